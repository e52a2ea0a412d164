#pragma once
/// @file Result of a static solve: nodal displacement and traction, applied and reaction forces.
#include <string>

#include <Eigen/Core>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Static solution on the geometric vertices.
struct StaticSolution {
  std::string name;              ///< Load-case name.
  Vertices displacement;         ///< #V by 3 displacement (m).
  Vertices traction;             ///< #V by 3 traction (Pa); area-weighted mean of the incident triangles' corner values.
  Eigen::Vector3d applied_force = Eigen::Vector3d::Zero();   ///< Integral of the known traction (N).
  Eigen::Vector3d reaction_force = Eigen::Vector3d::Zero();  ///< Integral of the traction on fixed vertices (N).
  double applied_magnitude = 0.0;   ///< Integral of |known traction| (N), the scale of the residual.
  double reaction_magnitude = 0.0;  ///< Integral of |traction| on fixed vertices (N).
  double solve_seconds = 0.0;    ///< Wall time of this solve (s).
  /// applied + reaction (N); zero in exact equilibrium.
  Eigen::Vector3d residual() const { return applied_force + reaction_force; }
  /// |residual| relative to the larger of the applied and reaction magnitudes (0 when both vanish).
  double residual_ratio() const {
    const double scale = applied_magnitude > reaction_magnitude ? applied_magnitude : reaction_magnitude;
    return scale > 0.0 ? residual().norm() / scale : 0.0;
  }
};

}  // namespace organbem
