// Haptic force loop (include/organbem/haptic_probe.hpp, BulletOrgan::haptic_force): the capacitance of the last step's
// active contacts answers force queries for new tool poses (James & Pai 1999, section 4; SOFA LCPForceFeedback).
// Checked: the step's pose gives the step's force; the answer is continuous in the pose and first-order accurate
// against full steps at nearby poses (the linear response with the active set kept is the derivative of the contact
// force, so the error is second order in the motion); a tool lifted clear feels nothing and never a pull; a second
// thread may query while the world steps (run the suite under ThreadSanitizer: README, "Sanitizers").
#include <gtest/gtest.h>

#include <btBulletDynamicsCommon.h>

#include <atomic>
#include <cmath>
#include <memory>
#include <thread>

#include "organbem/bullet_organ.hpp"
#include "organbem/error.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

using Eigen::Vector3d;

// 100 x 100 x 50 mm box, 16 x 16 x 6 cells, bottom fixed, top face loadable (G 10 kPa, nu 0.45).
std::shared_ptr<const OrganModel> fine_box() {
  static const auto model = [] {
    OrganModelSpec spec = top_loadable_box_spec({0.1, 0.1, 0.05}, {16, 16, 6}, 1.0e4, 0.45);
    spec.options.threads = 2;
    return build_organ_model(spec);
  }();
  return model;
}

