// Tests of the Bullet -> ToolShape conversion: per shape, Bullet's own support mapping (with margin) and our exact
// signed distance agree on what is inside, except in a thin band around the surface; organ-vertex contacts agree too.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCapsuleShape.h>
#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <BulletCollision/CollisionShapes/btConeShape.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <BulletCollision/CollisionShapes/btCylinderShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>

#include "organbem/bullet_shapes.hpp"
#include "organbem/contact_detection.hpp"
#include "organbem/error.hpp"
#include "organbem/mesh_generate.hpp"

namespace organbem {
namespace {

using Eigen::Vector3d;

btVector3 bt(const Vector3d& v) {
  return btVector3(static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()), static_cast<btScalar>(v.z()));
}

// Bullet's GJK with a tiny probe sphere is not accurate enough as a reference in the margin region (measured: a
// btCapsuleShapeZ point 0.4 mm inside came back 0.34 mm outside), so the reference is Bullet's own support mapping,
// as its GJK/EPA use it: h(n) = n . localGetSupportingVertexWithoutMargin(n) + getMargin(). By support-function
// duality the signed distance of p to a convex set is exactly max over unit n of (n . p - h(n)); we evaluate it on
// 800 fixed directions plus the normal our ToolShape reports. The sampled max is a lower bound that equals our value
// when Bullet's surface is ours; a Bullet shape larger or smaller than ours shows as a difference.
const std::vector<Vector3d>& directions() {
  static const std::vector<Vector3d> d = [] {
    std::vector<Vector3d> v;
    const int n = 800;
    for (int i = 0; i < n; ++i) {  // Fibonacci sphere
      const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z), phi = i * 2.399963229728653;
      v.emplace_back(r * std::cos(phi), r * std::sin(phi), z);
    }
    return v;
  }();
  return d;
}

double support_gap(const btConvexShape& s, const Vector3d& n_local, const Vector3d& p_local) {
  const btVector3 sv = s.localGetSupportingVertexWithoutMargin(bt(n_local));
  const double h = n_local.dot(Vector3d(sv.x(), sv.y(), sv.z())) + static_cast<double>(s.getMargin());
  return n_local.dot(p_local) - h;
}

// Bullet's signed distance of world point p to `shape` placed at `pose` (compound: min over children). `ours` is our
// conversion of the same shape (used only for its normal, one extra direction).
double bullet_distance(const btCollisionShape& shape, const Pose& pose, const Vector3d& p, const ToolShape& ours) {
  if (shape.isCompound()) {
    const auto& c = static_cast<const btCompoundShape&>(shape);
    double d = 1e30;
    for (int i = 0; i < c.getNumChildShapes(); ++i)
      d = std::min(d, bullet_distance(*c.getChildShape(i), pose * pose_from_bullet(c.getChildTransform(i)), p,
                                      ours.children()[i].shape));
    return d;
  }
  const auto& cs = static_cast<const btConvexShape&>(shape);
  const Vector3d pl = pose.inverse(Eigen::Isometry) * p;
  const Pose id = Pose::Identity();
  // Our conversion of a Y/X capsule or cylinder is a one-child compound in the same (Bullet) frame.
  double best = support_gap(cs, ours.distance(id, pl).normal, pl);
  for (const Vector3d& n : directions()) best = std::max(best, support_gap(cs, n, pl));
  return best;
}

struct Agreement {
  int samples = 0, inside = 0, outside = 0, disagree = 0, in_band = 0;
  double max_abs_diff = 0.0;  // |ours - Bullet| over all samples
};

// Random points in the shape's bounds (grown by 30%); the signs must agree outside a band of `band` metres.
Agreement agree(const btCollisionShape& shape, const ToolShape& tool, double band, int n = 3000, unsigned seed = 1) {
  Agreement a;
  std::mt19937 rng(seed);
  const Eigen::AlignedBox3d b = tool.local_bounds();
  const Vector3d c = b.center(), h = 0.65 * b.sizes();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < n; ++i) {
    const Vector3d pf = c + Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(h);
    const double ours = tool.local_distance(pf).distance;
    const double theirs = bullet_distance(shape, Pose::Identity(), pf, tool);
    ++a.samples;
    a.max_abs_diff = std::max(a.max_abs_diff, std::abs(ours - theirs));
    if (std::abs(ours) < band) {
      ++a.in_band;
      continue;
    }
    (ours < 0 ? a.inside : a.outside)++;
    if ((ours < 0) != (theirs < 0)) ++a.disagree;
  }
  return a;
}

