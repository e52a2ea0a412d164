// Coulomb friction in the contact solve (ContactKind::kCoulomb, plugin/core/contact_friction.cpp).
// References: Coulomb's law and the Signorini-Coulomb conditions, Kikuchi & Oden, "Contact Problems in Elasticity",
// SIAM 1988, chapters 5 and 10; the augmented Lagrangian (Alart-Curnier) equations, Alart & Curnier, Comput. Methods
// Appl. Mech. Engrg. 92 (1991) 353; Cattaneo (1938) and Mindlin, J. Appl. Mech. 16 (1949) 259, in K. L. Johnson,
// "Contact Mechanics", CUP 1985, section 7.2: a sphere pressed with P (Hertz: a = sqrt(R d), P = 4/3 E* sqrt(R) d^1.5)
// and then displaced tangentially by delta keeps a stick zone of radius c = a (1 - Q / (mu P))^(1/3) and
// delta = 3 mu P (2 - nu) / (16 G a) [1 - (1 - Q / (mu P))^(2/3)] (eq. 7.42 with a rigid indenter, 7.39 for c).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>

#include <Eigen/Geometry>

#include "organbem/contact_solve.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/detail/verification.hpp"
#include "graded_block.hpp"

namespace organbem {
namespace {

using Constraints = std::vector<ContactConstraint>;

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

// 100 x 100 x 50 mm box, 16 x 16 x 6 cells (6.25 mm on top), bottom fixed, the top face loadable (G 10 kPa, nu 0.45).
const OrganModel& box_model() {
  static const auto model = build_organ_model(top_loadable_box_spec({0.1, 0.1, 0.05}, {16, 16, 6}, 1.0e4, 0.45));
  return *model;
}

Eigen::Vector3d disp(const OrganModel& m, const Eigen::VectorXd& x, int v) {
  return m.length_scale * x.segment<3>(3 * m.layout.free_index[v]);
}

// A rigid sphere (centre c, radius R) on the rest surface: every loadable vertex within `margin` of it, with the
// sphere's outward normal (from the tool into the organ) and the target onto the sphere surface, of kind `kind`.
Constraints sphere_constraints(const OrganModel& m, const Eigen::Vector3d& c, double radius, double margin,
                               ContactKind kind, double mu = 0.0) {
  Constraints out;
  const Vertices& p = m.spec.mesh.vertices;
  for (int v = 0; v < p.rows(); ++v) {
    if (m.layout.free_index[v] < 0) continue;
    const Eigen::Vector3d x = p.row(v).transpose();
    const double dist = (x - c).norm();
    if (dist - radius > margin || dist == 0.0) continue;
    ContactConstraint k;
    k.vertex = v;
    k.kind = kind;
    k.mu = mu;
    k.normal = (x - c) / dist;
    k.target = -(dist - radius) * k.normal;
    out.push_back(k);
  }
  return out;
}

// Top-face vertices of box_model() with |x|, |y| <= half.
std::vector<int> top_square(const OrganModel& m, double half) {
  std::vector<int> out;
  const Vertices& p = m.spec.mesh.vertices;
  for (int v = 0; v < p.rows(); ++v)
    if (std::abs(p(v, 2) - 0.05) < 1e-9 && std::abs(p(v, 0)) <= half + 1e-9 && std::abs(p(v, 1)) <= half + 1e-9)
      out.push_back(v);
  return out;
}

double max_abs(const Eigen::MatrixXd& a) { return a.size() ? a.cwiseAbs().maxCoeff() : 0.0; }

// Coulomb's law holds at every constraint of `s`, checked from the full response x (independent of the solver's
// residual): released: gap >= 0, no traction; active: p >= 0, gap = 0, |tau| <= mu p; sticking: no slip; sliding:
// |tau| = mu p and tau = -mu p slip / |slip|, slip = the tangential part of u - target. Tolerances relative to the
// largest traction (tt) and the largest target (ut).
void expect_coulomb_conditions(const OrganModel& m, const Constraints& c, const ContactSolution& s, double tol) {
  ASSERT_EQ(s.sliding.size(), c.size());
  ASSERT_EQ(s.slip.rows(), static_cast<Eigen::Index>(c.size()));
  const double tt = std::max(1e-300, max_abs(s.traction));
  double ut = 1e-300;
  for (const auto& ci : c) ut = std::max(ut, ci.target.cwiseAbs().maxCoeff());
  for (size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3d t = s.traction.row(i).transpose(), u = disp(m, s.x, c[i].vertex);
    if (c[i].kind == ContactKind::kStick) {
      EXPECT_TRUE(s.active[i]);
      EXPECT_LE((u - c[i].target).norm(), tol * ut) << i;
      continue;
    }
    const Eigen::Vector3d n = c[i].normal.normalized();
    const double gap = n.dot(u - c[i].target), p = t.dot(n);
    const Eigen::Vector3d tau = t - p * n;
    const Eigen::Vector3d slip = (u - c[i].target) - gap * n;
    const double mu = c[i].kind == ContactKind::kCoulomb ? c[i].mu : 0.0;
    if (!s.active[i]) {
      EXPECT_GE(gap, -tol * ut) << i;
      EXPECT_EQ(t.norm(), 0.0) << i;
      EXPECT_FALSE(s.sliding[i]) << i;
      continue;
    }
    EXPECT_GE(p, -tol * tt) << i;
    EXPECT_LE(std::abs(gap), tol * ut) << i;
    EXPECT_LE(tau.norm(), mu * p + tol * tt) << i;
    if (c[i].kind != ContactKind::kCoulomb) continue;
    if (s.sliding[i]) {
      EXPECT_NEAR(tau.norm(), mu * p, tol * tt) << i;
      EXPECT_LE((tau + mu * p * slip / slip.norm()).norm(), tol * tt) << i;
      EXPECT_LE((Eigen::Vector3d(s.slip.row(i).transpose()) - slip).norm(), tol * ut) << i;
    } else {
      EXPECT_LE(slip.norm(), tol * ut) << i;
      EXPECT_EQ(s.slip.row(i).norm(), 0.0) << i;
    }
  }
}

// mu = 0 is frictionless contact (Coulomb's cone degenerates to the normal, Kikuchi & Oden section 10.1): the same
// active set and tractions as the frictionless LCP solved by block principal pivoting, whatever the tangential
// targets (anchors). A rigid sphere pressing 2.5 mm off-centre, with gap candidates and some kStick vertices.
TEST(Friction, ZeroCoefficientEqualsFrictionless) {
  const OrganModel& m = box_model();
  const Eigen::Vector3d centre(0.004, -0.003, 0.05 + 0.03 - 4e-3);
  Constraints frictionless = sphere_constraints(m, centre, 0.03, 2e-3, ContactKind::kFrictionless);
  for (size_t i = 0; i < frictionless.size(); i += 7)
    if (frictionless[i].target.dot(frictionless[i].normal) > 0.0) frictionless[i].kind = ContactKind::kStick;
  Constraints coulomb = frictionless;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> off(-1e-3, 1e-3);
  int nc = 0;
  for (auto& c : coulomb)
    if (c.kind == ContactKind::kFrictionless) {
      c.kind = ContactKind::kCoulomb;
      c.mu = 0.0;
      c.target += Eigen::Vector3d(off(rng), off(rng), off(rng)).cross(c.normal);  // tangential anchors: irrelevant
      ++nc;
    }
  const ContactSolution a = solve_contact(m, frictionless), b = solve_contact(m, coulomb);
  ASSERT_TRUE(a.converged);
  ASSERT_TRUE(b.converged);
  int active = 0;
  for (char x : a.active) active += x;
  std::printf("  %zu candidates (%d Coulomb, mu = 0), %d active; Newton steps %d, BPP iterations %d\n",
              coulomb.size(), nc, active, b.iterations, a.iterations);
  ASSERT_GE(active, 10);
  ASSERT_LT(active, static_cast<int>(coulomb.size()));  // some candidates stay released: the set is decided
  EXPECT_EQ(a.active, b.active);
  const double dt = max_abs(a.traction - b.traction) / max_abs(a.traction);
  const double dx = max_abs(a.x - b.x) / max_abs(a.x);
  std::printf("  relative difference: tractions %.2e, response %.2e\n", dt, dx);
  EXPECT_LE(dt, 1e-9);
  EXPECT_LE(dx, 1e-9);
  expect_coulomb_conditions(m, coulomb, b, 1e-9);
}

// x = prescribed + sum of the basis columns of each vertex's load nodes times its traction / G (the response to given
// nodal hat tractions, written out independently of the solvers).
Eigen::VectorXd response_to(const OrganModel& m, const std::vector<int>& vertices,
                            const Eigen::Matrix<double, Eigen::Dynamic, 3>& t) {
  Eigen::VectorXd x = m.basis.prescribed_response;
  for (size_t i = 0; i < vertices.size(); ++i) {
    const int v = vertices[i];
    for (int q = m.basis.vertex_node_offset[v]; q < m.basis.vertex_node_offset[v + 1]; ++q)
      for (int d = 0; d < 3; ++d)
        x += m.basis.columns.col(m.basis.node_column[m.basis.vertex_nodes[q]] + d) * t(i, d) / m.traction_scale;
  }
  return x;
}

// mu -> infinity is stick contact: the cone contains every traction, so Coulomb's law reduces to the bilateral
// constraint u = target wherever the stick solution presses (p > 0); and the cone is all that matters: any mu above
// the stick solution's largest |tau| / p gives the stick solution, any mu below it makes a vertex slide. Manufactured
// solution on a 5 x 5 vertex patch with a tilted tool normal: compressive tractions with a tangential part are
// chosen, their displacements are the targets, so the stick solution is known (the compliance is invertible).
TEST(Friction, HugeCoefficientEqualsStickAndTheConeDecides) {
  const OrganModel& m = box_model();
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, -0.2, -1.0).normalized();
  const std::vector<int> patch = top_square(m, 0.013);
  const int k = static_cast<int>(patch.size());
  Eigen::Matrix<double, Eigen::Dynamic, 3> t(k, 3);
  const Eigen::Vector3d e = (Eigen::Matrix3d::Identity() - n * n.transpose()) * Eigen::Vector3d(1, 0.5, 0);
  for (int i = 0; i < k; ++i) {
    const Eigen::Vector3d x = m.spec.mesh.vertices.row(patch[i]).transpose();
    const double p = 1000.0 * (1.5 + std::cos(60.0 * x.x()) * std::sin(40.0 * x.y() + 0.3));
    const Eigen::Vector3d tau = 300.0 * (1.0 + 0.5 * std::sin(90.0 * x.x() - 30.0 * x.y())) * e.normalized();
    t.row(i) = (p * n + tau).transpose();
  }
  const Eigen::VectorXd x0 = response_to(m, patch, t);
  Constraints stick, coulomb;
  double ratio = 0.0;
  for (int i = 0; i < k; ++i) {
    const Eigen::Vector3d target = disp(m, x0, patch[i]);
    stick.push_back({patch[i], 0, ContactKind::kStick, target, n});
    coulomb.push_back({patch[i], 0, ContactKind::kCoulomb, target, n, 1e6});
    const Eigen::Vector3d ti = t.row(i).transpose();
    ratio = std::max(ratio, (ti - ti.dot(n) * n).norm() / ti.dot(n));
  }
  const ContactSolution a = solve_contact(m, stick), b = solve_contact(m, coulomb);
  ASSERT_TRUE(a.converged);
  ASSERT_TRUE(b.converged);
  const double ds = max_abs(a.traction - t) / max_abs(t);
  const double dt = max_abs(a.traction - b.traction) / max_abs(a.traction);
  const double dx = max_abs(a.x - b.x) / max_abs(a.x);
  std::printf("  %d vertices, max |tau| / p %.4f; stick vs manufactured %.2e; mu = 1e6 vs stick: tractions %.2e, "
              "response %.2e, %d Newton steps\n", k, ratio, ds, dt, dx, b.iterations);
  EXPECT_LE(ds, 1e-9);
  EXPECT_EQ(a.active, b.active);
  for (char s : b.sliding) EXPECT_FALSE(s);
  EXPECT_LE(dt, 1e-9);
  EXPECT_LE(dx, 1e-9);
  // Just above the largest ratio: still the stick solution; just below: the vertex with the largest ratio slides.
  for (auto& c : coulomb) c.mu = ratio * (1.0 + 1e-6);
  const ContactSolution above = solve_contact(m, coulomb);
  ASSERT_TRUE(above.converged);
  EXPECT_LE(max_abs(above.traction - a.traction), 1e-9 * max_abs(a.traction));
  int slid = 0;
  for (char s : above.sliding) slid += s;
  EXPECT_EQ(slid, 0);
  for (auto& c : coulomb) c.mu = ratio * (1.0 - 1e-3);
  const ContactSolution below = solve_contact(m, coulomb);
  ASSERT_TRUE(below.converged);
  for (char s : below.sliding) slid += s;
  std::printf("  mu = (1 - 1e-3) max |tau| / p: %d sliding, %d Newton steps\n", slid, below.iterations);
  EXPECT_GE(slid, 1);
  expect_coulomb_conditions(m, coulomb, below, 1e-9);
}

// Random sets of every kind (kStick, kFrictionless, kCoulomb with mu in [0, 1.5]) under a sphere pressed and
// pushed sideways: the solution meets the Signorini-Coulomb conditions at every vertex, checked from the response
// (Kikuchi & Oden, eq. 10.5); ContactSolver answers the same; a frictionless set solved after them is unchanged.
TEST(Friction, RandomSetsMeetCoulombsLawAndContactSolverAgrees) {
  const OrganModel& m = box_model();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  ContactSolver solver;
  int sliding = 0, sticking = 0, released = 0, steps = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const Eigen::Vector3d centre(0.01 * (uni(rng) - 0.5), 0.01 * (uni(rng) - 0.5), 0.05 + 0.03 - 2e-3 - 3e-3 * uni(rng));
    Constraints c = sphere_constraints(m, centre, 0.03, 2e-3, ContactKind::kCoulomb);
    const Eigen::Vector3d drag(3e-3 * (uni(rng) - 0.5), 3e-3 * (uni(rng) - 0.5), 0.0);
    for (auto& ci : c) {
      const double kind = uni(rng);
      ci.mu = 1.5 * uni(rng);
      if (kind < 0.1 && ci.target.dot(ci.normal) > 0.0) ci.kind = ContactKind::kStick;
      else if (kind < 0.25) ci.kind = ContactKind::kFrictionless;
      ci.target += drag - drag.dot(ci.normal) * ci.normal;  // the anchor moved with the tool
    }
    const ContactSolution s = solve_contact(m, c);
    ASSERT_TRUE(s.converged) << trial;
    expect_coulomb_conditions(m, c, s, 1e-9);
    const ContactSolution g = solver.solve(m, c, m.basis.prescribed_response);
    EXPECT_EQ(g.active, s.active);
    EXPECT_EQ(g.sliding, s.sliding);
    EXPECT_LE(max_abs(g.traction - s.traction), 1e-9 * max_abs(s.traction));  // warm start: Newton tolerance
    for (size_t i = 0; i < c.size(); ++i) {
      if (c[i].kind != ContactKind::kCoulomb) continue;
      if (!s.active[i]) ++released;
      else if (s.sliding[i]) ++sliding;
      else ++sticking;
    }
    steps += s.iterations;
  }
  std::printf("  Coulomb vertices over 8 sets: %d sliding, %d sticking, %d released; %d Newton steps in all\n", sliding,
              sticking, released, steps);
  EXPECT_GT(sliding, 20);
  EXPECT_GT(sticking, 20);
  EXPECT_GT(released, 20);
  // Frictionless after friction: the incremental path again, equal to the reference.
  const Constraints f = sphere_constraints(m, Eigen::Vector3d(0, 0, 0.05 + 0.015 - 2e-3), 0.015, 1e-3,
                                           ContactKind::kFrictionless);
  const ContactSolution ref = solve_contact(m, f), got = solver.solve(m, f, m.basis.prescribed_response);
  EXPECT_EQ(got.active, ref.active);
  EXPECT_LE(max_abs(got.traction - ref.traction), 1e-9 * max_abs(ref.traction));
}

