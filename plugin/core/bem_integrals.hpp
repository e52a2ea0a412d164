#pragma once
// Internal: element integrals of the Kelvin kernels against linear shape functions (G = 1, scaled units).
#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "organbem/quadrature.hpp"

namespace organbem {

/// A quadrature point of an element's top-level rule: position, weight (with 2A) and shape-function values.
struct QuadPoint {
  double y[3];   ///< Position.
  double wn[4];  ///< Weight (with the area Jacobian) times each linear shape function at y; last lane 0.
};

/// A flat triangle: corners, unit outward normal, area, longest edge and centroid.
struct ElementGeometry {
  std::array<Eigen::Vector3d, 3> p;  ///< Corners.
  Eigen::Vector3d n;                 ///< Unit outward normal.
  double area = 0.0;                 ///< Area.
  double size = 0.0;                 ///< Longest edge.
  Eigen::Vector3d centroid;          ///< Centroid.
  std::vector<QuadPoint> far_points;   ///< far rule mapped onto the element (filled by prepare_element).
  std::vector<QuadPoint> near_points;  ///< near rule mapped onto the element.
};

/// h[k] = integral of p* N_k, g[k] = integral of u* N_k over one element (row-major 3x3 blocks, row = load direction).
struct ElementIntegrals {
  double h[3][9];  ///< Traction kernel moments per corner.
  double g[3][9];  ///< Displacement kernel moments per corner.
};

/// Rules prepared once per model.
struct IntegrationRules {
  QuadratureOptions options;  ///< Settings.
  TriangleRule near_rule;     ///< near_order rule.
  TriangleRule far_rule;      ///< far_order rule.
  TriangleRule singular_rule; ///< Duffy rule.
  double poisson_ratio = 0.3; ///< nu.
};

/// Point kernels in scaled units (G = 1), row-major 3x3: used by the vertex-lumped far field.
struct KernelPair {
  double cu, cp, a, b;  ///< u* scale, p* scale, 1 - 2nu, 3 - 4nu.
  /// Constants for Poisson ratio nu.
  explicit KernelPair(double nu);
  /// u*(x, y).
  void displacement(const Eigen::Vector3d& x, const Eigen::Vector3d& y, double* out) const;
  /// p*(x, y) for the (not necessarily unit) normal n; linear in n.
  void traction(const Eigen::Vector3d& x, const Eigen::Vector3d& y, const Eigen::Vector3d& n, double* out) const;
};

/// Prepares the rules.
IntegrationRules make_integration_rules(const QuadratureOptions& options, double poisson_ratio);

/// Element geometry from three corners.
ElementGeometry make_element(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// Maps the far and near rules onto the element once, so that the assembly loop only evaluates kernels.
void prepare_element(ElementGeometry& e, const IntegrationRules& rules);

/// Integrals for a collocation point x outside the element (adaptive subdivision when near).
void integrate_regular(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                       ElementIntegrals& out);

/// Far-field moments of one collocation point, summed per destination instead of per element: the element integrals
/// are linear in the quadrature weights, so the far elements around a vertex can share one finalisation and one
/// scatter. h: 12 moments per vertex (b, b r r^T, pad, (r x n) / r^2, pad), g: 8 per G slot (1/r, r r^T / r, pad) (a traction node or a group of load columns); see
/// accumulate_far_points and finalize_far_h / finalize_far_g.
struct FarMoments {
  std::vector<double> h;  ///< 12 #V.
  std::vector<double> g;  ///< 8 #slots.
};

/// Adds the points `pts` (e.far_points or e.near_points) of element e (corner vertices v, G slots s; -1 = none) seen
/// from x to the moments.
void accumulate_far_points(const Eigen::Vector3d& x, const ElementGeometry& e, const std::vector<QuadPoint>& pts,
                           const int v[3], const int s[3], FarMoments& m);

/// Adds the adaptively subdivided element e (x near it, not on it) to the moments: the subdivision of
/// integrate_regular, with the leaves summed per vertex / slot.
void accumulate_subdivided_points(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                                  const int v[3], const int s[3], FarMoments& m);

/// The far-rule points of all elements, four consecutive elements per block with element 4b + l in lane l (the
/// last block's missing lanes repeat its last element): per block the normals n[3][4], then per point y[3][4] and
/// the weight times each corner's shape function w[3][4].
struct FarBlocks {
  int points = 0;            ///< Far-rule points per element.
  int blocks = 0;            ///< ceil(#F / 4).
  std::vector<double> data;  ///< blocks * stride() values.
  /// Doubles per block.
  int stride() const { return 12 + 24 * points; }
};

/// Lays out the far-rule points of prepared elements in blocks.
FarBlocks make_far_blocks(const std::vector<ElementGeometry>& elements);

/// Adds the far-rule integrals of block b's elements whose lane bit is set in `lanes` to the moments; v and s hold
/// each lane's corner vertices and G slots (12 values each, lane-major; slot -1 = none). Lanes not set are computed
/// and discarded (they may contain x).
void accumulate_far_block(const Eigen::Vector3d& x, const FarBlocks& blocks, int b, unsigned lanes, const int* v,
                          const int* s, FarMoments& m);

/// The 3x3 h block (row-major) of one vertex's accumulated moments.
void finalize_far_h(const KernelPair& kc, const double* moments, double h[9]);

/// The 3x3 g block (row-major) of one slot's accumulated moments.
void finalize_far_g(const KernelPair& kc, const double* moments, double g[9]);

/// Integrals for x on the element (barycentric bx): h[k] holds the regularised integral of p* (N_k - N_k(x)).
void integrate_singular(const Eigen::Vector3d& x, const Eigen::Vector3d& bx, const ElementGeometry& e,
                        const IntegrationRules& rules, ElementIntegrals& out);

/// Only the g part for x outside the element (used for known-traction right-hand sides).
void integrate_regular_g(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                         double g[3][9]);

}  // namespace organbem
