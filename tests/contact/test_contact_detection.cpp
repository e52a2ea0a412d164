// Tests of contact detection: FCL candidates + exact vertex distances, tools FCL misses, refit, every shape kind.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <map>
#include <set>
#include <vector>

#include "organbem/contact_detection.hpp"
#include "organbem/detail/triangle_closest.hpp"
#include "organbem/error.hpp"
#include "organbem/mesh_generate.hpp"

namespace organbem {
namespace {

using Eigen::Vector3d;

SurfaceMesh sphere_organ() {  // radius 0.05 m, 642 vertices
  return generate_mesh(MeshRecipe{"icosphere", {{"radius", {0.05}}, {"frequency", {8}}}});
}

// Brute force: every vertex with exact signed distance <= margin.
std::set<int> brute_force(const Vertices& x, const ToolShape& s, const Pose& pose, double margin = 0.0) {
  std::set<int> out;
  for (int v = 0; v < x.rows(); ++v)
    if (s.signed_distance(pose, x.row(v).transpose()) <= margin) out.insert(v);
  return out;
}

std::set<int> reported_within(const std::vector<VertexContact>& c, double margin = 0.0) {
  std::set<int> out;
  for (const VertexContact& k : c)
    if (k.distance <= margin) out.insert(k.vertex);
  return out;
}

std::vector<ToolShape> shapes() {
  std::vector<ToolShape> s;
  s.push_back(ToolShape::sphere(0.01));
  s.push_back(ToolShape::capsule(0.006, 0.03));
  s.push_back(ToolShape::cylinder(0.008, 0.03));
  s.push_back(ToolShape::box(Vector3d(0.02, 0.015, 0.03)));
  s.push_back(ToolShape::convex_hull({Vector3d(-0.01, -0.01, -0.01), Vector3d(0.012, -0.01, -0.01),
                                      Vector3d(0, 0.012, -0.01), Vector3d(0, 0, 0.015), Vector3d(0.004, 0.004, 0.008)}));
  s.push_back(ToolShape::box(Vector3d(0.012, 0.012, 0.02)).rounded(0.003));
  s.push_back(ToolShape::compound(
      {{make_pose(Vector3d(0, 0, 0.01)), ToolShape::sphere(0.006)},
       {make_pose(Vector3d(0, 0, -0.01), Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Vector3d::UnitX()))),
        ToolShape::cylinder(0.004, 0.02)}}));
  return s;
}

TEST(ContactDetection, SphereTouchingReportsExactlyThePenetratingVertices) {
  const SurfaceMesh m = sphere_organ();
  OrganCollider col(m);
  const ToolShape tool = ToolShape::sphere(0.01);
  const Pose pose = make_pose(Vector3d(0, 0, 0.055));  // 5 mm into the organ
  ContactQueryStats st;
  const std::vector<VertexContact> c = col.find_contacts(ToolGeometry(tool), pose, 0.0, &st);
  EXPECT_GT(st.fcl_triangles, 0);
  EXPECT_EQ(reported_within(c), brute_force(m.vertices, tool, pose));
  EXPECT_GT(st.penetrating, 3);
  EXPECT_EQ(st.penetrating_off_fcl, 0);
  for (const VertexContact& k : c) {
    const Vector3d x = m.vertices.row(k.vertex).transpose();
    EXPECT_NEAR(k.distance, (x - Vector3d(0, 0, 0.055)).norm() - 0.01, 1e-15);
    EXPECT_NEAR((k.point - Vector3d(0, 0, 0.055)).norm(), 0.01, 1e-15);
    EXPECT_LT((k.normal - (x - Vector3d(0, 0, 0.055)).normalized()).norm(), 1e-12);
    if (k.distance > 0.0) EXPECT_TRUE(k.on_candidate_triangle);
  }
  for (std::size_t i = 1; i < c.size(); ++i) EXPECT_LT(c[i - 1].vertex, c[i].vertex);  // sorted
  // The top vertex (0, 0, 0.05) is 5 mm deep, its normal points up (into the organ it pushes).
  std::printf("sphere 5 mm deep: %d FCL triangles, %d penetrating vertices, %.1f us\n", st.fcl_triangles,
              st.penetrating, st.seconds * 1e6);
}

