# Fuzz targets (issue 11): the scene parser, the mesh readers (one binary per format) and the model cache loader.
#
# Normal build: organbem_fuzz_replay_TARGET (the target + replay_main.cpp) and the ctest fuzz_regressions.TARGET,
#   which replays tests/fuzz/regressions/TARGET/* (every crash a fuzzer found) and tests/fuzz/seeds/TARGET/*.
# -DORGANBEM_FUZZ=ON with clang (CC=clang-14 CXX=clang++-14): also organbem_fuzz_TARGET, linked with libFuzzer;
#   the library is built with -fsanitize=fuzzer-no-link,address,undefined (top-level CMakeLists.txt).
#   `cmake --build build-fuzz --target organbem_fuzz_all`, then .ci/fuzz.sh build-fuzz SECONDS runs each one.

set(ORGANBEM_FUZZ_TARGETS scene mesh_obj mesh_stl mesh_ply mesh_off mesh_gltf mesh_glb cache cache_payload)
add_library(organbem_fuzz_replay_main OBJECT replay_main.cpp)
if(ORGANBEM_FUZZ)
  add_custom_target(organbem_fuzz_all)
endif()

foreach(t IN LISTS ORGANBEM_FUZZ_TARGETS)
  set(_defs ORGANBEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(t MATCHES "^mesh_(.*)$")
    set(_src fuzz_mesh.cpp)
    list(APPEND _defs ORGANBEM_FUZZ_EXT=".${CMAKE_MATCH_1}")
  else()
    set(_src fuzz_${t}.cpp)
  endif()

  add_executable(organbem_fuzz_replay_${t} ${_src} $<TARGET_OBJECTS:organbem_fuzz_replay_main>)
  target_link_libraries(organbem_fuzz_replay_${t} PRIVATE organbem)
  target_compile_definitions(organbem_fuzz_replay_${t} PRIVATE ${_defs})
  add_test(NAME fuzz_regressions.${t}
    COMMAND organbem_fuzz_replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t} ${CMAKE_CURRENT_SOURCE_DIR}/seeds/${t})
  set_tests_properties(fuzz_regressions.${t} PROPERTIES LABELS fuzz_regressions TIMEOUT 120
    ENVIRONMENT "OMP_NUM_THREADS=2")

  if(ORGANBEM_FUZZ)
    add_executable(organbem_fuzz_${t} ${_src})
    target_link_libraries(organbem_fuzz_${t} PRIVATE organbem)
    target_compile_definitions(organbem_fuzz_${t} PRIVATE ${_defs})
    target_compile_options(organbem_fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_options(organbem_fuzz_${t} PRIVATE -fsanitize=fuzzer)
    add_dependencies(organbem_fuzz_all organbem_fuzz_${t})
  endif()
endforeach()
