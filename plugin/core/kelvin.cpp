#include "organbem/detail/kelvin.hpp"

#include <cmath>
#include <numbers>

namespace organbem {

Eigen::Matrix3d kelvin_displacement(const Eigen::Vector3d& x, const Eigen::Vector3d& y, double shear_modulus,
                                    double poisson_ratio) {
  const Eigen::Vector3d d = y - x;
  const double r = d.norm();
  const Eigen::Vector3d rh = d / r;
  const double c = 1.0 / (16.0 * std::numbers::pi * shear_modulus * (1.0 - poisson_ratio) * r);
  return c * ((3.0 - 4.0 * poisson_ratio) * Eigen::Matrix3d::Identity() + rh * rh.transpose());
}

Eigen::Matrix3d kelvin_traction(const Eigen::Vector3d& x, const Eigen::Vector3d& y, const Eigen::Vector3d& n,
                                double poisson_ratio) {
  const Eigen::Vector3d d = y - x;
  const double r = d.norm();
  const Eigen::Vector3d rh = d / r;
  const double drdn = rh.dot(n);
  const double a = 1.0 - 2.0 * poisson_ratio;
  const double c = -1.0 / (8.0 * std::numbers::pi * (1.0 - poisson_ratio) * r * r);
  return c * (drdn * (a * Eigen::Matrix3d::Identity() + 3.0 * rh * rh.transpose()) -
              a * (rh * n.transpose() - n * rh.transpose()));
}

}  // namespace organbem
