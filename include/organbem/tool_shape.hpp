#pragma once
/// @file Rigid tool (instrument) shapes in the tool's local frame, with exact signed distance, closest surface point
/// and outward normal. Eigen only (no FCL, no Bullet).
///
/// Conventions:
/// - Every shape is described in the tool's LOCAL frame; a Pose (Eigen::Isometry3d) maps local to world:
///   p_world = pose * p_local.
/// - Axial shapes (capsule, cylinder) have their axis along local +z and are centred at the origin.
/// - Box and hull are not centred by the library: box spans [-size/2, size/2]; hull points are used as given.
/// - Signed distance is negative inside the tool, zero on its surface, positive outside (metres).
/// - The normal is the tool's OUTWARD unit surface normal at the closest point (pointing from the tool into the organ
///   for a penetrating organ vertex). For an outside query it equals (p - point)/|p - point|.
/// - `rounding` r >= 0 is a Minkowski sum with a sphere of radius r (Bullet's collision margin): the rounded shape's
///   signed distance is exactly d_core - r and its closest point is core_point + r * normal.
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace organbem {

/// Rigid transform local -> world (rotation + translation; no scaling).
using Pose = Eigen::Isometry3d;

/// Pose from a position and a unit quaternion (normalised here); w, x, y, z order as in Eigen's constructor.
Pose make_pose(const Eigen::Vector3d& position, const Eigen::Quaterniond& orientation = Eigen::Quaterniond::Identity());

/// Signed distance query result.
struct ShapeDistance {
  double distance = 0.0;                              ///< Signed distance (m), negative inside.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    ///< Closest point on the tool surface (query's frame).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< Outward unit tool normal at `point` (query's frame).
};

/// Convex polytope: the hull of the input points, triangulated, outward-oriented.
struct ConvexHull {
  std::vector<Eigen::Vector3d> vertices;          ///< Hull vertices (interior and duplicate input points dropped).
  std::vector<Eigen::Vector3i> triangles;         ///< Indices into vertices, counter-clockwise seen from outside.
  std::vector<Eigen::Vector3d> normals;           ///< Per triangle: outward unit plane normal.
  std::vector<double> offsets;                    ///< Per triangle: plane offset, n . x = offset on the plane.
};

/// Builds the convex hull of `points` (exact incremental hull with a relative tolerance of 1e-10 of the extent;
/// coplanar facets are split into triangles). Throws Error "<field>: ..." for < 4 points, non-finite values or a flat
/// (coplanar) or collinear point set.
ConvexHull compute_convex_hull(const std::vector<Eigen::Vector3d>& points, const std::string& field = "tool.shape.hull.points");

class ToolShape;

/// Child of a compound shape: its shape and its pose in the compound's frame.
struct ToolShapeChild;

/// What a ToolShape is.
enum class ToolShapeKind { kSphere, kCapsule, kCylinder, kBox, kConvexHull, kCompound };

/// Name of a kind, as used in scenes and messages: sphere, capsule, cylinder, box, hull, compound.
const char* tool_shape_kind_name(ToolShapeKind kind);

/// A tool shape (value type). Build it with the static factories; they validate and throw organbem::Error whose
/// message starts with the field, e.g. "tool.shape.sphere.radius: must be > 0 (got -1)". `field` is the prefix
/// naming where the shape came from (e.g. "instruments[0].shape").
class ToolShape {
 public:
  /// Sphere of `radius` centred at the origin.
  static ToolShape sphere(double radius, const std::string& field = "tool.shape");
  /// Capsule: segment from (0,0,-length/2) to (0,0,length/2) swept by `radius`; `length` is the cylindrical part
  /// (caps excluded, >= 0; 0 gives a sphere).
  static ToolShape capsule(double radius, double length, const std::string& field = "tool.shape");
  /// Flat-capped cylinder of `radius`, axis z, z in [-length/2, length/2].
  static ToolShape cylinder(double radius, double length, const std::string& field = "tool.shape");
  /// Box of full extents `size`, centred at the origin, axis-aligned in the local frame.
  static ToolShape box(const Eigen::Vector3d& size, const std::string& field = "tool.shape");
  /// Convex hull of `points` (local frame).
  static ToolShape convex_hull(const std::vector<Eigen::Vector3d>& points, const std::string& field = "tool.shape");
  /// Union of children (each with its pose in this shape's frame); at least one child.
  static ToolShape compound(std::vector<ToolShapeChild> children, const std::string& field = "tool.shape");

  /// This shape inflated by `r` >= 0 (Minkowski sum with a sphere; adds to an existing rounding). For a compound
  /// the rounding is applied to every child.
  ToolShape rounded(double r, const std::string& field = "tool.shape") const;

  ToolShapeKind kind() const { return kind_; }
  double radius() const { return radius_; }                    ///< Sphere, capsule, cylinder (core, without rounding).
  double length() const { return length_; }                    ///< Capsule (cylindrical part), cylinder.
  const Eigen::Vector3d& size() const { return size_; }        ///< Box full extents (core, without rounding).
  const ConvexHull& hull() const { return hull_; }             ///< Convex hull data.
  const std::vector<ToolShapeChild>& children() const { return children_; }  ///< Compound children.
  double rounding() const { return rounding_; }                ///< Minkowski radius (0 unless rounded()).

  /// Exact signed distance, closest surface point and outward normal for a point in the LOCAL frame.
  ///
  /// Primitives: analytic. Hull: inside = max plane distance with the projection onto that plane (exact: the
  /// projection lies on the face); outside = exact closest point over all hull triangles (O(#triangles)).
  /// Compound: the child with the smallest signed distance (exact outside the union and wherever children do not
  /// overlap; inside an overlap it is the deepest child's value, a lower bound of the union's true depth).
  /// Degenerate points (sphere centre, cylinder axis) get a fixed, documented normal choice (+z / +x).
  ShapeDistance local_distance(const Eigen::Vector3d& p) const;

  /// Same in world coordinates: `p` and the result are world-frame, `pose` maps the tool's local frame to world.
  ShapeDistance distance(const Pose& pose, const Eigen::Vector3d& p) const;

  /// Signed distance only (world frame).
  double signed_distance(const Pose& pose, const Eigen::Vector3d& p) const { return distance(pose, p).distance; }

  /// True if the world point is inside or on the tool (signed distance <= tolerance).
  bool contains(const Pose& pose, const Eigen::Vector3d& p, double tolerance = 0.0) const {
    return signed_distance(pose, p) <= tolerance;
  }

  /// Axis-aligned bounds in the local frame (rounding included).
  Eigen::AlignedBox3d local_bounds() const;

  /// Axis-aligned world bounds of the posed shape (exact for sphere; tight or conservative otherwise).
  Eigen::AlignedBox3d world_bounds(const Pose& pose) const;

  /// One-line description, e.g. "capsule(radius=0.005, length=0.02)".
  std::string describe() const;

 private:
  /// A sphere, capsule or cylinder of checked radius and length (m).
  static ToolShape round_shape(ToolShapeKind kind, double radius, double length);
  ToolShape() = default;
  ShapeDistance core_distance(const Eigen::Vector3d& p) const;

  ToolShapeKind kind_ = ToolShapeKind::kSphere;
  double radius_ = 0.0;
  double length_ = 0.0;
  Eigen::Vector3d size_ = Eigen::Vector3d::Zero();
  ConvexHull hull_;
  std::vector<ToolShapeChild> children_;
  double rounding_ = 0.0;
};

struct ToolShapeChild {
  Pose pose;        ///< Child frame -> compound frame.
  ToolShape shape;  ///< Child shape (in its own frame).
};

}  // namespace organbem
