# Benchmarks (Google Benchmark); built with the project, run by hand, not a ctest test:
#   ./build/tests/bench/organbem_bench [--benchmark_filter=BasisUpdate]
find_package(benchmark REQUIRED)
add_executable(organbem_bench bench_bem.cpp bench_contact.cpp)
target_link_libraries(organbem_bench PRIVATE organbem benchmark::benchmark OpenMP::OpenMP_CXX ${OpenBLAS_LIBRARIES})  # dgemm
