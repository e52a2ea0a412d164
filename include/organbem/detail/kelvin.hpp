#pragma once
/// @file Kelvin fundamental solutions of 3-D linear elastostatics in (G, nu), valid for -1 < nu <= 0.5.
#include <Eigen/Core>

namespace organbem {

/// Displacement kernel u*_lk(x, y) = [(3-4nu) d_lk + r_l r_k] / (16 pi G (1-nu) r), r = y - x (m/N).
Eigen::Matrix3d kelvin_displacement(const Eigen::Vector3d& x, const Eigen::Vector3d& y, double shear_modulus,
                                    double poisson_ratio);

/// Traction kernel p*_lk(x, y) on a surface with outward normal n at y (1/m^2); no 1/(1-2nu) factor.
Eigen::Matrix3d kelvin_traction(const Eigen::Vector3d& x, const Eigen::Vector3d& y, const Eigen::Vector3d& n,
                                double poisson_ratio);

}  // namespace organbem
