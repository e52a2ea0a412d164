// Contact between vertices (issue 10 section 2): face contacts on the interpolated displacement of a triangle's
// corners (include/organbem/face_contact.hpp, contact_solve.hpp, contact_solver.hpp).
// References: closest points, Ericson, "Real-Time Collision Detection", 2005, 5.1.5 and 5.1.9; a point force on a
// linear element is consistent (virtual work) when its nodal forces are the shape-function values times the force,
// Zienkiewicz & Taylor, "The Finite Element Method", vol. 1, 6th ed., 2005, 2.2.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "organbem/contact_solve.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/face_contact.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

using Constraints = std::vector<ContactConstraint>;

constexpr double kSpacing = 5e-3;   // mesh spacing (m)
constexpr double kNeedle = 0.5e-3;  // needle tip radius (m)
constexpr double kTop = 0.02;       // top face height (m)
constexpr int kPasses = 80;         // cap of the quasi-static re-detection passes
constexpr double kMargin = 1e-3;   // gap candidates within this distance outside the tool (m)
// (max - min) / mean of the force of a needle sliding at constant depth over a 5 mm mesh: measured 0.626 (the least
// force on a vertex, the most near a triangle's centroid, where the point force spreads over three hat functions).
constexpr double kSlidingBound = 0.7;

// 40 x 40 x 20 mm block with 5 mm cells, bottom fixed, top loadable.
const OrganModel& block() {
  static const auto model = build_organ_model(top_loadable_box_spec({0.04, 0.04, kTop}, {8, 8, 4}, 1.0e4, 0.45));
  return *model;
}

bool all_loadable(const OrganModel& m, int t) {
  for (int k = 0; k < 3; ++k)
    if (!vertex_loadable(m, m.spec.mesh.triangles(t, k))) return false;
  return true;
}

// A top triangle near the centre (its corners all loadable) and its corners' rest positions.
int centre_triangle(const OrganModel& m) {
  const SurfaceMesh& mesh = m.spec.mesh;
  int best = -1;
  double best_d = 1e9;
  for (int t = 0; t < mesh.triangles.rows(); ++t) {
    if (!all_loadable(m, t)) continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) c += mesh.vertices.row(mesh.triangles(t, k)).transpose() / 3.0;
    if (std::abs(c.z() - kTop) > 1e-9) continue;
    const double d = c.head<2>().norm();
    if (d < best_d) best_d = d, best = t;
  }
  return best;
}

Eigen::Vector3d corner(const OrganModel& m, int t, int k) { return m.spec.mesh.vertices.row(m.spec.mesh.triangles(t, k)); }

struct Pressed {
  Constraints constraints;
  ContactSolution solution;
  Vertices u;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  // organ on the tool (N)
  int faces = 0;
  int iterations = 0;
};

// Quasi-static contact of `tool` at `pose`: vertex contacts of the penetrating vertices and (with `faces`) the face
// contacts of the between-vertices rule, detected on the deformed surface and re-solved until the displacement stops
// changing (the same constraints BulletOrgan builds, without the world).
Pressed press(const OrganModel& m, const ToolShape& tool, const Pose& pose, bool faces) {
  const SurfaceMesh& mesh = m.spec.mesh;
  const int nv = static_cast<int>(mesh.vertices.rows());
  std::vector<int> candidates;
  for (int t = 0; t < mesh.triangles.rows(); ++t) candidates.push_back(t);
  Pressed p;
  p.u = Vertices::Zero(nv, 3);
  std::vector<int> held;  // the last pass's active face contacts (BulletOrgan keeps the last substep's)
  for (int it = 0; it < kPasses; ++it) {
    const Vertices x = mesh.vertices + p.u;
    Constraints c;
    int penetrating = 0;
    for (int v = 0; v < nv; ++v) {
      if (!vertex_loadable(m, v)) continue;
      const ShapeDistance d = tool.distance(pose, x.row(v).transpose());
      if (!(d.distance <= kMargin)) continue;
      if (d.distance < 0.0) ++penetrating;
      ContactConstraint k;
      k.vertex = v;
      k.normal = d.normal;
      k.target = p.u.row(v).transpose() - d.distance * d.normal;
      c.push_back(k);
    }
    if (faces)
      append_face_constraints(between_vertex_contacts(mesh.triangles, x, candidates, tool, pose, penetrating, kMargin, held),
                              mesh.triangles, p.u, 0, 0, c, [&](int v) { return !vertex_loadable(m, v); });
    p.solution = solve_contact(m, c);
    p.constraints = c;
    p.faces = static_cast<int>(std::count_if(c.begin(), c.end(), [](const ContactConstraint& k) { return k.face >= 0; }));
    const Vertices u = vertex_displacement(m, p.solution.x);
    const double change = (u - p.u).cwiseAbs().maxCoeff();
    p.u = u;
    p.iterations = it + 1;
    held.clear();
    for (size_t i = 0; i < c.size(); ++i)
      if (c[i].face >= 0 && p.solution.active[i]) held.push_back(c[i].face);
    std::sort(held.begin(), held.end());
    if (change < 1e-12) break;
  }
  Eigen::Vector3d torque;
  tool_reaction(m, p.constraints, p.solution, 0, pose.translation(), p.force, torque);
  return p;
}

