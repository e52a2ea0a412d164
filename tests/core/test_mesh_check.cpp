// Tests of the mesh verdict, statistics, self-intersection detection and orientation repair.
#include <cstdio>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "organbem/mesh_check.hpp"
#include "organbem/mesh_generate.hpp"

namespace organbem {
namespace {

/// Unit right tetrahedron, outward.
SurfaceMesh tetra() {
  SurfaceMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.triangles.resize(4, 3);
  m.triangles << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return m;
}

SurfaceMesh flipped(SurfaceMesh m, Eigen::Index from = 0, Eigen::Index to = -1) {
  if (to < 0) to = m.triangles.rows();
  for (Eigen::Index f = from; f < to; ++f) std::swap(m.triangles(f, 1), m.triangles(f, 2));
  return m;
}

SurfaceMesh merged(const SurfaceMesh& a, const SurfaceMesh& b) {
  SurfaceMesh m;
  m.vertices.resize(a.vertices.rows() + b.vertices.rows(), 3);
  m.vertices << a.vertices, b.vertices;
  m.triangles.resize(a.triangles.rows() + b.triangles.rows(), 3);
  m.triangles << a.triangles, (b.triangles.array() + static_cast<int>(a.vertices.rows())).matrix();
  return m;
}

TEST(MeshCheck, TetrahedronIsValidWithStatistics) {
  const MeshCheck c = check_mesh(tetra());
  EXPECT_TRUE(c.ok());
  EXPECT_TRUE(c.closed && c.edge_manifold && c.consistently_oriented && c.outward);
  EXPECT_EQ(c.shells, 1);
  EXPECT_EQ(c.vertices, 4);
  EXPECT_EQ(c.triangles, 4);
  EXPECT_NEAR(c.volume, 1.0 / 6.0, 1e-15);
  EXPECT_NEAR(c.area, 1.5 + std::sqrt(3.0) / 2.0, 1e-14);
  EXPECT_NEAR(c.smallest_angle_deg, 45.0, 1e-9);
  EXPECT_NEAR(c.worst_aspect_ratio, 2.0, 1e-12);
  EXPECT_EQ(c.self_intersecting_pairs, 0);
  EXPECT_TRUE(c.warnings.empty());
}

TEST(MeshCheck, OpenMeshNamesBoundaryEdges) {
  SurfaceMesh m = tetra();
  m.triangles.conservativeResize(3, 3);
  const MeshCheck c = check_mesh(m);
  EXPECT_FALSE(c.closed);
  EXPECT_TRUE(c.edge_manifold);
  EXPECT_FALSE(c.outward);
  ASSERT_EQ(c.errors.size(), 3u);
  EXPECT_EQ(c.errors[0], "edge 1-2 is a boundary edge (used only by triangle 0)");
  EXPECT_EQ(c.errors[2], "edge 2-3 is a boundary edge (used only by triangle 2)");
}

TEST(MeshCheck, InconsistentOrientationIsRepaired) {
  const SurfaceMesh m = flipped(tetra(), 3, 4);
  const MeshCheck c = check_mesh(m);
  EXPECT_TRUE(c.closed);
  EXPECT_FALSE(c.consistently_oriented);
  EXPECT_FALSE(c.outward);
  ASSERT_FALSE(c.errors.empty());
  EXPECT_EQ(c.errors[0], "triangles 0 and 3 are inconsistently oriented (both traverse edge 1-2 in the same direction)");
  std::vector<std::string> repairs;
  const SurfaceMesh r = repair_orientation(m, &repairs);
  ASSERT_EQ(repairs.size(), 1u);
  EXPECT_EQ(repairs[0], "made the orientation of shell 0 consistent (flipped 1 of 4 triangles)");
  EXPECT_EQ(r.triangles, tetra().triangles);
  EXPECT_TRUE(check_mesh(r).ok());
}

TEST(MeshCheck, InsideOutShellIsFlippedOutward) {
  const MeshCheck c = check_mesh(flipped(tetra()));
  EXPECT_TRUE(c.closed && c.consistently_oriented);
  EXPECT_FALSE(c.outward);
  ASSERT_EQ(c.errors.size(), 1u);
  EXPECT_EQ(c.errors[0], "shell 0 faces inward (signed volume -0.166667 m^3); an outer shell must face outward");

  const SurfaceMesh sphere = generate_mesh({"icosphere", {{"frequency", {7}}}});
  std::vector<std::string> repairs;
  const SurfaceMesh r = repair_orientation(flipped(sphere), &repairs);
  ASSERT_EQ(repairs.size(), 1u);
  EXPECT_EQ(repairs[0], "flipped all 980 triangles of shell 0 to face outward");
  EXPECT_EQ(r.triangles, sphere.triangles);
  // A valid mesh is left alone.
  repairs.clear();
  EXPECT_EQ(repair_orientation(sphere, &repairs).triangles, sphere.triangles);
  EXPECT_TRUE(repairs.empty());
}

TEST(MeshCheck, CavityShellMustFaceInward) {
  const SurfaceMesh shell = generate_mesh({"shell", {{"frequency", {4}}}});
  const MeshCheck ok = check_mesh(shell);
  EXPECT_TRUE(ok.ok());
  EXPECT_EQ(ok.shells, 2);
  // Inner sphere turned to face outward: an error, repaired by flipping it back.
  const SurfaceMesh bad = flipped(shell, 320, 640);
  const MeshCheck c = check_mesh(bad);
  EXPECT_FALSE(c.outward);
  ASSERT_EQ(c.errors.size(), 1u);
  EXPECT_EQ(c.errors[0].rfind("shell 1 is a cavity inside another shell but faces outward (signed volume 0.", 0), 0u)
      << c.errors[0];
  std::vector<std::string> repairs;
  const SurfaceMesh r = repair_orientation(bad, &repairs);
  ASSERT_EQ(repairs.size(), 1u);
  EXPECT_EQ(repairs[0], "flipped all 320 triangles of shell 1 to face into the cavity");
  EXPECT_EQ(r.triangles, shell.triangles);
  // Both shells inside out: both flipped.
  repairs.clear();
  EXPECT_EQ(repair_orientation(flipped(shell), &repairs).triangles, shell.triangles);
  EXPECT_EQ(repairs.size(), 2u);
}

TEST(MeshCheck, SeparateShellsAreBothOuter) {
  const SurfaceMesh a = generate_mesh({"icosphere", {{"frequency", {3}}}});
  const SurfaceMesh b = generate_mesh({"icosphere", {{"frequency", {3}}, {"center", {3, 0, 0}}}});
  const MeshCheck c = check_mesh(merged(a, b));
  EXPECT_TRUE(c.ok());
  EXPECT_TRUE(c.outward);
  EXPECT_EQ(c.shells, 2);
}

TEST(MeshCheck, DegenerateAndNonFiniteTrianglesAreNamed) {
  SurfaceMesh m = tetra();
  m.triangles.conservativeResize(6, 3);
  m.triangles.row(4) << 0, 0, 1;
  m.vertices.conservativeResize(5, 3);
  m.vertices.row(4) << 0.5, 0, 0;  // on edge 0-1
  m.triangles.row(5) << 0, 4, 1;
  MeshCheck c = check_mesh(m);
  EXPECT_FALSE(c.ok());
  EXPECT_NE(std::find(c.errors.begin(), c.errors.end(), "triangle 4 is degenerate (repeated vertex index 0)"),
            c.errors.end());
  EXPECT_NE(std::find(c.errors.begin(), c.errors.end(), "triangle 5 is degenerate (zero area)"), c.errors.end());

  SurfaceMesh n = tetra();
  n.vertices(3, 1) = std::numeric_limits<double>::quiet_NaN();
  c = check_mesh(n);
  ASSERT_FALSE(c.errors.empty());
  EXPECT_EQ(c.errors[0], "triangle 1 has a non-finite coordinate (vertex 3)");

  SurfaceMesh o = tetra();
  o.triangles(2, 1) = 7;
  c = check_mesh(o);
  ASSERT_FALSE(c.errors.empty());
  EXPECT_EQ(c.errors[0], "triangle 2 has vertex index 7 out of range (mesh has 4 vertices)");
}

TEST(MeshCheck, UnusedVertexIsAnError) {
  SurfaceMesh m = tetra();
  m.vertices.conservativeResize(5, 3);
  m.vertices.row(4) << 2, 2, 2;
  const MeshCheck c = check_mesh(m);
  EXPECT_TRUE(c.closed && c.outward);
  ASSERT_EQ(c.errors.size(), 1u);
  EXPECT_EQ(c.errors[0], "vertex 4 is not used by any triangle");
}

TEST(MeshCheck, NonManifoldEdge) {
  // Two tetrahedra sharing only the edge 0-1 (the second is the first rotated 180 degrees about x).
  SurfaceMesh m;
  m.vertices.resize(6, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, -1, 0, 0, 0, -1;
  m.triangles.resize(8, 3);
  m.triangles << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3, 0, 4, 1, 0, 1, 5, 0, 5, 4, 1, 4, 5;
  const MeshCheck c = check_mesh(m);
  EXPECT_FALSE(c.edge_manifold);
  EXPECT_FALSE(c.closed);
  EXPECT_EQ(c.shells, 1);
  ASSERT_FALSE(c.errors.empty());
  EXPECT_EQ(c.errors[0], "edge 0-1 is non-manifold (shared by 4 triangles: 0, 1, 4, 5)");
}

TEST(MeshCheck, InterpenetratingSpheresAreReportedAsWarning) {
  const SurfaceMesh a = generate_mesh({"icosphere", {{"frequency", {4}}}});
  const SurfaceMesh b = generate_mesh({"icosphere", {{"frequency", {4}}, {"center", {1.2, 0.1, 0.05}}}});
  const MeshCheck c = check_mesh(merged(a, b));
  EXPECT_GT(c.self_intersecting_pairs, 10);
  EXPECT_TRUE(c.ok());  // tolerated, but warned about (load_mesh refuses it unless allowed)
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("pairs of triangles intersect each other"), std::string::npos);
  ASSERT_EQ(static_cast<int>(c.self_intersections.size()), c.self_intersecting_pairs);
  EXPECT_TRUE(std::is_sorted(c.self_intersections.begin(), c.self_intersections.end()));
  const auto [f, g] = c.self_intersections.front();
  EXPECT_LT(f, g);
  const std::string example = self_intersection_example(merged(a, b), c);
  EXPECT_EQ(example.rfind("triangle " + std::to_string(f) + " (vertices ", 0), 0u) << example;
  EXPECT_NE(example.find(") crosses triangle " + std::to_string(g) + " (vertices "), std::string::npos) << example;
}

TEST(MeshCheck, SelfIntersectionExampleNamesTrianglesAndVertices) {
  // A tetrahedron and a small triangle-pierced copy: one pair crosses (tri 0 of the second shell vs tri 3).
  SurfaceMesh m;
  m.vertices.resize(8, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1,  //
      0.2, 0.2, -0.5, 0.3, 0.2, -0.5, 0.2, 0.3, -0.5, 0.2, 0.2, 0.5;
  m.triangles.resize(8, 3);
  m.triangles << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3, 4, 6, 5, 4, 5, 7, 4, 7, 6, 5, 6, 7;
  const MeshCheck c = check_mesh(m);
  ASSERT_GT(c.self_intersecting_pairs, 0);
  EXPECT_EQ(self_intersection_example(m, c).rfind("triangle 0 (vertices 0 (0, 0, 0), 2 (0, 1, 0), 1 (1, 0, 0)) crosses "
                                                  "triangle ",
                                                  0),
            0u)
      << self_intersection_example(m, c);
  EXPECT_EQ(self_intersection_example(m, MeshCheck{}), "");
}

TEST(MeshCheck, EmptyMesh) {
  const MeshCheck c = check_mesh(SurfaceMesh{});
  ASSERT_EQ(c.errors.size(), 1u);
  EXPECT_EQ(c.errors[0], "mesh has no triangles");
}

/// Minimal OBJ reader for the shared liver mesh (core tests may not use assimp).
bool read_obj(const std::filesystem::path& file, SurfaceMesh& m) {
  std::ifstream in(file);
  if (!in) return false;
  std::vector<Eigen::RowVector3d> v;
  std::vector<Eigen::RowVector3i> f;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string w;
    s >> w;
    if (w == "v") {
      Eigen::RowVector3d p;
      s >> p[0] >> p[1] >> p[2];
      v.push_back(0.01 * p);
    } else if (w == "f") {
      Eigen::RowVector3i t;
      for (int c = 0; c < 3; ++c) {
        std::string tok;
        s >> tok;
        t[c] = std::stoi(tok.substr(0, tok.find('/'))) - 1;
      }
      f.push_back(t);
    }
  }
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i];
  m.triangles.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.triangles.row(static_cast<Eigen::Index>(i)) = f[i];
  return true;
}

TEST(MeshCheck, SharedLiverSmoothHasFiveCrossingPairs) {
  const std::filesystem::path file = std::filesystem::path(ORGANBEM_SHARED_DIR) / "meshes" / "liver-smooth.obj";
  SurfaceMesh m;
  if (!std::filesystem::exists(file) || !read_obj(file, m)) GTEST_SKIP() << "no shared mesh " << file;
  ASSERT_EQ(m.vertices.rows(), 2194);
  ASSERT_EQ(m.triangles.rows(), 4384);
  const auto t0 = std::chrono::steady_clock::now();
  const MeshCheck c = check_mesh(m);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("  %.3f s (speed: a benchmark matter, not asserted here)\n", seconds);
  EXPECT_TRUE(c.ok()) << (c.errors.empty() ? "" : c.errors[0]);
  EXPECT_TRUE(c.closed && c.edge_manifold && c.consistently_oriented && c.outward);
  EXPECT_EQ(c.shells, 1);
  EXPECT_EQ(c.self_intersecting_pairs, 5);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_EQ(c.warnings[0], "5 pairs of triangles intersect each other (811/1951, 811/1953, 811/1958, 813/1958, 1958/4099)");
  EXPECT_GT(c.volume, 0.0);
}

}  // namespace
}  // namespace organbem
