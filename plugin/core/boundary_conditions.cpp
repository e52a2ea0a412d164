/// @file Total per-triangle traction of a static load case.
#include "organbem/boundary_conditions.hpp"

#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "organbem/error.hpp"

namespace organbem {

Eigen::Matrix<double, Eigen::Dynamic, 3> load_traction(const SurfaceMesh& mesh, const SurfaceLoad& load) {
  const Eigen::Index f_count = mesh.triangles.rows();
  Eigen::Matrix<double, Eigen::Dynamic, 3> total = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(f_count, 3);
  if (load.traction.rows() != 0) {
    if (load.traction.rows() != f_count) {
      throw Error("load '" + load.name + "': traction has " + std::to_string(load.traction.rows()) +
                  " rows, the mesh has " + std::to_string(f_count) + " triangles");
    }
    total = load.traction;
  }
  if (load.pressure.size() != 0) {
    if (load.pressure.size() != f_count) {
      throw Error("load '" + load.name + "': pressure has " + std::to_string(load.pressure.size()) +
                  " entries, the mesh has " + std::to_string(f_count) + " triangles");
    }
    for (Eigen::Index f = 0; f < f_count; ++f) {
      const double p = load.pressure[f];
      if (p == 0.0) continue;
      const Eigen::Vector3d v0 = mesh.vertices.row(mesh.triangles(f, 0)).transpose();
      const Eigen::Vector3d v1 = mesh.vertices.row(mesh.triangles(f, 1)).transpose();
      const Eigen::Vector3d v2 = mesh.vertices.row(mesh.triangles(f, 2)).transpose();
      const Eigen::Vector3d normal = (v1 - v0).cross(v2 - v0);
      const double length = normal.norm();
      if (!(length > 0.0)) continue;
      const double scale = p / length;  // overflows for p near the largest double on a small triangle
      if (std::isfinite(scale)) {
        total.row(f) -= scale * normal.transpose();
      } else {
        total.row(f) -= p * (normal / length).transpose();
      }
    }
  }
  return total;
}

}  // namespace organbem
