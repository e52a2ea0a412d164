// Contact constraints to tractions on the deformation basis (plugin/core/contact_solve.cpp).
// References: capacitance-matrix method, James & Pai, "ArtDefo", SIGGRAPH 1999, section 4; Signorini conditions and
// the linear complementarity problem, Kikuchi & Oden, "Contact Problems in Elasticity", SIAM 1988, chapter 2;
// block principal pivoting, Judice & Pires, Comput. Oper. Res. 21 (1994) 587; Maxwell-Betti reciprocity, Timoshenko &
// Goodier, "Theory of Elasticity", 3rd ed., section 96 (reciprocal theorem).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include <Eigen/Geometry>

#include "organbem/contact_solve.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

using Constraints = std::vector<ContactConstraint>;

const OrganModel& box_model() {
  static const auto model = build_organ_model(box_patch_spec(6, 1.0e4, 0.45, ModelOptions{}));
  return *model;
}

// Top-face vertices (z = 0.05) with |x|, |y| <= half, ordered by distance from the centre.
std::vector<int> top_vertices(const OrganModel& m, double half) {
  std::vector<int> out;
  const Vertices& p = m.spec.mesh.vertices;
  for (int v = 0; v < p.rows(); ++v)
    if (std::abs(p(v, 2) - 0.05) < 1e-9 && std::abs(p(v, 0)) <= half + 1e-9 && std::abs(p(v, 1)) <= half + 1e-9)
      out.push_back(v);
  std::sort(out.begin(), out.end(), [&](int a, int b) {
    return p.row(a).head<2>().squaredNorm() < p.row(b).head<2>().squaredNorm() ||
           (p.row(a).head<2>().squaredNorm() == p.row(b).head<2>().squaredNorm() && a < b);
  });
  return out;
}

Eigen::Vector3d disp(const OrganModel& m, const Eigen::VectorXd& x, int v) {
  return m.length_scale * x.segment<3>(3 * m.layout.free_index[v]);
}

// x = prescribed + sum over the vertex's load nodes of columns * t / G, written out independently of the solver.
Eigen::VectorXd response_of(const OrganModel& m, const Constraints& c, const ContactSolution& s) {
  Eigen::VectorXd x = m.basis.prescribed_response;
  for (size_t i = 0; i < c.size(); ++i) {
    if (!s.active[i]) continue;
    const int v = c[i].vertex;
    for (int q = m.basis.vertex_node_offset[v]; q < m.basis.vertex_node_offset[v + 1]; ++q)
      for (int d = 0; d < 3; ++d)
        x += m.basis.columns.col(m.basis.node_column[m.basis.vertex_nodes[q]] + d) * s.traction(i, d) /
             m.traction_scale;
  }
  return x;
}

double vertex_weight(const OrganModel& m, int v) {  // A_v / 3
  const SurfaceMesh& mesh = m.spec.mesh;
  double w = 0.0;
  for (int t = 0; t < mesh.triangles.rows(); ++t)
    for (int k = 0; k < 3; ++k)
      if (mesh.triangles(t, k) == v) {
        const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(t, 0)), b = mesh.vertices.row(mesh.triangles(t, 1)),
                              cc = mesh.vertices.row(mesh.triangles(t, 2));
        w += (b - a).cross(cc - a).norm() / 6.0;
      }
  return w;
}

