#include "mesh_topology.hpp"

namespace organbem {

VertexTriangles vertex_triangles(const SurfaceMesh& mesh) {
  const int nv = static_cast<int>(mesh.vertices.rows());
  const int nf = static_cast<int>(mesh.triangles.rows());
  VertexTriangles adj;
  adj.offset.assign(nv + 1, 0);
  for (int t = 0; t < nf; ++t)
    for (int k = 0; k < 3; ++k) ++adj.offset[mesh.triangles(t, k) + 1];
  for (int v = 0; v < nv; ++v) adj.offset[v + 1] += adj.offset[v];
  adj.triangles.resize(adj.offset[nv]);
  std::vector<int> fill(adj.offset.begin(), adj.offset.end() - 1);
  for (int t = 0; t < nf; ++t)
    for (int k = 0; k < 3; ++k) adj.triangles[fill[mesh.triangles(t, k)]++] = t;
  return adj;
}

Eigen::MatrixX3d triangle_normals(const SurfaceMesh& mesh) {
  Eigen::MatrixX3d n(mesh.triangles.rows(), 3);
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(t, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.triangles(t, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.triangles(t, 2));
    n.row(t) = (b - a).cross(c - a).normalized();
  }
  return n;
}

Eigen::VectorXd triangle_areas(const SurfaceMesh& mesh) {
  Eigen::VectorXd area(mesh.triangles.rows());
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(t, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.triangles(t, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.triangles(t, 2));
    area[t] = 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

}  // namespace organbem
