// Tests of tool shapes: analytic signed distances per primitive, hull = box, rounding, compound min, poses, errors.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "organbem/error.hpp"
#include "organbem/tool_shape.hpp"

namespace organbem {
namespace {

using Eigen::Vector3d;
constexpr double kTol = 1e-12;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

void expect_query(const ToolShape& s, const Vector3d& p, double d, const Vector3d& point, const Vector3d& normal) {
  const ShapeDistance r = s.local_distance(p);
  EXPECT_NEAR(r.distance, d, kTol) << s.describe() << " at " << p.transpose();
  EXPECT_TRUE(r.point.isApprox(point, 1e-12) || (r.point - point).norm() < kTol)
      << s.describe() << " point " << r.point.transpose() << " expected " << point.transpose();
  EXPECT_LT((r.normal - normal).norm(), 1e-12) << s.describe() << " normal " << r.normal.transpose();
}

// Reference box SDF (exact, analytic, the textbook formula).
double box_sdf(const Vector3d& half, const Vector3d& p) {
  const Vector3d q = p.cwiseAbs() - half;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

std::vector<ToolShape> all_shapes() {
  std::vector<ToolShape> s;
  s.push_back(ToolShape::sphere(0.3));
  s.push_back(ToolShape::capsule(0.2, 0.5));
  s.push_back(ToolShape::cylinder(0.25, 0.6));
  s.push_back(ToolShape::box(Vector3d(0.4, 0.6, 0.8)));
  s.push_back(ToolShape::convex_hull({Vector3d(0, 0, 0), Vector3d(0.5, 0, 0), Vector3d(0, 0.4, 0),
                                      Vector3d(0, 0, 0.6), Vector3d(0.3, 0.3, 0.3)}));
  s.push_back(ToolShape::box(Vector3d(0.3, 0.3, 0.3)).rounded(0.05));
  s.push_back(ToolShape::compound({{make_pose(Vector3d(0.2, 0, 0)), ToolShape::sphere(0.2)},
                                   {make_pose(Vector3d(-0.2, 0, 0), Eigen::Quaterniond(Eigen::AngleAxisd(
                                                                        0.7, Vector3d(1, 1, 0).normalized()))),
                                    ToolShape::cylinder(0.1, 0.4)}}));
  return s;
}

TEST(ToolShape, SphereInsideOutsideSurfaceAndCentre) {
  const ToolShape s = ToolShape::sphere(0.5);
  expect_query(s, Vector3d(2, 0, 0), 1.5, Vector3d(0.5, 0, 0), Vector3d(1, 0, 0));
  expect_query(s, Vector3d(0, -0.1, 0), -0.4, Vector3d(0, -0.5, 0), Vector3d(0, -1, 0));
  expect_query(s, Vector3d(0, 0, 0.5), 0.0, Vector3d(0, 0, 0.5), Vector3d(0, 0, 1));
  expect_query(s, Vector3d::Zero(), -0.5, Vector3d(0, 0, 0.5), Vector3d(0, 0, 1));  // documented +z at the centre
}

TEST(ToolShape, CapsuleSideCapsAndAxis) {
  const ToolShape s = ToolShape::capsule(0.1, 0.4);  // segment z in [-0.2, 0.2]
  expect_query(s, Vector3d(0.3, 0, 0.1), 0.2, Vector3d(0.1, 0, 0.1), Vector3d(1, 0, 0));
  expect_query(s, Vector3d(0, 0, 0.5), 0.2, Vector3d(0, 0, 0.3), Vector3d(0, 0, 1));
  expect_query(s, Vector3d(0, 0.05, -0.1), -0.05, Vector3d(0, 0.1, -0.1), Vector3d(0, 1, 0));
  const double c = std::sqrt(0.5);
  expect_query(s, Vector3d(0.2, 0, -0.4), std::sqrt(0.08) - 0.1, Vector3d(0.1 * c, 0, -0.2 - 0.1 * c),
               Vector3d(c, 0, -c));
  expect_query(s, Vector3d(0, 0, 0.1), -0.1, Vector3d(0.1, 0, 0.1), Vector3d(1, 0, 0));  // axis: +x
  EXPECT_NEAR(s.local_distance(Vector3d(0, 0, 0.3)).distance, 0.0, kTol);
}

TEST(ToolShape, CylinderSideCapRimAndInterior) {
  const ToolShape s = ToolShape::cylinder(0.2, 1.0);  // z in [-0.5, 0.5]
  expect_query(s, Vector3d(0, 0.5, 0.1), 0.3, Vector3d(0, 0.2, 0.1), Vector3d(0, 1, 0));
  expect_query(s, Vector3d(0.1, 0, -0.9), 0.4, Vector3d(0.1, 0, -0.5), Vector3d(0, 0, -1));
  expect_query(s, Vector3d(0.5, 0, 0.9), 0.5, Vector3d(0.2, 0, 0.5), Vector3d(0.6, 0, 0.8));  // rim: 3-4-5
  expect_query(s, Vector3d(0.15, 0, 0.0), -0.05, Vector3d(0.2, 0, 0), Vector3d(1, 0, 0));     // side is nearer
  expect_query(s, Vector3d(0.0, 0.05, 0.45), -0.05, Vector3d(0, 0.05, 0.5), Vector3d(0, 0, 1));  // cap is nearer
  expect_query(s, Vector3d(0.2, 0, 0.5), 0.0, Vector3d(0.2, 0, 0.5), Vector3d(1, 0, 0));      // on the rim
}

TEST(ToolShape, BoxFacesEdgesCornersInterior) {
  const ToolShape s = ToolShape::box(Vector3d(0.2, 0.4, 0.6));
  expect_query(s, Vector3d(0.3, 0, 0), 0.2, Vector3d(0.1, 0, 0), Vector3d(1, 0, 0));
  expect_query(s, Vector3d(0.4, 0.6, 0), 0.5, Vector3d(0.1, 0.2, 0), Vector3d(0.6, 0.8, 0));       // edge
  expect_query(s, Vector3d(-0.2, -0.3, -0.4), std::sqrt(0.03), Vector3d(-0.1, -0.2, -0.3),
               Vector3d(-1, -1, -1).normalized());                                                // corner
  expect_query(s, Vector3d(0.05, 0.1, 0.25), -0.05, Vector3d(0.05, 0.1, 0.3), Vector3d(0, 0, 1));  // z face nearest
  expect_query(s, Vector3d(0, 0, 0), -0.1, Vector3d(0.1, 0, 0), Vector3d(1, 0, 0));
}

TEST(ToolShape, HullOfBoxPointsEqualsBox) {
  const Vector3d half(0.1, 0.2, 0.3);
  std::vector<Vector3d> pts;
  for (int i = 0; i < 8; ++i)
    pts.emplace_back((i & 1 ? 1 : -1) * half.x(), (i & 2 ? 1 : -1) * half.y(), (i & 4 ? 1 : -1) * half.z());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 50; ++i) pts.push_back(Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(half));  // interior
  pts.emplace_back(half.x(), 0.0, 0.0);  // on a face
  pts.emplace_back(half.x(), half.y(), 0.0);  // on an edge
  pts.push_back(pts[3]);  // duplicate
  const ToolShape hull = ToolShape::convex_hull(pts);
  const ToolShape box = ToolShape::box(2.0 * half);
  EXPECT_EQ(hull.hull().vertices.size(), 8u);
  EXPECT_EQ(hull.hull().triangles.size(), 12u);
  double max_err = 0.0, max_point = 0.0, max_normal = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const Vector3d p(0.4 * u(rng), 0.6 * u(rng), 0.8 * u(rng));
    const ShapeDistance a = hull.local_distance(p), b = box.local_distance(p);
    max_err = std::max(max_err, std::abs(a.distance - b.distance));
    max_err = std::max(max_err, std::abs(a.distance - box_sdf(half, p)));
    max_point = std::max(max_point, (a.point - b.point).norm());
    max_normal = std::max(max_normal, (a.normal - b.normal).norm());
  }
  EXPECT_LT(max_err, 1e-12);
  EXPECT_LT(max_point, 1e-12);
  EXPECT_LT(max_normal, 1e-9);
}

TEST(ToolShape, HullOfRandomSpherePointsIsClosedAndContainsInput) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  std::vector<Vector3d> pts;
  for (int i = 0; i < 300; ++i) pts.push_back(Vector3d(g(rng), g(rng), g(rng)).normalized() * 0.01);
  const ToolShape s = ToolShape::convex_hull(pts);
  const ConvexHull& h = s.hull();
  EXPECT_EQ(h.vertices.size(), 300u);
  EXPECT_EQ(h.triangles.size(), 2 * h.vertices.size() - 4);  // closed genus-0 triangulation
  for (const Vector3d& p : pts) EXPECT_LE(s.local_distance(p).distance, 1e-15);
  // Volume by divergence theorem is positive (outward orientation) and below the sphere's.
  double vol = 0.0;
  for (const Eigen::Vector3i& t : h.triangles) vol += h.vertices[t[0]].dot(h.vertices[t[1]].cross(h.vertices[t[2]])) / 6;
  EXPECT_GT(vol, 0.95 * 4.0 / 3.0 * M_PI * 1e-6);
  EXPECT_LT(vol, 4.0 / 3.0 * M_PI * 1e-6);
}