TEST(ContactDetection, SphereNotTouchingReportsNothingAndMarginFindsNearVertices) {
  const SurfaceMesh m = sphere_organ();
  OrganCollider col(m);
  const ToolShape tool = ToolShape::sphere(0.01);
  const Pose pose = make_pose(Vector3d(0.0, 0.0, 0.062));  // 2 mm gap
  ContactQueryStats st;
  EXPECT_TRUE(col.find_contacts(tool, pose, 0.0, &st).empty());
  EXPECT_EQ(st.fcl_triangles, 0);
  EXPECT_FALSE(st.tool_inside_organ);
  const std::vector<VertexContact> c = col.find_contacts(tool, pose, 0.003);
  EXPECT_FALSE(c.empty());
  EXPECT_EQ(reported_within(c, 0.003), brute_force(m.vertices, tool, pose, 0.003));
  for (const VertexContact& k : c) EXPECT_GT(k.distance, 0.0);
  // Far away: the tool box misses the organ box entirely.
  EXPECT_TRUE(col.find_contacts(tool, make_pose(Vector3d(1, 0, 0)), 0.0, &st).empty());
  EXPECT_EQ(st.evaluated, 0);
}

TEST(ContactDetection, ToolSwallowingTheOrganReportsEveryVertex) {
  // A small organ entirely inside a large tool: every vertex penetrates, whatever FCL reports.
  const SurfaceMesh m = generate_mesh(MeshRecipe{"icosphere", {{"radius", {0.005}}, {"frequency", {4}}}});
  OrganCollider col(m);
  for (const ToolShape& tool : {ToolShape::sphere(0.05), ToolShape::box(Vector3d(0.1, 0.1, 0.1)),
                                ToolShape::capsule(0.03, 0.02), ToolShape::cylinder(0.03, 0.05)}) {
    ContactQueryStats st;
    const std::vector<VertexContact> c = col.find_contacts(tool, make_pose(Vector3d(0.001, 0, 0)), 0.0, &st);
    EXPECT_EQ(static_cast<int>(c.size()), m.vertices.rows()) << tool.describe();
    EXPECT_EQ(st.penetrating, m.vertices.rows()) << tool.describe();
    for (const VertexContact& k : c) EXPECT_LT(k.distance, -0.01) << tool.describe();
  }
}

TEST(ContactDetection, ToolEntirelyInsideTheOrganIsFlaggedAndVerticesInsideTheToolAreReported) {
  const SurfaceMesh m = sphere_organ();
  OrganCollider col(m);
  ContactQueryStats st;
  // Tool entirely inside the organ: FCL gives no triangle and no vertex penetrates; the condition is flagged.
  EXPECT_TRUE(col.find_contacts(ToolShape::sphere(0.01), make_pose(Vector3d(0.01, 0, 0)), 0.0, &st).empty());
  EXPECT_EQ(st.fcl_triangles, 0);
  EXPECT_TRUE(st.tool_inside_organ);
  EXPECT_TRUE(col.inside(Vector3d(0.01, 0.02, 0)));
  EXPECT_FALSE(col.inside(Vector3d(0.06, 0.0, 0)));
  // Vertices pushed INTO the tool while no triangle crosses its surface as FCL sees it (vertices moved inside a
  // tool sitting inside the organ): they are found by the BVH box query and reported as penetrating.
  Vertices x = m.vertices;
  const Vector3d c0(0.0, 0.0, 0.03);
  std::vector<int> moved;
  for (int v = 0; v < x.rows(); ++v)
    if (x(v, 2) > 0.047) {
      moved.push_back(v);
      x.row(v) = (c0 + 0.5 * (x.row(v).transpose() - Vector3d(0, 0, 0.05))).transpose();  // into the tool
    }
  ASSERT_FALSE(moved.empty());
  col.set_positions(x);
  const ToolShape tool = ToolShape::sphere(0.008);
  const std::vector<VertexContact> c = col.find_contacts(tool, make_pose(c0), 0.0, &st);
  const std::set<int> expected = brute_force(x, tool, make_pose(c0));
  EXPECT_EQ(reported_within(c), expected);
  for (int v : moved) EXPECT_TRUE(expected.count(v));
  std::printf("vertices moved into a tool: %zu penetrating, %d of them on no FCL triangle\n", expected.size(),
              st.penetrating_off_fcl);
}