// Invalid coefficients are dropped like any invalid constraint; nothing throws and nothing is NaN.
TEST(Friction, InvalidCoefficientsAreDroppedAndNothingThrows) {
  const OrganModel& m = box_model();
  const std::vector<int> top = top_square(m, 0.01);
  ASSERT_GE(top.size(), 4u);
  Constraints c;
  const Eigen::Vector3d n(0, 0, -1);
  c.push_back({top[0], 0, ContactKind::kCoulomb, Eigen::Vector3d(1e-4, 0, -5e-4), n, -0.1});
  c.push_back({top[1], 0, ContactKind::kCoulomb, Eigen::Vector3d(1e-4, 0, -5e-4), n, std::nan("")});
  c.push_back({top[2], 0, ContactKind::kCoulomb, Eigen::Vector3d(1e-4, 0, -5e-4), n, HUGE_VAL});
  c.push_back({top[3], 0, ContactKind::kCoulomb, Eigen::Vector3d(1e-4, 0, -5e-4), Eigen::Vector3d::Zero(), 0.3});
  c.push_back({top[3], 0, ContactKind::kCoulomb, Eigen::Vector3d(1e-4, 0, -5e-4), n, 0.3});
  c.push_back({top[3], 0, ContactKind::kCoulomb, Eigen::Vector3d(1e-4, 0, -5e-4), n, 0.3});  // duplicate vertex
  ContactSolution s;
  ASSERT_NO_THROW(s = solve_contact(m, c));
  EXPECT_EQ(s.dropped, 5);
  EXPECT_TRUE(s.converged);
  EXPECT_TRUE(s.traction.allFinite());
  EXPECT_TRUE(s.x.allFinite());
  EXPECT_TRUE(s.active[4]);
  EXPECT_EQ(s.active[0] + s.active[1] + s.active[2] + s.active[3] + s.active[5], 0);
  // An iteration cap of 1 cannot meet a sliding set: converged = false, finite.
  Constraints slide;
  for (int v : top_square(m, 0.02)) slide.push_back({v, 0, ContactKind::kCoulomb, Eigen::Vector3d(2e-3, 0, -5e-4), n, 0.2});
  const ContactSolution capped = solve_contact(m, slide, 1);
  std::printf("  capped solve: %d Newton steps, converged %d\n", capped.iterations, int(capped.converged));
  EXPECT_TRUE(capped.traction.allFinite());
  EXPECT_TRUE(capped.x.allFinite());
}