TEST(ToolShape, RoundedBoxMatchesMinkowskiFormula) {
  const Vector3d half(0.1, 0.2, 0.3);
  const double r = 0.04;
  const ToolShape s = ToolShape::box(2 * half).rounded(r);
  std::vector<Vector3d> corners;
  for (int i = 0; i < 8; ++i)
    corners.emplace_back((i & 1 ? 1 : -1) * half.x(), (i & 2 ? 1 : -1) * half.y(), (i & 4 ? 1 : -1) * half.z());
  const ToolShape hull = ToolShape::convex_hull(corners).rounded(r);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int i = 0; i < 5000; ++i) {
    const Vector3d p(u(rng), u(rng), u(rng));
    const ShapeDistance a = s.local_distance(p);
    EXPECT_NEAR(a.distance, box_sdf(half, p) - r, 1e-12);
    EXPECT_NEAR(hull.local_distance(p).distance, a.distance, 1e-12);
    EXPECT_NEAR(s.local_distance(a.point).distance, 0.0, 1e-12);  // the closest point is on the surface
  }
  EXPECT_NEAR(ToolShape::sphere(0.1).rounded(0.02).radius(), 0.12, 1e-15);
}

TEST(ToolShape, CompoundIsMinOverChildren) {
  const ToolShape a = ToolShape::sphere(0.1);
  const ToolShape b = ToolShape::box(Vector3d(0.1, 0.1, 0.1));
  const Pose pa = make_pose(Vector3d(0.3, 0, 0));
  const Pose pb = make_pose(Vector3d(-0.3, 0, 0), Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Vector3d::UnitZ())));
  const ToolShape c = ToolShape::compound({{pa, a}, {pb, b}});
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  for (int i = 0; i < 2000; ++i) {
    const Vector3d p(u(rng), u(rng), u(rng));
    const ShapeDistance da = a.distance(pa, p), db = b.distance(pb, p), dc = c.local_distance(p);
    const ShapeDistance& m = da.distance < db.distance ? da : db;
    EXPECT_DOUBLE_EQ(dc.distance, m.distance);
    EXPECT_LT((dc.point - m.point).norm(), 1e-14);
    EXPECT_LT((dc.normal - m.normal).norm(), 1e-14);
  }
  EXPECT_NEAR(c.local_distance(Vector3d(0, 0, 0)).distance, 0.2, 1e-12);  // sphere surface at x = 0.2
}

