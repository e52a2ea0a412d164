// Tests of BulletOrgan: registration with a user's world (callbacks chained, forces once per substep), Newton's third
// law between the Bullet body and the organ, a kinematic probe against the static contact solve, grasp, and the
// implicit coupling: a dynamic sphere resting on the organ for 1 g..1 kg and G = 1 kPa..1 MPa at 60 Hz x 4 substeps.
//
// Coupling scheme under test (see bullet_organ.hpp): backward Euler in the probe's translation with the organ solved at
// the end-of-substep position (Newton on the contact force, stiffness from the contact solve) plus a Kelvin-Voigt
// contact damping tau = 10 ms; the organ's force is applied to the body unchanged.
#include <gtest/gtest.h>

#include <btBulletDynamicsCommon.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <map>
#include <string>
#include <memory>
#include <vector>

#include "organbem/bullet_organ.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/bullet_shapes.hpp"
#include "organbem/contact_detection.hpp"
#include "organbem/contact_solve.hpp"
#include "organbem/error.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

using Eigen::Vector3d;

constexpr double kTop = 0.05;  // top face of box_patch_spec (m); the box spans x, y in [-0.05, 0.05]

// Contact is vertex-based and box_patch_spec(4) has a 25 mm grid on top: a sphere balanced on one vertex is an
// unstable equilibrium (a ball on a peak: it rolls off) and a sphere smaller than a cell falls through the face between
// vertices. The dynamic probes therefore are r = 30 mm spheres centred over the cell (0..25 mm)^2, where they rest in
// the stable cup of its four corners; `cup_height` puts the centre so that the sphere just touches them.
constexpr double kCell = 0.025;
double cup_height(double r) { return kTop + std::sqrt(r * r - 2.0 * (kCell / 2) * (kCell / 2)); }

std::shared_ptr<const OrganModel> box_model(double shear_modulus) {
  static std::map<double, std::shared_ptr<const OrganModel>> cache;  // immutable models, shared by the tests
  auto& m = cache[shear_modulus];
  if (!m) {
    ModelOptions o;
    o.threads = 2;
    m = build_organ_model(box_patch_spec(4, shear_modulus, 0.45, o));
  }
  return m;
}

