// The full-surface update from a dense and from a compressed deformation basis (issue 14: "full-surface update at 250
// contacts on a 5k-vertex organ >= 5x faster than the dense product"), side by side in one run:
//   ./build/tests/bench/organbem_bench --benchmark_filter=CompressedBasis --benchmark_repetitions=5
// Organ: a 50 mm icosphere (frequency 22: 4842 vertices, 14526 unknowns), the bottom quarter fixed (z < -25 mm), the
// kLoadable = 1000 vertices nearest the top pole loadable (3000 basis columns), G = 10 kPa, nu = 0.45. The dense
// model is cached in $ORGANBEM_BENCH_BASIS_CACHE or /tmp/organbem_bench_basis.obemcache (first run: about 1.5 min on
// 2 cores); each compressed basis is made from its columns once per process (compress_s).
// Load: an instrument footprint, the k loadable vertices nearest a point 8 mm from the pole, held (kStick) 0.5 mm
// into the organ; the tractions are solved once on the dense model. One iteration = contact_response (the step's
// full-surface update: x = prescribed response + basis columns x tractions / G) with those tractions.
//   BM_CompressedBasisUpdate/<form>/<k>        form 0: dense columns; form e > 0: compressed to bem.tolerance 1e-e.
//   BM_CompressedBasisContactSolve/<form>/<k>  a contact that starts: a new ContactSolver gathers its 3 x 3 blocks from the
//                                    basis (compressed: read from the blocks), factors and solves (no full surface).
// Counters: median_us / p99_us per iteration, basis_MB (the basis entries held), rel_error (|x - x_dense| / |x_dense|),
// and for compressed forms max_rank, low_rank (blocks) and compress_s.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "organbem/contact_solver.hpp"
#include "organbem/detail/compressed_basis.hpp"
#include "organbem/detail/verification.hpp"
#include "organbem/organ_model.hpp"

