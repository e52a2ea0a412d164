#pragma once
/// @file Boundary conditions and static load cases of an organ.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Prescribed-displacement part of the boundary: every other vertex is traction-specified.
struct BoundaryConditions {
  std::vector<char> fixed;  ///< #V flags: 1 = displacement prescribed at this vertex.
  Vertices displacement;    ///< #V by 3 prescribed displacement (m) of fixed vertices; empty means zero.
};

/// One static load case: a known traction on each triangle (zero where unloaded).
struct SurfaceLoad {
  std::string name;  ///< Load-case name (output folder name).
  Eigen::Matrix<double, Eigen::Dynamic, 3> traction;  ///< #F by 3 traction vector (Pa); empty means zero.
  Eigen::VectorXd pressure;  ///< #F pressure (Pa) acting along the inward normal; empty means zero.
};

/// Per-triangle total traction of a load, traction - pressure * n (Pa), #F by 3.
Eigen::Matrix<double, Eigen::Dynamic, 3> load_traction(const SurfaceMesh& mesh, const SurfaceLoad& load);

}  // namespace organbem
