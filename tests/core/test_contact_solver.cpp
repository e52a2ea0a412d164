// Incremental contact solve (plugin/core/contact_solver.cpp) against the from-scratch reference solve_contact.
// References: the LCP of frictionless contact on a P-matrix compliance has one solution (Cottle, Pang & Stone, "The
// Linear Complementarity Problem", 1992, Thm. 3.3.7), so any correct active-set method must find the same set and
// tractions; bordered (Schur-complement) solves and the Woodbury identity: Golub & Van Loan, "Matrix Computations",
// 4th ed., sections 2.1.4 and 3.5; the stiffness is the derivative of the linear response with the set kept.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "organbem/contact_solve.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/haptic_probe.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

using Constraints = std::vector<ContactConstraint>;

// 100 x 100 x 50 mm box, 16 x 16 x 6 cells (3.1 mm on top), bottom fixed, the top face loadable (G 10 kPa, nu 0.45).
const OrganModel& box_model() {
  static const auto model = build_organ_model(top_loadable_box_spec({0.1, 0.1, 0.05}, {16, 16, 6}, 1.0e4, 0.45));
  return *model;
}

// Constraints of a rigid sphere (centre c, radius R) on the rest surface: every loadable vertex within `margin` of
// it, frictionless with the sphere's normal, or kStick for every `stick_every`-th penetrating vertex (0: none).
Constraints sphere_constraints(const OrganModel& m, const Eigen::Vector3d& c, double radius, double margin,
                               int tool = 0, int stick_every = 0) {
  Constraints out;
  const Vertices& p = m.spec.mesh.vertices;
  int penetrating = 0;
  for (int v = 0; v < p.rows(); ++v) {
    const Eigen::Vector3d x = p.row(v).transpose();
    const double dist = (x - c).norm();
    const double d = dist - radius;
    if (d > margin || dist == 0.0) continue;
    ContactConstraint k;
    k.vertex = v;
    k.tool = tool;
    k.normal = (x - c) / dist;  // the sphere's outward normal: from the tool into the organ
    k.target = -d * k.normal;  // rest + target is the sphere surface point
    if (d < 0 && stick_every > 0 && (penetrating++ % stick_every) == 0) k.kind = ContactKind::kStick;
    out.push_back(k);
  }
  return out;
}

// The solutions agree: same active flags; tractions and response within `rel` of their largest entries.
void expect_same(const ContactSolution& a, const ContactSolution& b, double rel, const char* what) {
  ASSERT_EQ(a.active, b.active) << what;
  EXPECT_EQ(a.dropped, b.dropped) << what;
  EXPECT_EQ(a.converged, b.converged) << what;
  ASSERT_EQ(a.traction.rows(), b.traction.rows()) << what;
  if (b.traction.rows() == 0) return;
  const double tmax = std::max(1e-300, b.traction.cwiseAbs().maxCoeff());
  EXPECT_LE((a.traction - b.traction).cwiseAbs().maxCoeff(), rel * tmax) << what;
  if (a.x.size() && b.x.size()) {
    const double xmax = std::max(1e-300, b.x.cwiseAbs().maxCoeff());
    EXPECT_LE((a.x - b.x).cwiseAbs().maxCoeff(), rel * xmax) << what;
  }
}

TEST(ContactSolver, PressingSphereSequenceEqualsFromScratchSolves) {
  const OrganModel& m = box_model();
  ContactSolver solver;
  // A 15 mm sphere presses 2 mm, slides sideways and lifts off: the set grows, moves and shrinks step by step.
  int steps = 0, touched = 0;
  for (int s = 0; s <= 60; ++s) {
    const double t = s / 60.0;
    const double depth = 2e-3 * std::sin(M_PI * t);
    const Eigen::Vector3d c(0.01 * t - 0.005, 0.004 * t, 0.05 + 0.015 - depth);
    const Constraints cons = sphere_constraints(m, c, 0.015, 1e-3);
    const ContactSolution ref = solve_contact(m, cons);
    const ContactSolution got = solver.solve(m, cons, m.basis.prescribed_response);
    expect_same(got, ref, 1e-9, "step");
    ++steps;
    for (char a : ref.active) touched += a;
  }
  EXPECT_GT(touched, 120);
  const ContactSolverStats& st = solver.stats();
  std::printf("  %d steps: %ld factorizations, %ld bordered, %ld refinement sweeps, %ld gathered vertices\n", steps,
              st.factorizations, st.bordered_solves, st.refinement_iterations, st.gathered_vertices);
  // Incremental: far fewer factorisations than steps, and each vertex's compliance is read once while it stays.
  EXPECT_LT(st.factorizations, steps / 2);
  EXPECT_GT(st.bordered_solves, 0);
}

