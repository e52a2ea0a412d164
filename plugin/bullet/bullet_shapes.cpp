// Bullet collision shapes -> ToolShape: axes (Bullet Y -> ToolShape z), margins, scaling, compounds, float -> double.
#include "organbem/bullet_shapes.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <BulletCollision/BroadphaseCollision/btBroadphaseProxy.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCapsuleShape.h>
#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <BulletCollision/CollisionShapes/btCylinderShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>

#include "organbem/error.hpp"

#include "organbem/detail/format.hpp"

namespace organbem {
namespace {

Eigen::Vector3d vec(const btVector3& v) {
  return Eigen::Vector3d(static_cast<double>(v.x()), static_cast<double>(v.y()), static_cast<double>(v.z()));
}

std::string num(double v) { return detail::format_g(v, 6); }

// Pose mapping ToolShape's z axis onto Bullet's axis `up` (0 = X, 1 = Y, 2 = Z).
Pose axis_pose(int up) {
  Pose p = Pose::Identity();
  if (up == 1) p.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  if (up == 0) p.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  return p;
}

ToolShape along_axis(ToolShape s, int up, const std::string& field) {
  if (up == 2) return s;
  return ToolShape::compound({{axis_pose(up), std::move(s)}}, field);
}

ToolShape convert(const btCollisionShape& shape, const BulletShapeOptions& opt, const std::string& field,
                  std::vector<std::string>& warnings) {
  const bool exact = opt.margin == BulletMargin::kExact;
  switch (shape.getShapeType()) {
    case SPHERE_SHAPE_PROXYTYPE: {
      const auto& s = static_cast<const btSphereShape&>(shape);
      const Eigen::Vector3d sc = vec(s.getLocalScaling());
      if (sc.maxCoeff() - sc.minCoeff() > 1e-6 * sc.maxCoeff())
        warnings.push_back(field + ": btSphereShape with non-uniform local scaling; Bullet (and this conversion) "
                                   "use the x scale only");
      return ToolShape::sphere(static_cast<double>(s.getRadius()), field);
    }
    case CAPSULE_SHAPE_PROXYTYPE: {
      const auto& s = static_cast<const btCapsuleShape&>(shape);
      return along_axis(ToolShape::capsule(static_cast<double>(s.getRadius()),
                                           2.0 * static_cast<double>(s.getHalfHeight()), field),
                        s.getUpAxis(), field);
    }
    case CYLINDER_SHAPE_PROXYTYPE: {
      const auto& s = static_cast<const btCylinderShape&>(shape);
      const int up = s.getUpAxis();
      const int ri = up == 0 ? 1 : 0;  // Bullet's radius component: y for CylinderX, x otherwise
      const double margin = static_cast<double>(s.getMargin());
      const Eigen::Vector3d with = vec(s.getHalfExtentsWithMargin());
      const Eigen::Vector3d core = vec(s.getHalfExtentsWithoutMargin());
      ToolShape c = exact ? ToolShape::cylinder(core[ri], 2.0 * core[up], field).rounded(margin, field)
                          : ToolShape::cylinder(with[ri], 2.0 * with[up], field);
      return along_axis(std::move(c), up, field);
    }
    case BOX_SHAPE_PROXYTYPE: {
      const auto& s = static_cast<const btBoxShape&>(shape);
      const double margin = static_cast<double>(s.getMargin());
      if (exact) return ToolShape::box(2.0 * vec(s.getHalfExtentsWithoutMargin()), field).rounded(margin, field);
      return ToolShape::box(2.0 * vec(s.getHalfExtentsWithMargin()), field);
    }
    case CONVEX_HULL_SHAPE_PROXYTYPE: {
      const auto& s = static_cast<const btConvexHullShape&>(shape);
      const Eigen::Vector3d sc = vec(s.getLocalScaling());
      std::vector<Eigen::Vector3d> pts;
      pts.reserve(s.getNumPoints());
      for (int i = 0; i < s.getNumPoints(); ++i) pts.push_back(vec(s.getUnscaledPoints()[i]).cwiseProduct(sc));
      ToolShape h = ToolShape::convex_hull(pts, field);
      const double margin = static_cast<double>(s.getMargin());
      const Eigen::AlignedBox3d b = h.local_bounds();
      const double smallest = b.sizes().minCoeff();
      if (margin > opt.warn_margin_fraction * smallest) {
        warnings.push_back(field + ": btConvexHullShape margin " + num(margin) + " is " +
                           num(100.0 * margin / smallest) + "% of the hull's smallest extent " + num(smallest) +
                           (exact ? " and inflates it by that much (Bullet collides the points grown by the margin; "
                                    "the default 0.04 is 4 cm in metres): call setMargin() on the hull"
                                  : "; it is ignored (BulletMargin::kIgnore), Bullet's hull is larger by it"));
      }
      return exact && margin > 0.0 ? h.rounded(margin, field) : h;
    }
    case COMPOUND_SHAPE_PROXYTYPE: {
      const auto& s = static_cast<const btCompoundShape&>(shape);
      std::vector<ToolShapeChild> children;
      for (int i = 0; i < s.getNumChildShapes(); ++i) {
        const std::string f = field + ".compound[" + std::to_string(i) + "]";
        children.push_back({pose_from_bullet(s.getChildTransform(i)), convert(*s.getChildShape(i), opt, f, warnings)});
      }
      if (children.empty()) throw Error(field + ": btCompoundShape has no children");
      return ToolShape::compound(std::move(children), field);
    }
    default: break;
  }
  throw Error(field + ": unsupported Bullet collision shape '" + std::string(shape.getName()) + "' (shape type " +
              std::to_string(shape.getShapeType()) +
              "); supported: btSphereShape, btCapsuleShape(X/Z), btCylinderShape(X/Z), btBoxShape, btConvexHullShape, "
              "btCompoundShape");
}

}  // namespace

BulletShapeConversion tool_shape_from_bullet(const btCollisionShape& shape, const BulletShapeOptions& options) {
  std::vector<std::string> warnings;
  ToolShape s = convert(shape, options, options.field, warnings);
  return {std::move(s), std::move(warnings)};
}

Pose pose_from_bullet(const btTransform& t) {
  const btQuaternion q = t.getRotation();
  const Eigen::Quaterniond qd(static_cast<double>(q.w()), static_cast<double>(q.x()), static_cast<double>(q.y()),
                              static_cast<double>(q.z()));
  return make_pose(vec(t.getOrigin()), qd);
}

btTransform pose_to_bullet(const Pose& pose) {
  const Eigen::Quaterniond q(pose.linear());
  const Eigen::Vector3d o = pose.translation();
  return btTransform(btQuaternion(static_cast<btScalar>(q.x()), static_cast<btScalar>(q.y()),
                                  static_cast<btScalar>(q.z()), static_cast<btScalar>(q.w())),
                     btVector3(static_cast<btScalar>(o.x()), static_cast<btScalar>(o.y()), static_cast<btScalar>(o.z())));
}

}  // namespace organbem