// A flat probe pressed 1 mm at constant depth and dragged sideways in 60 steps of 0.05 mm (Coulomb's law with the
// anchors carried from step to step: moved with the tool, then by the slip, as a caller does; a released vertex
// re-anchors where it is). Physics: once every contact slides (gross slip, after about delta* = mu (2 - nu) d /
// (2 (1 - nu)) for a paraboloid, similar here) the elastic state tends to a steady one in which every vertex slips by
// the tool's step, so the tangential force tends to mu times the normal force (Amontons-Coulomb; the slip directions
// align with the drag as the mesh's asymmetric diagonals' transverse part relaxes); the work of the friction tractions on
// the slip is never positive (tau . s = -mu p |s|: dissipation, Kikuchi & Oden section 10.2), and in steady sliding
// the tool's work per step is all dissipated; Newton's third law: the force on the tool is the support's reaction on
// the organ (the organ is in equilibrium), within the BEM's equilibrium residual as for the other kinds.
TEST(Friction, DraggedProbeSlidesAtMuAndDissipates) {
  const OrganModel& m = box_model();
  const Eigen::VectorXd hat = vertex_hat_areas(m.spec.mesh);
  const double mu = 0.4, depth = 1e-3, step = 5e-5;
  const Eigen::Vector3d n(0, 0, -1);
  Constraints c;
  for (int v : top_square(m, 0.013)) c.push_back({v, 0, ContactKind::kCoulomb, Eigen::Vector3d(0, 0, -depth), n, mu});
  ContactSolver solver;
  double worst_dissipation = -1.0, dissipated = 0.0, ratio_at_gross = 0.0, ratio = 0.0, balance = 0.0;
  int first_gross = -1;
  long cold_steps = 0;
  ContactSolution s;
  for (int i = 0; i <= 60; ++i) {
    if (i > 0)
      for (auto& ci : c) ci.target.x() += step;  // the tool moves: its stuck points move with it
    s = solve_contact(m, c);
    ASSERT_TRUE(s.converged) << i;
    {  // ContactSolver, warm-started from the previous step, gives the same answer within the Newton tolerance
      const ContactSolution g = solver.solve(m, c, m.basis.prescribed_response, 50, false);
      EXPECT_EQ(g.sliding, s.sliding) << i;
      EXPECT_LE(max_abs(g.traction - s.traction), 1e-9 * max_abs(s.traction)) << i;
      cold_steps += s.iterations;
    }
    const Eigen::Vector3d f = tool_force(c, s, 0, hat);  // on the tool
    // Friction work on the slip (J): sum A_v / 3 tau . s; the tool's work on the organ this step: -f . step.
    double work = 0.0, slip_scale = 0.0;
    int active = 0, sliding = 0;
    for (size_t j = 0; j < c.size(); ++j) {
      if (!s.active[j]) continue;
      ++active;
      sliding += s.sliding[j];
      const Eigen::Vector3d t = s.traction.row(j).transpose(), slip = s.slip.row(j).transpose();
      work += hat[c[j].vertex] * (t - t.dot(n) * n).dot(slip);
      slip_scale += hat[c[j].vertex] * (t - t.dot(n) * n).norm() * slip.norm();
    }
    if (slip_scale > 0.0) worst_dissipation = std::max(worst_dissipation, work / slip_scale);
    EXPECT_LE(work, 0.0) << "friction must dissipate, step " << i;
    dissipated -= work;
    ratio = std::abs(f.x()) / f.z();
    if (sliding == active && first_gross < 0) {
      first_gross = i;
      ratio_at_gross = ratio;
    }
    if (sliding == active) balance = -f.x() * step / -work - 1.0;  // (tool work - dissipation) / dissipation
    if (i % 10 == 0)
      std::printf("  step %2d: x %.2f mm, F = (%+.5f, %+.5f, %+.5f) N, |Fx|/Fz %.6f, %2d/%2d sliding, friction work "
                  "%+.3e J, %d Newton steps\n", i, i * step * 1e3, f.x(), f.y(), f.z(), ratio, sliding, active, work,
                  s.iterations);
    ASSERT_LE(ratio, mu * (1.0 + 1e-9)) << "the cone bounds the force";
    // Anchors: sliding vertices follow by their slip; released ones re-anchor where they are.
    for (size_t j = 0; j < c.size(); ++j) {
      if (s.active[j]) {
        c[j].target += s.slip.row(j).transpose();
      } else {
        c[j].target.head<2>() = disp(m, s.x, c[j].vertex).head<2>();
      }
    }
  }
  std::printf("  gross slip from step %d (%.2f mm): |Fx|/Fz / mu - 1 = %.2e there, %.2e at the end; tool work / "
              "dissipation - 1 at the end %.2e; largest tau . s / (|tau| |s|) %.12f; %.3e J dissipated\n", first_gross,
              first_gross * step * 1e3, ratio_at_gross / mu - 1.0, ratio / mu - 1.0, balance, worst_dissipation,
              dissipated);
  std::printf("  Newton steps over the drag: %ld from scratch, %ld warm-started (ContactSolver)\n", cold_steps,
              solver.stats().active_set_iterations);
  EXPECT_LT(solver.stats().active_set_iterations, cold_steps);
  EXPECT_GT(first_gross, 1);   // partial slip first: the probe drags the surface before it slides
  EXPECT_LE(first_gross, 30);  // and then slides
  EXPECT_LE(std::abs(ratio / mu - 1.0), 1e-6);  // -> mu
  EXPECT_LT(std::abs(ratio / mu - 1.0), 0.1 * std::abs(ratio_at_gross / mu - 1.0));
  EXPECT_LE(std::abs(balance), 1e-4);  // steady: the tool's work is all dissipated
  EXPECT_LE(worst_dissipation, -1.0 + 1e-9);  // tau exactly opposes the slip at every sliding vertex
  // Third law and equilibrium at the last (sliding) step: the force on the tool equals the support reaction.
  Eigen::Vector3d force, torque;
  tool_reaction(m, c, s, 0, Eigen::Vector3d(0, 0, 0.05), force, torque);
  // tool_reaction uses the constraints only for vertex and tool: the anchors moved above do not change it.
  EXPECT_LE((force - tool_force(c, s, 0, hat)).norm(), 1e-12 * force.norm());
  const StaticSolution e = expand_solution(m, s.x, SurfaceLoad{});
  const double rel = (force - e.reaction_force).norm() / force.norm();
  std::printf("  tool force (%.6e, %.6e, %.6e) N, support reaction (%.6e, %.6e, %.6e) N, relative difference %.2e\n",
              force.x(), force.y(), force.z(), e.reaction_force.x(), e.reaction_force.y(), e.reaction_force.z(), rel);
  EXPECT_LT(rel, 0.01);
  EXPECT_GT(std::abs(force.x()), 0.3 * force.z());  // the tangential part is there
}

