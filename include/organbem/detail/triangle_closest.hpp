#pragma once
// Internal: closest points on a triangle (Ericson, Real-Time Collision Detection, 5.1.5 and 5.1.9), shared by the
// visual mapping, the face contacts, the convex-hull tool distance and prepare-mesh's Hausdorff distance.
#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace organbem::detail {

/// Closest point of triangle abc to p as barycentric weights (>= 0, sum 1).
inline Eigen::Vector3d closest_weights(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c) {
  // Ericson's regions in his order: corner a; corner b, edge ab; corner c, edge ac (the b tests with b and c
  // swapped, so one loop); edge bc; the interior. Names as his: d1 = ab.ap, d2 = ac.ap, d3 = ab.bp, d4 = ac.bp,
  // d5 = ab.cp, d6 = ac.cp; vc and vb are the edge tests of ab and ac.
  const Eigen::Vector3d edge[2] = {b - a, c - a}, ap = p - a;
  const double da[2] = {edge[0].dot(ap), edge[1].dot(ap)};  // d1, d2
  if (da[0] <= 0 && da[1] <= 0) return {1, 0, 0};
  const Eigen::Vector3d corner_p[2] = {p - b, p - c};
  double own[2], other[2], side[2];  // b: d3, d4, vc; c: d6, d5, vb
  for (int k = 0; k < 2; ++k) {
    own[k] = edge[k].dot(corner_p[k]);
    other[k] = edge[1 - k].dot(corner_p[k]);
    if (own[k] >= 0 && other[k] <= own[k]) return k == 0 ? Eigen::Vector3d(0, 1, 0) : Eigen::Vector3d(0, 0, 1);
    side[k] = da[k] * other[k] - own[k] * da[1 - k];
    if (side[k] <= 0 && da[k] >= 0 && own[k] <= 0) {
      const double t = da[k] / (da[k] - own[k]);
      return k == 0 ? Eigen::Vector3d(1 - t, t, 0) : Eigen::Vector3d(1 - t, 0, t);
    }
  }
  const double d3 = own[0], d4 = other[0], d5 = other[1], d6 = own[1], vc = side[0], vb = side[1];
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double den = va + vb + vc;
  if (!(std::abs(den) > 0)) {  // a degenerate (zero-area) triangle: the nearest corner
    const double sa = ap.squaredNorm(), sb = corner_p[0].squaredNorm(), sc = corner_p[1].squaredNorm();
    return sa <= sb && sa <= sc ? Eigen::Vector3d(1, 0, 0) : (sb <= sc ? Eigen::Vector3d(0, 1, 0) : Eigen::Vector3d(0, 0, 1));
  }
  const double v = vb / den, w = vc / den;
  return {1 - v - w, v, w};
}

/// Closest point of triangle abc to p (m): closest_weights applied to the corners.
inline Eigen::Vector3d closest_point(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                     const Eigen::Vector3d& c) {
  const Eigen::Vector3d w = closest_weights(p, a, b, c);
  return w[0] * a + w[1] * b + w[2] * c;
}

/// Closest points of segments p0-p1 and q0-q1: parameters s, t in [0, 1] (Ericson 5.1.9, degenerate segments too).
inline void closest_segment_params(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                                   const Eigen::Vector3d& q1, double& s, double& t) {
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double kTiny = 1e-300;
  if (a <= kTiny && e <= kTiny) {
    s = t = 0.0;
    return;
  }
  if (a <= kTiny) {
    s = 0.0;
    t = std::clamp(f / e, 0.0, 1.0);
    return;
  }
  const double c = d1.dot(r);
  if (e <= kTiny) {
    t = 0.0;
    s = std::clamp(-c / a, 0.0, 1.0);
    return;
  }
  const double b = d1.dot(d2), denom = a * e - b * b;
  s = denom > 0.0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  t = (b * s + f) / e;
  if (t < 0.0) {
    t = 0.0;
    s = std::clamp(-c / a, 0.0, 1.0);
  } else if (t > 1.0) {
    t = 1.0;
    s = std::clamp((b - c) / a, 0.0, 1.0);
  }
}

}  // namespace organbem::detail