struct World {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btRigidBody>> bodies;
  World() { world.setGravity(btVector3(0, 0, -9.81f)); }
  ~World() {
    for (auto& b : bodies) world.removeRigidBody(b.get());
  }
  btRigidBody* sphere(double radius, double mass, const Vector3d& at) {
    shapes.push_back(std::make_unique<btSphereShape>(btScalar(radius)));
    btVector3 inertia(0, 0, 0);
    if (mass > 0) shapes.back()->calculateLocalInertia(btScalar(mass), inertia);
    btRigidBody::btRigidBodyConstructionInfo info(btScalar(mass), nullptr, shapes.back().get(), inertia);
    info.m_startWorldTransform.setOrigin(btVector3(btScalar(at.x()), btScalar(at.y()), btScalar(at.z())));
    bodies.push_back(std::make_unique<btRigidBody>(info));
    btRigidBody* b = bodies.back().get();
    if (mass == 0) {
      b->setCollisionFlags(b->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
      b->setActivationState(DISABLE_DEACTIVATION);
    }
    world.addRigidBody(b);
    return b;
  }
};

Vector3d v3(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

// Force the tool exerts on the organ, rebuilt from the state's tractions: sum over the tool's active constraints of
// t_v A_v / 3 (A_v = rest area of the triangles at v).
Vector3d force_on_organ(const OrganModel& model, const OrganState& s, int tool) {
  const auto& mesh = model.spec.mesh;
  std::vector<double> area(mesh.vertices.rows(), 0.0);
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    const Vector3d a = mesh.vertices.row(mesh.triangles(t, 0)), b = mesh.vertices.row(mesh.triangles(t, 1)),
                   c = mesh.vertices.row(mesh.triangles(t, 2));
    const double third = (b - a).cross(c - a).norm() / 6.0;
    for (int k = 0; k < 3; ++k) area[mesh.triangles(t, k)] += third;
  }
  Vector3d f = Vector3d::Zero();
  for (const SolvedContact& r : s.solved)
    if (r.constraint.tool == tool && r.active) f += r.traction * area[r.constraint.vertex];
  return f;
}

struct PreTickAccess : btDynamicsWorld {
  static btInternalTickCallback get(btDynamicsWorld* w) { return w->*(&PreTickAccess::m_internalPreTickCallback); }
};

int g_user_pre_ticks = 0;
void* g_user_info_seen = nullptr;
void user_pre_tick(btDynamicsWorld* w, btScalar) {
  ++g_user_pre_ticks;
  g_user_info_seen = w->getWorldUserInfo();
}

TEST(BulletOrgan, ChainsTheUsersPreTickCallbackAndRestoresIt) {
  World w;
  int info = 0;
  w.world.setInternalTickCallback(&user_pre_tick, &info, true);
  g_user_pre_ticks = 0;
  {
    BulletOrgan a(&w.world, box_model(1e4));
    BulletOrgan b(&w.world, box_model(1e4));  // two organs in one world
    w.world.stepSimulation(1.0 / 60.0, 4, 1.0 / 240.0);
    EXPECT_EQ(g_user_pre_ticks, 4);
    EXPECT_EQ(g_user_info_seen, &info);  // the user's world info is untouched
    EXPECT_EQ(a.stats().substeps, 4);
    EXPECT_EQ(b.stats().substeps, 4);
  }
  EXPECT_EQ(PreTickAccess::get(&w.world), &user_pre_tick);
  EXPECT_EQ(w.world.getWorldUserInfo(), &info);
  w.world.stepSimulation(1.0 / 60.0, 4, 1.0 / 240.0);
  EXPECT_EQ(g_user_pre_ticks, 8);
}

TEST(BulletOrgan, RejectsBadInput) {
  World w;
  EXPECT_THROW(BulletOrgan(nullptr, box_model(1e4)), Error);
  EXPECT_THROW(BulletOrgan(&w.world, nullptr), Error);
  BulletOrganOptions o;
  o.damping_time = -1;
  EXPECT_THROW(BulletOrgan(&w.world, box_model(1e4), o), Error);
  BulletOrgan organ(&w.world, box_model(1e4));
  btRigidBody* b = w.sphere(0.01, 0.1, {0, 0, 0.2});
  EXPECT_EQ(organ.add_instrument(b), 0);
  EXPECT_THROW(organ.add_instrument(b), Error);
  EXPECT_THROW(organ.force(1), Error);
  EXPECT_THROW(organ.grasp(0), Error);  // frictionless
}

// Records, inside the substep (after our pre-tick, before integration's end), the body's total force.
struct ForceProbe : btActionInterface {
  btRigidBody* body;
  std::vector<Vector3d> totals;
  explicit ForceProbe(btRigidBody* b) : body(b) {}
  void updateAction(btCollisionWorld*, btScalar) override { totals.push_back(v3(body->getTotalForce())); }
  void debugDraw(btIDebugDraw*) override {}
};

Vector3d g_total_after_substep;
void record_total_force(btDynamicsWorld* w, btScalar) {
  auto* b = btRigidBody::upcast(w->getCollisionObjectArray()[0]);
  g_total_after_substep = v3(b->getTotalForce());
}

TEST(BulletOrgan, NewtonsThirdLawEverySubstepAndNoAccumulation) {
  World w;
  const double m = 0.05, r = 0.03;
  btRigidBody* probe = w.sphere(r, m, {0.011, 0.014, cup_height(r) + 0.002});  // falls 2 mm, hits, settles
  ForceProbe recorder(probe);
  w.world.addAction(&recorder);  // runs before the organ's action: sees the force during the substep
  w.world.setInternalTickCallback(&record_total_force, nullptr, false);
  BulletOrgan organ(&w.world, box_model(1e4));
  organ.add_instrument(probe);
  const Vector3d gravity = m * Vector3d(0, 0, -9.81f);
  double worst_organ = 0, worst_bullet = 0, worst_left = 0;
  int in_contact = 0;
  for (int frame = 0; frame < 60; ++frame) {
    for (int sub = 0; sub < 4; ++sub) {
      // One substep per call so every substep is checked (the same internalSingleStepSimulation as 4 substeps).
      recorder.totals.clear();
      w.world.stepSimulation(btScalar(1.0 / 240.0), 0);  // maxSubSteps 0: exactly one internal step of 1/240 s
      ASSERT_EQ(recorder.totals.size(), 1u);
      const Vector3d applied = organ.applied_force(0);
      const Vector3d on_organ = force_on_organ(organ.model(), organ.state(), 0);
      const double scale = std::max(applied.norm(), 1e-300);
      if (applied.norm() > 0) ++in_contact;
      worst_organ = std::max(worst_organ, (applied + on_organ).norm() / scale);
      EXPECT_EQ(applied, organ.force(0));
      EXPECT_EQ(applied, organ.state().tool_force[0]);
      // What Bullet integrated: gravity + our force, in btScalar.
      worst_bullet = std::max(worst_bullet, (recorder.totals[0] - gravity - applied).norm() / (applied.norm() + m * 9.81));
      // After the substep our force is taken off again: only gravity is left.
      worst_left = std::max(worst_left, (g_total_after_substep - gravity).norm() / (m * 9.81));
    }
  }
  w.world.removeAction(&recorder);
  std::printf("newton: %d substeps in contact, |F_body + F_on_organ| / |F| <= %.3g, Bullet's total - (mg + F) <= %.3g "
              "(float), left after substep <= %.3g, final Fz / mg = %.6f\n",
              in_contact, worst_organ, worst_bullet, worst_left, organ.force(0).z() / (m * 9.81));
  EXPECT_GT(in_contact, 200);
  EXPECT_LE(worst_organ, 1e-9);
  EXPECT_LE(worst_bullet, 1e-6);
  EXPECT_LE(worst_left, 1e-6);
}

TEST(BulletOrgan, KinematicProbeReportsTheStaticContactForce) {
  // A flat-bottomed box (70 x 70 x 20 mm, margin 1 mm) pressed 2 mm into the top: its bottom face covers 9 top
  // vertices. A flat face keeps the distance of a vertex that slides along it, so the held equilibrium is the static
  // solve itself (a curved tool would move it by the geometric nonlinearity of the re-linearised contact).
  World w;
  const double depth = 0.002;
  const Vector3d at(0.004, 0.002, kTop + 0.01 - depth);
  w.shapes.push_back(std::make_unique<btBoxShape>(btVector3(0.035f, 0.035f, 0.01f)));
  w.shapes.back()->setMargin(0.001f);
  btRigidBody::btRigidBodyConstructionInfo info(0, nullptr, w.shapes.back().get());
  info.m_startWorldTransform.setOrigin(btVector3(btScalar(at.x()), btScalar(at.y()), btScalar(at.z())));
  w.bodies.push_back(std::make_unique<btRigidBody>(info));
  btRigidBody* probe = w.bodies.back().get();
  probe->setCollisionFlags(probe->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
  probe->setActivationState(DISABLE_DEACTIVATION);
  w.world.addRigidBody(probe);
  auto model = box_model(1e4);
  BulletOrgan organ(&w.world, model);
  organ.add_instrument(probe);
  w.world.stepSimulation(btScalar(1.0 / 240.0), 0);

  // The static solve by hand: rest surface, the same pose and shape as Bullet holds them, constraints onto the tool.
  OrganCollider rest(model->spec.mesh);
  const Pose pose = pose_from_bullet(probe->getWorldTransform());
  const ToolShape shape = tool_shape_from_bullet(*probe->getCollisionShape()).shape;
  std::vector<ContactConstraint> cons;
  for (const VertexContact& c : rest.find_contacts(shape, pose, *organ.options().contact_margin)) {
    if (c.distance > *organ.options().contact_margin) continue;
    ContactConstraint k;
    k.vertex = c.vertex;
    k.target = -c.distance * c.normal;
    k.normal = c.normal;
    cons.push_back(k);
  }
  const ContactSolution sol = solve_contact(*model, cons);
  Vector3d f, t;
  tool_reaction(*model, cons, sol, 0, pose.translation(), f, t);
  std::printf("kinematic: static force %.12g N (%d constraints), BulletOrgan %.12g N, %d active\n", f.z(),
              int(cons.size()), organ.force(0).z(), organ.contact_vertices(0));
  ASSERT_GT(f.norm(), 0.0);
  EXPECT_LE((organ.force(0) - f).norm(), 1e-9 * f.norm());
  EXPECT_GT(organ.force(0).z(), 0.0);                   // pushes the probe up
  EXPECT_EQ(organ.applied_force(0), Vector3d::Zero());  // kinematic: reported only
  EXPECT_EQ(organ.contact_vertices(0), 9);
  for (int i = 0; i < 30; ++i) w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
  std::printf("kinematic: after 0.5 s held %.12g N, rel. diff %.3g\n", organ.force(0).z(),
              (organ.force(0) - f).norm() / f.norm());
  EXPECT_LE((organ.force(0) - f).norm(), 1e-6 * f.norm());
  EXPECT_EQ(v3(probe->getWorldTransform().getOrigin()), v3(info.m_startWorldTransform.getOrigin()));
}

TEST(BulletOrgan, GraspPullsTissueUntilRelease) {
  World w;
  const double r = 0.01;
  btRigidBody* jaw = w.sphere(r, 0.0, {0, 0, kTop + r - 0.001});
  BulletOrgan organ(&w.world, box_model(1e4));
  organ.add_instrument(jaw, InstrumentContact::kGrasp);
  w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
  EXPECT_GT(organ.force(0).z(), 0.0);  // pressing
  EXPECT_GT(organ.grasp(0), 0);
  btTransform tr = jaw->getWorldTransform();
  tr.setOrigin(tr.getOrigin() + btVector3(0, 0, 0.005f));  // lift 5 mm: the grasped tissue is pulled up
  jaw->getMotionState() ? jaw->getMotionState()->setWorldTransform(tr) : jaw->setWorldTransform(tr);
  w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
  std::printf("grasp: %d anchored, force while lifted %.6g N\n", organ.anchored_vertices(0), organ.force(0).z());
  EXPECT_GT(organ.anchored_vertices(0), 0);
  EXPECT_LT(organ.force(0).z(), 0.0);  // the tissue pulls the jaw down
  EXPECT_GT(organ.state().displacement.col(2).maxCoeff(), 0.0);
  organ.release(0);
  w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
  EXPECT_EQ(organ.anchored_vertices(0), 0);
  EXPECT_EQ(organ.force(0), Vector3d::Zero());
}

TEST(BulletOrgan, StickContactHoldsTangentially) {
  World w;
  const double r = 0.01;
  btRigidBody* tip = w.sphere(r, 0.0, {0, 0, kTop + r - 0.001});
  BulletOrgan organ(&w.world, box_model(1e4));
  organ.add_instrument(tip, InstrumentContact::kStick);
  w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
  ASSERT_GT(organ.anchored_vertices(0), 0);
  btTransform tr = tip->getWorldTransform();
  tr.setOrigin(tr.getOrigin() + btVector3(0.002f, 0, 0));  // slide 2 mm: the stuck tissue resists
  tip->setWorldTransform(tr);
  w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
  std::printf("stick: %d anchored, force %.4g %.4g %.4g N\n", organ.anchored_vertices(0), organ.force(0).x(),
              organ.force(0).y(), organ.force(0).z());
  EXPECT_LT(organ.force(0).x(), 0.0);
}

// A dynamic sphere released touching the organ top comes to rest with F = m g.
TEST(BulletOrgan, RestingDynamicProbeSweep) {
  const double r = 0.03;
  int failures = 0;
  for (double G : {1e3, 1e4, 1e5, 1e6}) {
    auto model = box_model(G);
    for (double m : {1e-3, 1e-2, 1e-1, 1.0}) {
      // Beyond small strain (see HeavyProbeOnSoftestOrganIsFlaggedBeyondSmallStrain): 1 kg on 1 kPa would sink more
      // than the block is deep.
      if (G == 1e3 && m == 1.0 && !std::getenv("ORGANBEM_SWEEP_ALL")) continue;
      World w;
      btRigidBody* probe = w.sphere(r, m, {kCell / 2, kCell / 2, cup_height(r)});
      BulletOrgan organ(&w.world, model);
      organ.add_instrument(probe);
      const double mg = m * 9.81f;
      const int frames = 180;  // 3 s
      double vmax_last = 0, vmax_before = 0, fz = 0;
      bool finite = true;
      for (int f = 0; f < frames; ++f) {
        w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
        const double v = v3(probe->getLinearVelocity()).norm();
        fz = organ.force(0).z();
        finite = finite && std::isfinite(v) && organ.force(0).allFinite() && organ.state().displacement.allFinite();
        if (f >= frames - 30) vmax_last = std::max(vmax_last, v);
        else if (f >= frames - 60) vmax_before = std::max(vmax_before, v);
      }
      const double err = std::abs(fz - mg) / mg;
      const double sink = cup_height(r) - organ.organ_side_position(0).z();
      std::printf("sweep G=%-7.0e m=%-6.0e: |Fz-mg|/mg=%.2e, max|v| last 0.5 s=%.2e m/s (before %.2e), sink %.3e m, "
                  "%d contacts, newton %.2f/substep, not converged %ld, resyncs %ld\n",
                  G, m, err, vmax_last, vmax_before, sink, organ.contact_vertices(0),
                  double(organ.stats().newton_iterations) / organ.stats().substeps, organ.stats().newton_not_converged,
                  organ.stats().shadow_resyncs);
      EXPECT_TRUE(finite) << "G " << G << " m " << m;
      // A resting probe is the passive case: no warning of the fast-tool kind.
      EXPECT_EQ(organ.stats().warnings.energy_injection, 0) << "G " << G << " m " << m;
      EXPECT_EQ(organ.stats().warnings.tunnelling, 0) << "G " << G << " m " << m;
      EXPECT_EQ(organ.stats().warnings.tool_out_of_range, 0) << "G " << G << " m " << m;
      EXPECT_LE(err, 1e-2) << "G " << G << " m " << m;
      EXPECT_LE(vmax_last, 1e-4) << "G " << G << " m " << m;
      EXPECT_LE(vmax_last, vmax_before + 1e-9) << "G " << G << " m " << m;  // not growing
      failures += !(err <= 1e-2 && vmax_last <= 1e-4 && finite);
    }
  }
  EXPECT_EQ(failures, 0);
}

// The whole range of the issue, with a tool that has a small-strain equilibrium everywhere: a flat 15 x 15 cm plate
// resting on a 30 x 30 x 20 cm block (bottom fixed, 5 cm cells: the plate sits on 3 x 3 top vertices), dropped from
// 0.5 mm. 1 kg on 1 kPa indents 12 mm here (6 % of the depth).
std::shared_ptr<const OrganModel> plate_block_model(double shear_modulus) {
  ModelOptions mo;
  mo.threads = 2;
  OrganModelSpec spec = box_patch_spec(2, shear_modulus, 0.45, mo);  // a template: replaced by the large block below
  spec.mesh = generate_mesh({"box", {{"size", {0.3, 0.3, 0.2}}, {"divisions", {6, 6, 4}}}});
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  spec.bc = BoundaryConditions{};
  spec.bc.fixed.assign(nv, 0);
  spec.bc.displacement = Vertices::Zero(nv, 3);
  spec.loads.clear();
  spec.loadable.assign(nv, 0);
  for (int v = 0; v < nv; ++v) {
    spec.bc.fixed[v] = spec.mesh.vertices(v, 2) <= 1e-9;
    spec.loadable[v] = spec.mesh.vertices(v, 2) >= 0.2 - 1e-9;
  }
  return build_organ_model(spec);
}

struct PlateRun {
  double err = 0;           // |Fz - m g| / m g at the end (3 s)
  double vmax_last = 0;     // max |v| over the last 0.5 s (m/s)
  double vmax_before = 0;   // the same over the 0.5 s before
  double wmax_last = 0;     // max |w| over the last 0.5 s (rad/s)
  double wmax_before = 0;   // the same over the 0.5 s before
  double tilt = 0;          // angle of the plate's normal from z at the end (rad)
  bool finite = true;
  BulletOrganStats stats;
  long large_displacement = 0;
};

// The plate of mass m dropped on plate_block_model(G) at 60 Hz x 4 substeps for 3 s: guided (angular factor 0) or
// free in rotation, with frictionless or Coulomb contact (mu).
PlateRun drop_plate(const std::shared_ptr<const OrganModel>& model, double G, double m, bool free, double mu) {
  World w;
  w.shapes.push_back(std::make_unique<btBoxShape>(btVector3(0.075f, 0.075f, 0.01f)));
  w.shapes.back()->setMargin(0.001f);
  btVector3 inertia(0, 0, 0);
  w.shapes.back()->calculateLocalInertia(btScalar(m), inertia);
  btRigidBody::btRigidBodyConstructionInfo info(btScalar(m), nullptr, w.shapes.back().get(), inertia);
  info.m_startWorldTransform.setOrigin(btVector3(0.0f, 0.0f, btScalar(0.2 + 0.01 + 0.0005)));
  w.bodies.push_back(std::make_unique<btRigidBody>(info));
  btRigidBody* plate = w.bodies.back().get();
  if (!free) plate->setAngularFactor(btVector3(0, 0, 0));  // guided
  w.world.addRigidBody(plate);
  BulletOrgan organ(&w.world, model);
  if (mu > 0) {
    organ.add_instrument(plate, InstrumentContact::kCoulomb);
    organ.set_friction(0, mu);
  } else {
    organ.add_instrument(plate);
  }
  const double mg = m * 9.81f;
  PlateRun r;
  double fz = 0;
  for (int f = 0; f < 180; ++f) {
    w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
    const double v = v3(plate->getLinearVelocity()).norm(), om = v3(plate->getAngularVelocity()).norm();
    fz = organ.force(0).z();
    r.finite = r.finite && std::isfinite(v) && std::isfinite(om) && organ.force(0).allFinite() &&
               organ.state().displacement.allFinite();
    if (f >= 150) {
      r.vmax_last = std::max(r.vmax_last, v);
      r.wmax_last = std::max(r.wmax_last, om);
    } else if (f >= 120) {
      r.vmax_before = std::max(r.vmax_before, v);
      r.wmax_before = std::max(r.wmax_before, om);
    }
  }
  r.err = std::abs(fz - mg) / mg;
  const btVector3 up = plate->getWorldTransform().getBasis().getColumn(2);
  r.tilt = std::asin(std::min(1.0, std::hypot(double(up.x()), double(up.y()))));  // resolves float's 1e-7
  r.stats = organ.stats();
  r.large_displacement = organ.state().warnings.large_displacement;
  const double sink = 0.2105 - organ.organ_side_position(0).z();
  std::printf("plate %s %s G=%-7.0e m=%-6.0e: |Fz-mg|/mg=%.2e, max|v| last 0.5 s=%.2e m/s, max|w| %.2e rad/s, "
              "tilt %.2e rad, sink %.3e m, %d contacts, newton %.2f/substep (not converged %ld)\n",
              free ? "free  " : "guided", mu > 0 ? "coulomb" : "frictionless", G, m, r.err, r.vmax_last, r.wmax_last,
              r.tilt, sink, organ.contact_vertices(0), double(r.stats.newton_iterations) / r.stats.substeps,
              r.stats.newton_not_converged);
  return r;
}

// Guided (angular factor 0), frictionless: every (m, G) cell comes to rest carrying m g within 1 % and without a
// growing oscillation.
TEST(BulletOrgan, DynamicPlateSweepRestsOnEveryMassAndModulus) {
  int failures = 0;
  for (double G : {1e3, 1e4, 1e5, 1e6}) {
    const auto model = plate_block_model(G);
    for (double m : {1e-3, 1e-2, 1e-1, 1.0}) {
      const PlateRun r = drop_plate(model, G, m, false, 0.0);
      EXPECT_TRUE(r.finite) << "G " << G << " m " << m;
      EXPECT_LE(r.err, 1e-2) << "G " << G << " m " << m;
      EXPECT_LE(r.vmax_last, 1e-4) << "G " << G << " m " << m;
      EXPECT_LE(r.vmax_last, r.vmax_before + 1e-9) << "G " << G << " m " << m;
      EXPECT_EQ(r.large_displacement, 0) << "G " << G << " m " << m;
      EXPECT_EQ(r.stats.warnings.energy_injection, 0) << "G " << G << " m " << m;
      EXPECT_EQ(r.stats.warnings.tunnelling, 0) << "G " << G << " m " << m;
      failures += !(r.err <= 1e-2 && r.vmax_last <= 1e-4 && r.finite);
    }
  }
  EXPECT_EQ(failures, 0);
}

// Free in rotation (issue 10 section 3): rotation coupled implicitly with the 6 x 6 contact stiffness, Coulomb contact
// with mu = 0.5 (Bullet's default body friction). Every (m, G) cell comes to rest flat, carrying m g within 1e-6,
// with neither its velocity nor its angular velocity growing (no rocking).
// Frictionless, a free flat plate on the 5 cm vertex grid is not at rest and cannot be: while it slides on the same
// 3 x 3 supporting vertices their resultant stays put, so a sideways drift x turns it by m g x and a tilt theta
// pushes it sideways by m g theta, a divergent mode e^(lambda t) with lambda ~ g sqrt(m / k_theta) (measured 2.1 /s
// for 100 g on 1 kPa: the note of this change). Friction removes the drift.
TEST(BulletOrgan, FreePlateSweepRestsFlatOnEveryMassAndModulus) {
  int failures = 0;
  for (double G : {1e3, 1e4, 1e5, 1e6}) {
    const auto model = plate_block_model(G);
    for (double m : {1e-3, 1e-2, 1e-1, 1.0}) {
      const PlateRun r = drop_plate(model, G, m, true, 0.5);
      EXPECT_TRUE(r.finite) << "G " << G << " m " << m;
      EXPECT_LE(r.err, 1e-6) << "G " << G << " m " << m;
      EXPECT_LE(r.vmax_last, 1e-4) << "G " << G << " m " << m;
      EXPECT_LE(r.wmax_last, 1e-4) << "G " << G << " m " << m;
      EXPECT_LE(r.vmax_last, r.vmax_before + 1e-9) << "G " << G << " m " << m;
      EXPECT_LE(r.wmax_last, r.wmax_before + 1e-9) << "G " << G << " m " << m;
      EXPECT_LE(r.tilt, 1e-3) << "G " << G << " m " << m;
      EXPECT_EQ(r.large_displacement, 0) << "G " << G << " m " << m;
      EXPECT_EQ(r.stats.warnings.energy_injection, 0) << "G " << G << " m " << m;
      EXPECT_EQ(r.stats.warnings.tunnelling, 0) << "G " << G << " m " << m;
      failures += !(r.err <= 1e-6 && r.vmax_last <= 1e-4 && r.wmax_last <= 1e-4 && r.finite);
    }
  }
  EXPECT_EQ(failures, 0);
}

// Two dynamic probes free in rotation resting at once on the organ, each in the cup of its own cell, one cell apart:
// the coupling takes their Newton steps together, with the organ's coupling between them (ContactSolver::
// rigid_motion_stiffness; block Gauss-Seidel with the one-body safeguard if that does not converge). Both come to
// rest carrying their own weight within 1e-6, neither velocity growing. Not covered, and not yet stable on this
// coarse 5 cm grid: 100 g on 1 kPa (the probe sinks between its corners) and probes on 1 MPa (a 10 g probe is
// thrown off even alone, rotation locked or not: the impact case of a light tool on a stiff organ).
TEST(BulletOrgan, TwoDynamicProbesRestAtOnceCoupledThroughTheOrgan) {
  // plate_block_model's 5 cm grid: r = 40 mm spheres in the cups of the interior cells (-10..-5 cm, 0..5 cm) and
  // (5..10 cm, 0..5 cm), 15 cm apart.
  const double r = 0.04, top = 0.2, half = 0.025;
  // Placed just touching the four corners of their cells, as in RestingDynamicProbeSweep (a light probe dropped onto
  // a stiff organ is the impact case, not this one).
  const double z = top + std::sqrt(r * r - 2.0 * half * half);
  for (const auto& [G, m] : {std::pair{1e4, 0.1}, std::pair{1e5, 0.1}, std::pair{1e5, 0.02}}) {
    const auto model = plate_block_model(G);
    World w;
    btRigidBody* a = w.sphere(r, m, {-0.075, half, z});
    btRigidBody* b = w.sphere(r, 0.5 * m, {0.075, half, z});
    BulletOrgan organ(&w.world, model);
    organ.add_instrument(a);
    organ.add_instrument(b);
    btRigidBody* probes[2] = {a, b};
    double v_last[2] = {0, 0}, v_before[2] = {0, 0};
    bool finite = true;
    for (int f = 0; f < 180; ++f) {
      w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
      for (int i = 0; i < 2; ++i) {
        const double v = v3(probes[i]->getLinearVelocity()).norm() + r * v3(probes[i]->getAngularVelocity()).norm();
        finite = finite && std::isfinite(v) && organ.force(i).allFinite();
        if (f >= 150) v_last[i] = std::max(v_last[i], v);
        else if (f >= 120) v_before[i] = std::max(v_before[i], v);
      }
    }
    EXPECT_TRUE(finite);
    for (int i = 0; i < 2; ++i) {
      const double mg = (i == 0 ? m : 0.5 * m) * 9.81f, err = std::abs(organ.force(i).z() - mg) / mg;
      std::printf("two probes G=%.0e: probe %d m=%.3g kg: |Fz-mg|/mg=%.2e, max|v|+r|w| last 0.5 s %.2e (before %.2e), "
                  "%d contacts\n",
                  G, i, mg / 9.81f, err, v_last[i], v_before[i], organ.contact_vertices(i));
      EXPECT_EQ(organ.contact_vertices(i), 4) << "G " << G << " probe " << i;  // the four corners of its cell
      EXPECT_LE(err, 1e-6) << "G " << G << " probe " << i;
      EXPECT_LE(v_last[i], 1e-4) << "G " << G << " probe " << i;
      EXPECT_LE(v_last[i], v_before[i] + 1e-8) << "G " << G << " probe " << i;  // above round-off at rest
    }
    EXPECT_EQ(organ.stats().warnings.energy_injection, 0) << "G " << G;
    EXPECT_EQ(organ.stats().warnings.tunnelling, 0) << "G " << G;
  }
}

// The corner the sweep leaves out: 1 kg on G = 1 kPa has no small-strain equilibrium on this block. The sink is
// linear in m / G (4.6e-5 m at 1 g, 4.6e-4 m at 10 g, 5.0e-3 m at 100 g on 1 kPa), so 1 kg would need >= 5 cm: the
// whole 5 cm depth of the block (100 % strain). The probe pushes its four supporting vertices aside and falls through
// the coarse top. What the product owes then: no NaN, no crash, and a counted warning that the organ was driven
// beyond the small-strain range (OrganWarnings::large_displacement) long before it lets the probe through.
TEST(BulletOrgan, HeavyProbeOnSoftestOrganIsFlaggedBeyondSmallStrain) {
  const double r = 0.03, depth = 0.05;
  double sink_100g = 0;
  for (double m : {0.1, 1.0}) {
    World w;
    btRigidBody* probe = w.sphere(r, m, {kCell / 2, kCell / 2, cup_height(r)});
    BulletOrgan organ(&w.world, box_model(1e3));
    organ.add_instrument(probe);
    bool finite = true;
    for (int f = 0; f < 180; ++f) {
      w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
      finite = finite && organ.force(0).allFinite() && organ.state().displacement.allFinite() &&
               v3(probe->getLinearVelocity()).allFinite();
    }
    const double sink = cup_height(r) - organ.organ_side_position(0).z();
    std::printf("  m = %.1f kg on G = 1 kPa: sink %.4g m, large-displacement warnings %ld (threshold %.4g m)\n", m, sink,
                organ.state().warnings.large_displacement, *organ.state().options.large_displacement);
    EXPECT_TRUE(finite);
    if (m == 0.1) {
      sink_100g = sink;
      EXPECT_EQ(organ.state().warnings.large_displacement, 0);  // 5 mm on a 5 cm block: within small strain
    } else {
      EXPECT_GT(organ.state().warnings.large_displacement, 0);
    }
  }
  EXPECT_GE(10.0 * sink_100g, depth);  // the linear equilibrium of 1 kg lies at or below the block's bottom
}

// Issue 11, class 6: fast and extreme instruments either work or are counted by name (BulletOrganWarnings).
// A kinematic probe teleported from above the organ to below it in one substep never touches: tunnelling.
TEST(BulletOrgan, TeleportedToolThroughTheOrganIsCountedAsTunnelling) {
  World w;
  btRigidBody* probe = w.sphere(0.005, 0.0, {0.0, 0.0, kTop + 0.02});
  BulletOrgan organ(&w.world, box_model(1e4));
  organ.add_instrument(probe);
  w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
  EXPECT_EQ(organ.stats().warnings.tunnelling, 0);
  organ.set_pose(0, make_pose(Vector3d(0.0, 0.0, -0.03)));  // the block spans z in [0, 0.05]: straight through it
  w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
  EXPECT_EQ(organ.contact_vertices(0), 0);
  EXPECT_EQ(organ.stats().warnings.tunnelling, 1);
  organ.set_pose(0, make_pose(Vector3d(0.3, 0.0, -0.03)));  // a long move beside the organ: no warning
  w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
  EXPECT_EQ(organ.stats().warnings.tunnelling, 1);
  EXPECT_EQ(organ.stats().warnings.tool_out_of_range, 0);
}

// A pose far outside the scene or not finite gets no contact and is counted: tool_out_of_range; outputs stay finite.
TEST(BulletOrgan, FarOrNonFinitePoseIsCountedAsOutOfRange) {
  World w;
  btRigidBody* probe = w.sphere(0.005, 0.0, {0.0, 0.0, kTop + 0.02});
  BulletOrgan organ(&w.world, box_model(1e4));
  organ.add_instrument(probe);
  organ.set_pose(0, make_pose(Vector3d(1e6, 0.0, 0.0)));
  w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
  EXPECT_EQ(organ.stats().warnings.tool_out_of_range, 1);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  organ.set_pose(0, make_pose(Vector3d(nan, 0.0, 0.0)));
  w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
  EXPECT_EQ(organ.stats().warnings.tool_out_of_range, 2);
  EXPECT_TRUE(organ.force(0).allFinite());
  EXPECT_TRUE(organ.state().displacement.allFinite());
  EXPECT_EQ(organ.state().warnings.constraints_dropped, 0);
  organ.pre_tick(std::numeric_limits<double>::quiet_NaN());  // a bad substep is skipped and counted
  organ.pre_tick(-1.0);
  EXPECT_EQ(organ.stats().warnings.bad_substeps, 2);
  EXPECT_EQ(organ.stats().warnings.nonfinite_forces, 0);
}

// A 1e-15 kg sphere dropped 2 mm onto a 1 GPa organ (the "thrown 1.5e6 m"): it stays at the organ, every output
// finite; whatever energy the coupling could not account for is counted as energy_injection and taken off.
TEST(BulletOrgan, NearMasslessToolOnAStiffOrganIsNotThrownAway) {
  World w;
  const double r = 0.03;
  btRigidBody* probe = w.sphere(r, 1e-15, {kCell / 2, kCell / 2, cup_height(r) + 2e-3});  // falls a few substeps
  BulletOrgan organ(&w.world, box_model(1e9));
  organ.add_instrument(probe);
  double highest = 0, lateral = 0, lowest = 1.0;
  for (int f = 0; f < 120; ++f) {
    w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
    const Vector3d p = organ.organ_side_position(0);
    highest = std::max(highest, p.z());
    lowest = std::min(lowest, p.z());
    lateral = std::max(lateral, std::hypot(p.x() - kCell / 2, p.y() - kCell / 2));
    ASSERT_TRUE(organ.force(0).allFinite()) << f;
  }
  std::printf("near-massless: highest z %.6g m, lateral %.3g m, lowest z %.6g m, energy_injection %ld, not converged %ld, out of range %ld\n", highest, lateral, lowest,
              organ.stats().warnings.energy_injection, organ.stats().newton_not_converged,
              organ.stats().warnings.tool_out_of_range);
  EXPECT_LT(highest, cup_height(r) + 1e-2);  // it bounces (a few mm), it is not thrown (1.5e6 m before)
  // ... nor sideways off the organ (rounding-level torques once spun it 0.2 m off; with the energy budget, a few
  // 1e-18 J, it may still wander over the top face at a few cm/s: a 1e-15 kg tool has no meaningful inertia).
  EXPECT_LT(lateral, 0.05 + r);
  EXPECT_GT(lowest, kTop);                   // ... nor through the organ
  EXPECT_EQ(organ.stats().warnings.tool_out_of_range, 0);
  EXPECT_EQ(organ.stats().warnings.tunnelling, 0);
  EXPECT_GT(organ.stats().warnings.energy_injection, 0);  // the coupling cannot resolve it: said so, and limited
}

// Coulomb contact (issue 10): a kinematic sphere pressed 2 mm into a block (top face loadable, 6.25 mm grid: about
// ten contact vertices) and dragged sideways at constant depth drags the surface, then slides: once every contact
// vertex slides, the tangential force is mu times the normal force (Coulomb's law summed over the vertices, the
// tilt of the sphere's normals cancelling by symmetry); mu = 0 gives the frictionless force.
TEST(BulletOrgan, CoulombProbeDraggedSidewaysSlidesWithTangentialForceMuTimesNormal) {
  static const std::shared_ptr<const OrganModel> block =
      build_organ_model(top_loadable_box_spec({0.1, 0.1, 0.04}, {16, 16, 3}, 1.0e4, 0.45));
  auto drag = [](InstrumentContact kind, double mu, std::vector<Vector3d>* forces) {
    World w;
    const double r = 0.03, depth = 0.002, top = 0.04;
    btRigidBody* probe = w.sphere(r, 0.0, {0.0, 0.0, top + r});
    BulletOrgan organ(&w.world, block);
    organ.add_instrument(probe, kind);
    if (kind == InstrumentContact::kCoulomb) organ.set_friction(0, mu);
    for (int s = 0; s <= 80; ++s) {
      const double x = s <= 20 ? 0.0 : 2.5e-4 * (s - 20);  // press for 20 steps, then drag 15 mm
      const double z = top + r - depth * std::min(1.0, s / 20.0);
      organ.set_pose(0, make_pose(Vector3d(x, 0.0, z)));
      w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
      forces->push_back(organ.force(0));
    }
    return organ.state().warnings.contact_not_converged;
  };
  std::vector<Vector3d> fr, f0, fc;
  EXPECT_EQ(drag(InstrumentContact::kFrictionless, 0.0, &fr), 0);
  EXPECT_EQ(drag(InstrumentContact::kCoulomb, 0.0, &f0), 0);
  EXPECT_EQ(drag(InstrumentContact::kCoulomb, 0.3, &fc), 0);
  for (size_t s = 0; s < fr.size(); ++s) EXPECT_LE((f0[s] - fr[s]).norm(), 1e-9 * fr[s].norm() + 1e-15) << s;
  const Vector3d end = fc.back();
  ASSERT_GT(end.z(), 0.0);
  // The organ resists the drag: the force on the tool points against the motion (-x), at mu of the normal force.
  EXPECT_LT(end.x(), 0.0);
  EXPECT_NEAR(-end.x() / end.z(), 0.3, 0.3 * 0.05) << end.transpose();
  EXPECT_LT(std::abs(fr.back().x()), 0.1 * std::abs(end.x()));  // frictionless: hardly any drag
}

// A dynamic Coulomb probe (mu 0.5) resting in the cup of four top vertices comes to rest carrying its weight, as the
// frictionless one does (RestingDynamicProbeSweep), over light and heavy probes on soft and stiff organs.
TEST(BulletOrgan, RestingDynamicCoulombProbeCarriesItsWeight) {
  const double r = 0.03;
  for (double G : {1e4, 1e6}) {
    for (double m : {1e-2, 1.0}) {
      World w;
      btRigidBody* probe = w.sphere(r, m, {kCell / 2, kCell / 2, cup_height(r)});
      BulletOrgan organ(&w.world, box_model(G));
      probe->setAngularFactor(0);  // rotation is coupled explicitly: friction torques would rock it (issue 10 §3)
      organ.add_instrument(probe, InstrumentContact::kCoulomb);
      organ.set_friction(0, 0.5);
      double vmax_last = 0, fz = 0;
      bool finite = true;
      for (int f = 0; f < 180; ++f) {
        w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
        const double v = v3(probe->getLinearVelocity()).norm();
        fz = organ.force(0).z();
        finite = finite && std::isfinite(v) && organ.force(0).allFinite();
        if (f >= 150) vmax_last = std::max(vmax_last, v);
      }
      const double mg = m * 9.81f;
      std::printf("coulomb rest G=%-7.0e m=%-6.0e: |Fz-mg|/mg=%.2e, max|v| last 0.5 s=%.2e m/s, newton %.2f/substep, "
                  "not converged %ld, energy_injection %ld\n", G, m, std::abs(fz - mg) / mg, vmax_last,
                  double(organ.stats().newton_iterations) / organ.stats().substeps, organ.stats().newton_not_converged,
                  organ.stats().warnings.energy_injection);
      EXPECT_TRUE(finite);
      EXPECT_LE(std::abs(fz - mg) / mg, 1e-2) << "G " << G << " m " << m;
      EXPECT_LE(vmax_last, 1e-4) << "G " << G << " m " << m;
    }
  }
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// The needle tests' organ: a 40 x 40 x 20 mm block with 5 mm cells (bottom fixed, top loadable), and the needle tip.
constexpr double kNeedleRadius = 0.5e-3, kNeedleDepth = 0.2e-3, kNeedleTop = 0.02;  // m
const std::shared_ptr<const OrganModel>& needle_block() {
  static const std::shared_ptr<const OrganModel> block =
      build_organ_model(top_loadable_box_spec({0.04, 0.04, kNeedleTop}, {8, 8, 4}, 1.0e4, 0.45));
  return block;
}

// Contact between vertices (issue 10 §2): a kinematic needle tip (sphere, r = 0.5 mm) pressed 0.2 mm into a block
// with a 5 mm grid through BulletOrgan. With set_between_vertices it is stopped wherever it lands (a vertex, an edge,
// inside a triangle) by one face contact, the organ's support reaction balancing its force (Newton's third law);
// without it, it passes through the surface between vertices (no force).
TEST(BulletOrgan, NeedleBetweenVerticesIsStoppedByFaceContacts) {
  const std::shared_ptr<const OrganModel>& block = needle_block();
  const double r = kNeedleRadius, depth = kNeedleDepth, top = kNeedleTop;
  double seconds[2][2] = {{0, 0}, {0, 0}};  // [faces][collision, whole substep]
  auto press = [&](const Vector3d& at, bool faces, double* reaction_error) {
    World w;
    btRigidBody* needle = w.sphere(r, 0.0, {at.x(), at.y(), top + r + 1e-3});
    BulletOrgan organ(&w.world, block);
    organ.add_instrument(needle, InstrumentContact::kFrictionless);
    organ.set_between_vertices(0, faces);
    for (int s = 0; s <= 30; ++s) {
      const double z = top + r - depth * std::min(1.0, s / 20.0) + 1e-3 * std::max(0.0, 1.0 - s / 5.0);
      organ.set_pose(0, make_pose(Vector3d(at.x(), at.y(), z)));
      w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
      const auto& last = organ.stats().last;
      seconds[faces][0] += last.collision;
      seconds[faces][1] += last.collision + last.coupling + last.constraint_solve + last.surface_update;
    }
    const OrganState& st = organ.state();
    EXPECT_EQ(st.warnings.contact_not_converged, 0);
    EXPECT_EQ(st.warnings.constraints_dropped, 0);
    if (reaction_error && st.contact_unknowns.size()) {
      const StaticSolution e = expand_solution(*block, st.contact_unknowns, SurfaceLoad{});
      *reaction_error = (organ.force(0) - e.reaction_force).norm() / organ.force(0).norm();
    }
    return organ.force(0);
  };
  const struct {
    const char* name;
    Vector3d at;
  } spots[] = {{"vertex", {0, 0, 0}}, {"edge", {2.5e-3, 0, 0}}, {"mid-triangle", {1.7e-3, 1.2e-3, 0}}};
  for (const auto& s : spots) {
    for (auto& row : seconds) row[0] = row[1] = 0.0;
    double rel = 1.0;
    const Vector3d f = press(s.at, true, &rel);
    const Vector3d f0 = press(s.at, false, nullptr);
    // Timings for the record (not asserted): per substep, collision (queries and refit) and the whole organ step.
    std::printf("  %-12s face contacts %.4e N (support reaction within %.1e), vertex-only %.4e N; per substep "
                "collision %.1f / %.1f us, step %.1f / %.1f us\n",
                s.name, f.z(), rel, f0.z(), 1e6 * seconds[1][0] / 31, 1e6 * seconds[0][0] / 31,
                1e6 * seconds[1][1] / 31, 1e6 * seconds[0][1] / 31);
    EXPECT_GT(f.z(), 0.0) << s.name;
    EXPECT_LT(std::hypot(f.x(), f.y()), 0.05 * f.z()) << s.name;  // pressed straight down on a flat top
    EXPECT_LT(rel, 0.01) << s.name;
    if (std::string(s.name) != "vertex") EXPECT_EQ(f0.norm(), 0.0) << s.name;
  }
  World w;
  BulletOrgan organ(&w.world, block);
  organ.add_instrument(w.sphere(r, 0.0, {0, 0, 0.05}), InstrumentContact::kStick);
  EXPECT_THROW(organ.set_between_vertices(0, true), Error);
}

// The needle of NeedleBetweenVerticesIsStoppedByFaceContacts pressed 0.2 mm on a vertex, then dragged at constant
// depth over two cells along x and one along y (through vertices, edges and both diagonals' triangles), 25 um per
// substep: with face contacts the force never drops to zero and stays within the band the quasi-static test states
// (tests/core/test_face_contact.cpp, (max - min) / mean < 0.7), and moves by little from one substep to the next;
// vertex contact alone loses it between vertices.
TEST(BulletOrgan, NeedleDraggedAcrossTheMeshKeepsItsForce) {
  const std::shared_ptr<const OrganModel>& block = needle_block();
  const double r = kNeedleRadius, depth = kNeedleDepth, top = kNeedleTop;
  for (bool faces : {true, false}) {
    World w;
    btRigidBody* needle = w.sphere(r, 0.0, {0, 0, top + r});
    BulletOrgan organ(&w.world, block);
    organ.add_instrument(needle, InstrumentContact::kFrictionless);
    organ.set_between_vertices(0, faces);
    double fmin = 1e9, fmax = 0.0, fsum = 0.0, jump = 0.0, last = -1.0;
    int n = 0;
    const int press = 20, drag = 400;  // 400 x 25 um = 10 mm along x
    for (int s = 0; s <= press + drag; ++s) {
      const double u = s <= press ? 0.0 : double(s - press) / drag;
      const double z = top + r - depth * std::min(1.0, s / double(press));
      organ.set_pose(0, make_pose(Vector3d(10e-3 * u, 5e-3 * u, z)));
      w.world.stepSimulation(btScalar(1.0 / 240.0), 0);
      if (s <= press) continue;
      const double f = organ.force(0).z();
      fmin = std::min(fmin, f), fmax = std::max(fmax, f), fsum += f, ++n;
      if (last >= 0.0) jump = std::max(jump, std::abs(f - last));
      last = f;
    }
    const double mean = fsum / n;
    std::printf("  %s: force %.4e..%.4e N (mean %.4e), (max - min) / mean %.3f, largest substep change %.3f of the "
                "mean; not converged %ld\n",
                faces ? "face contacts" : "vertex-only", fmin, fmax, mean, (fmax - fmin) / mean, jump / mean,
                organ.state().warnings.contact_not_converged);
    if (faces) {
      EXPECT_GT(fmin, 0.0);
      EXPECT_LT((fmax - fmin) / mean, 0.7);
      EXPECT_LT(jump / mean, 0.1);  // continuous in the tool's position: 25 um steps move it by a few percent
      EXPECT_EQ(organ.state().warnings.contact_not_converged, 0);
    } else {
      EXPECT_EQ(fmin, 0.0);
    }
  }
}

// A dynamic needle tip (1 g, r = 0.5 mm) released just above the middle of a triangle of the 5 mm block: with face
// contacts it comes to rest on the surface carrying its weight (the implicit coupling's stiffness and the haptic
// snapshot from the face contact); without them it falls through the face (tunnelling).
TEST(BulletOrgan, DynamicNeedleRestsOnAFaceBetweenVertices) {
  const std::shared_ptr<const OrganModel>& block = needle_block();
  const double r = kNeedleRadius, m = 1e-3, top = kNeedleTop;
  for (bool faces : {true, false}) {
    World w;
    btRigidBody* needle = w.sphere(r, m, {1.7e-3, 1.2e-3, top + r + 1e-5});
    needle->setLinearFactor(btVector3(0, 0, 1));
    BulletOrgan organ(&w.world, block);
    organ.add_instrument(needle);
    organ.set_between_vertices(0, faces);
    organ.enable_haptics(0);
    double vmax_last = 0.0;
    for (int f = 0; f < 120; ++f) {
      w.world.stepSimulation(btScalar(1.0 / 60.0), 4, btScalar(1.0 / 240.0));
      if (f >= 90) vmax_last = std::max(vmax_last, v3(needle->getLinearVelocity()).norm());
    }
    const double mg = m * 9.81f, fz = organ.force(0).z();
    const Pose pose = make_pose(organ.organ_side_position(0));
    std::printf("  %s: Fz = %.6e N (m g = %.6e), max |v| over the last 0.5 s %.2e m/s, tunnelling %ld, z %.4f mm\n",
                faces ? "face contacts" : "vertex-only", fz, mg, vmax_last, organ.stats().warnings.tunnelling,
                1e3 * (organ.organ_side_position(0).z() - top));
    if (faces) {
      EXPECT_NEAR(fz, mg, 1e-3 * mg);
      EXPECT_LT(vmax_last, 1e-4);
      EXPECT_EQ(organ.stats().warnings.tunnelling, 0);
      // The snapshot of a face contact answers the step's pose (its orientation is Bullet's, here the identity's
      // within round-off) and stiffens as the tool goes deeper.
      EXPECT_LT((organ.haptic_force(0, pose) - organ.force(0)).norm(), 1e-9 * mg);
      const Eigen::Vector3d deeper = organ.haptic_force(0, make_pose(pose.translation() - Vector3d(0, 0, 1e-6)));
      EXPECT_GT(deeper.z(), fz);
    } else {
      EXPECT_LT(organ.organ_side_position(0).z(), top);  // through the surface
      EXPECT_GT(organ.stats().warnings.tunnelling, 0);
    }
  }
}

}  // namespace
}  // namespace organbem