TEST(ContactSolver, RandomizedContactSetsEqualFromScratchSolves) {
  const OrganModel& m = box_model();
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ContactSolver solver;
  Eigen::Vector3d c(0, 0, 0.05 + 0.012 - 0.0015);
  for (int s = 0; s < 80; ++s) {
    // A random walk of the sphere with random subsets dropped and stick vertices mixed in.
    c += Eigen::Vector3d(2e-3 * u(rng), 2e-3 * u(rng), 3e-4 * u(rng));
    c.x() = std::clamp(c.x(), -0.03, 0.03);
    c.y() = std::clamp(c.y(), -0.03, 0.03);
    c.z() = std::clamp(c.z(), 0.05 + 0.012 - 0.003, 0.05 + 0.012 + 0.0005);
    Constraints cons = sphere_constraints(m, c, 0.012, 1.5e-3, 0, s % 3 == 0 ? 4 : 0);
    Constraints kept;
    for (const ContactConstraint& k : cons)
      if (u(rng) > -0.8) kept.push_back(k);
    if (s % 7 == 3 && !kept.empty()) kept.push_back(kept.front());  // a duplicate vertex: dropped
    const ContactSolution ref = solve_contact(m, kept);
    const ContactSolution got = solver.solve(m, kept, m.basis.prescribed_response);
    expect_same(got, ref, 1e-9, ("random step " + std::to_string(s)).c_str());
  }
  EXPECT_GT(solver.stats().bordered_solves, 0);
}

// The compliance cache is compacted while a reference factor lives: a flat punch's disc (every vertex active, the
// reference) beside many clear candidates fills the cache; then the disc alone, two of its vertices left out and a new
// one entering, is solved by a bordered update on the reference after the cache dropped the clear candidates. The
// update reads the reference's blocks, so compaction must keep them (it dropped them: reads at slot -1 under ASan).
TEST(ContactSolver, CompactionKeepsTheReferenceBlocksABorderedUpdateReads) {
  const OrganModel& m = box_model();
  const Vertices& p = m.spec.mesh.vertices;
  const Eigen::Vector3d down(0.0, 0.0, -1.0);  // from the punch into the organ
  Constraints disc, clear;
  int entering = -1;
  for (int v = 0; v < p.rows(); ++v) {
    if (p(v, 2) < 0.05 - 1e-9) continue;  // the top face only
    const double r = std::hypot(p(v, 0), p(v, 1));
    ContactConstraint k;
    k.vertex = v;
    k.normal = down;
    k.target = (r < 0.016 ? 1e-3 : -2e-3) * down;  // pressed 1 mm in the disc, 2 mm clear outside
    (r < 0.016 ? disc : clear).push_back(k);
    if (r >= 0.016 && r < 0.02 && entering < 0) entering = static_cast<int>(clear.size()) - 1;
  }
  ASSERT_GT(disc.size(), 10u);
  ASSERT_GT(clear.size(), 150u);
  ASSERT_GE(entering, 0);
  Constraints first = disc;
  first.insert(first.end(), clear.begin(), clear.end());
  ContactSolver solver;
  const ContactSolution a = solver.solve(m, first, m.basis.prescribed_response);
  expect_same(a, solve_contact(m, first), 1e-9, "disc and clear");
  ASSERT_EQ(std::count(a.active.begin(), a.active.end(), 1), static_cast<long>(disc.size()));
  const ContactSolverStats before = solver.stats();
  Constraints second = disc;
  second.erase(second.begin() + 4);
  second.erase(second.begin() + 1);
  ContactConstraint in = clear[static_cast<size_t>(entering)];
  in.target = 1e-3 * down;  // pressed like the disc
  second.push_back(in);
  expect_same(solver.solve(m, second, m.basis.prescribed_response), solve_contact(m, second), 1e-9, "disc changed");
  EXPECT_GT(solver.stats().compactions, before.compactions);          // the cache was compacted
  EXPECT_EQ(solver.stats().factorizations, before.factorizations);    // with the reference kept
  EXPECT_GT(solver.stats().bordered_solves, before.bordered_solves);  // and updated by bordering
}