TEST(ContactDetection, RefitAfterMovingVerticesChangesTheResult) {
  const SurfaceMesh m = sphere_organ();
  OrganCollider col(m);
  const ToolShape tool = ToolShape::capsule(0.004, 0.02);
  const Pose pose = make_pose(Vector3d(0.0, 0.0, 0.058),  // horizontal, 4 mm above the organ's top
                              Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitX())));
  EXPECT_TRUE(col.find_contacts(tool, pose).empty());
  // Bulge the top up by 6 mm (smooth bump): the surface now crosses the tool.
  Vertices u = Vertices::Zero(m.vertices.rows(), 3);
  for (int v = 0; v < u.rows(); ++v) {
    const double z = m.vertices(v, 2) / 0.05;
    if (z > 0.7) u(v, 2) = 0.006 * (z - 0.7) / 0.3;
  }
  col.update(u);
  EXPECT_GT(col.bounds().max().z(), 0.0559);
  const Vertices x = m.vertices + u;
  const std::vector<VertexContact> c = col.find_contacts(tool, pose);
  EXPECT_FALSE(reported_within(c).empty());
  EXPECT_EQ(reported_within(c), brute_force(x, tool, pose));
  EXPECT_FALSE(col.candidate_triangles(ToolGeometry(tool), pose).empty());
  // Back to rest: no contact again.
  col.update(Vertices::Zero(m.vertices.rows(), 3));
  EXPECT_TRUE(col.find_contacts(tool, pose).empty());
  EXPECT_TRUE(col.candidate_triangles(ToolGeometry(tool), pose).empty());
}

TEST(ContactDetection, EveryShapeKindMatchesBruteForceAtRandomPoses) {
  const SurfaceMesh m = generate_mesh(MeshRecipe{"kidney", {}});
  OrganCollider col(m);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const ToolShape& shape : shapes()) {
    const ToolGeometry tool(shape);
    int touching = 0, total_pen = 0, fcl_tris = 0;
    for (int trial = 0; trial < 60; ++trial) {
      // Place the tool near a random surface vertex, randomly oriented, up to 1 cm in or out.
      const int v0 = static_cast<int>(rng() % m.vertices.rows());
      const Vector3d c = m.vertices.row(v0).transpose() + 0.01 * Vector3d(u(rng), u(rng), u(rng));
      const Pose pose = make_pose(c, Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)));
      ContactQueryStats st;
      const std::vector<VertexContact> r = col.find_contacts(tool, pose, 0.0, &st);
      const std::set<int> expected = brute_force(m.vertices, shape, pose);
      ASSERT_EQ(reported_within(r), expected) << shape.describe() << " trial " << trial;
      for (const VertexContact& k : r) {
        const ShapeDistance d = shape.distance(pose, m.vertices.row(k.vertex).transpose());
        EXPECT_EQ(k.distance, d.distance);
        if (k.distance > 0.0) EXPECT_TRUE(k.on_candidate_triangle);
      }
      touching += expected.empty() ? 0 : 1;
      total_pen += static_cast<int>(expected.size());
      fcl_tris += st.fcl_triangles;
      // Every triangle with a penetrating vertex is an FCL candidate (FCL's solid shape test), except grazing.
    }
    EXPECT_GT(touching, 10) << shape.describe();
    std::printf("%-60s touching %2d/60, penetrating vertices %5d, FCL triangles %5d\n", shape.describe().c_str(),
                touching, total_pen, fcl_tris);
  }
}