TEST(ContactSolve, StickMeetsTargetsEqualsBasisResponseAndSuperposes) {
  const OrganModel& m = box_model();
  const std::vector<int> top = top_vertices(m, 0.02);
  ASSERT_GE(top.size(), 4u);
  Constraints c;
  const Eigen::Vector3d targets[4] = {{1e-4, -2e-4, -5e-4}, {0.0, 0.0, -3e-4}, {-1e-4, 0.5e-4, -4e-4}, {0, 1e-4, 2e-4}};
  for (int i = 0; i < 4; ++i) c.push_back({top[i], 0, ContactKind::kStick, targets[i], Eigen::Vector3d::UnitZ()});
  const ContactSolution s = solve_contact(m, c);
  ASSERT_TRUE(s.converged);
  EXPECT_EQ(s.dropped, 0);
  EXPECT_EQ(s.iterations, 1);
  // Some of these vertices sit on the patch-load border and own two load nodes: their hat traction is the sum.
  bool multi = false;
  for (const auto& ci : c) multi |= m.basis.vertex_node_offset[ci.vertex + 1] - m.basis.vertex_node_offset[ci.vertex] > 1;
  EXPECT_TRUE(multi);
  for (size_t i = 0; i < c.size(); ++i) {
    EXPECT_TRUE(s.active[i]);
    EXPECT_LT((disp(m, s.x, c[i].vertex) - c[i].target).norm(), 1e-10 * c[i].target.norm()) << i;
  }
  // The static response to those nodal hat tractions, formed from the basis columns directly.
  const Eigen::VectorXd x = response_of(m, c, s);
  EXPECT_LT((x - s.x).norm(), 1e-12 * s.x.norm());
  // vertex_displacement matches the layout.
  const Vertices u = vertex_displacement(m, s.x);
  for (size_t i = 0; i < c.size(); ++i) EXPECT_LT((u.row(c[i].vertex).transpose() - c[i].target).norm(), 1e-15);
  // Superposition (linear elasticity, zero prescribed displacement): twice the targets, twice everything.
  Constraints c2 = c;
  for (auto& ci : c2) ci.target *= 2.0;
  const ContactSolution s2 = solve_contact(m, c2);
  EXPECT_LT((s2.traction - 2.0 * s.traction).norm(), 1e-10 * s.traction.norm());
  EXPECT_LT((s2.x - 2.0 * s.x).norm(), 1e-10 * s.x.norm());
}

TEST(ContactSolve, FrictionlessPrescribesOnlyTheNormalAndHasNoTangentialTraction) {
  const OrganModel& m = box_model();
  const std::vector<int> top = top_vertices(m, 0.02);
  Constraints c;
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, -0.2, -1.0).normalized();  // into the organ (top face: -z)
  for (int i = 0; i < 5; ++i) c.push_back({top[i], 0, ContactKind::kFrictionless, Eigen::Vector3d(3e-4, 1e-4, -5e-4), n});
  const ContactSolution s = solve_contact(m, c);
  ASSERT_TRUE(s.converged);
  for (size_t i = 0; i < c.size(); ++i) {
    ASSERT_TRUE(s.active[i]);
    const Eigen::Vector3d t = s.traction.row(i);
    EXPECT_LT((t - t.dot(n) * n).norm(), 1e-12 * t.norm()) << "tangential traction at " << i;
    EXPECT_GT(t.dot(n), 0.0) << "a pushing tool gives compressive p = t.n > 0";
    EXPECT_NEAR(disp(m, s.x, c[i].vertex).dot(n), c[i].target.dot(n), 1e-10 * std::abs(c[i].target.dot(n)));
  }
  // The tangential target is not imposed: the vertices slide.
  EXPECT_GT((disp(m, s.x, c[0].vertex) - c[0].target).norm(), 1e-5);
}

// A narrow dimple: the centre is pushed 1 mm, its neighbours 0.1 mm; the deep centre drags them below 0.1 mm, so
// holding them at 0.1 mm would pull on the tool. All five penetrate at rest (initial active set), the loop must release
// the pullers, and the result must satisfy Signorini's conditions: p >= 0, gap >= 0, p gap = 0.
Constraints dimple(const OrganModel& m, double scale) {
  const std::vector<int> top = top_vertices(m, 0.02);
  const Eigen::Vector3d n(0, 0, -1);
  Constraints c;
  for (int i = 0; i < 5; ++i) {
    const double depth = (i == 0 ? 1.0e-3 : 0.1e-3) * scale;
    c.push_back({top[i], 0, ContactKind::kFrictionless, Eigen::Vector3d(0, 0, -depth), n});
  }
  return c;
}

