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
