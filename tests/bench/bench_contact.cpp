// Contact step at realistic contact sizes (issue 9): BM_ContactStep/<k> for k = 20, 100, 250, 1000 contact vertices.
//
// Organ: a 100 x 100 x 40 mm block, 40 x 40 x 3 cells (2.5 mm on top; 3682 vertices, 11526 unknowns), bottom fixed,
// the whole top face loadable (1681 vertices, 5043 basis columns), G = 10 kPa, nu = 0.45. The model is cached in
// $ORGANBEM_BENCH_CACHE or /tmp/organbem_bench_contact.obemcache (first run: about a minute to build).
// Tool: a rigid sphere R = 0.3 m pressed to the depth d = a^2 / R whose Hertz contact radius a covers k top vertices,
// sliding sideways 2 mm sinusoidally over 500 steps (up to 25 um per step, e.g. 25 mm/s at 1 kHz), so every step has
// new normals and vertices entering and leaving. One iteration = one step: FCL query of the rest surface (margin
// 0.5 mm), constraints, contact solve (tractions only) and tool force. Counters: median / p99 per step (us), mean
// active contacts, factorisations per step; query_* (FCL query and constraints) and solve_* (contact solve and force)
// split the step. The sphere is far larger than a real instrument tip (R = 0.3 m, to reach 1000 contacts on this
// grid), so the query, which tests every triangle under the sphere's bounding box, is pessimistic.
//   BM_ContactStep/<k>            the incremental solve (ContactSolver)
//   BM_ContactStepReference/<k>   today's from-scratch solve_contact (refactors every active-set iteration, and
//                                 always computes the full-surface response)
//   BM_ContactStepCoulomb/<k>     the same steps with Coulomb friction (mu = 0.3, kCoulomb): stick anchors carried
//                                 from step to step (moved with the tool, then by the slip); ContactSolver hands
//                                 the set to solve_contact (Newton on the Alart-Curnier equations), tractions only
//   BM_SurfaceUpdate/<k>          the full-surface response of the step's tractions (basis columns x tractions)
//   BM_SurfaceUpdateSingle/<k>    the same from the float copy of the basis (bem.surface_precision: single)
//   BM_BasisRead/<k>              reading the same columns once (the memory-bandwidth bound of BM_SurfaceUpdate)
//   BM_HapticForce/<k>            one haptic force query from the step's snapshot (haptic_probe.hpp)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "organbem/contact_detection.hpp"
#include "organbem/contact_solve.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/haptic_probe.hpp"
#include "organbem/detail/verification.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/tool_shape.hpp"