TEST(ContactSolve, FrictionlessActiveSetReleasesPullingVerticesWithoutPenetration) {
  const OrganModel& m = box_model();
  const Constraints c = dimple(m, 1.0);
  const ContactSolution s = solve_contact(m, c);
  ASSERT_TRUE(s.converged);
  EXPECT_GE(s.iterations, 2);
  int released = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3d n = c[i].normal;
    const double p = s.traction.row(i).dot(n);
    const double gap = n.dot(disp(m, s.x, c[i].vertex) - c[i].target);  // >= 0: outside the tool
    if (s.active[i]) {
      EXPECT_GE(p, 0.0) << i;
      EXPECT_NEAR(gap, 0.0, 1e-12) << i;
    } else {
      ++released;
      EXPECT_EQ(p, 0.0) << i;
      EXPECT_GE(gap, -1e-15) << "released vertex " << i << " penetrates the tool";
    }
  }
  EXPECT_TRUE(s.active[0]);
  EXPECT_GT(released, 0);
  // The LCP has a unique solution (P-matrix): enumerate all 2^5 active sets and find the complementary one.
  int complementary = 0;
  for (int mask = 0; mask < 32; ++mask) {
    Constraints sub;
    for (int i = 0; i < 5; ++i)
      if (mask >> i & 1) sub.push_back(c[i]);
    // Bilateral solve of the chosen set: stick along n only = frictionless with all kept; check signs by hand.
    ContactSolution t = solve_contact(m, sub);
    bool ok = t.converged;
    for (size_t j = 0; j < sub.size(); ++j) ok &= t.active[j];  // all penetrate => all must stay
    if (!ok) continue;
    bool comp = true;
    for (int i = 0; i < 5; ++i) {
      const double gap = c[i].normal.dot(disp(m, t.x, c[i].vertex) - c[i].target);
      if (!(mask >> i & 1)) comp &= gap >= -1e-15;
    }
    if (comp) {
      ++complementary;
      for (int i = 0; i < 5; ++i) EXPECT_EQ(bool(mask >> i & 1), bool(s.active[i])) << "mask " << mask;
    }
  }
  EXPECT_EQ(complementary, 1);
  // The iteration cap is reported, never thrown, and the iterate stays finite.
  const ContactSolution capped = solve_contact(m, c, 1);
  EXPECT_FALSE(capped.converged);
  EXPECT_EQ(capped.iterations, 1);
  EXPECT_TRUE(capped.x.allFinite());
  EXPECT_TRUE(capped.traction.allFinite());
}

TEST(ContactSolve, VerticesOutsideTheToolAtRestAreGapsNotContacts) {
  const OrganModel& m = box_model();
  Constraints c = dimple(m, 1.0);
  for (size_t i = 1; i < c.size(); ++i) c[i].target *= -1.0;  // the tool is 0.1 mm above those: a gap
  const ContactSolution s = solve_contact(m, c);
  ASSERT_TRUE(s.converged);
  EXPECT_TRUE(s.active[0]);
  for (size_t i = 1; i < c.size(); ++i) {
    EXPECT_FALSE(s.active[i]);
    EXPECT_GE(c[i].normal.dot(disp(m, s.x, c[i].vertex) - c[i].target), 0.0);
  }
}