// A collider covering only part of the surface (BulletOrgan covers the triangles a tool can load) finds exactly the
// full collider's contacts among the covered vertices, and its inside test still sees the whole closed surface.
TEST(ContactDetection, PartialColliderMatchesTheFullOneOnItsVertices) {
  const SurfaceMesh m = generate_mesh(MeshRecipe{"kidney", {}});
  std::vector<char> covered(static_cast<size_t>(m.triangles.rows()), 0), vertex(static_cast<size_t>(m.vertices.rows()), 0);
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    const Vector3d c = (m.vertices.row(m.triangles(f, 0)) + m.vertices.row(m.triangles(f, 1)) +
                        m.vertices.row(m.triangles(f, 2))).transpose() / 3.0;
    if (c.z() > 0.0) {
      covered[f] = 1;
      for (int k = 0; k < 3; ++k) vertex[m.triangles(f, k)] = 1;
    }
  }
  OrganCollider full(m), part(m, covered);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const ToolGeometry tool(ToolShape::sphere(0.006));
  int compared = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int v0 = static_cast<int>(rng() % m.vertices.rows());
    const Pose pose = make_pose(m.vertices.row(v0).transpose() + 0.004 * Vector3d(u(rng), u(rng), u(rng)));
    std::set<int> a, b;
    for (const VertexContact& k : full.find_contacts(tool, pose, 0.002))
      if (vertex[k.vertex] && k.distance <= 0.002) a.insert(k.vertex);
    for (const VertexContact& k : part.find_contacts(tool, pose, 0.002)) {
      EXPECT_TRUE(vertex[k.vertex]) << "vertex " << k.vertex << " is not covered";
      if (k.distance <= 0.002) b.insert(k.vertex);
    }
    EXPECT_EQ(a, b) << "trial " << trial;
    compared += static_cast<int>(a.size());
  }
  EXPECT_GT(compared, 20);
  for (const Vector3d& p : {Vector3d(0, 0, 0), Vector3d(0, 0, -0.02), Vector3d(0, 0, 0.2), Vector3d(0.03, 0, -0.01)})
    EXPECT_EQ(part.inside(p), full.inside(p)) << p.transpose();
  EXPECT_THROW(OrganCollider(m, std::vector<char>(3, 1)), Error);
  EXPECT_THROW(OrganCollider(m, std::vector<char>(covered.size(), 0)), Error);
}

TEST(ContactDetection, ThinToolThroughAFaceFlagsTheTriangleVertices) {
  // A coarse box organ; a thin capsule pokes through the middle of a big top face without reaching any vertex.
  const SurfaceMesh m =
      generate_mesh(MeshRecipe{"box", {{"size", {0.1, 0.1, 0.05}}, {"divisions", {2, 2, 1}}}});
  OrganCollider col(m);
  const ToolShape tool = ToolShape::capsule(0.001, 0.01);
  const Pose pose = make_pose(Vector3d(0.021, 0.013, 0.05));
  ContactQueryStats st;
  const std::vector<VertexContact> c = col.find_contacts(tool, pose, 0.0, &st);
  EXPECT_GT(st.fcl_triangles, 0);
  EXPECT_EQ(st.penetrating, 0);
  ASSERT_FALSE(c.empty());
  for (const VertexContact& k : c) {
    EXPECT_TRUE(k.on_candidate_triangle);
    EXPECT_GT(k.distance, 0.0);
  }
}

// Distance from segment p0-p1 to triangle abc (0 if they cross): the endpoints to the triangle, the segment to the
// edges, and the segment's crossing of the triangle's plane (Ericson 5.1.10 by its cases).
double segment_triangle_distance(const Vector3d& p0, const Vector3d& p1, const Vector3d& a, const Vector3d& b,
                                 const Vector3d& c) {
  double d = std::min((p0 - detail::closest_point(p0, a, b, c)).norm(), (p1 - detail::closest_point(p1, a, b, c)).norm());
  const Vector3d e[3][2] = {{a, b}, {b, c}, {c, a}};
  for (const auto& edge : e) {
    double s = 0.0, t = 0.0;
    detail::closest_segment_params(p0, p1, edge[0], edge[1], s, t);
    d = std::min(d, ((p0 + s * (p1 - p0)) - (edge[0] + t * (edge[1] - edge[0]))).norm());
  }
  const Vector3d n = (b - a).cross(c - a);
  const double s0 = n.dot(p0 - a), s1 = n.dot(p1 - a);
  if ((s0 <= 0.0) != (s1 <= 0.0) && s0 != s1) {
    const Vector3d x = p0 + (s0 / (s0 - s1)) * (p1 - p0);
    if ((x - detail::closest_point(x, a, b, c)).norm() <= 1e-15) d = 0.0;
  }
  return d;
}