namespace {

using namespace organbem;

constexpr int kFrequency = 22, kLoadable = 1000;

const OrganModel& dense_model() {
  static const std::shared_ptr<const OrganModel> model = [] {
    const char* env = std::getenv("ORGANBEM_BENCH_BASIS_CACHE");
    std::string note;
    return load_or_build_organ_model(pole_loadable_sphere_spec(kFrequency, kLoadable, 1e4, 0.45), env ? env : "/tmp/organbem_bench_basis.obemcache", &note);
  }();
  return *model;
}

struct Compressed {
  std::shared_ptr<const OrganModel> model;
  double seconds = 0.0;
};

// The dense model's basis compressed to 10^-e (no LU: the update and the contact solve read the basis only).
const Compressed& compressed_model(int e) {
  static std::map<int, Compressed> cache;
  auto it = cache.find(e);
  if (it != cache.end()) return it->second;
  const OrganModel& d = dense_model();
  auto m = std::make_shared<OrganModel>();
  m->spec = d.spec;
  m->spec.options.basis = BasisStorage::compressed;
  m->spec.options.tolerance = std::pow(10.0, -e);
  m->layout = d.layout;
  m->length_scale = d.length_scale;
  m->traction_scale = d.traction_scale;
  m->vertex_areas = d.vertex_areas;
  m->key = organ_model_key(m->spec);
  m->basis = d.basis;
  std::vector<Eigen::Vector3d> rows, cols(d.basis.column_count());
  for (const CollocationPoint& p : d.layout.points) rows.push_back(p.position);
  for (size_t node = 0; node < d.basis.node_vertex.size(); ++node)
    for (int k = 0; k < 3; ++k) cols[d.basis.node_column[node] + k] = d.spec.mesh.vertices.row(d.basis.node_vertex[node]);
  CompressedBasisOptions o;
  o.tolerance = m->spec.options.tolerance;
  const auto t0 = std::chrono::steady_clock::now();
  m->basis.compressed = std::make_shared<const CompressedBasis>(compress_basis(d.basis.columns, rows, cols, o));
  Compressed c;
  c.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  m->basis.columns.resize(0, d.basis.column_count());
  c.model = std::move(m);
  return cache.emplace(e, std::move(c)).first->second;
}

// The footprint: the k loadable vertices nearest a point 8 mm from the pole, held 0.5 mm along -normal.
std::vector<ContactConstraint> footprint(const OrganModel& m, int k) {
  const Vertices& x = m.spec.mesh.vertices;
  const Eigen::Vector3d at = 0.05 * Eigen::Vector3d(0.16, 0.0, 1.0).normalized();
  std::vector<int> v;
  for (int i = 0; i < m.layout.vertex_count; ++i)
    if (vertex_loadable(m, i)) v.push_back(i);
  std::sort(v.begin(), v.end(),
            [&](int a, int b) { return (x.row(a).transpose() - at).norm() < (x.row(b).transpose() - at).norm(); });
  v.resize(std::min<size_t>(v.size(), static_cast<size_t>(k)));
  std::vector<ContactConstraint> out;
  for (int i : v) {
    ContactConstraint c;
    c.vertex = i;
    c.kind = ContactKind::kStick;
    c.target = -5e-4 * x.row(i).transpose().normalized();
    out.push_back(c);
  }
  return out;
}

struct Load {
  std::vector<ContactConstraint> cons;
  ContactSolution sol;  // tractions from the dense model
  Eigen::VectorXd x;    // the dense full-surface update
};
const Load& load(int k) {
  static std::map<int, Load> cache;
  auto it = cache.find(k);
  if (it != cache.end()) return it->second;
  const OrganModel& d = dense_model();
  Load l;
  l.cons = footprint(d, k);
  ContactSolver solver;
  l.sol = solver.solve(d, l.cons, d.basis.prescribed_response, 50, false);
  contact_response(d, l.cons, l.sol, d.basis.prescribed_response, l.x);
  return cache.emplace(k, std::move(l)).first->second;
}

double percentile(std::vector<double> t, double q) {
  if (t.empty()) return 0.0;
  std::sort(t.begin(), t.end());
  return t[std::min(t.size() - 1, static_cast<size_t>(q * static_cast<double>(t.size())))];
}

const OrganModel& model_of(int form) { return form == 0 ? dense_model() : *compressed_model(form).model; }

void form_counters(benchmark::State& state, int form) {
  const OrganModel& d = dense_model();
  state.counters["vertices"] = d.layout.vertex_count;
  state.counters["columns"] = d.basis.column_count();
  if (form == 0) {
    state.counters["basis_MB"] = 8e-6 * static_cast<double>(d.basis.columns.size());
    return;
  }
  const Compressed& c = compressed_model(form);
  const CompressedBasis& cb = *c.model->basis.compressed;
  state.counters["basis_MB"] = 1e-6 * static_cast<double>(cb.memory_bytes());
  state.counters["max_rank"] = cb.max_rank();
  state.counters["low_rank"] = cb.low_rank_blocks();
  state.counters["compress_s"] = c.seconds;
}

void BM_CompressedBasisUpdate(benchmark::State& state) {
  const int form = static_cast<int>(state.range(0));
  const OrganModel& m = model_of(form);
  const Load& l = load(static_cast<int>(state.range(1)));
  Eigen::VectorXd x;
  std::vector<double> times;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    contact_response(m, l.cons, l.sol, m.basis.prescribed_response, x);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    benchmark::DoNotOptimize(x.data());
  }
  int active = 0;
  for (char a : l.sol.active) active += a;
  state.counters["contacts"] = active;
  state.counters["median_us"] = 1e6 * percentile(times, 0.5);
  state.counters["p99_us"] = 1e6 * percentile(times, 0.99);
  state.counters["rel_error"] = (x - l.x).norm() / l.x.norm();
  form_counters(state, form);
  // Multiply-adds of the update (dense: n per loaded column).
  CompressedBasis::Terms terms;
  for (size_t i = 0; i < l.cons.size(); ++i)
    if (l.sol.active[i])
      for (int d = 0; d < 3; ++d) terms.emplace_back(m.basis.node_column[m.basis.vertex_nodes[m.basis.vertex_node_offset[l.cons[i].vertex]]] + d, 1.0);
  state.counters["Mmadds"] = 1e-6 * (m.basis.compressed ? m.basis.compressed->add_cost(terms)
                                                         : static_cast<double>(terms.size()) * m.layout.size());
}

void BM_CompressedBasisContactSolve(benchmark::State& state) {
  const int form = static_cast<int>(state.range(0));
  const OrganModel& m = model_of(form);
  const Load& l = load(static_cast<int>(state.range(1)));
  ContactSolution s;
  std::vector<double> times;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    ContactSolver solver;
    s = solver.solve(m, l.cons, m.basis.prescribed_response, 50, false);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    benchmark::DoNotOptimize(s.traction.data());
  }
  state.counters["median_us"] = 1e6 * percentile(times, 0.5);
  state.counters["p99_us"] = 1e6 * percentile(times, 0.99);
  state.counters["rel_error"] = (s.traction - l.sol.traction).norm() / l.sol.traction.norm();
  form_counters(state, form);
}

}  // namespace

BENCHMARK(BM_CompressedBasisUpdate)
    ->ArgNames({"form", "contacts"})
    ->Args({0, 250})->Args({8, 250})->Args({6, 250})->Args({4, 250})->Args({0, 20})->Args({8, 20})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CompressedBasisContactSolve)
    ->ArgNames({"form", "contacts"})
    ->Args({0, 250})->Args({8, 250})
    ->Unit(benchmark::kMicrosecond);
