// Precompute, basis-update, direct-solve and dense-LU timings on the generated organ meshes.
//
// The meshes and loads are organbem::table1_spec: bottom 15% of the z-range fixed, every other vertex loadable,
// one load case of 1 kPa on the triangles of the 10 vertices nearest the top.
#include <algorithm>
#include <map>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>
#include <benchmark/benchmark.h>

#include "organbem/detail/dense_lu.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/detail/verification.hpp"

namespace {

struct Case {
  organbem::OrganModelSpec spec;
  int loaded_vertices = 0;
  std::shared_ptr<const organbem::OrganModel> model;  // built on first use
};

Case make_case(const std::string& kind) {
  Case c;
  c.spec = organbem::table1_spec(kind, &c.loaded_vertices);  // shared with `organbem report`
  return c;
}

// Specs are made once per mesh; models are built once, on first use, outside the timed loops.
Case& get_case(const std::string& kind, bool with_model) {
  static std::map<std::string, Case> cases;
  auto it = cases.find(kind);
  if (it == cases.end()) it = cases.emplace(kind, make_case(kind)).first;
  if (with_model && !it->second.model) it->second.model = organbem::build_organ_model(it->second.spec);
  return it->second;
}

extern "C" void dgemm_(const char* ta, const char* tb, const int* m, const int* n, const int* k, const double* alpha,
                       const double* a, const int* lda, const double* b, const int* ldb, const double* beta, double* c,
                       const int* ldc, std::size_t ta_len, std::size_t tb_len);

void set_size_counters(benchmark::State& state, const Case& c) {
  state.counters["vertices"] = static_cast<double>(c.spec.mesh.vertices.rows());
  state.counters["loaded_vertices"] = c.loaded_vertices;
  if (c.model) {
    state.counters["unknowns"] = c.model->layout.size();
    state.counters["basis_columns"] = c.model->basis.column_count();
  }
}

// Precompute: boundary integration, LU factorisation and basis columns, with each phase as a counter.
void BM_Assembly(benchmark::State& state, const std::string& kind) {
  Case& c = get_case(kind, false);
  double assembly = 0, factor = 0, basis = 0;
  for (auto _ : state) {
    auto model = organbem::build_organ_model(c.spec);
    assembly += model->timings.assembly_seconds;
    factor += model->timings.factor_seconds;
    basis += model->timings.basis_seconds;
    if (!c.model) c.model = std::move(model);
  }
  set_size_counters(state, c);
  using benchmark::Counter;
  state.counters["assembly_s"] = Counter(assembly, Counter::kAvgIterations);
  state.counters["factor_s"] = Counter(factor, Counter::kAvgIterations);
  state.counters["basis_s"] = Counter(basis, Counter::kAvgIterations);
  // Rates of the dense phases (dgetrf: 2/3 n^3 flops; basis, dgetrs on m columns: 2 n^2 m), to compare with
  // BM_OpenBlasGemm, the rate this machine's BLAS reaches at all.
  const double n = c.model->layout.size(), m = c.model->basis.column_count();
  const double iters = static_cast<double>(state.iterations());
  state.counters["factor_gflops"] = 2.0 / 3.0 * n * n * n / (factor / iters) * 1e-9;
  state.counters["basis_gflops"] = 2.0 * n * n * m / (basis / iters) * 1e-9;
}

// Real-time path: one load update through the precomputed basis, the product over the load's nonzero columns giving
// every unknown (displacement of all free vertices, traction of all fixed ones); target <= 20 us for 10 loaded vertices.
void BM_BasisUpdate(benchmark::State& state, const std::string& kind) {
  const Case& c = get_case(kind, true);
  const organbem::BasisLoad load = organbem::basis_load(*c.model, c.model->spec.loads.front());
  Eigen::VectorXd x;
  for (auto _ : state) {
    organbem::apply_basis(c.model->basis, c.model->traction_scale, load, x);
    benchmark::DoNotOptimize(x.data());
  }
  set_size_counters(state, c);
  state.counters["load_columns"] = static_cast<double>(load.columns.size());
}

// The same through the static-solve API: load to basis columns (O(#F) checks), product, nodal output and forces.
void BM_BasisStaticSolve(benchmark::State& state, const std::string& kind) {
  const Case& c = get_case(kind, true);
  const organbem::SurfaceLoad& load = c.model->spec.loads.front();
  for (auto _ : state) {
    organbem::StaticSolution s = organbem::solve_static_by_basis(*c.model, load);
    benchmark::DoNotOptimize(s.displacement.data());
  }
  set_size_counters(state, c);
}

// Standard BEM with the cached LU: load integration plus one forward/back substitution.
void BM_DirectSolve(benchmark::State& state, const std::string& kind) {
  const Case& c = get_case(kind, true);
  const organbem::SurfaceLoad& load = c.model->spec.loads.front();
  for (auto _ : state) {
    organbem::StaticSolution s = organbem::solve_static_direct(*c.model, load);
    benchmark::DoNotOptimize(s.displacement.data());
  }
  set_size_counters(state, c);
}

// Dense LU of the kidney system's size (3 * 1294 unknowns): Eigen's PartialPivLU against OpenBLAS dgetrf.
constexpr int kLuSize = 3882;

const Eigen::MatrixXd& lu_matrix() {
  static const Eigen::MatrixXd a = [] {
    std::srand(42);
    Eigen::MatrixXd m = Eigen::MatrixXd::Random(kLuSize, kLuSize);
    m.diagonal().array() += kLuSize;  // diagonally dominant: well conditioned
    return m;
  }();
  return a;
}

void BM_EigenLU(benchmark::State& state) {
  Eigen::MatrixXd work;
  for (auto _ : state) {
    state.PauseTiming();
    work = lu_matrix();
    state.ResumeTiming();
    Eigen::PartialPivLU<Eigen::Ref<Eigen::MatrixXd>> lu(work);  // in place, like dgetrf
    benchmark::DoNotOptimize(lu.matrixLU().data());
  }
  state.counters["n"] = kLuSize;
  state.counters["eigen_threads"] = Eigen::nbThreads();
}

void BM_OpenBlasLU(benchmark::State& state) {
  Eigen::MatrixXd work;
  for (auto _ : state) {
    state.PauseTiming();
    work = lu_matrix();
    state.ResumeTiming();
    organbem::DenseLu lu = organbem::dense_lu_factor(std::move(work));
    benchmark::DoNotOptimize(lu.lu.data());
  }
  state.counters["n"] = kLuSize;
}

// The machine's dense floating-point roof: OpenBLAS dgemm on the kidney basis's shape (n x n times n x 3420). No
// factorisation or triangular solve of the same size can beat this rate, so factor + full basis cannot take less than
// (2/3 n^3 + 2 n^2 m) / gflops.
void BM_OpenBlasGemm(benchmark::State& state) {
  const int n = kLuSize, m = 3420;
  const Eigen::MatrixXd& a = lu_matrix();
  const Eigen::MatrixXd b = a.leftCols(m);
  Eigen::MatrixXd c(n, m);
  const double one = 1.0, zero = 0.0;
  for (auto _ : state) {
    dgemm_("N", "N", &n, &m, &n, &one, a.data(), &n, b.data(), &n, &zero, c.data(), &n, 1, 1);
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["n"] = n;
  state.counters["m"] = m;
  state.counters["gflops"] = benchmark::Counter(2.0 * n * n * static_cast<double>(m) * 1e-9,
                                                benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

int main(int argc, char** argv) {
  using benchmark::RegisterBenchmark;
  const auto ms = benchmark::kMillisecond;
  const auto us = benchmark::kMicrosecond;
  for (const std::string kind : {"tissue", "tumor", "kidney"}) {
    RegisterBenchmark(("BM_Assembly/" + kind).c_str(), BM_Assembly, kind)->Unit(ms)->Iterations(1)
        ->Repetitions(5)->ReportAggregatesOnly(true);
    RegisterBenchmark(("BM_BasisUpdate/" + kind).c_str(), BM_BasisUpdate, kind)->Unit(us)
        ->Repetitions(5)->ReportAggregatesOnly(true);
    RegisterBenchmark(("BM_BasisStaticSolve/" + kind).c_str(), BM_BasisStaticSolve, kind)->Unit(us)
        ->Repetitions(5)->ReportAggregatesOnly(true);
    RegisterBenchmark(("BM_DirectSolve/" + kind).c_str(), BM_DirectSolve, kind)->Unit(ms)
        ->Repetitions(5)->ReportAggregatesOnly(true);
  }
  RegisterBenchmark("BM_EigenLU", BM_EigenLU)->Unit(ms)->Iterations(1)->Repetitions(5)->ReportAggregatesOnly(true);
  RegisterBenchmark("BM_OpenBlasLU", BM_OpenBlasLU)->Unit(ms)->Iterations(1)->Repetitions(5)
      ->ReportAggregatesOnly(true);
  RegisterBenchmark("BM_OpenBlasGemm", BM_OpenBlasGemm)->Unit(ms)->Iterations(1)->Repetitions(5)->UseRealTime()
      ->ReportAggregatesOnly(true);

  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
