#pragma once
/// @file A visual mesh bound to the physics surface (issue 12 §2; SOFA's BarycentricMapping, iMSTK's geometry maps):
/// every visual vertex is tied to its closest point on a physics triangle (barycentric weights) and keeps its offset
/// from that point in the triangle's own frame, so it follows the physics displacement exactly under rigid motions and
/// to first order under deformation.
#include <cstddef>
#include <span>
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
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   ///< Rest unit normal in the triangle frame (-); the face
                                                       ///< normal (0, 0, 1) unless bound with the visual triangles.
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

/// As bind_visual(physics, visual.vertices), and each binding keeps the visual mesh's own rest vertex normal
/// (area-weighted over its triangles; the face normal for a vertex of no triangle) for map_visual_into's normals.
/// Throws Error as bind_visual does, or for a visual triangle with an out-of-range index.
VisualMapping bind_visual(const SurfaceMesh& physics, const SurfaceMesh& visual);

/// Visual vertex positions (#P by 3, m) for the physics vertex displacements (#V by 3, m): the bound point moved with
/// its triangle, plus the offset in the deformed triangle's frame. O(P). Throws Error on a size mismatch.
Vertices map_visual(const SurfaceMesh& physics, const VisualMapping& mapping, const Vertices& physics_displacement);

/// The per-frame form of map_visual for a renderer: writes the visual positions (m) into the caller's `positions`
/// (#P by 3, sized once by the caller) and, when `normals` is not null, the unit normals (#P by 3: each binding's rest
/// normal turned with its deformed triangle's frame). O(P + #F): each physics triangle's deformed frame once, in a
/// thread-local buffer that allocates only the first time a thread maps a physics mesh this large. Equal to
/// map_visual. Throws Error (nothing written) on a size mismatch or a binding naming no triangle of `physics`.
void map_visual_into(const SurfaceMesh& physics, const VisualMapping& mapping, const Vertices& physics_displacement,
                     Vertices& positions, Vertices* normals = nullptr);

/// As map_visual_into into interleaved float buffers (a GPU vertex buffer): vertex v's x, y, z at [3 v, 3 v + 3) of
/// `positions` (m) and of `normals` (unit; left alone when empty). Throws Error unless each non-empty span holds
/// 3 #P floats, or for a binding naming no triangle of `physics` (nothing written).
void map_visual_into(const SurfaceMesh& physics, const VisualMapping& mapping, const Vertices& physics_displacement,
                     std::span<float> positions, std::span<float> normals = {});

}  // namespace organbem
