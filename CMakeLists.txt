cmake_minimum_required(VERSION 3.25)
project(OrganBEM VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(ORGANBEM_BUILD_TESTS "Build the test suite and benchmarks" ON)
option(ORGANBEM_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang: CC=clang-14 CXX=clang++-14)" OFF)
# Sanitizers for every target of this project (library, CLI, tests) and, through the tests' environment, the
# consumer projects built by ctest: e.g. "address,undefined" or "thread" (see .ci/run and .ci/*.supp).
set(ORGANBEM_SANITIZE "" CACHE STRING "-fsanitize= list for every target, e.g. address,undefined or thread")
set(ORGANBEM_SANITIZE_FLAGS "")
if(ORGANBEM_SANITIZE)
  set(ORGANBEM_SANITIZE_FLAGS -fsanitize=${ORGANBEM_SANITIZE} -fno-omit-frame-pointer)
  if(ORGANBEM_SANITIZE MATCHES "undefined")
    list(APPEND ORGANBEM_SANITIZE_FLAGS -fno-sanitize-recover=undefined)
  endif()
endif()
if(ORGANBEM_FUZZ)
  # The library is instrumented for coverage (fuzzer-no-link); the fuzz targets link libFuzzer (tests/fuzz).
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "ORGANBEM_FUZZ needs clang (CC=clang-14 CXX=clang++-14)")
  endif()
  if(NOT ORGANBEM_SANITIZE)
    set(ORGANBEM_SANITIZE "address,undefined" CACHE STRING "" FORCE)
    set(ORGANBEM_SANITIZE_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  endif()
  list(APPEND ORGANBEM_SANITIZE_FLAGS -fsanitize=fuzzer-no-link)
endif()
if(ORGANBEM_SANITIZE_FLAGS)
  add_compile_options(${ORGANBEM_SANITIZE_FLAGS})
  add_link_options(${ORGANBEM_SANITIZE_FLAGS})
endif()

include(GNUInstallDirs)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(OpenBLAS CONFIG REQUIRED)
find_package(assimp REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)  # Debian libopenmesh-dev: imported targets OpenMeshCore, OpenMeshTools

# --- core numerics: Eigen (+ OpenBLAS LAPACK for the dense LU) only -----------------------------
file(GLOB ORGANBEM_CORE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/plugin/core/*.cpp)
# --- scene and mesh IO: assimp, yaml-cpp; mesh preparation (plugin/io/mesh_prepare.cpp): OpenMesh ---------------------------------------------------------
file(GLOB ORGANBEM_IO_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/plugin/io/*.cpp)

add_library(organbem SHARED ${ORGANBEM_CORE_SOURCES} ${ORGANBEM_IO_SOURCES})
add_library(organbem::organbem ALIAS organbem)
target_include_directories(organbem PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(organbem PUBLIC Eigen3::Eigen
  PRIVATE OpenMP::OpenMP_CXX ${OpenBLAS_LIBRARIES} assimp::assimp yaml-cpp OpenMeshCore OpenMeshTools)
target_compile_options(organbem PRIVATE -Wall -Wextra)
# The quadrature kernels never read errno: without it sqrt is one instruction (no library call / branch per point).
set_source_files_properties(${PROJECT_SOURCE_DIR}/plugin/core/bem_integrals.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
# --- contact: FCL / libccd (candidate triangles, tool shapes); private to the library -----------------------
file(GLOB ORGANBEM_CONTACT_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/plugin/contact/*.cpp)
if(ORGANBEM_CONTACT_SOURCES)
  find_package(fcl REQUIRED)
  target_sources(organbem PRIVATE ${ORGANBEM_CONTACT_SOURCES})
  target_link_libraries(organbem PRIVATE fcl)
endif()
set_target_properties(organbem PROPERTIES EXPORT_NAME organbem VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})

file(GLOB ORGANBEM_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/plugin/cli/*.cpp)
if(NOT ORGANBEM_CLI_SOURCES)
  message(FATAL_ERROR "plugin/cli has no sources")
endif()
add_executable(organbem_cli ${ORGANBEM_CLI_SOURCES})
set_target_properties(organbem_cli PROPERTIES OUTPUT_NAME organbem INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
target_link_libraries(organbem_cli PRIVATE organbem)

# --- Bullet glue: its own library, organbem::bullet (users' btRigidBody / btDiscreteDynamicsWorld in its API) -----
file(GLOB ORGANBEM_BULLET_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/plugin/bullet/*.cpp)
if(ORGANBEM_BULLET_SOURCES)
  find_package(Bullet REQUIRED)  # CMake's FindBullet: absolute library paths, /usr/include/bullet
  add_library(organbem_bullet SHARED ${ORGANBEM_BULLET_SOURCES})
  add_library(organbem::bullet ALIAS organbem_bullet)
  target_include_directories(organbem_bullet PUBLIC ${BULLET_INCLUDE_DIRS})
  target_link_libraries(organbem_bullet PUBLIC organbem ${BULLET_LIBRARIES})
  target_compile_options(organbem_bullet PRIVATE -Wall -Wextra)
  set_target_properties(organbem_bullet PROPERTIES EXPORT_NAME bullet VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR})
  target_link_libraries(organbem_cli PRIVATE organbem_bullet)
  install(TARGETS organbem_bullet EXPORT OrganBEMTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

# --- install + CMake package ---------------------------------------------------------------------
include(CMakePackageConfigHelpers)
if(TARGET organbem_bullet)
  set(ORGANBEM_HAS_BULLET TRUE)
else()
  set(ORGANBEM_HAS_BULLET FALSE)
endif()
install(TARGETS organbem EXPORT OrganBEMTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS organbem_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/organbem DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT OrganBEMTargets NAMESPACE organbem::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/OrganBEM)
configure_package_config_file(cmake/OrganBEMConfig.cmake.in
  ${PROJECT_BINARY_DIR}/OrganBEMConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/OrganBEM)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/OrganBEMConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/OrganBEMConfig.cmake ${PROJECT_BINARY_DIR}/OrganBEMConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/OrganBEM)

if(ORGANBEM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
