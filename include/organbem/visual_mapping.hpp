#pragma once
/// @file A visual mesh bound to the physics surface (issue 12 §2; SOFA's BarycentricMapping, iMSTK's geometry maps):
/// every visual vertex is tied to its closest point on a physics triangle (barycentric weights) and keeps its offset
/// from that point in the triangle's own frame, so it follows the physics displacement exactly under rigid motions and
/// to first order under deformation.
#include <vector>

#include <Eigen/Core>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// One visual vertex: its physics triangle, the barycentric weights of its closest point there, and its offset from
/// that point in the triangle's frame (edge 0-1, in-plane perpendicular, face normal; m).
struct VisualBinding {
  int triangle = -1;                                   ///< Physics triangle index.
  Eigen::Vector3d weights = Eigen::Vector3d::Zero();   ///< Barycentric weights of corners 0, 1, 2 (sum 1, >= 0).
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();    ///< Offset in the triangle frame (m).
};

/// The binding of every vertex of a visual mesh (built once; immutable and shareable).
struct VisualMapping {
  std::vector<VisualBinding> bindings;  ///< One per visual vertex, in order.
  double max_offset = 0.0;              ///< Largest |offset| (m): the visual mesh's distance from the physics one.
};

/// Binds every visual point (#P by 3, m) to the closest point of the physics surface (exact point-triangle distance
/// over a uniform grid of the triangles). Throws Error ("visual_mapping: ...") for a physics mesh without triangles,
/// with out-of-range indices, non-finite or degenerate (zero-area) triangles, or a non-finite visual point.
VisualMapping bind_visual(const SurfaceMesh& physics, const Vertices& visual_points);

/// Visual vertex positions (#P by 3, m) for the physics vertex displacements (#V by 3, m): the bound point moved with
/// its triangle, plus the offset in the deformed triangle's frame. O(P). Throws Error on a size mismatch.
Vertices map_visual(const SurfaceMesh& physics, const VisualMapping& mapping, const Vertices& physics_displacement);

}  // namespace organbem
