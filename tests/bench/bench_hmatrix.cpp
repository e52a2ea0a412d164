// Compressed (hierarchical-matrix) BEM against the dense path, side by side on icospheres (issue 14):
//   ./build/tests/bench/organbem_bench_hmatrix [--benchmark_filter=/14] [--benchmark_repetitions=3]
// Frequency 14 = 1962 vertices, 22 = 4842; the bottom quarter clamped with a prescribed shear (mixed system).
// Dense: assemble_system (A, prescribed rhs), dense_lu_factor + solve, A x by dgemv. Compressed: compress_system
// (H-matrix at eps, regularisation, block-Jacobi LUs), GMRES to 0.1 eps, H x. Memory counters are the bytes of the
// matrix entries (dense: 8 n^2; compressed: H blocks + leaf LUs).
// BM_ModelBuild/<solver>/<frequency>: the whole build_organ_model (bem.solver dense = 0 or compressed = 1 at the
// default bem.tolerance) of the same icosphere with the 100 vertices nearest the top pole loadable (300 basis
// columns; the compressed build costs one GMRES solve per column), each in a forked child: peak_MB is that child's
// peak resident set (getrusage), so the two solvers' peaks do not mix. Frequency 14 = 1962 vertices, 22 = 4842,
// 32 = 10242 (compressed only, about 10 min; dense would hold 7 GB). Run these rows on their own (the filter below):
// a child forked after OpenMP ran in the parent may hang in libgomp.
//   ./build/tests/bench/organbem_bench_hmatrix --benchmark_filter=ModelBuild
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <numeric>

#include <Eigen/Core>
#include <benchmark/benchmark.h>

#include "../../plugin/core/bem_assembly.hpp"
#include "../../plugin/core/bem_compressed.hpp"
#include "organbem/detail/dense_lu.hpp"
#include "organbem/detail/verification.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/organ_model.hpp"

