#pragma once
/// @file Bullet collision shapes -> organbem::ToolShape (and btTransform <-> Pose), part of organbem::bullet.
///
/// Conventions:
/// - Bullet capsules and cylinders have their axis along local Y by default (X / Z variants via getUpAxis());
///   ToolShape's are along local z. A non-z axis becomes a one-child compound whose child pose maps ToolShape z onto
///   Bullet's axis: Y -> Rx(-90 deg), X -> Ry(+90 deg), Z -> identity. The result is in the Bullet shape's local frame,
///   so the tool pose is simply pose_from_bullet(body.getWorldTransform()).
/// - btCapsuleShape::getHalfHeight() excludes the caps: capsule(radius, 2 * halfHeight). Its margin is its radius:
///   nothing to add.
/// - Margins (BulletMargin::kExact, the default): Bullet collides box, cylinder and convex hull as their core grown by
///   the margin (Minkowski sum with a sphere, i.e. rounded edges). Box and cylinder: core = half extents WITHOUT
///   margin, rounding = margin, so the faces lie at getHalfExtentsWithMargin(). Hull: points = getUnscaledPoints() x
///   getLocalScaling(), rounding = getMargin(): the margin lies OUTSIDE the points (Bullet's default
///   CONVEX_DISTANCE_MARGIN = 0.04 units = 4 cm in metres; a warning is emitted when it exceeds
///   `warn_margin_fraction` of the hull's smallest extent — call setMargin() on the hull).
///   BulletMargin::kIgnore: sharp box / cylinder at the WithMargin extents, hull at its points (margin dropped).
/// - Bullet is single precision unless BT_USE_DOUBLE_PRECISION: every value is widened to double; rotations are
///   re-normalised (via the quaternion) so poses are exact rigid transforms in double.
#include <string>
#include <vector>

#include <LinearMath/btTransform.h>

#include "organbem/tool_shape.hpp"

class btCollisionShape;

namespace organbem {

/// How Bullet's collision margin is represented.
enum class BulletMargin {
  kExact,   ///< Rounded by the margin, exactly the shape Bullet collides (default).
  kIgnore,  ///< Sharp shapes: box / cylinder at their WithMargin extents, hull at its points.
};

/// Conversion options.
struct BulletShapeOptions {
  BulletMargin margin = BulletMargin::kExact;
  double warn_margin_fraction = 0.1;  ///< Warn when a hull margin exceeds this fraction of its smallest extent.
  std::string field = "tool.shape";   ///< Prefix of error messages.
};

/// Result: the shape and human-readable warnings (margins, non-uniform sphere scaling, ...).
struct BulletShapeConversion {
  ToolShape shape;
  std::vector<std::string> warnings;
};

/// Converts btSphereShape, btCapsuleShape(X/Z), btCylinderShape(X/Z), btBoxShape, btConvexHullShape and
/// btCompoundShape (recursively, child transforms applied). Throws Error naming the unsupported shape type, e.g.
/// "tool.shape: unsupported Bullet collision shape 'Cone' (shape type 11); supported: ...".
BulletShapeConversion tool_shape_from_bullet(const btCollisionShape& shape, const BulletShapeOptions& options = {});

/// btTransform (float or double) -> Pose in double, rotation re-normalised.
Pose pose_from_bullet(const btTransform& transform);

/// Pose -> btTransform (narrowed to btScalar).
btTransform pose_to_bullet(const Pose& pose);

}  // namespace organbem