// The deepest point of a triangle into a sphere or capsule is the minimum of the tool's signed distance over the
// triangle: dense barycentric sampling never finds a deeper point, and comes within its resolution of it.
TEST(FaceContact, DeepestTrianglePointIsTheMinimumOfTheSignedDistanceOverTheTriangle) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d a(0, 0, 0), b(4e-3, 0, 0), c(1e-3, 3.5e-3, 0);
  const ToolShape shapes[] = {ToolShape::sphere(kNeedle), ToolShape::capsule(kNeedle, 3e-3),
                              ToolShape::capsule(0.3e-3, 0.0).rounded(0.2e-3)};
  int cases = 0;
  for (const ToolShape& shape : shapes)
    for (int trial = 0; trial < 40; ++trial) {
      const Eigen::Vector3d centre(2e-3 + 3e-3 * u(rng), 1.5e-3 + 3e-3 * u(rng), 0.5e-3 + 0.4e-3 * u(rng));
      const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng))).normalized();
      const Pose pose = make_pose(centre, q);
      FaceContact f;
      ASSERT_TRUE(triangle_contact(shape, pose, a, b, c, f));
      // Only where the core stays above the plane (a core below it is the "passed through" case, not a minimum).
      bool above = true;
      const int n = 120;
      double sampled = 1e9;
      for (int i = 0; i <= n; ++i)
        for (int j = 0; i + j <= n; ++j) {
          const Eigen::Vector3d p = a + (b - a) * (double(i) / n) + (c - a) * (double(j) / n);
          const ShapeDistance d = shape.distance(pose, p);
          sampled = std::min(sampled, d.distance);
          const double half = shape.kind() == ToolShapeKind::kCapsule ? 0.5 * shape.length() : 0.0;
          above = above && (pose * Eigen::Vector3d(0, 0, -half)).z() > 0 && (pose * Eigen::Vector3d(0, 0, half)).z() > 0;
        }
      if (!above) continue;
      ++cases;
      const Eigen::Vector3d x = f.weights[0] * a + f.weights[1] * b + f.weights[2] * c;
      EXPECT_NEAR(f.weights.sum(), 1.0, 1e-12);
      EXPECT_GE(f.weights.minCoeff(), 0.0);
      EXPECT_NEAR(shape.signed_distance(pose, x), f.distance, 1e-12);   // the point's own distance
      EXPECT_LE(f.distance, sampled + 1e-12);                            // nothing sampled is deeper
      EXPECT_GT(f.distance, sampled - 4e-3 / n);                         // within the sampling resolution
      EXPECT_LT((f.point - (x - f.distance * f.normal)).norm(), 1e-15);  // point = x - d n on the tool
      EXPECT_NEAR(shape.signed_distance(pose, f.point), 0.0, 1e-12);
    }
  std::printf("  %d poses checked against %d-point sampling\n", cases, 121 * 122 / 2);
  EXPECT_GT(cases, 60);
}

