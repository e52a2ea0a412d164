#pragma once
/// @file Tool-organ contact detection: the organ's current surface in a refitted FCL BVH, FCL for candidate triangles,
/// exact per-vertex signed distances from ToolShape. FCL stays inside the library (this header does not include it).
///
/// Conventions:
/// - The organ lives in the world frame (its BVH has the identity transform); vertices are rest + displacement (m).
/// - The tool is a ToolShape in its local frame placed by a Pose (local -> world).
/// - VertexContact::distance is the exact signed distance of the vertex to the tool surface: negative = the vertex is
///   inside the tool (penetrating). point/normal are world-frame: the closest tool-surface point and the tool's
///   OUTWARD unit normal there (it points from the tool into the organ at a penetrating vertex; moving the vertex to
///   `point` = vertex - distance * normal resolves the penetration, up to the compound caveat in tool_shape.hpp).
/// - Completeness: every vertex with distance <= margin is reported, whatever FCL says (FCL reports nothing for a tool
///   entirely inside the organ). The vertices are found with the organ BVH (all vertices inside the tool's world AABB
///   grown by max(margin, 0), less the BVH nodes a sphere or capsule provably does not reach within the margin) and
///   evaluated exactly; FCL's traversal skips the nodes out of a sphere's or capsule's reach the same way. In addition, the vertices of every triangle FCL reports as
///   intersecting the tool are reported (flag on_candidate_triangle) even when their distance is > margin: the tool
///   then passes between vertices through a face. Filter by distance for penetrating vertices.
/// - Results are sorted by vertex index and are deterministic.
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "organbem/surface_mesh.hpp"
#include "organbem/tool_shape.hpp"

namespace organbem {

/// One organ vertex near or inside a tool.
struct VertexContact {
  int vertex = -1;                                    ///< Organ vertex index.
  double distance = 0.0;                              ///< Exact signed distance to the tool (m), negative inside.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    ///< Closest point on the tool surface (world, m).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< Tool outward unit normal at `point` (world).
  bool on_candidate_triangle = false;                 ///< The vertex belongs to a triangle FCL reports intersecting.
};

/// Counters and time of one query (for reports and tests).
struct ContactQueryStats {
  int fcl_triangles = 0;        ///< Triangles FCL reported intersecting the tool (all children together, distinct).
  int box_vertices = 0;         ///< Vertices inside the tool's world AABB (grown by the margin) in reachable nodes.
  int evaluated = 0;            ///< Distinct vertices whose exact signed distance was evaluated.
  int penetrating = 0;          ///< Reported vertices with distance < 0.
  int penetrating_off_fcl = 0;  ///< Penetrating vertices on no FCL triangle (e.g. a tool entirely inside).
  bool tool_inside_organ = false;  ///< No vertex penetrates, FCL reports nothing, yet the tool lies inside the organ
                                   ///< surface (ray parity of its centre): it passed through; no vertex constraint.
  double seconds = 0.0;         ///< Wall time of the query.
};

/// A tool shape with its FCL geometry prepared once (FCL shapes for every compound leaf; a rounded box, cylinder or
/// hull gets a conservative FCL shape that contains it). Immutable, cheap to share; build it at load time.
class ToolGeometry {
 public:
  explicit ToolGeometry(ToolShape shape);
  ~ToolGeometry();
  ToolGeometry(const ToolGeometry&);
  ToolGeometry& operator=(const ToolGeometry&);
  ToolGeometry(ToolGeometry&&) noexcept;
  ToolGeometry& operator=(ToolGeometry&&) noexcept;

  const ToolShape& shape() const { return shape_; }
  /// Number of FCL leaf geometries (1 for a primitive, #leaves for a compound).
  int leaf_count() const;

 private:
  friend class OrganCollider;
  struct Impl;
  ToolShape shape_;
  std::shared_ptr<const Impl> impl_;
};

/// The organ's current surface in an FCL BVHModel<AABB<double>>, refitted (never rebuilt) on update.
///
/// Not thread-safe for update(); concurrent const queries are safe.
class OrganCollider {
 public:
  /// Builds the BVH of the rest surface. Throws Error for an empty mesh, out-of-range indices, non-finite vertices
  /// or an FCL build failure.
  explicit OrganCollider(const SurfaceMesh& rest);
  /// Same, with the BVH covering only the flagged triangles (#F flags, e.g. those a tool can load): queries find only
  /// their vertices and a refit costs in proportion to them. Throws Error as above, for a flag count other than #F
  /// or for no flagged triangle.
  OrganCollider(const SurfaceMesh& rest, const std::vector<char>& covered_triangles);
  ~OrganCollider();
  OrganCollider(OrganCollider&&) noexcept;
  OrganCollider& operator=(OrganCollider&&) noexcept;
  OrganCollider(const OrganCollider&) = delete;
  OrganCollider& operator=(const OrganCollider&) = delete;

  /// Current surface = rest + `displacement` (#V by 3, m): replace + refit of the BVH, local and object AABBs
  /// refreshed (nothing to do when the surface is unchanged). Throws Error on a size mismatch, non-finite values or
  /// an FCL error code.
  void update(const Vertices& displacement);
  /// Same with absolute current positions (#V by 3).
  void set_positions(const Vertices& positions);

  const SurfaceMesh& rest() const;            ///< Rest surface.
  const Vertices& positions() const;          ///< Current vertex positions (#V by 3).
  Eigen::AlignedBox3d bounds() const;         ///< Current bounds of the covered surface (the refreshed BVH root box).
  /// True if `p` (world) is inside the current closed surface (ray parity over the BVH, O(log F) typical; over every
  /// triangle, O(F), when the BVH covers only some).
  bool inside(const Eigen::Vector3d& p) const;
  int vertex_count() const;
  int triangle_count() const;
  double last_refit_seconds() const;          ///< Wall time of the last update / set_positions (s).

  /// Vertices near or inside the tool (see the file comment). `margin` (m): also report vertices within this
  /// distance outside the tool (0 = penetrating and touching only).
  std::vector<VertexContact> find_contacts(const ToolGeometry& tool, const Pose& pose, double margin = 0.0,
                                           ContactQueryStats* stats = nullptr) const;
  /// Convenience overload; prepares the FCL geometry on every call (prefer a ToolGeometry in a step loop).
  std::vector<VertexContact> find_contacts(const ToolShape& tool, const Pose& pose, double margin = 0.0,
                                           ContactQueryStats* stats = nullptr) const;

  /// The raw FCL candidate set: sorted distinct indices of triangles FCL reports intersecting the (FCL) tool shape.
  std::vector<int> candidate_triangles(const ToolGeometry& tool, const Pose& pose) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace organbem