// Issue 9 (collision cost follows the tools): FCL's traversal and the vertex walk skip BVH nodes out of a sphere's or
// capsule's reach, instead of every node under the tool's bounding box. The answers stay those of brute force: the
// candidate triangles are exactly the triangles the tool's solid crosses (up to a 1e-9 m band at the surface), the
// vertices within the margin exactly those by distance. The tools are the benchmark's kind: a sphere much larger than
// the organ, nearly flat on it, and a long capsule lying tilted across it, whose boxes cover the organ; fewer vertices
// are visited than lie in the box.
TEST(ContactDetection, SphereAndCapsuleSkipWhatTheyCannotReachAndStillMatchBruteForce) {
  const SurfaceMesh m = generate_mesh(MeshRecipe{"kidney", {}});
  OrganCollider col(m);
  const Eigen::AlignedBox3d organ = col.bounds();
  const double margin = 5e-4;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int boxed = 0, visited = 0, compared = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int v0 = static_cast<int>(rng() % m.vertices.rows());
    const Vector3d p = m.vertices.row(v0).transpose();
    const Vector3d out = (p - organ.center()).normalized();
    const bool sphere = trial % 2 == 0;
    const ToolShape shape = sphere ? ToolShape::sphere(0.3) : ToolShape::capsule(0.004, 0.2);
    // The sphere's surface 0..2 mm into the organ at v0; the capsule's axis through a point 0..3 mm off the surface.
    const double depth = 1e-3 * (1.0 + u(rng));
    const Vector3d centre = sphere ? Vector3d(p + (0.3 - depth) * out) : Vector3d(p + (0.004 - 1.5 * depth) * out);
    const Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
    const Pose pose = make_pose(centre, q);
    ContactQueryStats st;
    const std::vector<VertexContact> r = col.find_contacts(ToolGeometry(shape), pose, margin, &st);
    ASSERT_EQ(reported_within(r, margin), brute_force(m.vertices, shape, pose, margin)) << "trial " << trial;
    // Candidate triangles against the solid's exact distance to each triangle (band of 1e-9 m left out).
    const std::vector<int> cand = col.candidate_triangles(ToolGeometry(shape), pose);
    const std::set<int> got(cand.begin(), cand.end());
    const Vector3d a0 = pose * Vector3d(0, 0, sphere ? 0.0 : -0.1), a1 = pose * Vector3d(0, 0, sphere ? 0.0 : 0.1);
    const double radius = sphere ? 0.3 : 0.004;
    for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
      const Vector3d a = m.vertices.row(m.triangles(f, 0)).transpose(), b = m.vertices.row(m.triangles(f, 1)).transpose(),
                     c = m.vertices.row(m.triangles(f, 2)).transpose();
      const double d = segment_triangle_distance(a0, a1, a, b, c) - radius;
      if (std::abs(d) < 1e-9) continue;
      ++compared;
      ASSERT_EQ(got.count(static_cast<int>(f)) == 1, d < 0.0) << "trial " << trial << " triangle " << f << " d " << d;
    }
    // What the walk visited against what lies in the tool's box grown by the margin.
    Eigen::AlignedBox3d box = shape.world_bounds(pose);
    box = Eigen::AlignedBox3d(box.min() - Vector3d::Constant(margin), box.max() + Vector3d::Constant(margin));
    for (Eigen::Index v = 0; v < m.vertices.rows(); ++v) boxed += box.contains(m.vertices.row(v).transpose());
    visited += st.box_vertices;
  }
  EXPECT_GT(compared, 1000);
  std::printf("vertices in the tools' boxes %d, visited %d\n", boxed, visited);
  EXPECT_LT(visited, boxed / 4);  // the large tools' boxes hold most of the organ; their reach a small part of it
}

