#include "organbem/detail/bem_layout.hpp"

#include <cmath>
#include <numbers>
#include <numeric>
#include <string>

#include "organbem/error.hpp"
#include "mesh_topology.hpp"

namespace organbem {

namespace {

int find_root(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

}  // namespace

BemLayout make_bem_layout(const SurfaceMesh& mesh, const BoundaryConditions& bc, double feature_angle_deg) {
  const int nv = static_cast<int>(mesh.vertices.rows());
  const int nf = static_cast<int>(mesh.triangles.rows());
  if (static_cast<int>(bc.fixed.size()) != nv)
    throw Error("boundary conditions: fixed has " + std::to_string(bc.fixed.size()) + " flags for " +
                std::to_string(nv) + " vertices");
  const VertexTriangles adj = vertex_triangles(mesh);
  const Eigen::MatrixX3d normals = triangle_normals(mesh);
  const double cos_feature = std::cos(feature_angle_deg * std::numbers::pi / 180.0);

  BemLayout layout;
  layout.vertex_count = nv;
  layout.free_index.assign(nv, -1);
  layout.corner_node.assign(3 * static_cast<size_t>(nf), -1);
  for (int v = 0; v < nv; ++v) {
    if (!bc.fixed[v]) {
      layout.free_index[v] = layout.free_count++;
      CollocationPoint p;
      p.position = mesh.vertices.row(v).transpose();
      p.vertex = v;
      layout.points.push_back(p);
    }
  }
  std::vector<int> parent;
  for (int v = 0; v < nv; ++v) {
    if (!bc.fixed[v]) continue;
    const int begin = adj.offset[v], end = adj.offset[v + 1];
    const int count = end - begin;
    parent.resize(count);
    std::iota(parent.begin(), parent.end(), 0);
    // Two incident triangles are in one smooth group when they share an edge at v with a small dihedral angle.
    for (int a = 0; a < count; ++a) {
      const int ta = adj.triangles[begin + a];
      for (int b = a + 1; b < count; ++b) {
        const int tb = adj.triangles[begin + b];
        int shared = 0;
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j)
            if (mesh.triangles(ta, i) == mesh.triangles(tb, j)) ++shared;
        if (shared < 2) continue;
        if (normals.row(ta).dot(normals.row(tb)) >= cos_feature) parent[find_root(parent, a)] = find_root(parent, b);
      }
    }
    std::vector<int> group_node(count, -1);
    std::vector<int> roots;
    for (int a = 0; a < count; ++a) {
      const int r = find_root(parent, a);
      if (group_node[r] < 0) {
        group_node[r] = static_cast<int>(layout.node_vertex.size());
        layout.node_vertex.push_back(v);
        roots.push_back(r);
      }
    }
    for (int a = 0; a < count; ++a) {
      const int t = adj.triangles[begin + a];
      const int node = group_node[find_root(parent, a)];
      for (int k = 0; k < 3; ++k)
        if (mesh.triangles(t, k) == v) layout.corner_node[3 * t + k] = node;
    }
    if (roots.size() == 1) {
      CollocationPoint p;
      p.position = mesh.vertices.row(v).transpose();
      p.vertex = v;
      layout.points.push_back(p);
      continue;
    }
    // Sharp fixed vertex: one collocation point per group, shifted into the group's triangle with the widest angle at v.
    for (const int r : roots) {
      int best = -1;
      double best_angle = -1.0;
      int best_corner = 0;
      for (int a = 0; a < count; ++a) {
        if (find_root(parent, a) != r) continue;
        const int t = adj.triangles[begin + a];
        int k = 0;
        while (mesh.triangles(t, k) != v) ++k;
        const Eigen::Vector3d p0 = mesh.vertices.row(v);
        const Eigen::Vector3d e1 = Eigen::Vector3d(mesh.vertices.row(mesh.triangles(t, (k + 1) % 3))) - p0;
        const Eigen::Vector3d e2 = Eigen::Vector3d(mesh.vertices.row(mesh.triangles(t, (k + 2) % 3))) - p0;
        const double angle = std::atan2(e1.cross(e2).norm(), e1.dot(e2));
        if (angle > best_angle * (1.0 + 1e-9)) {  // ties (structured meshes) go to the first triangle, whatever the rounding
          best_angle = angle;
          best = t;
          best_corner = k;
        }
      }
      constexpr double kShift = 0.2;  // barycentric weight moved to each of the two other corners
      CollocationPoint p;
      p.triangle = best;
      p.barycentric = Eigen::Vector3d::Constant(kShift);
      p.barycentric[best_corner] = 1.0 - 2.0 * kShift;
      p.position.setZero();
      for (int k = 0; k < 3; ++k) p.position += p.barycentric[k] * mesh.vertices.row(mesh.triangles(best, k)).transpose();
      layout.points.push_back(p);
    }
  }
  return layout;
}

}  // namespace organbem