TEST(ToolShape, PoseTransformsQueryAndResult) {
  const ToolShape s = ToolShape::capsule(0.1, 0.4);
  const Pose pose = make_pose(Vector3d(1, 2, 3), Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitX())));
  // Local z maps to world -y: the world point (1, 2 - 0.5, 3) is 0.2 beyond the cap tip.
  const ShapeDistance r = s.distance(pose, Vector3d(1, 1.5, 3));
  EXPECT_NEAR(r.distance, 0.2, kTol);
  EXPECT_LT((r.point - Vector3d(1, 1.7, 3)).norm(), 1e-12);
  EXPECT_LT((r.normal - Vector3d(0, -1, 0)).norm(), 1e-12);
  EXPECT_TRUE(s.contains(pose, Vector3d(1, 2.25, 3)));
  EXPECT_FALSE(s.contains(pose, Vector3d(1.2, 2, 3)));
}

TEST(ToolShape, NormalIsGradientAndPointIsOnSurfaceForAllKinds) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  const double h = 1e-6;
  for (const ToolShape& s : all_shapes()) {
    int checked = 0;
    for (int i = 0; i < 3000; ++i) {
      const Vector3d p(u(rng), u(rng), u(rng));
      const ShapeDistance r = s.local_distance(p);
      EXPECT_NEAR(std::abs(r.distance), (p - r.point).norm(), 1e-12) << s.describe();
      EXPECT_NEAR(s.local_distance(r.point).distance, 0.0, 1e-12) << s.describe();
      EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12);
      Vector3d grad;
      for (int k = 0; k < 3; ++k)
        grad[k] = (s.local_distance(p + h * Vector3d::Unit(k)).distance -
                   s.local_distance(p - h * Vector3d::Unit(k)).distance) / (2 * h);
      // Away from the medial axis / ridges the SDF is smooth and its gradient is the normal.
      if (std::abs(grad.norm() - 1.0) < 1e-6) {
        EXPECT_LT((grad - r.normal).norm(), 1e-4) << s.describe() << " at " << p.transpose();
        ++checked;
      }
    }
    EXPECT_GT(checked, 2000) << s.describe();
  }
}