// A face contact whose point is a corner (weights e_i) is that vertex's contact: same traction and force to round-off,
// in the reference solve and the incremental one.
TEST(FaceContact, FaceContactAtACornerEqualsTheVertexContact) {
  const OrganModel& m = block();
  const int t = centre_triangle(m);
  ASSERT_GE(t, 0);
  for (int k = 0; k < 3; ++k) {
    ContactConstraint face;
    face.face = t;
    face.corners = m.spec.mesh.triangles.row(t).transpose();
    face.weights = Eigen::Vector3d::Unit(k);
    face.normal = Eigen::Vector3d(0.1, -0.2, -1.0).normalized();
    face.target = Eigen::Vector3d(0, 0, -2e-4);
    ContactConstraint vertex = face;
    vertex.face = -1;
    vertex.vertex = face.corners[k];
    const ContactSolution sf = solve_contact(m, {face}), sv = solve_contact(m, {vertex});
    ASSERT_TRUE(sf.active[0] && sv.active[0]);
    EXPECT_LT((sf.traction - sv.traction).norm(), 1e-12 * sv.traction.norm());
    EXPECT_LT((sf.x - sv.x).cwiseAbs().maxCoeff(), 1e-12 * sv.x.cwiseAbs().maxCoeff());
    ContactSolver solver;
    const ContactSolution si = solver.solve(m, {face}, m.basis.prescribed_response);
    EXPECT_LT((si.traction - sv.traction).norm(), 1e-11 * sv.traction.norm());
    const Eigen::Vector3d ff = tool_force({face}, si, 0, solver.hat_areas()), fv = tool_force({vertex}, sv, 0, solver.hat_areas());
    EXPECT_LT((ff - fv).norm(), 1e-11 * fv.norm());
  }
}

// The gap of an active face contact is zero on the interpolated displacement, and the incremental solver answers
// mixed vertex + face sets (some released) as the reference does, its stiffness included.
TEST(FaceContact, IncrementalSolverMatchesTheReferenceOnMixedVertexAndFaceSets) {
  const OrganModel& m = block();
  const SurfaceMesh& mesh = m.spec.mesh;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<int> top;
  for (int t = 0; t < mesh.triangles.rows(); ++t)
    if (all_loadable(m, t)) top.push_back(t);
  ContactSolver solver;
  for (int trial = 0; trial < 12; ++trial) {
    Constraints c;
    std::vector<char> used(mesh.vertices.rows(), 0);
    std::shuffle(top.begin(), top.end(), rng);
    for (int t : top) {
      const Eigen::Vector3i tri = mesh.triangles.row(t).transpose();
      if (used[tri[0]] || used[tri[1]] || used[tri[2]]) continue;
      for (int v : tri) used[v] = 1;
      ContactConstraint k;
      k.tool = static_cast<int>(c.size() % 2);
      k.normal = Eigen::Vector3d(0.2 * (u01(rng) - 0.5), 0.2 * (u01(rng) - 0.5), -1.0).normalized();
      k.target = Eigen::Vector3d(0, 0, -1e-4 * (u01(rng) - 0.2));  // a fifth of them are gaps
      if (c.size() % 3 == 0) {
        k.vertex = tri[0];
      } else {
        Eigen::Vector3d w(u01(rng), u01(rng), u01(rng));
        k.face = t;
        k.corners = tri;
        k.weights = w / w.sum();
      }
      c.push_back(k);
      if (c.size() == 12) break;
    }
    const ContactSolution ref = solve_contact(m, c);
    const ContactSolution inc = solver.solve(m, c, m.basis.prescribed_response);
    ASSERT_TRUE(ref.converged && inc.converged);
    ASSERT_EQ(ref.dropped, 0);
    EXPECT_EQ(ref.active, inc.active);
    EXPECT_LT((ref.traction - inc.traction).cwiseAbs().maxCoeff(), 1e-9 * ref.traction.cwiseAbs().maxCoeff());
    EXPECT_LT((ref.x - inc.x).cwiseAbs().maxCoeff(), 1e-9 * ref.x.cwiseAbs().maxCoeff());
    const Vertices disp = vertex_displacement(m, ref.x);
    for (size_t i = 0; i < c.size(); ++i) {
      const double gap = c[i].normal.dot(constraint_interpolate(c[i], disp) - c[i].target);
      if (ref.active[i]) EXPECT_NEAR(gap, 0.0, 1e-9 * 1e-4);
      else EXPECT_GT(gap, -1e-9 * 1e-4);  // Signorini: a released one does not penetrate
      if (ref.active[i]) EXPECT_GT(ref.traction.row(i).dot(c[i].normal), 0.0);  // nor pull
    }
    // Stiffness -dF/dy against a finite difference of the targets (linear at a fixed active set).
    const Eigen::Matrix3d k = solver.stiffness(0);
    Constraints moved = c;
    const double h = 1e-7;
    for (auto& q : moved)
      if (q.tool == 0) q.target += q.normal * q.normal.dot(Eigen::Vector3d(0, 0, h));
    const ContactSolution fd = solve_contact(m, moved);
    if (fd.active == ref.active) {
      const Eigen::VectorXd& hat = solver.hat_areas();
      const Eigen::Vector3d dk = (tool_force(moved, fd, 0, hat) - tool_force(c, ref, 0, hat)) / h;
      EXPECT_LT((-k.col(2) - dk).norm(), 1e-6 * k.norm());
    }
  }
}