// Cylinders, boxes, hulls and compounds are pruned through a capsule that contains them: a long tilted shaft (the
// instrument's) visits a small part of what its bounding box holds, and every query still equals brute force (the
// vertices within the margin by exact distance; every vertex inside the tool on an FCL triangle).
TEST(ContactDetection, ShaftsBoxesAndHullsSkipWhatTheirCapsuleCannotReach) {
  const SurfaceMesh m = generate_mesh(MeshRecipe{"kidney", {}});
  OrganCollider col(m);
  const Eigen::AlignedBox3d organ = col.bounds();
  const double margin = 5e-4;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const std::vector<ToolShape> tools = {
      ToolShape::cylinder(0.004, 0.2), ToolShape::box(Vector3d(0.006, 0.008, 0.2)).rounded(0.001),
      ToolShape::convex_hull({Vector3d(-0.004, -0.004, -0.1), Vector3d(0.004, -0.004, -0.1), Vector3d(0, 0.005, -0.1),
                              Vector3d(0, 0, 0.1)})};
  for (const ToolShape& shape : tools) {
    int boxed = 0, visited = 0, inside = 0;
    for (int trial = 0; trial < 30; ++trial) {
      const int v0 = static_cast<int>(rng() % m.vertices.rows());
      const Vector3d p = m.vertices.row(v0).transpose();
      const Vector3d out = (p - organ.center()).normalized();
      // The long axis tilted at random through a point 0..3 mm under the surface at v0.
      const Pose pose = make_pose(Vector3d(p - 1.5e-3 * (1.0 + u(rng)) * out),
                                  Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)));
      ContactQueryStats st;
      const std::vector<VertexContact> r = col.find_contacts(ToolGeometry(shape), pose, margin, &st);
      ASSERT_EQ(reported_within(r, margin), brute_force(m.vertices, shape, pose, margin))
          << shape.describe() << " trial " << trial;
      for (const VertexContact& k : r)
        if (k.distance < 0.0) {
          EXPECT_TRUE(k.on_candidate_triangle) << shape.describe() << " trial " << trial << " vertex " << k.vertex;
          ++inside;
        }
      Eigen::AlignedBox3d box = shape.world_bounds(pose);
      box = Eigen::AlignedBox3d(box.min() - Vector3d::Constant(margin), box.max() + Vector3d::Constant(margin));
      for (Eigen::Index v = 0; v < m.vertices.rows(); ++v) boxed += box.contains(m.vertices.row(v).transpose());
      visited += st.box_vertices;
    }
    std::printf("%-50s vertices in the boxes %5d, visited %5d, inside %4d\n", shape.describe().c_str(), boxed, visited,
                inside);
    EXPECT_GT(inside, 30) << shape.describe();
    EXPECT_LT(visited, boxed / 3) << shape.describe();
  }
}

