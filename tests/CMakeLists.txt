find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per source folder; tests mirror plugin/ paths (tests/core <-> plugin/core, ...).
foreach(dir core io cli contact bullet)
  file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/test_*.cpp)
  if(_srcs)
    add_executable(organbem_${dir}_tests ${_srcs})
    target_link_libraries(organbem_${dir}_tests PRIVATE organbem GTest::gtest_main)
    if(dir STREQUAL "bullet" AND TARGET organbem_bullet)
      target_link_libraries(organbem_${dir}_tests PRIVATE organbem_bullet)
    endif()
    target_compile_definitions(organbem_${dir}_tests PRIVATE
      ORGANBEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      ORGANBEM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
      ORGANBEM_CLI="$<TARGET_FILE:organbem_cli>")
    add_dependencies(organbem_${dir}_tests organbem_cli)
    gtest_discover_tests(organbem_${dir}_tests DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")
  endif()
endforeach()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/consumer/consumer_test.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/consumer/consumer_test.cmake)
endif()

# Fuzz targets (-DORGANBEM_FUZZ=ON with clang) and, in every build, the replay of their regression inputs.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/CMakeLists.txt)
  add_subdirectory(fuzz)
endif()

# Sanitizer builds (-DORGANBEM_SANITIZE=...): the consumer projects ctest builds get the same -fsanitize flags, so
# no unsanitized code shares Eigen objects with sanitized code (Eigen's aligned allocator differs under ASan).
# CMake seeds CMAKE_CXX_FLAGS / CMAKE_EXE_LINKER_FLAGS from CXXFLAGS / LDFLAGS (consumer.configure is --fresh).
if(ORGANBEM_SANITIZE_FLAGS AND TEST consumer.configure)
  list(JOIN ORGANBEM_SANITIZE_FLAGS " " _organbem_san)
  set_property(TEST consumer.configure APPEND PROPERTY ENVIRONMENT
    "CXXFLAGS=${_organbem_san}" "LDFLAGS=${_organbem_san}")
endif()

# Label sanitizer_slow: the tests that dominate a sanitizer run (each 45-95 s under ASan+UBSan on 2 cores, 430 of
# the suite's 895 s; 10-18 s in Release). .ci/run runs them; ORGANBEM_ASAN_CTEST_ARGS="-LE sanitizer_slow" leaves
# them out when time is short (about 3.5 minutes less on 2 cores). The labels are set when ctest reads the
# gtest-discovered tests (an include file read after theirs; a name that is gone is ignored).
set(ORGANBEM_SANITIZER_SLOW_TESTS
  Hertz.RigidSphereOnElasticBlockMatchesHertzForceAndContactRadius
  HertzScene.RunPathMatchesHertzForceAndContactRadius
  PoissonRatios/LameSphere.InnerRadialDisplacementConvergesAtSecondOrder/0.3
  PoissonRatios/LameSphere.InnerRadialDisplacementConvergesAtSecondOrder/0.45
  PullPush.SameForceGivesDisplacementInverseToTheShearModulus
  BulletOrgan.DynamicPlateSweepRestsOnEveryMassAndModulus)
set(_organbem_slow_labels "")
foreach(t IN LISTS ORGANBEM_SANITIZER_SLOW_TESTS)
  string(APPEND _organbem_slow_labels "set_tests_properties([=[${t}]=] PROPERTIES LABELS sanitizer_slow)\n")
endforeach()
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/sanitizer_slow_labels.cmake CONTENT "${_organbem_slow_labels}")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/sanitizer_slow_labels.cmake)