// ---------------------------------------------------------------------------------------------------------------
// Cattaneo-Mindlin partial slip (Johnson 1985, section 7.2). Rigid sphere R = 10 mm on a 200 x 200 x 100 mm block
// (G 10 kPa, nu 0.45, bottom fixed; 0.5 mm cells over 8 mm, 1234 vertices: a 3 s build; CM_* variables override
// the mesh for studies only), small-strain half-space setting of the theory: the gap of the paraboloid
// r^2 / (2 R) - d and the normal -z everywhere. Normal loading first (frictionless: the theory's uncoupled normal
// problem), then the sphere moves tangentially by delta with the anchors at the loaded state. With P / a = 4/3 E* d
// (Hertz) the closed form is, per unit delta* = mu (2 - nu) d / (2 (1 - nu)) (the displacement at which gross slip
// starts): Q / (mu P) = 1 - (1 - delta / delta*)^(3/2), c / a = (1 - delta / delta*)^(1/2).
constexpr double kR = 0.01, kG = 1.0e4, kNu = 0.45, kWidth = 0.2, kDepth = 0.1;

struct SphereBlock {
  std::shared_ptr<const OrganModel> model;
  std::vector<int> top;  // loadable top vertices
  Eigen::VectorXd hat;   // A_v / 3
  double h0 = 0.0;       // cell size at the centre
  std::string description;
};

