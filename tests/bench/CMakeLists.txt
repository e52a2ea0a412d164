# Benchmarks (Google Benchmark); built with the project, run by hand, not a ctest test:
#   ./build/tests/bench/organbem_bench [--benchmark_filter=BasisUpdate]  (PrepareMesh: prepare-mesh, 500k triangles;
#   VisualMap: the visual map per frame, 100k visual vertices; CompressedBasis: the full-surface update from a dense
#   and a compressed basis, 5k vertices)
find_package(benchmark REQUIRED)
add_executable(organbem_bench bench_basis.cpp bench_bem.cpp bench_contact.cpp bench_mesh_prepare.cpp bench_visual_map.cpp)
target_link_libraries(organbem_bench PRIVATE organbem benchmark::benchmark OpenMP::OpenMP_CXX ${OpenBLAS_LIBRARIES})  # dgemm
# Compressed (H-matrix) against dense BEM on 2k and 5k-vertex icospheres (issue 14), about 5 minutes:
#   ./build/tests/bench/organbem_bench_hmatrix [--benchmark_filter=/14]
add_executable(organbem_bench_hmatrix bench_hmatrix.cpp)
target_link_libraries(organbem_bench_hmatrix PRIVATE organbem benchmark::benchmark OpenMP::OpenMP_CXX)
# Hertz indentation, OrganBEM against Bullet's deformable FEM (btDeformableMultiBodyDynamicsWorld, linear tets):
#   ./build/tests/bench/organbem_bench_fem [--benchmark_min_time=2]  (about 4 min; prints a side-by-side table)
if(TARGET organbem_bullet)
  add_executable(organbem_bench_fem bench_bullet_fem.cpp)
  target_link_libraries(organbem_bench_fem PRIVATE organbem organbem_bullet benchmark::benchmark ${BULLET_LIBRARIES})
  target_compile_definitions(organbem_bench_fem PRIVATE ORGANBEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    ORGANBEM_BENCH_CACHE_DIR="${CMAKE_CURRENT_BINARY_DIR}")
  # BulletOrgan::pre_tick with a kinematic and a dynamic probe: ./build/tests/bench/organbem_bench_bullet
  add_executable(organbem_bench_bullet bench_pre_tick.cpp)
  target_link_libraries(organbem_bench_bullet PRIVATE organbem organbem_bullet benchmark::benchmark ${BULLET_LIBRARIES})
endif()
