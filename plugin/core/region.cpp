/// @file Region selectors: point / vertex / triangle membership tests.
#include "organbem/region.hpp"

#include <algorithm>

namespace organbem {
namespace {

bool listed(const Region& region, int vertex) {
  return vertex >= 0 && std::binary_search(region.vertex_ids.begin(), region.vertex_ids.end(), vertex);
}

/// Triangle membership: geometric selectors test the centroid, vertex lists need all three corners.
bool triangle_in(const Region& region, const Eigen::Vector3d& centroid, const int corners[3]) {
  switch (region.kind) {
    case Region::Kind::kVertices:
      return listed(region, corners[0]) && listed(region, corners[1]) && listed(region, corners[2]);
    case Region::Kind::kNot:
      return region.children.size() == 1 && !triangle_in(region.children.front(), centroid, corners);
    case Region::Kind::kUnion:
      for (const Region& child : region.children) {
        if (triangle_in(child, centroid, corners)) return true;
      }
      return false;
    default:
      return region_contains(region, centroid, -1);
  }
}

}  // namespace

bool region_contains(const Region& region, const Eigen::Vector3d& point, int vertex) {
  switch (region.kind) {
    case Region::Kind::kBox:
      return (point.array() >= region.a.array()).all() && (point.array() <= region.b.array()).all();
    case Region::Kind::kSphere:
      return (point - region.a).squaredNorm() <= region.radius * region.radius;
    case Region::Kind::kHalfSpace:
      return (point - region.a).dot(region.b) >= 0.0;
    case Region::Kind::kVertices:
      return listed(region, vertex);
    case Region::Kind::kNot:
      return region.children.size() == 1 && !region_contains(region.children.front(), point, vertex);
    case Region::Kind::kUnion:
      for (const Region& child : region.children) {
        if (region_contains(child, point, vertex)) return true;
      }
      return false;
  }
  return false;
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
