/// @file Region selectors: point / vertex / triangle membership tests.
#include "organbem/region.hpp"

#include <algorithm>

namespace organbem {
namespace {

bool listed(const Region& region, int vertex) {
  return vertex >= 0 && std::binary_search(region.vertex_ids.begin(), region.vertex_ids.end(), vertex);
}

/// Not and union combine their children's answers; every other kind is a leaf, answered by `leaf`.
template <class Leaf>
bool evaluate(const Region& region, const Leaf& leaf) {
  switch (region.kind) {
    case Region::Kind::kNot:
      return region.children.size() == 1 && !evaluate(region.children.front(), leaf);
    case Region::Kind::kUnion:
      for (const Region& child : region.children) {
        if (evaluate(child, leaf)) return true;
      }
      return false;
    default:
      return leaf(region);
  }
}

/// A leaf selector's answer for a point (vertex: its index, -1 for none).
bool leaf_contains(const Region& region, const Eigen::Vector3d& point, int vertex) {
  switch (region.kind) {
    case Region::Kind::kBox:
      return (point.array() >= region.a.array()).all() && (point.array() <= region.b.array()).all();
    case Region::Kind::kSphere:
      return (point - region.a).squaredNorm() <= region.radius * region.radius;
    case Region::Kind::kHalfSpace:
      return (point - region.a).dot(region.b) >= 0.0;
    case Region::Kind::kVertices:
      return listed(region, vertex);
    default:
      return false;
  }
}

/// Triangle membership: geometric selectors test the centroid, vertex lists need all three corners.
bool triangle_in(const Region& region, const Eigen::Vector3d& centroid, const int corners[3]) {
  return evaluate(region, [&](const Region& leaf) {
    return leaf.kind == Region::Kind::kVertices
               ? listed(leaf, corners[0]) && listed(leaf, corners[1]) && listed(leaf, corners[2])
               : leaf_contains(leaf, centroid, -1);
  });
}

}  // namespace

bool region_contains(const Region& region, const Eigen::Vector3d& point, int vertex) {
  return evaluate(region, [&](const Region& leaf) { return leaf_contains(leaf, point, vertex); });
}

std::vector<char> select_vertices(const Region& region, const SurfaceMesh& mesh) {
  const int n = static_cast<int>(mesh.vertices.rows());
  std::vector<char> flags(static_cast<std::size_t>(n), 0);
  for (int v = 0; v < n; ++v) {
    flags[static_cast<std::size_t>(v)] = region_contains(region, mesh.vertices.row(v).transpose(), v) ? 1 : 0;
  }
  return flags;
}

std::vector<char> select_triangles(const Region& region, const SurfaceMesh& mesh) {
  const int n = static_cast<int>(mesh.triangles.rows());
  std::vector<char> flags(static_cast<std::size_t>(n), 0);
  for (int f = 0; f < n; ++f) {
    const int corners[3] = {mesh.triangles(f, 0), mesh.triangles(f, 1), mesh.triangles(f, 2)};
    const Eigen::Vector3d centroid = (mesh.vertices.row(corners[0]) + mesh.vertices.row(corners[1]) +
                                      mesh.vertices.row(corners[2])).transpose() / 3.0;
    flags[static_cast<std::size_t>(f)] = triangle_in(region, centroid, corners) ? 1 : 0;
  }
  return flags;
}

}  // namespace organbem
