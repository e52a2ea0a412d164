#pragma once
/// @file Region selectors that pick vertices and triangles of a mesh (scene `fixed`, `loads`, `loadable`).
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// A selector tree: box, sphere, half-space, explicit vertex list, negation, or union of children.
struct Region {
  /// Which selector this node is.
  enum class Kind { kBox, kSphere, kHalfSpace, kVertices, kNot, kUnion };
  Kind kind = Kind::kUnion;          ///< Selector kind; an empty union selects nothing.
  Eigen::Vector3d a = Eigen::Vector3d::Zero();  ///< box min, sphere center, half-space point (m).
  Eigen::Vector3d b = Eigen::Vector3d::Zero();  ///< box max, half-space normal (any length > 0).
  double radius = 0.0;               ///< sphere radius (m).
  std::vector<int> vertex_ids;       ///< kVertices: zero-based vertex indices (sorted, unique).
  std::vector<Region> children;      ///< kNot: exactly one child; kUnion: any number.
};

/// True if the point lies inside a geometric selector (boundary included); vertex lists use `vertex` (-1: not a vertex).
bool region_contains(const Region& region, const Eigen::Vector3d& point, int vertex = -1);

/// #V flags: vertices inside the region.
std::vector<char> select_vertices(const Region& region, const SurfaceMesh& mesh);

/// #F flags: triangles whose centroid lies inside (vertex lists: all three corners listed).
std::vector<char> select_triangles(const Region& region, const SurfaceMesh& mesh);

}  // namespace organbem