// Newton's third law and equilibrium for face contacts: the force on the tool is the point force, the organ's support
// reaction balances it (to the BEM's equilibrium error, as for vertex contacts), and it acts at the contact point
// (no torque about it): the nodal forces w_i F have the point as their centroid.
TEST(FaceContact, ReactionBalancesTheSupportAndActsAtTheContactPoint) {
  const OrganModel& m = block();
  const int t = centre_triangle(m);
  ContactConstraint face;
  face.face = t;
  face.corners = m.spec.mesh.triangles.row(t).transpose();
  face.weights = Eigen::Vector3d(0.2, 0.5, 0.3);
  face.normal = Eigen::Vector3d(0.05, 0.1, -1.0).normalized();
  face.target = Eigen::Vector3d(0, 0, -3e-4);
  const Constraints c{face};
  const ContactSolution s = solve_contact(m, c);
  ASSERT_TRUE(s.converged && s.active[0]);
  const Vertices u = vertex_displacement(m, s.x);
  const Eigen::Vector3d point = constraint_interpolate(face, m.spec.mesh.vertices) + constraint_interpolate(face, u);
  Eigen::Vector3d f, torque;
  tool_reaction(m, c, s, 0, point, f, torque);
  const Eigen::VectorXd hat = vertex_hat_areas(m.spec.mesh);
  EXPECT_LT((f - tool_force(c, s, 0, hat)).norm(), 1e-14 * f.norm());
  EXPECT_LT((f + constraint_area(face, hat) * s.traction.row(0).transpose()).norm(), 1e-14 * f.norm());
  EXPECT_LT(torque.norm(), 1e-12 * f.norm() * kSpacing);
  const StaticSolution e = expand_solution(m, s.x, SurfaceLoad{});
  const double rel = (f - e.reaction_force).norm() / f.norm();
  std::printf("  face contact force %.6e %.6e %.6e N, support reaction %.6e %.6e %.6e N, relative difference %.2e\n",
              f.x(), f.y(), f.z(), e.reaction_force.x(), e.reaction_force.y(), e.reaction_force.z(), rel);
  EXPECT_LT(rel, 0.01);
  // The same equilibrium with the vertex contact at the nearest corner: the face contact is no worse.
  ContactConstraint vertex = face;
  vertex.face = -1;
  vertex.vertex = face.corners[1];
  const ContactSolution sv = solve_contact(m, {vertex});
  Eigen::Vector3d fv, tv;
  tool_reaction(m, {vertex}, sv, 0, point, fv, tv);
  const double rel_v = (fv - expand_solution(m, sv.x, SurfaceLoad{}).reaction_force).norm() / fv.norm();
  std::printf("  vertex contact: relative difference %.2e\n", rel_v);
  EXPECT_LT(rel, 2.0 * rel_v + 1e-3);
}