TEST(ToolShape, WorldBoundsContainTheShape) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Pose pose = make_pose(Vector3d(0.1, -0.2, 0.3), Eigen::Quaterniond(0.3, 0.5, -0.2, 0.7));
  for (const ToolShape& s : all_shapes()) {
    const Eigen::AlignedBox3d wb = s.world_bounds(pose);
    const Eigen::AlignedBox3d lb = s.local_bounds();
    int inside = 0;
    for (int i = 0; i < 20000; ++i) {
      const Vector3d p(u(rng), u(rng), u(rng));
      if (s.signed_distance(pose, p) <= 0.0) {
        ++inside;
        EXPECT_TRUE(wb.contains(p)) << s.describe();
      }
      if (s.local_distance(p).distance <= 0.0) {
        EXPECT_TRUE(lb.contains(p)) << s.describe();
      }
    }
    EXPECT_GT(inside, 10) << s.describe();
  }
  // Sphere and capsule world bounds are tight.
  const Eigen::AlignedBox3d b = ToolShape::capsule(0.1, 0.4).world_bounds(make_pose(Vector3d(1, 0, 0)));
  EXPECT_LT((b.min() - Vector3d(0.9, -0.1, -0.3)).norm(), 1e-15);
  EXPECT_LT((b.max() - Vector3d(1.1, 0.1, 0.3)).norm(), 1e-15);
}

TEST(ToolShape, ErrorsNameTheField) {
  EXPECT_EQ(error_of([] { ToolShape::sphere(-1); }), "tool.shape.sphere.radius: must be > 0 m (got -1)");
  EXPECT_EQ(error_of([] { ToolShape::sphere(0.0, "instruments[2].shape"); }),
            "instruments[2].shape.sphere.radius: must be > 0 m (got 0)");
  EXPECT_EQ(error_of([] { ToolShape::capsule(0.1, -0.2); }), "tool.shape.capsule.length: must be >= 0 m (got -0.2)");
  EXPECT_EQ(error_of([] { ToolShape::cylinder(0.1, 0.0); }), "tool.shape.cylinder.length: must be > 0 m (got 0)");
  EXPECT_EQ(error_of([] { ToolShape::box(Vector3d(1, std::nan(""), 1)); }),
            "tool.shape.box.size[1]: must be > 0 m (got nan)");
  EXPECT_EQ(error_of([] { ToolShape::convex_hull({Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0)}); }),
            "tool.shape.hull.points: a hull needs at least 4 points (got 3)");
  EXPECT_EQ(error_of([] {
              ToolShape::convex_hull({Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0), Vector3d(1, 1, 0)});
            }),
            "tool.shape.hull.points: points are coplanar (a hull needs volume)");
  EXPECT_EQ(error_of([] { ToolShape::compound({}); }), "tool.shape.compound.children: must have at least one child");
  EXPECT_EQ(error_of([] { ToolShape::sphere(1).rounded(-0.1); }), "tool.shape.rounding: must be >= 0 m (got -0.1)");
  EXPECT_EQ(ToolShape::capsule(0.005, 0.02).describe(), "capsule(radius=0.005, length=0.02)");
}

}  // namespace
}  // namespace organbem