TEST(ContactSolve, MixedKindsInvalidAndDuplicateConstraintsNeverThrow) {
  const OrganModel& m = box_model();
  const std::vector<int> top = top_vertices(m, 0.02);
  int fixed_vertex = -1;
  for (int v = 0; v < m.layout.vertex_count; ++v)
    if (m.layout.free_index[v] < 0) fixed_vertex = v;
  ASSERT_GE(fixed_vertex, 0);
  const Eigen::Vector3d down(0, 0, -1);
  Constraints c = {
      {top[0], 0, ContactKind::kStick, {1e-4, 0, -4e-4}, down},
      {top[1], 1, ContactKind::kFrictionless, {0, 0, -3e-4}, down},
      {fixed_vertex, 0, ContactKind::kStick, {0, 0, -1e-3}, down},                           // fixed: dropped
      {-3, 0, ContactKind::kStick, {0, 0, -1e-3}, down},                                     // out of range
      {100000, 0, ContactKind::kFrictionless, {0, 0, -1e-3}, down},                          // out of range
      {top[2], 0, ContactKind::kFrictionless, {0, 0, std::nan("")}, down},                   // NaN target
      {top[3], 0, ContactKind::kFrictionless, {0, 0, -1e-4}, Eigen::Vector3d::Zero()},       // no normal
      {top[1], 0, ContactKind::kStick, {0, 0, -2e-4}, down},                                 // duplicate: stick wins
      {top[0], 1, ContactKind::kStick, {0, 0, -9e-4}, down},                                 // duplicate: first wins
  };
  ContactSolution s;
  ASSERT_NO_THROW(s = solve_contact(m, c));
  EXPECT_TRUE(s.converged);
  EXPECT_FALSE(s.regularized);
  EXPECT_EQ(s.dropped, 7);
  const std::vector<char> expect = {1, 0, 0, 0, 0, 0, 0, 1, 0};
  for (size_t i = 0; i < c.size(); ++i) EXPECT_EQ(s.active[i], expect[i]) << i;
  EXPECT_TRUE(s.x.allFinite());
  EXPECT_LT((disp(m, s.x, top[0]) - c[0].target).norm(), 1e-10 * c[0].target.norm());
  EXPECT_LT((disp(m, s.x, top[1]) - c[7].target).norm(), 1e-10 * c[7].target.norm());
  for (size_t i = 0; i < c.size(); ++i)
    if (!s.active[i]) EXPECT_EQ(s.traction.row(i).norm(), 0.0);
  // Nothing valid: x is the prescribed response.
  const ContactSolution none = solve_contact(m, Constraints(c.begin() + 2, c.begin() + 7));
  EXPECT_EQ(none.x, m.basis.prescribed_response);
  // A wrong-size base is reported, not thrown.
  const ContactSolution bad = solve_contact(m, c, Eigen::VectorXd::Zero(3));
  EXPECT_FALSE(bad.converged);
  EXPECT_EQ(bad.dropped, static_cast<int>(c.size()));
  // Non-loadable vertices are dropped.
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  spec.loadable.assign(spec.mesh.vertices.rows(), 0);
  const auto bare = build_organ_model(spec);
  int free_vertex = 0;
  while (bare->layout.free_index[free_vertex] < 0) ++free_vertex;
  const ContactSolution nl = solve_contact(*bare, {{free_vertex, 0, ContactKind::kStick, {0, 0, -1e-4}, down}});
  EXPECT_EQ(nl.active[0], 0);
  EXPECT_EQ(nl.dropped, 1);
}

// Linearity (linear elasticity, same active set): a flat frictionless punch pressed twice as deep pushes twice as hard.
TEST(ContactSolve, DoublingASmallIndentationDoublesTheForce) {
  const OrganModel& m = box_model();
  const std::vector<int> top = top_vertices(m, 0.02);
  auto punch = [&](double d) {
    Constraints c;
    for (int v : top) c.push_back({v, 0, ContactKind::kFrictionless, Eigen::Vector3d(0, 0, -d), Eigen::Vector3d(0, 0, -1)});
    return c;
  };
  const Constraints c1 = punch(1e-4), c2 = punch(2e-4);
  const ContactSolution s1 = solve_contact(m, c1), s2 = solve_contact(m, c2);
  ASSERT_TRUE(s1.converged && s2.converged);
  EXPECT_EQ(s1.active, s2.active);
  Eigen::Vector3d f1, f2, tq;
  tool_reaction(m, c1, s1, 0, Eigen::Vector3d::Zero(), f1, tq);
  tool_reaction(m, c2, s2, 0, Eigen::Vector3d::Zero(), f2, tq);
  EXPECT_GT(f1.z(), 0.0) << "the organ pushes the punch up";
  EXPECT_NEAR(f2.z() / f1.z(), 2.0, 1e-9);
  std::printf("  flat punch on %zu vertices: %.6e N at 0.1 mm, %.6e N at 0.2 mm, ratio %.12f\n", top.size(), f1.z(),
              f2.z(), f2.z() / f1.z());
}