const SphereBlock& sphere_block() {
  static const SphereBlock sb = [] {
    SphereBlock out;
    const int half = static_cast<int>(env_or("CM_HALF", 11));
    const int core = static_cast<int>(env_or("CM_CORE", 8));
    out.h0 = env_or("CM_H0", 0.5e-3);
    const int nz = static_cast<int>(env_or("CM_NZ", 3));
    const double r_load = env_or("CM_RLOAD", 4.0e-3);
    const testing_support::GradedBlock gb = testing_support::graded_block(kWidth, kDepth, half, core, out.h0, nz, 8.0);
    OrganModelSpec spec;
    spec.mesh = gb.mesh;
    spec.material = {kG, kNu};
    const int nv = static_cast<int>(spec.mesh.vertices.rows());
    spec.bc.fixed.assign(nv, 0);
    spec.loadable.assign(nv, 0);
    for (int v = 0; v < nv; ++v) {
      const Eigen::Vector3d p = spec.mesh.vertices.row(v);
      spec.bc.fixed[v] = p.z() <= 1e-12;
      if (p.z() >= kDepth - 1e-12 && p.head<2>().norm() <= r_load) {
        spec.loadable[v] = 1;
        out.top.push_back(v);
      }
    }
    out.model = build_organ_model(spec);
    out.hat = vertex_hat_areas(spec.mesh);
    char buf[400];
    std::snprintf(buf, sizeof(buf), "%s; %d vertices, %d unknowns, %zu loadable (r <= %.1f mm), build %.1f s",
                  gb.description.c_str(), nv, out.model->layout.size(), out.top.size(), r_load * 1e3,
                  out.model->timings.assembly_seconds + out.model->timings.factor_seconds +
                      out.model->timings.basis_seconds);
    out.description = buf;
    return out;
  }();
  return sb;
}