namespace {

using namespace organbem;

constexpr double kEps = 1e-6;

struct Problem {
  SurfaceMesh mesh;
  BemLayout layout;
  IntegrationRules rules;
  ScaledGeometry geo;
  Eigen::Matrix<double, Eigen::Dynamic, 3> ubar;
  std::unique_ptr<AssembledSystem> dense;        // on first use
  std::unique_ptr<CompressedSystem> compressed;  // on first use
};

Problem& problem(int frequency) {
  static std::map<int, std::unique_ptr<Problem>> cache;
  auto& p = cache[frequency];
  if (p) return *p;
  p = std::make_unique<Problem>();
  p->mesh = generate_mesh({"icosphere", {{"radius", {0.05}}, {"frequency", {double(frequency)}}}});
  const int nv = static_cast<int>(p->mesh.vertices.rows());
  BoundaryConditions bc;
  bc.fixed.assign(nv, 0);
  Eigen::MatrixX3d u = Eigen::MatrixX3d::Zero(nv, 3);
  for (int v = 0; v < nv; ++v)
    if (p->mesh.vertices(v, 2) < -0.025) bc.fixed[v] = 1, u.row(v) << 1e-3 * p->mesh.vertices(v, 2), 0.0, 2e-4;
  p->layout = make_bem_layout(p->mesh, bc, 40.0);
  p->rules = make_integration_rules(QuadratureOptions{}, 0.3);
  p->geo = make_scaled_geometry(p->mesh, 0.1, p->rules);
  p->ubar = u / 0.1;
  return *p;
}

HMatrixOptions hm_options() {
  HMatrixOptions o;
  o.tolerance = kEps;
  o.leaf_size = 32;
  return o;
}

void sizes(benchmark::State& state, const Problem& p) {
  state.counters["vertices"] = static_cast<double>(p.mesh.vertices.rows());
  state.counters["unknowns"] = p.layout.size();
}

void BM_DenseAssembly(benchmark::State& state) {
  Problem& p = problem(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    auto sys = std::make_unique<AssembledSystem>(assemble_system(p.geo, p.layout, p.ubar, p.rules, nullptr, 0, 0));
    benchmark::DoNotOptimize(sys->at.data());
    if (!p.dense) p.dense = std::move(sys);
  }
  sizes(state, p);
  state.counters["matrix_MB"] = 8.0 * p.layout.size() * double(p.layout.size()) / 1e6;
}

void BM_CompressedAssembly(benchmark::State& state) {
  Problem& p = problem(static_cast<int>(state.range(0)));
  double hm = 0.0, pre = 0.0;
  for (auto _ : state) {
    auto s = std::make_unique<CompressedSystem>(compress_system(p.geo, p.layout, p.ubar, p.rules, hm_options()));
    hm += s->seconds_compress;
    pre += s->seconds_preconditioner;
    if (!p.compressed) p.compressed = std::move(s);
  }
  sizes(state, p);
  const CompressedSystem& s = *p.compressed;
  double lu_bytes = 0.0;
  for (const auto& lu : s.leaf_lu) lu_bytes += 8.0 * static_cast<double>(lu.matrixLU().size());
  using benchmark::Counter;
  state.counters["hmatrix_s"] = Counter(hm, Counter::kAvgIterations);
  state.counters["precond_s"] = Counter(pre, Counter::kAvgIterations);
  state.counters["matrix_MB"] = (static_cast<double>(s.m.memory_bytes()) + lu_bytes) / 1e6;
  state.counters["storage_ratio"] = s.m.storage_ratio();
  state.counters["max_rank"] = s.m.max_rank();
}

void BM_DenseSolve(benchmark::State& state) {  // LU factor + one solve
  Problem& p = problem(static_cast<int>(state.range(0)));
  if (!p.dense) p.dense = std::make_unique<AssembledSystem>(assemble_system(p.geo, p.layout, p.ubar, p.rules, nullptr, 0, 0));
  for (auto _ : state) {
    Eigen::MatrixXd at = p.dense->at;
    const DenseLu lu = dense_lu_factor(std::move(at), /*transposed=*/true);
    Eigen::MatrixXd b = p.dense->prescribed_rhs;
    dense_lu_solve(lu, b);
    benchmark::DoNotOptimize(b.data());
  }
  sizes(state, p);
}

void BM_CompressedSolve(benchmark::State& state) {  // GMRES with the block-Jacobi preconditioner
  Problem& p = problem(static_cast<int>(state.range(0)));
  if (!p.compressed) p.compressed = std::make_unique<CompressedSystem>(compress_system(p.geo, p.layout, p.ubar, p.rules, hm_options()));
  GmresResult r;
  for (auto _ : state) {
    const Eigen::VectorXd x = p.compressed->solve(p.compressed->prescribed_rhs, 0.1 * kEps, &r);
    benchmark::DoNotOptimize(x.data());
  }
  sizes(state, p);
  state.counters["iterations"] = r.iterations;
}

// Preconditioners side by side on the same H-matrix (eps = 1e-8, the model's default) and the same 96 right-hand
// sides (random, the worst case for GMRES), solved to 1e-10 as the model's basis columns are:
//   BM_PreconditionedColumns/<frequency>/0   block-Jacobi over clusters of <= 160 points (kPreconditionerPoints)
//   BM_PreconditionedColumns/<frequency>/<k> H-LU at eps 10^-k
// Counters: precond_s (building the preconditioner), precond_MB, iterations (the most any column took), and the
// time per iteration is the solve of the 96 columns.
void BM_PreconditionedColumns(benchmark::State& state) {
  Problem& p = problem(static_cast<int>(state.range(0)));
  const int k = static_cast<int>(state.range(1));
  HMatrixOptions o = hm_options();
  o.tolerance = 1e-8;
  const CompressedSystem s =
      compress_system(p.geo, p.layout, p.ubar, p.rules, o, {}, 160, k > 0 ? std::pow(10.0, -k) : 0.0);
  Eigen::MatrixXd b(s.size(), 96);
  std::srand(7);
  b.setRandom();
  int iterations = 0;
  for (auto _ : state) {
    const Eigen::MatrixXd x = s.solve_many(b, 1e-10, &iterations);
    benchmark::DoNotOptimize(x.data());
  }
  sizes(state, p);
  double bytes = s.hlu ? static_cast<double>(s.hlu->memory_bytes()) : 0.0;
  for (const auto& lu : s.leaf_lu) bytes += 8.0 * static_cast<double>(lu.matrixLU().size());
  state.counters["precond_s"] = s.seconds_preconditioner;
  if (s.hlu) state.counters["hlu_aca_s"] = s.hlu->seconds_build, state.counters["hlu_factor_s"] = s.hlu->seconds_factor;
  state.counters["precond_MB"] = bytes / 1e6;
  state.counters["hmatrix_MB"] = static_cast<double>(s.m.memory_bytes()) / 1e6;
  state.counters["iterations"] = iterations;
}

void BM_DenseMatvec(benchmark::State& state) {
  Problem& p = problem(static_cast<int>(state.range(0)));
  if (!p.dense) p.dense = std::make_unique<AssembledSystem>(assemble_system(p.geo, p.layout, p.ubar, p.rules, nullptr, 0, 0));
  const Eigen::VectorXd x = Eigen::VectorXd::Ones(p.layout.size());
  Eigen::VectorXd y;
  for (auto _ : state) {
    y.noalias() = p.dense->at.transpose() * x;
    benchmark::DoNotOptimize(y.data());
  }
  sizes(state, p);
}

void BM_CompressedMatvec(benchmark::State& state) {
  Problem& p = problem(static_cast<int>(state.range(0)));
  if (!p.compressed) p.compressed = std::make_unique<CompressedSystem>(compress_system(p.geo, p.layout, p.ubar, p.rules, hm_options()));
  const Eigen::VectorXd x = Eigen::VectorXd::Ones(p.layout.size());
  Eigen::VectorXd y;
  for (auto _ : state) {
    p.compressed->apply(x, y);
    benchmark::DoNotOptimize(y.data());
  }
  sizes(state, p);
  if (p.dense) {
    const Eigen::VectorXd yd = p.dense->at.transpose() * x;
    state.counters["rel_error"] = (y - yd).norm() / yd.norm();
  }
}

// The model of BM_ModelBuild: bottom quarter fixed, the kLoadable vertices nearest the top pole loadable (G 10 kPa,
// nu 0.3).
constexpr int kLoadable = 100;
OrganModelSpec build_spec(int frequency, BemSolver solver) {
  OrganModelSpec spec = pole_loadable_sphere_spec(frequency, kLoadable, 1e4, 0.3);
  spec.options.solver = solver;
  return spec;
}

void BM_ModelBuild(benchmark::State& state) {
  const BemSolver solver = state.range(0) ? BemSolver::compressed : BemSolver::dense;
  const int frequency = static_cast<int>(state.range(1));
  double seconds[4] = {0, 0, 0, 0};  // total, assembly, factor, basis
  long peak_kb = 0;
  int vertices = 0, columns = 0;
  for (auto _ : state) {
    int fd[2];
    if (pipe(fd) != 0) {
      state.SkipWithError("pipe failed");
      return;
    }
    const pid_t pid = fork();
    if (pid == 0) {  // child: build, report the timings, exit without unwinding the benchmark
      close(fd[0]);
      const OrganModelSpec spec = build_spec(frequency, solver);
      const auto t0 = std::chrono::steady_clock::now();
      const auto model = build_organ_model(spec);
      double out[6] = {std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                       model->timings.assembly_seconds, model->timings.factor_seconds, model->timings.basis_seconds,
                       static_cast<double>(spec.mesh.vertices.rows()), static_cast<double>(model->basis.column_count())};
      const ssize_t written = write(fd[1], out, sizeof out);
      _exit(written == static_cast<ssize_t>(sizeof out) ? 0 : 1);
    }
    close(fd[1]);
    double in[6] = {0, 0, 0, 0, 0, 0};
    const ssize_t got = read(fd[0], in, sizeof in);
    close(fd[0]);
    int status = 0;
    struct rusage use {};
    wait4(pid, &status, 0, &use);
    if (got != static_cast<ssize_t>(sizeof in) || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      state.SkipWithError("the build failed");
      return;
    }
    state.SetIterationTime(in[0]);
    for (int k = 0; k < 4; ++k) seconds[k] += in[k];
    peak_kb = std::max(peak_kb, static_cast<long>(use.ru_maxrss));
    vertices = static_cast<int>(in[4]);
    columns = static_cast<int>(in[5]);
  }
  using benchmark::Counter;
  state.counters["vertices"] = vertices;
  state.counters["columns"] = columns;
  state.counters["assembly_s"] = Counter(seconds[1], Counter::kAvgIterations);
  state.counters["factor_s"] = Counter(seconds[2], Counter::kAvgIterations);
  state.counters["basis_s"] = Counter(seconds[3], Counter::kAvgIterations);
  state.counters["peak_MB"] = static_cast<double>(peak_kb) / 1024.0;
}

// Side by side per size: assembly, solve, then matvec (the matvec's rel_error compares against the dense A).
#define ORGANBEM_SIZES ->Arg(14)->Arg(22)
BENCHMARK(BM_DenseAssembly) ORGANBEM_SIZES->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_CompressedAssembly) ORGANBEM_SIZES->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_DenseSolve) ORGANBEM_SIZES->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_CompressedSolve) ORGANBEM_SIZES->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_DenseMatvec) ORGANBEM_SIZES->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CompressedMatvec) ORGANBEM_SIZES->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PreconditionedColumns)
    ->ArgNames({"frequency", "hlu"})
    ->Args({14, 0})->Args({14, 2})->Args({14, 3})->Args({14, 4})->Args({22, 0})->Args({22, 2})->Args({22, 3})->Args({22, 4})
    ->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_ModelBuild)
    ->ArgNames({"compressed", "frequency"})
    ->Args({0, 14})->Args({1, 14})->Args({0, 22})->Args({1, 22})->Args({1, 32})
    ->Unit(benchmark::kSecond)->Iterations(1)->UseManualTime();

}  // namespace

BENCHMARK_MAIN();