namespace {

using namespace organbem;

constexpr double kTop = 0.04, kRadius = 0.3, kSpacing = 0.1 / 40;

struct ContactCase {
  std::shared_ptr<const OrganModel> model;
  std::unique_ptr<OrganCollider> collider;
  std::unique_ptr<ToolGeometry> tool;
  std::shared_ptr<const OrganModel> single;  ///< With bem.surface_precision: single (BM_SurfaceUpdateSingle loads it).
};

// The contact benchmarks' model cache: ORGANBEM_BENCH_CACHE, else /tmp/organbem_bench_contact.obemcache.
std::string bench_cache() {
  const char* env = std::getenv("ORGANBEM_BENCH_CACHE");
  return env ? env : "/tmp/organbem_bench_contact.obemcache";
}

ContactCase& contact_case() {
  static ContactCase c = [] {
    ContactCase cc;
    const OrganModelSpec spec = top_loadable_box_spec({0.1, 0.1, kTop}, {40, 40, 3}, 1.0e4, 0.45);
    std::string note;
    cc.model = load_or_build_organ_model(spec, bench_cache(), &note);
    cc.collider = std::make_unique<OrganCollider>(cc.model->spec.mesh);
    cc.tool = std::make_unique<ToolGeometry>(ToolShape::sphere(kRadius));
    return cc;
  }();
  return c;
}

// Sphere pose at step i for about k contact vertices.
Pose tool_pose(int k, long i) {
  const double a = kSpacing * std::sqrt(k / M_PI);
  const double d = a * a / kRadius;
  const double x = 0.002 * std::sin(2.0 * M_PI * static_cast<double>(i) / 500.0);
  return make_pose(Eigen::Vector3d(x, 0.0, kTop + kRadius - d));
}

std::vector<ContactConstraint> constraints_at(const ContactCase& c, const Pose& pose) {
  std::vector<ContactConstraint> out;
  for (const VertexContact& vc : c.collider->find_contacts(*c.tool, pose, 5e-4)) {
    ContactConstraint k;
    k.vertex = vc.vertex;
    k.normal = vc.normal;
    k.target = -vc.distance * vc.normal;  // the surface is at rest here: u = 0
    out.push_back(k);
  }
  return out;
}

double percentile(std::vector<double> t, double q) {
  if (t.empty()) return 0.0;
  std::sort(t.begin(), t.end());
  return t[std::min(t.size() - 1, static_cast<size_t>(q * static_cast<double>(t.size())))];
}

enum class Mode { kIncremental, kReference };

void contact_step(benchmark::State& state, Mode mode) {
  ContactCase& c = contact_case();
  const OrganModel& m = *c.model;
  const int k = static_cast<int>(state.range(0));
  ContactSolver solver;
  std::vector<double> times;
  double active = 0.0;
  long i = 0;
  // Warm up: the first step gathers and factors everything (a contact that starts), not a steady step.
  {
    const auto cons = constraints_at(c, tool_pose(k, i++));
    solver.solve(m, cons, m.basis.prescribed_response, 50, false);
  }
  const long f0 = solver.stats().factorizations;
  std::vector<double> query_times;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<ContactConstraint> cons = constraints_at(c, tool_pose(k, i++));
    query_times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    const ContactSolution s = mode == Mode::kIncremental ? solver.solve(m, cons, m.basis.prescribed_response, 50, false)
                                                         : solve_contact(m, cons);
    Eigen::Vector3d f = tool_force(cons, s, 0, solver.hat_areas().size() ? solver.hat_areas()
                                                                          : vertex_hat_areas(m.spec.mesh));
    benchmark::DoNotOptimize(f);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    for (char a : s.active) active += a;
  }
  const double n = static_cast<double>(times.size());
  state.counters["median_us"] = 1e6 * percentile(times, 0.5);
  state.counters["p99_us"] = 1e6 * percentile(times, 0.99);
  state.counters["active"] = active / n;
  state.counters["query_median_us"] = 1e6 * percentile(query_times, 0.5);
  for (size_t q = 0; q < times.size(); ++q) times[q] -= query_times[q];
  state.counters["solve_median_us"] = 1e6 * percentile(times, 0.5);
  state.counters["solve_p99_us"] = 1e6 * percentile(times, 0.99);
  if (mode == Mode::kIncremental) {
    state.counters["factor_per_step"] = static_cast<double>(solver.stats().factorizations - f0) / n;
    state.counters["sweeps_per_step"] = static_cast<double>(solver.stats().refinement_iterations) / n;
    state.counters["pivots_per_step"] = static_cast<double>(solver.stats().active_set_iterations) / n;
    state.counters["compactions"] = static_cast<double>(solver.stats().compactions);
    state.counters["gathered_per_step"] = static_cast<double>(solver.stats().gathered_vertices) / n;
  }
}

void BM_ContactStep(benchmark::State& state) { contact_step(state, Mode::kIncremental); }