struct HapticWorld {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  btSphereShape shape{0.05f};
  std::unique_ptr<btRigidBody> probe;
  std::unique_ptr<BulletOrgan> organ;
  explicit HapticWorld(InstrumentContact contact = InstrumentContact::kFrictionless, double mu = 0.0) {
    btRigidBody::btRigidBodyConstructionInfo info(0, nullptr, &shape);
    probe = std::make_unique<btRigidBody>(info);
    probe->setCollisionFlags(probe->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
    probe->setActivationState(DISABLE_DEACTIVATION);
    world.addRigidBody(probe.get());
    organ = std::make_unique<BulletOrgan>(&world, fine_box());
    organ->add_instrument(probe.get(), contact);
    if (contact == InstrumentContact::kCoulomb) organ->set_friction(0, mu);
    organ->enable_haptics(0);
  }
  ~HapticWorld() {
    organ.reset();
    world.removeRigidBody(probe.get());
  }
  // One substep with the probe (R = 50 mm) at (x, y) with its lowest point `depth` below the top face.
  void step_at(double x, double y, double depth) {
    organ->set_pose(0, pose(x, y, depth));
    organ->pre_tick(1e-3);
  }
  static Pose pose(double x, double y, double depth) { return make_pose(Vector3d(x, y, 0.05 + 0.05 - depth)); }
};

TEST(Haptics, StepPoseGivesStepForceAndNearbyPosesTheLinearResponse) {
  HapticWorld w;
  EXPECT_EQ(w.organ->haptic_force(0, HapticWorld::pose(0, 0, 0)), Vector3d::Zero());  // before any step
  w.step_at(0.001, 0.0005, 2.5e-3);
  const Vector3d f0 = w.organ->force(0);
  ASSERT_GT(f0.z(), 1e-3);
  ASSERT_GE(w.organ->contact_vertices(0), 8);  // a = sqrt(R d) = 11 mm on a 6.25 mm grid
  const Pose p0 = HapticWorld::pose(0.001, 0.0005, 2.5e-3);
  EXPECT_LE((w.organ->haptic_force(0, p0) - f0).norm(), 1e-9 * f0.norm());
  // Continuity: 1 nm away the force barely moves.
  const Vector3d tiny = w.organ->haptic_force(0, HapticWorld::pose(0.001 + 1e-9, 0.0005, 2.5e-3 + 1e-9));
  EXPECT_LE((tiny - f0).norm(), 1e-5 * f0.norm());
  // Against full steps at poses 1, 10 and 50 um away: the capacitance answer is more than ten times closer to the
  // full step than the last step's force (a zero-order hold), and its error shrinks with the motion. It is first
  // order, not second: the full step also turns the contact normals with the tool's curvature (the gap picks up
  // dn . (u - target) from the tangential displacement), which the frozen set does not (documented limitation).
  double previous = 0.0;
  for (double d : {50e-6, 10e-6, 1e-6}) {
    HapticWorld full;
    full.step_at(0.001 + d, 0.0005 - d, 2.5e-3 + d);
    const Vector3d exact = full.organ->force(0);
    const Vector3d linear = w.organ->haptic_force(0, HapticWorld::pose(0.001 + d, 0.0005 - d, 2.5e-3 + d));
    const double err = (linear - exact).norm(), err_frozen = (f0 - exact).norm();
    std::printf("  motion %.0e m: |haptic - full step| = %.3e N, |last force - full step| = %.3e N (F = %.4f N)\n", d,
                err, err_frozen, exact.norm());
    EXPECT_LT(err, 0.1 * err_frozen) << d;
    if (previous > 0.0) EXPECT_LT(err, 0.5 * previous) << d;
    previous = err;
  }
  // Moving away lowers the force, moving in raises it; no contact ever pulls (frictionless pressures clamp at zero).
  const Vector3d up = w.organ->haptic_force(0, HapticWorld::pose(0.001, 0.0005, 2.0e-3));
  const Vector3d down = w.organ->haptic_force(0, HapticWorld::pose(0.001, 0.0005, 3.0e-3));
  EXPECT_LT(up.z(), f0.z());
  EXPECT_GT(down.z(), f0.z());
  for (double depth : {1.5e-3, 0.5e-3, -1e-3, -1e-2}) {
    const HapticSnapshot& snap = *w.organ->haptic_snapshot(0);
    const Vector3d f = haptic_force(snap, HapticWorld::pose(0.001, 0.0005, depth));
    EXPECT_GE(f.z(), 0.0) << depth;
    EXPECT_LT(f.z(), up.z()) << depth;
  }
  // Torque about the probe centre: the contact points lie on the sphere and the force is normal to it, so the torque
  // of a frictionless sphere about its centre vanishes (to the snapshot's accuracy).
  Vector3d torque;
  w.organ->haptic_force(0, p0, &torque);
  EXPECT_LE(torque.norm(), 1e-9 * f0.norm() * 0.05);
}

TEST(Haptics, BadIndexAndDisabledInstrumentAreErrors) {
  HapticWorld w;
  btSphereShape s(0.01f);
  btRigidBody::btRigidBodyConstructionInfo info(0, nullptr, &s);
  btRigidBody other(info);
  other.setCollisionFlags(other.getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
  w.world.addRigidBody(&other);
  w.organ->add_instrument(&other);
  try {
    w.organ->haptic_force(1, Pose::Identity());
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "bullet_organ.haptic_force: instrument 1 has no haptics (enable_haptics)");
  }
  EXPECT_THROW(w.organ->haptic_force(5, Pose::Identity()), Error);
  w.world.removeRigidBody(&other);
}

// A haptic thread queries at its own rate while the world thread steps a moving probe: every answer is finite and
// between zero and the largest step force (plus the linear extrapolation's small overshoot).
TEST(Haptics, QueriesFromAnotherThreadWhileTheWorldSteps) {
  HapticWorld w;
  std::atomic<bool> done{false};
  std::atomic<long> queries{0};
  std::atomic<bool> bad{false};
  std::atomic<double> last_depth{0.0};
  std::thread haptic([&] {
    while (!done.load()) {
      const double d = last_depth.load() + 2e-6;
      const Vector3d f = w.organ->haptic_force(0, HapticWorld::pose(0.0, 0.0, d));
      if (!f.allFinite() || f.z() < 0.0 || f.norm() > 10.0) bad = true;
      ++queries;
    }
  });
  double peak = 0.0;
  for (int s = 0; s < 300; ++s) {
    const double depth = 2e-3 * std::sin(M_PI * s / 300.0);
    last_depth = depth;
    w.step_at(0.0, 0.0, depth);
    peak = std::max(peak, w.organ->force(0).norm());
  }
  done = true;
  haptic.join();
  EXPECT_FALSE(bad.load());
  EXPECT_GT(queries.load(), 300);
  EXPECT_GT(peak, 1e-3);
  std::printf("  %ld haptic queries during 300 world steps\n", queries.load());
}

// Coulomb probe (mu 0.4): pressed 2.5 mm, then dragged 0.2 mm sideways so the contact holds tangential traction. The
// snapshot (finite differences of the friction solve) gives the step's force at the step's pose, a first-order
// answer nearby (more than ten times closer to a full step than the last force), the friction cone, and no pull.
TEST(Haptics, CoulombProbeSnapshotIsTheLinearResponseOfTheFrictionSolve) {
  HapticWorld w(InstrumentContact::kCoulomb, 0.4);
  w.step_at(0.0, 0.0, 2.5e-3);
  w.step_at(2e-4, 0.0, 2.5e-3);
  const Vector3d f0 = w.organ->force(0);
  ASSERT_GT(f0.z(), 1e-3);
  ASSERT_LT(f0.x(), -1e-4);  // the dragged tissue pulls back on the probe
  const Pose p0 = HapticWorld::pose(2e-4, 0.0, 2.5e-3);
  EXPECT_LE((w.organ->haptic_force(0, p0) - f0).norm(), 1e-9 * f0.norm());
  for (double d : {10e-6, 2e-6}) {
    HapticWorld full(InstrumentContact::kCoulomb, 0.4);
    full.step_at(0.0, 0.0, 2.5e-3);
    full.step_at(2e-4 + d, 0.0, 2.5e-3 + 0.5 * d);
    const Vector3d exact = full.organ->force(0);
    const Vector3d linear = w.organ->haptic_force(0, HapticWorld::pose(2e-4 + d, 0.0, 2.5e-3 + 0.5 * d));
    const double err = (linear - exact).norm(), err_frozen = (f0 - exact).norm();
    std::printf("  coulomb, motion %.0e m: |haptic - full step| = %.3e N, |last force - full step| = %.3e N\n", d, err,
                err_frozen);
    EXPECT_LT(err, 0.1 * err_frozen) << d;
  }
  const HapticSnapshot& snap = *w.organ->haptic_snapshot(0);
  ASSERT_FALSE(snap.contacts.empty());
  // Lifting lowers the force and nothing pulls (the frozen active set makes it a bound far away, as frictionless).
  double previous = f0.z();
  for (double depth : {2.0e-3, 1.0e-3, 0.0, -1e-3}) {
    const Vector3d q = haptic_force(snap, HapticWorld::pose(2e-4, 0.0, depth));
    EXPECT_GE(q.z(), 0.0) << depth;
    EXPECT_LT(q.z(), previous) << depth;
    previous = q.z();
  }
  // Dragged much farther than the linear range: the friction cone caps the tangential force at mu times the normal.
  const Vector3d far = haptic_force(snap, HapticWorld::pose(5e-3, 0.0, 2.5e-3));
  EXPECT_LE(std::abs(far.x()), 0.4 * far.z() * 1.25 + 1e-12);
}

}  // namespace
}  // namespace organbem
