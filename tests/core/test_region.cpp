// Region selectors: each kind, negation, union, half-space side, triangle centroid rule, vertex lists;
// load_traction and validate_material.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "organbem/boundary_conditions.hpp"
#include "organbem/error.hpp"
#include "organbem/material.hpp"
#include "organbem/region.hpp"

namespace organbem {
namespace {

/// Unit cube [0,1]^3 as 8 vertices and 12 outward triangles.
SurfaceMesh unit_cube() {
  SurfaceMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  m.triangles.resize(12, 3);
  m.triangles << 0, 2, 1, 1, 2, 3,  // z = 0 (normal -z)
      4, 5, 6, 5, 7, 6,             // z = 1 (+z)
      0, 1, 4, 1, 5, 4,             // y = 0 (-y)
      2, 6, 3, 3, 6, 7,             // y = 1 (+y)
      0, 4, 2, 2, 4, 6,             // x = 0 (-x)
      1, 3, 5, 3, 7, 5;             // x = 1 (+x)
  return m;
}

Region box(Eigen::Vector3d lo, Eigen::Vector3d hi) {
  Region r;
  r.kind = Region::Kind::kBox;
  r.a = lo;
  r.b = hi;
  return r;
}

Region sphere(Eigen::Vector3d c, double radius) {
  Region r;
  r.kind = Region::Kind::kSphere;
  r.a = c;
  r.radius = radius;
  return r;
}

Region half_space(Eigen::Vector3d point, Eigen::Vector3d normal) {
  Region r;
  r.kind = Region::Kind::kHalfSpace;
  r.a = point;
  r.b = normal;
  return r;
}

Region vertex_list(std::vector<int> ids) {
  Region r;
  r.kind = Region::Kind::kVertices;
  r.vertex_ids = std::move(ids);
  return r;
}

Region negate(Region child) {
  Region r;
  r.kind = Region::Kind::kNot;
  r.children.push_back(std::move(child));
  return r;
}

Region any_of(std::vector<Region> children) {
  Region r;
  r.kind = Region::Kind::kUnion;
  r.children = std::move(children);
  return r;
}

int count(const std::vector<char>& flags) {
  int n = 0;
  for (char f : flags) n += f ? 1 : 0;
  return n;
}

TEST(Region, BoxIncludesItsBoundary) {
  const Region r = box({0, 0, 0}, {1, 1, 0.5});
  EXPECT_TRUE(region_contains(r, {0.5, 0.5, 0.25}));
  EXPECT_TRUE(region_contains(r, {0, 1, 0.5}));
  EXPECT_FALSE(region_contains(r, {0.5, 0.5, 0.5000001}));
  EXPECT_FALSE(region_contains(r, {-1e-9, 0.5, 0.25}));
  const auto flags = select_vertices(r, unit_cube());
  EXPECT_EQ(count(flags), 4);
  for (int v = 0; v < 4; ++v) EXPECT_TRUE(flags[v]) << v;
}

TEST(Region, Sphere) {
  const Region r = sphere({0, 0, 0}, 1.0);
  EXPECT_TRUE(region_contains(r, {1, 0, 0}));
  EXPECT_TRUE(region_contains(r, {0.5, 0.5, 0.5}));
  EXPECT_FALSE(region_contains(r, {0.6, 0.6, 0.6}));
  // Only vertex 0 and its three neighbours at distance 1.
  EXPECT_EQ(count(select_vertices(r, unit_cube())), 4);
  EXPECT_EQ(count(select_vertices(sphere({0, 0, 0}, 0.99), unit_cube())), 1);
}

TEST(Region, HalfSpaceKeepsTheSideTheNormalPointsTo) {
  const Region up = half_space({0, 0, 0.5}, {0, 0, 2});
  EXPECT_TRUE(region_contains(up, {0, 0, 0.7}));
  EXPECT_TRUE(region_contains(up, {0, 0, 0.5}));
  EXPECT_FALSE(region_contains(up, {0, 0, 0.3}));
  const auto top = select_vertices(up, unit_cube());
  EXPECT_EQ(count(top), 4);
  for (int v = 4; v < 8; ++v) EXPECT_TRUE(top[v]) << v;
  const auto bottom = select_vertices(half_space({0, 0, 0.5}, {0, 0, -1}), unit_cube());
  EXPECT_EQ(count(bottom), 4);
  for (int v = 0; v < 4; ++v) EXPECT_TRUE(bottom[v]) << v;
}

TEST(Region, VertexListNeedsAVertexIndex) {
  const Region r = vertex_list({1, 5, 6});
  EXPECT_TRUE(region_contains(r, {0, 0, 0}, 5));
  EXPECT_FALSE(region_contains(r, {0, 0, 0}, 2));
  EXPECT_FALSE(region_contains(r, {1, 0, 0}, -1));  // a point that is not a vertex is never listed
  const auto flags = select_vertices(r, unit_cube());
  EXPECT_EQ(count(flags), 3);
  EXPECT_TRUE(flags[1] && flags[5] && flags[6]);
}

TEST(Region, NotAndUnion) {
  const SurfaceMesh cube = unit_cube();
  const Region bottom = box({-1, -1, -1}, {2, 2, 0.1});
  EXPECT_EQ(count(select_vertices(negate(bottom), cube)), 4);
  const Region corner = sphere({1, 1, 1}, 0.1);
  EXPECT_EQ(count(select_vertices(any_of({bottom, corner}), cube)), 5);
  EXPECT_EQ(count(select_vertices(any_of({bottom, bottom}), cube)), 4);
  EXPECT_EQ(count(select_vertices(negate(any_of({bottom, corner})), cube)), 3);
  EXPECT_EQ(count(select_vertices(Region{}, cube)), 0);  // empty union selects nothing
  EXPECT_EQ(count(select_vertices(negate(Region{}), cube)), 8);
  EXPECT_EQ(count(select_vertices(negate(negate(corner)), cube)), 1);
}

TEST(Region, TrianglesUseTheCentroid) {
  const SurfaceMesh cube = unit_cube();
  // The box holds all 4 top vertices but only thin around z = 1: selects exactly the two top triangles.
  const auto top = select_triangles(box({-1, -1, 0.9}, {2, 2, 1.1}), cube);
  EXPECT_EQ(count(top), 2);
  EXPECT_TRUE(top[2] && top[3]);
  // A half-space x >= 0.5: the +x face, plus the triangles of the other faces whose centroid has x = 2/3.
  const auto right = select_triangles(half_space({0.5, 0, 0}, {1, 0, 0}), cube);
  EXPECT_EQ(count(right), 6);
  EXPECT_TRUE(right[10] && right[11]);
  // A sphere holding vertex 7 only: no centroid is that close.
  EXPECT_EQ(count(select_triangles(sphere({1, 1, 1}, 0.4), cube)), 0);
  // Not: every triangle except the two top ones.
  EXPECT_EQ(count(select_triangles(negate(box({-1, -1, 0.9}, {2, 2, 1.1})), cube)), 10);
}

TEST(Region, TrianglesOfAVertexListNeedAllThreeCorners) {
  const SurfaceMesh cube = unit_cube();
  const auto flags = select_triangles(vertex_list({4, 5, 6}), cube);
  EXPECT_EQ(count(flags), 1);
  EXPECT_TRUE(flags[2]);
  EXPECT_EQ(count(select_triangles(vertex_list({4, 5, 6, 7}), cube)), 2);
  EXPECT_EQ(count(select_triangles(vertex_list({4, 5}), cube)), 0);
  // Inside a union, vertex lists and geometric selectors each apply their own rule.
  const Region mixed = any_of({vertex_list({4, 5, 6}), box({0.9, -1, -1}, {1.1, 2, 2})});
  EXPECT_EQ(count(select_triangles(mixed, cube)), 3);
  EXPECT_EQ(count(select_triangles(negate(vertex_list({4, 5, 6, 7})), cube)), 10);
}

TEST(LoadTraction, TractionMinusPressureTimesOutwardNormal) {
  const SurfaceMesh cube = unit_cube();
  SurfaceLoad load;
  load.name = "mix";
  load.traction = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(12, 3);
  load.traction.row(2) << 1, 2, 3;
  load.pressure = Eigen::VectorXd::Zero(12);
  load.pressure[2] = 10.0;   // top: n = +z
  load.pressure[10] = 5.0;   // +x face
  load.pressure[0] = -4.0;   // bottom: n = -z, suction
  const auto t = load_traction(cube, load);
  ASSERT_EQ(t.rows(), 12);
  EXPECT_NEAR(t(2, 0), 1.0, 1e-14);
  EXPECT_NEAR(t(2, 1), 2.0, 1e-14);
  EXPECT_NEAR(t(2, 2), 3.0 - 10.0, 1e-14);
  EXPECT_NEAR(t(10, 0), -5.0, 1e-14);
  EXPECT_NEAR(t(10, 1), 0.0, 1e-14);
  EXPECT_NEAR(t(0, 2), -4.0, 1e-14);  // -(-4) * (-z)
  EXPECT_EQ(t.row(5).norm(), 0.0);
}

TEST(LoadTraction, EmptyArraysMeanZeroAndSizesAreChecked) {
  const SurfaceMesh cube = unit_cube();
  SurfaceLoad load;
  load.name = "none";
  const auto t = load_traction(cube, load);
  EXPECT_EQ(t.rows(), 12);
  EXPECT_EQ(t.norm(), 0.0);
  load.pressure = Eigen::VectorXd::Ones(3);
  EXPECT_THROW(load_traction(cube, load), Error);
}

TEST(Material, Validation) {
  EXPECT_NO_THROW(validate_material(Material{1.0e4, 0.5}));
  EXPECT_NO_THROW(validate_material(Material{1.0, -0.99}));
  try {
    validate_material(Material{0.0, 0.3});
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "shear_modulus: must be > 0 Pa (got 0)");
  }
  try {
    validate_material(Material{1.0e4, 0.6});
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "poisson_ratio: must be in (-1, 0.5] (got 0.6)");
  }
  EXPECT_THROW(validate_material(Material{1.0e4, -1.0}), Error);
  EXPECT_THROW(validate_material(Material{std::nan(""), 0.3}), Error);
}

}  // namespace
}  // namespace organbem