TEST(Friction, CattaneoMindlinPartialSlipOfASphereMatchesTheClosedForm) {
  const SphereBlock& sb = sphere_block();
  const OrganModel& m = *sb.model;
  std::printf("  %s\n", sb.description.c_str());
  const double d = env_or("CM_D", 0.8e-3), mu = 0.3;
  const double a_h = std::sqrt(kR * d), delta_star = mu * (2.0 - kNu) * d / (2.0 * (1.0 - kNu));
  const Eigen::Vector3d n(0, 0, -1);
  // Normal loading, frictionless: the anchors are the loaded positions.
  Constraints normal;
  for (int v : sb.top) {
    const double r = m.spec.mesh.vertices.row(v).head<2>().norm();
    normal.push_back({v, 0, ContactKind::kFrictionless, Eigen::Vector3d(0, 0, -(d - r * r / (2 * kR))), n});
  }
  const ContactSolution s0 = solve_contact(m, normal);
  ASSERT_TRUE(s0.converged);
  const double p0 = tool_force(normal, s0, 0, sb.hat).z();  // the organ pushes the tool up
  double area = 0.0;
  for (size_t i = 0; i < normal.size(); ++i)
    if (s0.active[i]) area += sb.hat[normal[i].vertex];
  const double a_eq = std::sqrt(area / M_PI);
  std::printf("  d = %.2f mm: P = %.5f N (Hertz %.5f), a_eq = %.3f mm (Hertz %.3f), h0 = %.2f mm, delta* = %.4f mm\n",
              d * 1e3, p0, 4.0 / 3.0 * 2.0 * kG / (1.0 - kNu) * std::sqrt(kR) * std::pow(d, 1.5), a_eq * 1e3,
              a_h * 1e3, sb.h0 * 1e3, delta_star * 1e3);
  const double p_hertz = 4.0 / 3.0 * 2.0 * kG / (1.0 - kNu) * std::sqrt(kR) * std::pow(d, 1.5);
  std::printf("  %-6s %-8s %-8s %-8s %-11s %-8s %-7s %-7s %-8s %-7s %-6s %-6s %s\n", "d/d*", "Q/muP", "closed", "error",
              "d/Q (mm/N)", "error", "c (mm)", "closed", "err/a", "banded", "steps", "ms", "sliding/active");
  double worst_q = 0.0, worst_c = 0.0, worst_compliance = 0.0;
  for (double ratio : {0.1, 0.3, 0.5, 0.7, 0.9, 1.2, 2.0}) {
    const double delta = ratio * delta_star;
    Constraints c = normal;
    for (size_t i = 0; i < c.size(); ++i) {
      c[i].kind = ContactKind::kCoulomb;
      c[i].mu = mu;
      Eigen::Vector3d u0 = disp(m, s0.x, c[i].vertex);
      c[i].target.head<2>() = u0.head<2>() + Eigen::Vector2d(delta, 0.0);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const ContactSolution s = solve_contact(m, c);
    const double ms = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(s.converged) << ratio;
    const Eigen::Vector3d f = -tool_force(c, s, 0, sb.hat);  // on the organ
    const double p = -f.z(), q = f.x();  // the tool presses down (-z) and drags the surface along +x
    const double q_closed = ratio < 1.0 ? 1.0 - std::pow(1.0 - ratio, 1.5) : 1.0;
    const double c_closed = ratio < 1.0 ? a_h * std::sqrt(1.0 - ratio) : 0.0;
    // Stick zone: the stick vertices' tributary area as a disc; banded check: every vertex well inside c sticks,
    // every active vertex well outside slides (within one cell h0 of the closed-form boundary either way).
    double stick_area = 0.0;
    int active = 0, slide = 0, misplaced = 0;
    for (size_t i = 0; i < c.size(); ++i) {
      if (!s.active[i]) continue;
      ++active;
      const double r = m.spec.mesh.vertices.row(c[i].vertex).head<2>().norm();
      if (s.sliding[i]) ++slide;
      else stick_area += sb.hat[c[i].vertex];
      if (r < c_closed - sb.h0 && s.sliding[i]) ++misplaced;
      if (r > c_closed + sb.h0 && !s.sliding[i]) ++misplaced;
    }
    const double c_eq = std::sqrt(stick_area / M_PI);
    const double eq = q / (mu * p) / q_closed - 1.0;
    // Tangential compliance delta / Q against the closed form with Hertz's P (absolute, no measured quantity in it).
    const double compliance = delta / q, compliance_closed = delta / (mu * p_hertz * q_closed);
    const double ec = compliance / compliance_closed - 1.0;
    std::printf("  %-6.2f %-8.4f %-8.4f %-+8.4f %-11.4f %-+8.4f %-7.3f %-7.3f %-+8.3f %-7d %-6d %-6.1f %d/%d\n", ratio,
                q / (mu * p), q_closed, eq, compliance * 1e3, ec, c_eq * 1e3, c_closed * 1e3, (c_eq - c_closed) / a_h,
                misplaced, s.iterations, ms, slide, active);
    EXPECT_EQ(misplaced, 0) << ratio;
    if (ratio < 1.0) {
      worst_q = std::max(worst_q, std::abs(eq));
      worst_compliance = std::max(worst_compliance, std::abs(ec));
      worst_c = std::max(worst_c, std::abs(c_eq - c_closed) / a_h);
    } else {
      // Gross slip: every contact vertex slides and Q reaches mu P (less the spread of the slip directions, which
      // the elastic coupling turns by a little: bounded by 1e-3 here).
      EXPECT_EQ(slide, active);
      EXPECT_LE(q / (mu * p), 1.0 + 1e-12);
      EXPECT_GE(q / (mu * p), 1.0 - 1e-3);
    }
  }
  std::printf("  worst relative error below gross slip: Q / (mu P) %.3f, compliance %.3f; c - c_closed: %.3f a\n",
              worst_q, worst_compliance, worst_c);
  // Bounds (why): the same mesh's normal force is 3.5 % above Hertz (0.5 mm cells, a / h0 = 5.7; the Hertz test's
  // bound is 5 %), and the tangential problem on it is as accurate, so Q / (mu P) and delta / Q within 6 %; the
  // stick-zone radius from the stick vertices' tributary area is quantised by the cells, |c_eq - c| <= h0 / 2 + the
  // error of a (together 0.1 a); the banded check above is exact up to one cell h0 either side.
  EXPECT_LE(worst_q, 0.06);
  EXPECT_LE(worst_compliance, 0.06);
  EXPECT_LE(worst_c, 0.10);
}

}  // namespace
}  // namespace organbem