void BM_ContactStepCoulomb(benchmark::State& state) {
  ContactCase& c = contact_case();
  const OrganModel& m = *c.model;
  const int k = static_cast<int>(state.range(0));
  ContactSolver solver;
  std::vector<Eigen::Vector3d> anchor(m.layout.vertex_count, Eigen::Vector3d::Zero());
  std::vector<char> touching(m.layout.vertex_count, 0);
  const Eigen::VectorXd hat = vertex_hat_areas(m.spec.mesh);
  std::vector<double> times;
  double active = 0.0, sliding = 0.0, newton = 0.0;
  long i = 0, unconverged = 0;
  Pose last = tool_pose(k, i);
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const Pose pose = tool_pose(k, i++);
    const Eigen::Vector3d move = pose.translation() - last.translation();
    last = pose;
    std::vector<ContactConstraint> cons = constraints_at(c, pose);
    for (ContactConstraint& q : cons) {
      q.kind = ContactKind::kCoulomb;
      q.mu = 0.3;
      Eigen::Vector3d& a = anchor[q.vertex];
      if (touching[q.vertex]) a += move;  // stuck to the tool: the anchor moves with it
      else a.setZero();                   // first touch: stuck where it is (at rest in this benchmark)
      q.target += a - a.dot(q.normal) * q.normal;
    }
    const ContactSolution s = solver.solve(m, cons, m.basis.prescribed_response, 50, false);
    std::fill(touching.begin(), touching.end(), 0);
    for (size_t j = 0; j < cons.size(); ++j) {
      if (!s.active[j]) continue;
      touching[cons[j].vertex] = 1;
      Eigen::Vector3d& a = anchor[cons[j].vertex];
      a = cons[j].target - cons[j].target.dot(cons[j].normal) * cons[j].normal + s.slip.row(j).transpose();
    }
    Eigen::Vector3d f = tool_force(cons, s, 0, hat);
    benchmark::DoNotOptimize(f);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    for (size_t j = 0; j < cons.size(); ++j) {
      active += s.active[j];
      sliding += s.sliding[j];
    }
    newton += s.iterations;
    unconverged += !s.converged;
  }
  const double n = static_cast<double>(times.size());
  state.counters["median_us"] = 1e6 * percentile(times, 0.5);
  state.counters["p99_us"] = 1e6 * percentile(times, 0.99);
  state.counters["active"] = active / n;
  state.counters["sliding"] = sliding / n;
  state.counters["newton_per_step"] = newton / n;
  state.counters["unconverged"] = static_cast<double>(unconverged);
}
void BM_ContactStepReference(benchmark::State& state) { contact_step(state, Mode::kReference); }

// Full-surface response of one step's tractions, and the bound: reading the same basis columns once.
struct SurfaceCase {
  std::vector<ContactConstraint> cons;
  ContactSolution sol;
  std::vector<int> columns;
};
SurfaceCase surface_case(int k) {
  ContactCase& c = contact_case();
  SurfaceCase s;
  s.cons = constraints_at(c, tool_pose(k, 0));
  ContactSolver solver;
  s.sol = solver.solve(*c.model, s.cons, c.model->basis.prescribed_response, 50, false);
  const DeformationBasis& b = c.model->basis;
  for (size_t i = 0; i < s.cons.size(); ++i) {
    if (!s.sol.active[i]) continue;
    const int v = s.cons[i].vertex;
    for (int q = b.vertex_node_offset[v]; q < b.vertex_node_offset[v + 1]; ++q)
      for (int d = 0; d < 3; ++d) s.columns.push_back(b.node_column[b.vertex_nodes[q]] + d);
  }
  return s;
}