TEST(ContactSolver, TractionsOnlyAndReuse) {
  const OrganModel& m = box_model();
  ContactSolver solver;
  const Constraints cons = sphere_constraints(m, {0.003, -0.002, 0.05 + 0.01 - 0.0012}, 0.01, 1e-3);
  const ContactSolution a = solver.solve(m, cons, m.basis.prescribed_response, 50, false);
  EXPECT_EQ(a.x.size(), 0);
  const long factorizations = solver.stats().factorizations;
  const ContactSolution b = solver.solve(m, cons, m.basis.prescribed_response, 50, true);
  EXPECT_EQ(solver.stats().reused, 1);
  EXPECT_EQ(solver.stats().factorizations, factorizations);
  expect_same(b, solve_contact(m, cons), 1e-9, "reused");
  // The force needs no response: tool_force equals tool_reaction's force of the reference.
  Eigen::Vector3d f, torque;
  tool_reaction(m, cons, solve_contact(m, cons), 0, Eigen::Vector3d::Zero(), f, torque);
  EXPECT_LE((tool_force(cons, a, 0, solver.hat_areas()) - f).norm(), 1e-9 * f.norm());
  EXPECT_GT(f.norm(), 0.0);
}

TEST(ContactSolver, StiffnessEqualsFiniteDifferenceOfTheReference) {
  const OrganModel& m = box_model();
  for (int stick_every : {0, 3}) {
    ContactSolver solver;
    const Eigen::Vector3d c(0.002, 0.001, 0.05 + 0.012 - 0.0015);
    const Constraints cons = sphere_constraints(m, c, 0.012, 0.0, 0, stick_every);
    const ContactSolution sol = solver.solve(m, cons, m.basis.prescribed_response);
    const Eigen::Matrix3d k = solver.stiffness(0);
    Eigen::Vector3d f0, t0;
    tool_reaction(m, cons, sol, 0, Eigen::Vector3d::Zero(), f0, t0);
    // Central differences of the reference with the targets moved as a rigid tool translation moves them.
    const double h = 1e-7;
    Eigen::Matrix3d fd;
    for (int col = 0; col < 3; ++col) {
      Eigen::Vector3d fpm[2];
      for (int sgn = 0; sgn < 2; ++sgn) {
        Constraints moved = cons;
        const double step = sgn == 0 ? h : -h;
        for (ContactConstraint& q : moved) {
          if (q.kind == ContactKind::kStick)
            q.target(col) += step;
          else
            q.target += step * q.normal(col) * q.normal;
        }
        Eigen::Vector3d tq;
        tool_reaction(m, moved, solve_contact(m, moved), 0, Eigen::Vector3d::Zero(), fpm[sgn], tq);
      }
      fd.col(col) = -(fpm[0] - fpm[1]) / (2 * h);
    }
    EXPECT_LE((k - fd).norm(), 1e-6 * fd.norm()) << "stick_every " << stick_every << "\n" << k << "\n\n" << fd;
    EXPECT_GT(k(2, 2), 0.0);  // pushing the sphere down increases the upward force
    EXPECT_EQ(solver.stiffness(7), Eigen::Matrix3d::Zero());  // a tool without contact
    // Lifted clear of the surface (gap candidates only): no active constraint, no stiffness (a stale set once made
    // the coupling of a light tool on a stiff organ cycle).
    const Constraints gap = sphere_constraints(m, c + Eigen::Vector3d(0, 0, 0.0025), 0.012, 2e-3);
    ASSERT_FALSE(gap.empty());
    const ContactSolution lifted = solver.solve(m, gap, m.basis.prescribed_response);
    EXPECT_EQ(std::count(lifted.active.begin(), lifted.active.end(), 1), 0);
    EXPECT_EQ(solver.stiffness(0), Eigen::Matrix3d::Zero());
  }
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// rigid_motion_stiffness: two spheres pressing the box at once. Its diagonal blocks are the haptic snapshot's
// stiffness of each tool alone; its off-diagonal blocks are the organ's coupling between the tools: the change of one
// tool's force and torque when the other tool's targets move rigidly, checked by central differences of re-solves
// (the response is linear in the targets while the active set stays: Golub & Van Loan, as above).
TEST(ContactSolver, RigidMotionStiffnessCouplesTwoToolsThroughTheOrgan) {
  const OrganModel& m = box_model();
  const Eigen::Vector3d c0(-0.02, 0.0, 0.05 + 0.015 - 1.5e-3), c1(0.015, 0.005, 0.05 + 0.012 - 1.2e-3);
  Constraints cons = sphere_constraints(m, c0, 0.015, 1e-3, 0, 3);
  const Constraints more = sphere_constraints(m, c1, 0.012, 1e-3, 1);
  cons.insert(cons.end(), more.begin(), more.end());
  ContactSolver solver;
  const ContactSolution sol = solver.solve(m, cons, m.basis.prescribed_response);
  Eigen::MatrixX3d points(static_cast<Eigen::Index>(cons.size()), 3);
  for (size_t c = 0; c < cons.size(); ++c)
    points.row(static_cast<Eigen::Index>(c)) = m.spec.mesh.vertices.row(cons[c].vertex) + cons[c].target.transpose();
  const std::vector<Eigen::Vector3d> centres = {c0, c1};
  const Eigen::MatrixXd k = solver.rigid_motion_stiffness(cons, sol, points, {0, 1}, centres);
  ASSERT_EQ(k.rows(), 12);
  for (int t = 0; t < 2; ++t) {
    Pose pose = Pose::Identity();
    pose.translation() = centres[t];
    ContactSolver alone;
    const ContactSolution again = alone.solve(m, cons, m.basis.prescribed_response);
    const Eigen::Matrix<double, 6, 6> kt = haptic_stiffness(alone.haptic_snapshot(t, cons, again, points, pose));
    EXPECT_LE((k.block<6, 6>(6 * t, 6 * t) - kt).norm(), 1e-9 * kt.norm()) << "tool " << t;
  }
  // Tool 1's wrench about c1 when tool 0's targets move by the twist q about c0.
  auto wrench1 = [&](const Eigen::Matrix<double, 6, 1>& q) {
    Constraints moved = cons;
    for (size_t c = 0; c < moved.size(); ++c) {
      if (moved[c].tool != 0) continue;
      const Eigen::Vector3d d = q.head<3>() + q.tail<3>().cross(points.row(c).transpose() - c0);
      moved[c].target += moved[c].kind == ContactKind::kStick ? d : Eigen::Vector3d(moved[c].normal * moved[c].normal.dot(d));
    }
    ContactSolver fresh;
    const ContactSolution s = fresh.solve(m, moved, m.basis.prescribed_response);
    EXPECT_EQ(s.active, sol.active);  // the set is kept: the response is linear
    Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();
    for (size_t c = 0; c < moved.size(); ++c) {
      if (moved[c].tool != 1 || !s.active[c]) continue;
      const Eigen::Vector3d f = -fresh.hat_areas()[moved[c].vertex] * s.traction.row(c).transpose();
      w.head<3>() += f;
      w.tail<3>() += (points.row(c).transpose() - c1).cross(f);
    }
    return w;
  };
  Eigen::Matrix<double, 6, 6> fd;
  for (int j = 0; j < 6; ++j) {
    const double h = j < 3 ? 1e-7 : 1e-5;
    Eigen::Matrix<double, 6, 1> q = Eigen::Matrix<double, 6, 1>::Zero();
    q[j] = h;
    fd.col(j) = -(wrench1(q) - wrench1(-q)) / (2 * h);
  }
  const Eigen::Matrix<double, 6, 6> k10 = k.block<6, 6>(6, 0);
  EXPECT_GT(k10.norm(), (1e-3 * k.block<6, 6>(0, 0).norm()));  // the organ does couple them
  EXPECT_LE((k10 - fd).norm(), 1e-6 * fd.norm()) << "analytic\n" << k10 << "\ncentral differences\n" << fd;
}

}  // namespace
}  // namespace organbem