void check(const char* name, const btCollisionShape& shape, const BulletShapeOptions& opt = {}) {
  const BulletShapeConversion conv = tool_shape_from_bullet(shape, opt);
  const double size = conv.shape.local_bounds().sizes().maxCoeff();
  const double band = 1e-4 * size;
  const Agreement a = agree(shape, conv.shape, band);
  std::printf("%-22s %-62s samples %d (in %d, out %d, band %d): disagree %d, max |d - d_bullet| %.2e m\n", name,
              conv.shape.describe().c_str(), a.samples, a.inside, a.outside, a.in_band, a.disagree, a.max_abs_diff);
  EXPECT_EQ(a.disagree, 0) << name;
  EXPECT_GT(a.inside, 100) << name;
  EXPECT_GT(a.outside, 100) << name;
  EXPECT_LT(a.max_abs_diff, 2e-3 * size) << name;  // float support points, 800 sampled directions
}

TEST(BulletShapes, Sphere) {
  btSphereShape s(0.01f);
  check("btSphereShape", s);
  EXPECT_EQ(tool_shape_from_bullet(s).shape.kind(), ToolShapeKind::kSphere);
}

TEST(BulletShapes, CapsuleYXZ) {
  btCapsuleShape y(0.005f, 0.02f);
  btCapsuleShapeX x(0.004f, 0.03f);
  btCapsuleShapeZ z(0.006f, 0.01f);
  check("btCapsuleShape (Y)", y);
  check("btCapsuleShapeX", x);
  check("btCapsuleShapeZ", z);
  // Y capsule: a one-child compound; the child capsule has length 2 * halfHeight (caps excluded).
  const ToolShape s = tool_shape_from_bullet(y).shape;
  ASSERT_EQ(s.kind(), ToolShapeKind::kCompound);
  EXPECT_NEAR(s.children()[0].shape.length(), 0.02, 1e-7);
  EXPECT_NEAR(s.local_distance(Vector3d(0, 0.02, 0)).distance, 0.005, 1e-7);  // cap tip at y = 0.015
  EXPECT_EQ(tool_shape_from_bullet(z).shape.kind(), ToolShapeKind::kCapsule);
}

TEST(BulletShapes, CylinderYXZ) {
  btCylinderShape y(btVector3(0.006f, 0.015f, 0.006f));
  btCylinderShapeX x(btVector3(0.02f, 0.005f, 0.005f));
  btCylinderShapeZ z(btVector3(0.008f, 0.008f, 0.01f));
  check("btCylinderShape (Y)", y);
  check("btCylinderShapeX", x);
  check("btCylinderShapeZ", z);
  BulletShapeOptions sharp;
  sharp.margin = BulletMargin::kIgnore;
  const ToolShape s = tool_shape_from_bullet(x, sharp).shape;
  EXPECT_NEAR(s.local_distance(Vector3d(0.03, 0, 0)).distance, 0.01, 1e-7);  // flat cap at x = 0.02
}

TEST(BulletShapes, BoxRoundedByMarginAndSharp) {
  btBoxShape b(btVector3(0.01f, 0.02f, 0.015f));
  check("btBoxShape", b);
  const double m = static_cast<double>(b.getMargin());
  const ToolShape exact = tool_shape_from_bullet(b).shape;
  EXPECT_NEAR(exact.rounding(), m, 1e-9);
  EXPECT_NEAR(exact.local_distance(Vector3d(0.02, 0, 0)).distance, 0.01, 1e-7);  // faces at WithMargin
  BulletShapeOptions sharp;
  sharp.margin = BulletMargin::kIgnore;
  const ToolShape s = tool_shape_from_bullet(b, sharp).shape;
  EXPECT_NEAR(s.size().x(), 0.02, 1e-7);
  // The sharp box is slightly larger at its corners: points there are inside it but outside Bullet's box.
  const Vector3d corner(0.0099, 0.0199, 0.0149);
  EXPECT_LT(s.local_distance(corner).distance, 0.0);
  EXPECT_GT(bullet_distance(b, Pose::Identity(), corner, exact), 0.0);
}

TEST(BulletShapes, ConvexHullMarginInflatesAndWarns) {
  btConvexHullShape h;
  std::mt19937 rng(4);
  std::normal_distribution<float> g;
  for (int i = 0; i < 40; ++i) h.addPoint(btVector3(0.01f * g(rng), 0.006f * g(rng), 0.008f * g(rng)), false);
  h.recalcLocalAabb();
  h.setLocalScaling(btVector3(1.0f, 1.5f, 1.0f));
  // Default margin 0.04 (4 cm on a ~2 cm hull): warned, and Bullet's hull really is that much larger.
  const BulletShapeConversion def = tool_shape_from_bullet(h);
  ASSERT_EQ(def.warnings.size(), 1u);
  EXPECT_NE(def.warnings[0].find("margin 0.04"), std::string::npos) << def.warnings[0];
  check("btConvexHullShape m=.04", h);
  h.setMargin(0.001f);
  EXPECT_TRUE(tool_shape_from_bullet(h).warnings.empty());
  check("btConvexHullShape m=.001", h);
  // Ignoring the margin disagrees with Bullet by exactly the margin (checked on the distance values).
  BulletShapeOptions ign;
  ign.margin = BulletMargin::kIgnore;
  const ToolShape pts = tool_shape_from_bullet(h, ign).shape;
  const Vector3d far(0.1, 0.0, 0.0);
  EXPECT_NEAR(pts.local_distance(far).distance - bullet_distance(h, Pose::Identity(), far, pts), 0.001, 2e-5);
}