// Newton's third law and global equilibrium: the force on the tool equals the support's force on the organ (the
// organ is in equilibrium under the contact traction, -force on the tool, and the support reaction).
TEST(ContactSolve, ToolReactionBalancesTheSupportReactionAndTorqueIsAboutTheDeformedContact) {
  const OrganModel& m = box_model();
  Constraints c = dimple(m, 1.0);
  c[1].tool = 1;
  c.push_back({top_vertices(m, 0.02)[6], 1, ContactKind::kStick, {2e-4, -1e-4, -3e-4}, Eigen::Vector3d(0, 0, -1)});
  const ContactSolution s = solve_contact(m, c);
  ASSERT_TRUE(s.converged);
  const Eigen::Vector3d center(0.01, -0.02, 0.06);
  Eigen::Vector3d f0, t0, f1, t1;
  tool_reaction(m, c, s, 0, center, f0, t0);
  tool_reaction(m, c, s, 1, center, f1, t1);
  // By hand: -t A/3 at the deformed position.
  Eigen::Vector3d f = Eigen::Vector3d::Zero(), tq = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < c.size(); ++i) {
    if (!s.active[i] || c[i].tool != 0) continue;
    const Eigen::Vector3d fi = -vertex_weight(m, c[i].vertex) * s.traction.row(i).transpose();
    f += fi;
    tq += (m.spec.mesh.vertices.row(c[i].vertex).transpose() + disp(m, s.x, c[i].vertex) - center).cross(fi);
  }
  EXPECT_LT((f0 - f).norm(), 1e-12 * f.norm());
  EXPECT_LT((t0 - tq).norm(), 1e-12 * tq.norm());
  const StaticSolution e = expand_solution(m, s.x, SurfaceLoad{});
  const Eigen::Vector3d total = f0 + f1;
  const double rel = (total - e.reaction_force).norm() / total.norm();
  std::printf("  tool force %.6e %.6e %.6e N, support reaction %.6e %.6e %.6e N, relative difference %.2e\n",
              total.x(), total.y(), total.z(), e.reaction_force.x(), e.reaction_force.y(), e.reaction_force.z(), rel);
  EXPECT_LT(rel, 0.01);
}

