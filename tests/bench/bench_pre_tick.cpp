// BulletOrgan::pre_tick (issue 9): one Bullet step = one organ substep with one instrument, kinematic or dynamic.
//   ./build/tests/bench/organbem_bench_bullet [--benchmark_filter=PreTick]
//
// Organ: the block of bench_contact.cpp (100 x 100 x 40 mm, 40 x 40 x 3 cells, 2.5 mm on top, 3682 vertices, the
// whole top face loadable, G = 10 kPa, nu = 0.45), cached in $ORGANBEM_BENCH_CACHE or
// /tmp/organbem_bench_contact.obemcache (shared with organbem_bench). Tool: a btSphereShape R = 0.3 m whose Hertz
// contact radius a covers about k top vertices (d = a^2 / R).
//   BM_PreTick/<k>/0  kinematic sphere posed with BulletOrgan::set_pose before each step, sliding 2 mm sinusoidally
//                     over 500 steps at depth d: one FCL query, one incremental contact solve, one commit per step.
//   BM_PreTick/<k>/1  dynamic sphere (a btRigidBody of the mass whose Hertz force at depth d is its weight), resting on
//                     the block under gravity, pushed sideways by a sinusoidal force of 10 % of its weight: the implicit
//                     backward-Euler coupling (Newton on the contact force, stiffness from the factor) every step.
//   BM_PreTick/<k>/2  the dynamic sphere free in rotation: rotation solved with the translation (6 x 6 stiffness).
//   BM_PreTick/<k>/<d>/16  the same with surface_interval = 16 ms: every step updates the region the tool can reach
//                     (here the whole top face and its ring, 1 813 of 3 682 vertices), the rest of the surface every
//                     16th step (a 60 Hz display).
// One iteration = world.stepSimulation(1 ms, 0): one substep. Counters: median / p99 of the whole step (us), and
// the medians of BulletOrgan's split (collision = FCL queries + refit, solve = contact solve(s) and forces,
// surface = the commit's full-surface update), contact vertices, Newton evaluations per step.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <btBulletDynamicsCommon.h>

#include "organbem/bullet_organ.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/detail/verification.hpp"

namespace {

using namespace organbem;

constexpr double kTop = 0.04, kRadius = 0.3, kSpacing = 0.1 / 40, kDt = 1e-3, kG = 1.0e4, kNu = 0.45;

std::shared_ptr<const OrganModel> block_model() {
  static std::shared_ptr<const OrganModel> m = [] {
    const OrganModelSpec spec = top_loadable_box_spec({0.1, 0.1, kTop}, {40, 40, 3}, kG, kNu);
    const char* env = std::getenv("ORGANBEM_BENCH_CACHE");
    std::string note;
    return load_or_build_organ_model(spec, env ? env : "/tmp/organbem_bench_contact.obemcache", &note);
  }();
  return m;
}

double percentile(std::vector<double> t, double q) {
  if (t.empty()) return 0.0;
  std::sort(t.begin(), t.end());
  return t[std::min(t.size() - 1, static_cast<size_t>(q * static_cast<double>(t.size())))];
}

void BM_PreTick(benchmark::State& state) {
  const int k = static_cast<int>(state.range(0));
  const bool dynamic = state.range(1) != 0;
  const double surface_interval = 1e-3 * static_cast<double>(state.range(2));
  const double a = kSpacing * std::sqrt(k / M_PI), d = a * a / kRadius;
  const double e_star = 2 * kG * (1 + kNu) / (1 - kNu * kNu);
  const double weight = (4.0 / 3.0) * e_star * std::sqrt(kRadius) * std::pow(d, 1.5);  // Hertz force at d (N)
  const double g = 9.81, mass = weight / g;

  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher(&config);
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world(&dispatcher, &broadphase, &solver, &config);
  world.setGravity(btVector3(0, 0, btScalar(dynamic ? -g : 0.0)));
  btSphereShape shape{btScalar(kRadius)};
  btVector3 inertia(0, 0, 0);
  if (dynamic) shape.calculateLocalInertia(btScalar(mass), inertia);
  btRigidBody::btRigidBodyConstructionInfo ci(btScalar(dynamic ? mass : 0.0), nullptr, &shape, inertia);
  ci.m_startWorldTransform.setIdentity();
  ci.m_startWorldTransform.setOrigin(btVector3(0, 0, btScalar(kTop + kRadius - d)));
  btRigidBody body(ci);
  body.setActivationState(DISABLE_DEACTIVATION);
  if (!dynamic) body.setCollisionFlags(body.getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
  body.setCollisionFlags(body.getCollisionFlags() | btCollisionObject::CF_NO_CONTACT_RESPONSE);
  // Mode 1: guided (translation only, the per-body 3 x 3 Newton step); mode 2: free in rotation (the 6 x 6 joint step
  // with rigid_motion_stiffness's six solves per Newton iteration).
  if (state.range(1) != 2) body.setAngularFactor(0);
  world.addRigidBody(&body);
  {
    BulletOrganOptions options;
    options.state.surface_interval = surface_interval;
    BulletOrgan organ(&world, block_model(), options);
    organ.add_instrument(&body, ToolShape::sphere(kRadius));
    long i = 0;
    auto step = [&] {
      const double x = 0.002 * std::sin(2.0 * M_PI * static_cast<double>(i) / 500.0);
      if (dynamic)
        body.applyCentralForce(btVector3(btScalar(0.1 * weight * std::sin(2.0 * M_PI * static_cast<double>(i) / 500.0)), 0, 0));
      else
        organ.set_pose(0, make_pose(Eigen::Vector3d(x, 0.0, kTop + kRadius - d)));
      ++i;
      world.stepSimulation(btScalar(kDt), 0);
    };
    for (int w = 0; w < 100; ++w) step();  // settle (dynamic) and warm the caches: steady steps only
    const long newton0 = organ.stats().newton_iterations;
    std::vector<double> times, collision, solve, surface;
    double contacts = 0;
    for (auto _ : state) {
      const auto t0 = std::chrono::steady_clock::now();
      step();
      times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      const BulletOrganTimes& last = organ.stats().last;
      collision.push_back(last.collision);
      solve.push_back(last.constraint_solve + last.coupling);
      surface.push_back(last.surface_update);
      contacts += organ.contact_vertices(0);
    }
    const double n = static_cast<double>(times.size());
    state.counters["median_us"] = 1e6 * percentile(times, 0.5);
    state.counters["p99_us"] = 1e6 * percentile(times, 0.99);
    state.counters["collision_us"] = 1e6 * percentile(collision, 0.5);
    state.counters["solve_us"] = 1e6 * percentile(solve, 0.5);
    state.counters["surface_us"] = 1e6 * percentile(surface, 0.5);
    state.counters["contacts"] = contacts / n;
    state.counters["evals_per_step"] = static_cast<double>(organ.stats().newton_iterations - newton0) / n;
  }
  world.removeRigidBody(&body);
}

}  // namespace

BENCHMARK(BM_PreTick)
    ->ArgsProduct({{20, 250}, {0, 1, 2}, {0, 16}})
    ->Unit(benchmark::kMicrosecond)
    ->Iterations(500);
BENCHMARK_MAIN();