// A needle of radius 0.5 mm pressed 0.2 mm into a 5 mm mesh is stopped by the surface wherever it lands: on a vertex,
// on an edge, inside a triangle; as a bare tip (sphere) and as a shaft with a rounded tip (vertical capsule, 10 mm).
// Vertex contact alone lets it through between vertices.
TEST(FaceContact, NeedleIsStoppedByTheSurfaceWhereverItLands) {
  const OrganModel& m = block();
  const int t = centre_triangle(m);
  const Eigen::Vector3d a = corner(m, t, 0), b = corner(m, t, 1), c = corner(m, t, 2);
  const double depth = 0.2e-3, shaft = 10e-3;
  struct Spot {
    const char* name;
    Eigen::Vector3d p;
  };
  const Spot spots[] = {{"vertex", a}, {"edge", 0.5 * (a + b)}, {"mid-triangle", (a + b + c) / 3.0}};
  for (const bool capsule : {false, true}) {
    const ToolShape needle = capsule ? ToolShape::capsule(kNeedle, shaft) : ToolShape::sphere(kNeedle);
    const double lift = capsule ? 0.5 * shaft : 0.0;  // the capsule's centre is half its shaft above the tip's centre
    double fmin = 1e9, fmax = 0.0;
    for (const Spot& s : spots) {
      const Pose pose = make_pose(Eigen::Vector3d(s.p.x(), s.p.y(), kTop + kNeedle - depth + lift));
      const Pressed with = press(m, needle, pose, true);
      const Pressed without = press(m, needle, pose, false);
      ASSERT_TRUE(with.solution.converged);
      // The re-detection on the deformed surface settles (linearly, as the tool's normals do): the contact point
      // keeps its triangle instead of hopping across the crease of the dimple (held triangles).
      EXPECT_LT(with.iterations, kPasses) << s.name;
      // Stopped: force up, and the deformed surface nowhere inside the needle (every vertex and the contact point).
      EXPECT_GT(with.force.z(), 0.0) << s.name;
      const Vertices x = m.spec.mesh.vertices + with.u;
      for (int v = 0; v < x.rows(); ++v) EXPECT_GT(needle.signed_distance(pose, x.row(v).transpose()), -1e-3 * depth);
      for (size_t i = 0; i < with.constraints.size(); ++i) {
        if (!with.solution.active[i]) continue;
        const Eigen::Vector3d p = constraint_interpolate(with.constraints[i], x);
        // On the tool to 1 % of the depth: the contact point moves on the deformed triangles between passes (the
        // deepest point of a dimpled surface near a vertex hops between its triangles by ~R d / h).
        EXPECT_NEAR(needle.signed_distance(pose, p), 0.0, 1e-2 * depth) << s.name;
      }
      std::printf("  %-7s %-12s force %.4e N with face contacts (%d, %d passes), %.4e N vertex-only\n",
                  capsule ? "capsule" : "sphere", s.name, with.force.z(), with.faces, with.iterations,
                  without.force.z());
      fmin = std::min(fmin, with.force.z());
      fmax = std::max(fmax, with.force.z());
      if (std::string(s.name) != "vertex") EXPECT_EQ(without.force.norm(), 0.0) << s.name;  // today: it passes
    }
    EXPECT_GT(fmin, 0.4 * fmax);  // the mesh's point stiffness: about 2x from a vertex to a centroid
  }
}

// Sliding the needle at constant depth across vertices, edges and triangle interiors: the force stays within a
// bounded band (the mesh's stiffness varies over an element: a point load on linear elements), where vertex contact
// alone drops to zero between vertices.
TEST(FaceContact, SlidingNeedleForceVariesWithinABoundAtConstantDepth) {
  const OrganModel& m = block();
  const ToolShape needle = ToolShape::sphere(kNeedle);
  const double depth = 0.2e-3;
  const int t = centre_triangle(m);
  const Eigen::Vector3d start = corner(m, t, 0);
  // Two cells along x and one along y: through vertices, edges and interiors of both diagonals' triangles.
  const Eigen::Vector3d span(2 * kSpacing, kSpacing, 0.0);
  const int steps = 48;
  double fmin = 1e9, fmax = 0.0, vmin = 1e9, vmax = 0.0, fsum = 0.0;
  for (int i = 0; i <= steps; ++i) {
    const Eigen::Vector3d p = start + span * (double(i) / steps);
    const Pose pose = make_pose(Eigen::Vector3d(p.x(), p.y(), kTop + kNeedle - depth));
    const double f = press(m, needle, pose, true).force.z();
    const double fv = press(m, needle, pose, false).force.z();
    fmin = std::min(fmin, f), fmax = std::max(fmax, f), fsum += f;
    vmin = std::min(vmin, fv), vmax = std::max(vmax, fv);
  }
  const double mean = fsum / (steps + 1);
  const double variation = (fmax - fmin) / mean;
  std::printf("  face contacts: force %.4e..%.4e N (mean %.4e), (max - min) / mean = %.3f; vertex-only %.4e..%.4e N\n",
              fmin, fmax, mean, variation, vmin, vmax);
  EXPECT_GT(fmin, 0.0);
  EXPECT_LT(variation, kSlidingBound);
  EXPECT_EQ(vmin, 0.0);  // vertex contact alone loses the needle between vertices
}

}  // namespace
}  // namespace organbem
