#pragma once
// Internal helpers on mesh connectivity and geometry shared by the core sources (not installed).
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Triangles incident to each vertex in CSR form.
struct VertexTriangles {
  std::vector<int> offset;     ///< #V + 1.
  std::vector<int> triangles;  ///< Incident triangle indices, ascending per vertex.
};

/// Builds vertex -> incident triangles.
VertexTriangles vertex_triangles(const SurfaceMesh& mesh);

/// #F by 3 unit normals ((v1-v0) x (v2-v0) normalised).
Eigen::MatrixX3d triangle_normals(const SurfaceMesh& mesh);

/// #F areas.
Eigen::VectorXd triangle_areas(const SurfaceMesh& mesh);

}  // namespace organbem
