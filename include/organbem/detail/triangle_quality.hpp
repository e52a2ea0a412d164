#pragma once
// Internal: the shape measures of one triangle, shared by check-mesh's statistics and prepare-mesh's quality report.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace organbem::detail {

/// Shape of one triangle: twice its area (m^2), its smallest angle (degrees) and its aspect ratio.
struct TriangleShape {
  double twice_area = 0.0;     ///< |(p1 - p0) x (p2 - p0)| (m^2).
  double min_angle_deg = 0.0;  ///< Smallest interior angle (degrees).
  double aspect = 0.0;         ///< Longest edge over shortest altitude, L^2 / (2 A); infinity for a zero area.
};

/// The shape of triangle (p0, p1, p2). Never throws.
inline TriangleShape triangle_shape(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2) {
  constexpr double kPi = 3.14159265358979323846;
  const Eigen::Vector3d p[3] = {p0, p1, p2};
  TriangleShape s;
  s.twice_area = (p[1] - p[0]).cross(p[2] - p[0]).norm();
  s.min_angle_deg = 180.0;
  double lmax2 = 0.0;
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d e1 = p[(c + 1) % 3] - p[c], e2 = p[(c + 2) % 3] - p[c];
    lmax2 = std::max(lmax2, e1.squaredNorm());
    s.min_angle_deg = std::min(s.min_angle_deg, std::atan2(e1.cross(e2).norm(), e1.dot(e2)) * 180.0 / kPi);
  }
  s.aspect = s.twice_area > 0 ? lmax2 / s.twice_area : std::numeric_limits<double>::infinity();
  return s;
}

}  // namespace organbem::detail