// The full-surface update of `model` (the step's: full_surface); GB/s of the columns it reads.
void surface_update(benchmark::State& state, const OrganModel& model, double bytes_per_entry) {
  const SurfaceCase s = surface_case(static_cast<int>(state.range(0)));
  Eigen::VectorXd x;
  for (auto _ : state) {
    contact_response(model, s.cons, s.sol, model.basis.prescribed_response, x, nullptr, /*full_surface=*/true);
    benchmark::DoNotOptimize(x.data());
  }
  const double bytes =
      bytes_per_entry * static_cast<double>(model.layout.size()) * static_cast<double>(s.columns.size());
  state.counters["columns"] = static_cast<double>(s.columns.size());
  state.counters["GB_per_s"] = benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_SurfaceUpdate(benchmark::State& state) { surface_update(state, *contact_case().model, 8.0); }

// The contact case's model loaded again from its cache with bem.surface_precision: single (the key is the same).
void BM_SurfaceUpdateSingle(benchmark::State& state) {
  ContactCase& c = contact_case();
  if (!c.single) {
    OrganModelSpec spec = c.model->spec;
    spec.options.surface_precision = SurfacePrecision::single_precision;
    std::string note;
    c.single = load_or_build_organ_model(spec, bench_cache(), &note);
  }
  surface_update(state, *c.single, 4.0);
}

void BM_BasisRead(benchmark::State& state) {
  ContactCase& c = contact_case();
  const SurfaceCase s = surface_case(static_cast<int>(state.range(0)));
  const Eigen::MatrixXd& cols = c.model->basis.columns;
  for (auto _ : state) {
    double sum = 0.0;
    for (int j : s.columns) sum += cols.col(j).sum();
    benchmark::DoNotOptimize(sum);
  }
  const double bytes = 8.0 * static_cast<double>(c.model->layout.size()) * static_cast<double>(s.columns.size());
  state.counters["columns"] = static_cast<double>(s.columns.size());
  state.counters["GB_per_s"] = benchmark::Counter(bytes * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

// Haptic force query (haptic_probe.hpp) at k contacts: the snapshot of one step, queried at poses moving 1 um per
// call around the step's pose (a 1-10 kHz device between world steps). Counters: median / p99 per query (us).
void BM_HapticForce(benchmark::State& state) {
  ContactCase& c = contact_case();
  const OrganModel& m = *c.model;
  const int k = static_cast<int>(state.range(0));
  ContactSolver solver;
  const Pose pose = tool_pose(k, 0);
  const std::vector<ContactConstraint> cons = constraints_at(c, pose);
  const ContactSolution sol = solver.solve(m, cons, m.basis.prescribed_response, 50, false);
  Eigen::MatrixX3d points(static_cast<Eigen::Index>(cons.size()), 3);
  for (size_t i = 0; i < cons.size(); ++i)
    points.row(static_cast<Eigen::Index>(i)) = m.spec.mesh.vertices.row(cons[i].vertex) + cons[i].target.transpose();
  const HapticSnapshot snap = solver.haptic_snapshot(0, cons, sol, points, pose);
  std::vector<double> times;
  long i = 0;
  for (auto _ : state) {
    Pose p = pose;
    p.translation() += Eigen::Vector3d(1e-6 * std::sin(0.01 * i), 1e-6 * std::cos(0.01 * i), 1e-6 * std::sin(0.003 * i));
    ++i;
    const auto t0 = std::chrono::steady_clock::now();
    Eigen::Vector3d torque;
    const Eigen::Vector3d f = haptic_force(snap, p, &torque);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    benchmark::DoNotOptimize(f);
  }
  state.counters["contacts"] = static_cast<double>(snap.contacts.size());
  state.counters["median_us"] = 1e6 * percentile(times, 0.5);
  state.counters["p99_us"] = 1e6 * percentile(times, 0.99);
}

}  // namespace

// The collider's refit after a full-surface update (OrganCollider::update: the BVH of the loadable top face and its
// ring, as BulletOrgan covers it, refitted to a new displacement every iteration: two fields alternating, so that
// every call refits). The other half of a step's collision cost, besides the query in BM_ContactStep.
void BM_ColliderUpdate(benchmark::State& state) {
  ContactCase& c = contact_case();
  const OrganModel& m = *c.model;
  OrganCollider collider(m.spec.mesh, m.reachable.triangles);
  Vertices u[2] = {Vertices::Zero(m.spec.mesh.vertices.rows(), 3), Vertices::Zero(m.spec.mesh.vertices.rows(), 3)};
  for (Eigen::Index v = 0; v < u[1].rows(); ++v) u[1](v, 2) = -1e-4 * std::exp(-m.spec.mesh.vertices.row(v).squaredNorm() / 1e-3);
  long i = 0;
  for (auto _ : state) collider.update(u[i++ % 2]);
  state.counters["vertices"] = static_cast<double>(u[0].rows());
  state.counters["covered_triangles"] =
      static_cast<double>(std::count(m.reachable.triangles.begin(), m.reachable.triangles.end(), 1));
}

BENCHMARK(BM_HapticForce)->Arg(20)->Arg(250)->Arg(1000)->Unit(benchmark::kMicrosecond)->Iterations(20000);
BENCHMARK(BM_ContactStep)->Arg(20)->Arg(100)->Arg(250)->Arg(1000)->Unit(benchmark::kMicrosecond)->Iterations(500);
BENCHMARK(BM_ContactStepReference)->Arg(20)->Arg(100)->Arg(250)->Arg(1000)->Unit(benchmark::kMicrosecond)->Iterations(100);
BENCHMARK(BM_ContactStepCoulomb)->Arg(20)->Arg(100)->Arg(250)->Unit(benchmark::kMicrosecond)->Iterations(100);
BENCHMARK(BM_SurfaceUpdate)->Arg(20)->Arg(250)->Arg(1000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SurfaceUpdateSingle)->Arg(20)->Arg(250)->Arg(1000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ColliderUpdate)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BasisRead)->Arg(20)->Arg(250)->Arg(1000)->Unit(benchmark::kMicrosecond);
