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
# Only Eigen's MPL-2.0 parts: including one of its LGPL parts is a compile error (the build links nothing GPL/LGPL).
add_compile_definitions(EIGEN_MPL2_ONLY)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(OpenBLAS CONFIG REQUIRED)
find_package(assimp REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)  # Debian libopenmesh-dev: imported targets OpenMeshCore, OpenMeshTools
find_package(nlohmann_json 3 REQUIRED)  # Debian nlohmann-json3-dev (header-only): the JSON files io writes

# Link targets by dependency (explicit source lists): a trainer that builds its organ in code links organbem::core +
# organbem::bullet and never sees yaml-cpp, assimp or OpenMesh (tests/consumer proves it).
#   organbem::core     numerics on Eigen (OpenBLAS LAPACK for the dense LU, OpenMP for the assembly)
#   organbem::contact  tool-organ collision on FCL / libccd
#   organbem::io       meshes, scenes, results, run recorder on assimp, yaml-cpp, OpenMesh (nlohmann-json inside)
#   organbem::bullet   the organ in a btDiscreteDynamicsWorld (core + contact + Bullet)
#   organbem::scene    scripted scenes run in Bullet (io + bullet): organbem run
#   organbem::organbem everything but Bullet (core + contact + io), as before the split
function(organbem_library target export_name)
  add_library(${target} SHARED ${ARGN})
  add_library(organbem::${export_name} ALIAS ${target})
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  # INSTALL_RPATH $ORIGIN: each library finds the others beside it (an executable's RUNPATH covers only its direct
  # dependencies, and --as-needed drops the ones it does not call).
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name} VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR} INSTALL_RPATH "$ORIGIN")
  install(TARGETS ${target} EXPORT OrganBEMTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

set(_core plugin/core)
organbem_library(organbem_core core
  ${_core}/bem_assembly.cpp ${_core}/bem_blocks.cpp ${_core}/bem_compressed.cpp ${_core}/bem_integrals.cpp
  ${_core}/bem_layout.cpp ${_core}/boundary_conditions.cpp ${_core}/cluster_tree.cpp ${_core}/compressed_basis.cpp
  ${_core}/contact_friction.cpp
  ${_core}/contact_solve.cpp ${_core}/contact_solver.cpp ${_core}/dense_lu.cpp ${_core}/face_contact.cpp ${_core}/gmres.cpp
  ${_core}/hlu.cpp ${_core}/hmatrix.cpp
  ${_core}/implicit_coupling.cpp ${_core}/instrument_script.cpp ${_core}/kelvin.cpp ${_core}/material.cpp
  ${_core}/mesh_check.cpp ${_core}/mesh_generate.cpp ${_core}/mesh_topology.cpp ${_core}/organ_model.cpp
  ${_core}/organ_state.cpp ${_core}/precompute_estimate.cpp ${_core}/progress_report.cpp ${_core}/quadrature.cpp
  ${_core}/region.cpp ${_core}/restoring.cpp
  ${_core}/support_check.cpp ${_core}/tool_shape.cpp ${_core}/verification.cpp ${_core}/visual_mapping.cpp)
target_include_directories(organbem_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(organbem_core PUBLIC Eigen3::Eigen PRIVATE OpenMP::OpenMP_CXX ${OpenBLAS_LIBRARIES})
# The quadrature kernels never read errno: without it sqrt is one instruction (no library call / branch per point).
set_source_files_properties(${PROJECT_SOURCE_DIR}/plugin/core/bem_integrals.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)

find_package(fcl REQUIRED)
organbem_library(organbem_contact contact plugin/contact/contact_detection.cpp)
target_link_libraries(organbem_contact PUBLIC organbem_core PRIVATE fcl)

set(_io plugin/io)
organbem_library(organbem_io io
  ${_io}/mesh_file.cpp ${_io}/mesh_io.cpp ${_io}/mesh_off.cpp ${_io}/mesh_ply.cpp ${_io}/mesh_polygons.cpp
  ${_io}/mesh_prepare.cpp ${_io}/output_file.cpp ${_io}/result_io.cpp ${_io}/run_recorder.cpp ${_io}/scene.cpp
  ${_io}/scene_bem.cpp ${_io}/scene_instruments.cpp ${_io}/scene_loads.cpp ${_io}/scene_mesh.cpp ${_io}/scene_organ.cpp
  ${_io}/scene_output.cpp ${_io}/scene_reader.cpp ${_io}/scene_region.cpp ${_io}/scene_simulation.cpp
  ${_io}/subprocess.cpp ${_io}/summary_json.cpp ${_io}/surface_png.cpp)
target_link_libraries(organbem_io PUBLIC organbem_core
  PRIVATE OpenMP::OpenMP_CXX assimp::assimp yaml-cpp OpenMeshCore OpenMeshTools nlohmann_json::nlohmann_json)

add_library(organbem INTERFACE)
add_library(organbem::organbem ALIAS organbem)
target_link_libraries(organbem INTERFACE organbem_core organbem_contact organbem_io)
set_target_properties(organbem PROPERTIES EXPORT_NAME organbem)
install(TARGETS organbem EXPORT OrganBEMTargets)

# --- Bullet glue: organbem::bullet (users' btRigidBody / btDiscreteDynamicsWorld in its API), organbem::scene -----
find_package(Bullet REQUIRED)  # CMake's FindBullet: absolute library paths, /usr/include/bullet
set(_bt plugin/bullet)
organbem_library(organbem_bullet bullet
  ${_bt}/bullet_instruments.cpp ${_bt}/bullet_organ.cpp ${_bt}/bullet_shapes.cpp ${_bt}/world_hook.cpp)
target_include_directories(organbem_bullet PUBLIC ${BULLET_INCLUDE_DIRS})
target_link_libraries(organbem_bullet PUBLIC organbem_core organbem_contact ${BULLET_LIBRARIES})
organbem_library(organbem_scene scene ${_bt}/scene_run.cpp)
target_link_libraries(organbem_scene PUBLIC organbem_io organbem_bullet)

add_executable(organbem_cli plugin/cli/main.cpp plugin/cli/progress_printer.cpp plugin/cli/report.cpp
  plugin/cli/report_contact.cpp plugin/cli/report_scaling.cpp)
set_target_properties(organbem_cli PROPERTIES OUTPUT_NAME organbem INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
target_link_libraries(organbem_cli PRIVATE organbem organbem_scene)

# --- install + CMake package ---------------------------------------------------------------------
include(CMakePackageConfigHelpers)
set(ORGANBEM_HAS_BULLET TRUE)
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