// Maxwell-Betti: the displacement at a due to a unit force at b equals the displacement at b due to a unit force at a
// (component-wise, C_ab = C_ba^T). Collocation BEM is not symmetric, so it holds to the discretisation error only.
TEST(ContactSolve, ComplianceIsReciprocalWithinTheBemError) {
  OrganModelSpec spec;
  spec.mesh = generate_mesh({"icosphere", {{"radius", {0.05}}, {"frequency", {8}}}});
  spec.material = {1.0e4, 0.45};
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  spec.bc.fixed.assign(nv, 0);
  spec.loadable.assign(nv, 0);
  for (int v = 0; v < nv; ++v) {
    spec.bc.fixed[v] = spec.mesh.vertices(v, 2) < -0.035;
    spec.loadable[v] = spec.mesh.vertices(v, 2) > 0.0;
  }
  const auto model = build_organ_model(spec);
  const OrganModel& m = *model;
  // Unit-force compliance through the solver: a stick constraint at b with target u_b gives the nodal traction t_b;
  // 3 independent targets give the 3x3 stiffness; instead use the basis columns (the solver's H) and A_b / 3.
  auto compliance = [&](int a, int b) {  // 3x3: u_a per unit force (N) at b
    Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
    for (int q = m.basis.vertex_node_offset[b]; q < m.basis.vertex_node_offset[b + 1]; ++q)
      for (int d = 0; d < 3; ++d)
        c.col(d) += m.basis.columns.col(m.basis.node_column[m.basis.vertex_nodes[q]] + d).segment<3>(3 * m.layout.free_index[a]);
    return Eigen::Matrix3d(c * m.length_scale / m.traction_scale / vertex_weight(m, b));
  };
  std::vector<int> pts;
  for (int v = 0; v < nv; ++v)
    if (spec.loadable[v] && v % 7 == 0) pts.push_back(v);
  ASSERT_GE(pts.size(), 10u);
  double worst = 0.0, sum2 = 0.0, ref2 = 0.0;
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j) {
      const Eigen::Matrix3d cab = compliance(pts[i], pts[j]), cba = compliance(pts[j], pts[i]);
      const double e = (cab - cba.transpose()).norm() / cab.norm();
      worst = std::max(worst, e);
      sum2 += (cab - cba.transpose()).squaredNorm();
      ref2 += cab.squaredNorm();
    }
  const double rms = std::sqrt(sum2 / ref2);
  std::printf("  reciprocity on icosphere (V %d, %zu points): rms asymmetry %.2e, worst pair %.2e\n", nv, pts.size(),
              rms, worst);
  EXPECT_LT(rms, 1e-2);
  EXPECT_LT(worst, 5e-2);
}

// Cost: k contact vertices on the kidney (1294 vertices, n = 3882 unknowns), frictionless and stick.
TEST(ContactSolve, KidneyPlatesOfManyVerticesConverge) {
  OrganModelSpec spec;
  spec.mesh = generate_mesh({"kidney", {}});
  spec.material = {1.0e4, 0.45};
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  const double zmin = spec.mesh.vertices.col(2).minCoeff(), zmax = spec.mesh.vertices.col(2).maxCoeff();
  spec.bc.fixed.assign(nv, 0);
  spec.loadable.assign(nv, 0);
  std::vector<std::pair<double, int>> top;
  for (int v = 0; v < nv; ++v) {
    spec.bc.fixed[v] = spec.mesh.vertices(v, 2) < zmin + 0.1 * (zmax - zmin);
    if (!spec.bc.fixed[v]) top.push_back({-spec.mesh.vertices(v, 2), v});
  }
  std::sort(top.begin(), top.end());
  for (int i = 0; i < 300; ++i) spec.loadable[top[i].second] = 1;
  const auto t0 = std::chrono::steady_clock::now();
  const auto model = build_organ_model(spec);
  const double build = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const OrganModel& m = *model;
  for (int k : {20, 50, 100, 200}) {
    for (ContactKind kind : {ContactKind::kFrictionless, ContactKind::kStick}) {
      Constraints c;
      for (int i = 0; i < k; ++i) {
        const int v = top[i].second;
        // A flat plate pressed 1 mm down over the k highest vertices.
        c.push_back({v, 0, kind, Eigen::Vector3d(0, 0, -1e-3), Eigen::Vector3d(0, 0, -1)});
      }
      ContactSolution s;
      double best = 1e30;
      for (int rep = 0; rep < 5; ++rep) {
        const auto a = std::chrono::steady_clock::now();
        s = solve_contact(m, c);
        best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
      }
      int active = 0;
      for (char x : s.active) active += x;
      std::printf("  kidney V %d n %d: k %3d %-12s active %3d iterations %d  %.3f ms\n", nv, m.layout.size(), k,
                  kind == ContactKind::kStick ? "stick" : "frictionless", active, s.iterations, 1e3 * best);
      EXPECT_TRUE(s.converged);
      EXPECT_TRUE(s.x.allFinite());
      EXPECT_GT(active, 0);  // a plate pressed 1 mm into the top keeps contact (its cost: the printed numbers and
                             // BM_ContactStep; no timed assertions in unit tests)
    }
  }
  std::printf("  (model build %.1f s)\n", build);
}

}  // namespace
}  // namespace organbem