TEST(BulletShapes, CompoundWithTransformedChildren) {
  btCompoundShape c;
  btCapsuleShape cap(0.003f, 0.04f);
  btBoxShape box(btVector3(0.006f, 0.004f, 0.004f));
  btSphereShape tip(0.005f);
  btTransform t1;
  t1.setIdentity();
  t1.setRotation(btQuaternion(btVector3(0, 0, 1), 0.4f));
  c.addChildShape(t1, &cap);
  btTransform t2(btQuaternion(btVector3(1, 1, 0).normalized(), 0.7f), btVector3(0.01f, 0.02f, 0.0f));
  c.addChildShape(t2, &box);
  btTransform t3(btQuaternion::getIdentity(), btVector3(-0.01f, -0.02f, 0.005f));
  c.addChildShape(t3, &tip);
  check("btCompoundShape", c);
  EXPECT_EQ(tool_shape_from_bullet(c).shape.children().size(), 3u);
}

TEST(BulletShapes, OrganVertexContactsAgreeWithBullet) {
  // Kidney vertices: our penetrating set (FCL candidates + exact distances) vs Bullet's GJK/EPA on each vertex.
  const SurfaceMesh m = generate_mesh(MeshRecipe{"kidney", {}});
  OrganCollider col(m);
  btCapsuleShape cap(0.005f, 0.02f);
  btBoxShape box(btVector3(0.01f, 0.008f, 0.006f));
  btCylinderShapeX cyl(btVector3(0.012f, 0.006f, 0.006f));
  btConvexHullShape hull;
  for (const auto& p : {btVector3(-0.01f, -0.01f, -0.01f), btVector3(0.012f, -0.01f, -0.01f),
                        btVector3(0.0f, 0.012f, -0.01f), btVector3(0.0f, 0.0f, 0.015f)})
    hull.addPoint(p, false);
  hull.recalcLocalAabb();
  hull.setMargin(0.0005f);
  const std::vector<std::pair<const char*, const btCollisionShape*>> shapes = {
      {"capsule", &cap}, {"box", &box}, {"cylinderX", &cyl}, {"hull", &hull}};
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const auto& [name, shape] : shapes) {
    const ToolGeometry tool(tool_shape_from_bullet(*shape).shape);
    int ours = 0, disagree = 0, band = 0;
    for (int trial = 0; trial < 20; ++trial) {
      const int v0 = static_cast<int>(rng() % m.vertices.rows());
      const Vector3d c = m.vertices.row(v0).transpose() + 0.006 * Vector3d(u(rng), u(rng), u(rng));
      const Pose pose = pose_from_bullet(pose_to_bullet(make_pose(c, Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)))));
      std::vector<char> pen(m.vertices.rows(), 0);
      for (const VertexContact& k : col.find_contacts(tool, pose))
        if (k.distance < 0.0) pen[k.vertex] = 1, ++ours;
      const Eigen::AlignedBox3d wb = tool.shape().world_bounds(pose);
      for (int v = 0; v < m.vertices.rows(); ++v) {
        const Vector3d x = m.vertices.row(v).transpose();
        if (!wb.contains(x)) {
          if (pen[v]) ++disagree;
          continue;
        }
        const double d = tool.shape().signed_distance(pose, x);
        if (std::abs(d) < 1e-6) {
          ++band;
          continue;
        }
        if ((bullet_distance(*shape, pose, x, tool.shape()) < 0.0) != static_cast<bool>(pen[v])) ++disagree;
      }
    }
    std::printf("organ vertices vs Bullet, %-9s: %d penetrating (20 poses), %d disagree, %d within 1 um\n", name,
                ours, disagree, band);
    EXPECT_GT(ours, 20) << name;
    EXPECT_EQ(disagree, 0) << name;
  }
}

TEST(BulletShapes, PoseRoundTripAndUnsupportedShape) {
  const Pose p = make_pose(Vector3d(0.1, -0.2, 0.3), Eigen::Quaterniond(0.2, 0.4, -0.5, 0.7));
  const Pose q = pose_from_bullet(pose_to_bullet(p));
  EXPECT_LT((q.matrix() - p.matrix()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((q.linear().transpose() * q.linear() - Eigen::Matrix3d::Identity()).norm(), 1e-14);  // rigid in double
  btConeShape cone(0.01f, 0.02f);
  try {
    tool_shape_from_bullet(cone);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unsupported Bullet collision shape 'Cone'"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind("tool.shape: ", 0), 0u) << e.what();
  }
}

}  // namespace
}  // namespace organbem