// A sphere's one-walk query (FCL's triangles and the vertices in reach together) against FCL's own traversal
// (candidate_triangles) and exact distances: the same contacts, the same triangle flags, the same triangle count.
TEST(ContactDetection, SphereOneWalkEqualsFclTraversalAndExactDistances) {
  const SurfaceMesh m = generate_mesh(MeshRecipe{"kidney", {}});
  OrganCollider col(m);
  const Eigen::AlignedBox3d organ = col.bounds();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int flagged = 0, in_band = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int v0 = static_cast<int>(rng() % m.vertices.rows());
    const Vector3d p = m.vertices.row(v0).transpose();
    const Vector3d out = (p - organ.center()).normalized();
    const double radius = trial % 3 == 0 ? 0.3 : (trial % 3 == 1 ? 0.01 : 0.002);
    const double margin = trial % 2 == 0 ? 0.0 : 5e-4;
    const double depth = 1e-3 * (1.0 + u(rng));  // 0..2 mm in at v0
    const Pose pose = make_pose(Vector3d(p + (radius - depth) * out), Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)));
    const ToolShape shape = ToolShape::sphere(radius);
    const ToolGeometry tool(shape);
    ContactQueryStats st;
    const std::vector<VertexContact> r = col.find_contacts(tool, pose, margin, &st);
    const std::vector<int> tris = col.candidate_triangles(tool, pose);  // FCL's traversal with the reach prune
    std::set<int> corners;
    for (int t : tris)
      for (int k = 0; k < 3; ++k) corners.insert(m.triangles(t, k));
    std::map<int, bool> expected;  // vertex -> on an FCL triangle
    for (int v = 0; v < m.vertices.rows(); ++v) {
      const bool on = corners.count(v) == 1;
      if (on || shape.distance(pose, m.vertices.row(v).transpose()).distance <= margin) expected[v] = on;
    }
    std::map<int, bool> got;
    for (const VertexContact& k : r) {
      got[k.vertex] = k.on_candidate_triangle;
      in_band += k.distance > 0.0 && k.distance <= margin;
      EXPECT_EQ(k.distance, shape.distance(pose, m.vertices.row(k.vertex).transpose()).distance);
    }
    ASSERT_EQ(got, expected) << "trial " << trial << " radius " << radius << " margin " << margin;
    EXPECT_EQ(st.fcl_triangles, static_cast<int>(tris.size())) << "trial " << trial;
    flagged += static_cast<int>(corners.size());
  }
  EXPECT_GT(flagged, 500);  // FCL's triangles were tested
  EXPECT_GT(in_band, 50);   // and vertices outside the tool but within the margin found
}

TEST(ContactDetection, ErrorsAndRefitTiming) {
  const SurfaceMesh m = generate_mesh(MeshRecipe{"kidney", {}});
  ASSERT_EQ(m.triangles.rows(), 2584);
  OrganCollider col(m);
  EXPECT_THROW(col.update(Vertices::Zero(3, 3)), Error);
  Vertices bad = Vertices::Zero(m.vertices.rows(), 3);
  bad(5, 1) = std::nan("");
  EXPECT_THROW(col.update(bad), Error);
  SurfaceMesh broken = m;
  broken.triangles(0, 0) = 100000;
  EXPECT_THROW(OrganCollider{broken}, Error);

  // Refit timing (printed, not asserted): 200 updates with a changing displacement.
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0.0, 1e-3);
  Vertices u(m.vertices.rows(), 3);
  for (int i = 0; i < u.rows(); ++i) u.row(i) << g(rng), g(rng), g(rng);
  std::vector<double> t;
  for (int k = 0; k < 200; ++k) {
    col.update(u * std::sin(0.1 * k));
    t.push_back(col.last_refit_seconds());
  }
  std::sort(t.begin(), t.end());
  // Query timing: a 5 mm probe 3 mm deep at the top of the kidney.
  const ToolGeometry probe(ToolShape::sphere(0.005));
  int top = 0;
  for (int v = 0; v < m.vertices.rows(); ++v)
    if (m.vertices(v, 2) > m.vertices(top, 2)) top = v;
  const Pose pose = make_pose(col.positions().row(top).transpose() + Vector3d(0, 0, 0.002));
  std::vector<double> q;
  ContactQueryStats st;
  for (int k = 0; k < 200; ++k) {
    col.find_contacts(probe, pose, 0.0, &st);
    q.push_back(st.seconds);
  }
  std::sort(q.begin(), q.end());
  std::printf("kidney (%d triangles): refit median %.1f us, p99 %.1f us; probe query median %.1f us "
              "(%d FCL triangles, %d penetrating)\n",
              static_cast<int>(m.triangles.rows()), t[100] * 1e6, t[197] * 1e6, q[100] * 1e6, st.fcl_triangles,
              st.penetrating);
  EXPECT_GT(st.penetrating, 0);
}

}  // namespace
}  // namespace organbem
