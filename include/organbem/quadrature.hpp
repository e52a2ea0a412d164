#pragma once
/// @file Quadrature settings and rules for the boundary integrals.
#include <optional>
#include <vector>

#include <Eigen/Core>

namespace organbem {

/// Quadrature settings; all part of a model's cache key.
struct QuadratureOptions {
  int near_order = 4;             ///< Rule order n for near elements: exact to degree 2n-2 (triangle_rule, 1..20).
  int far_order = 2;              ///< Rule order n for elements farther than far_ratio sizes (1..20).
  double far_ratio = 4.0;         ///< distance / element size above which far_order is used.
  double subdivide_ratio = 1.5;   ///< distance / size below which an element is split in four.
  int max_depth = 7;              ///< Maximum number of subdivision levels.
  int singular_order = 8;         ///< Points per direction of the Duffy rule on elements containing the collocation point.
  std::optional<double> lump_ratio;  ///< distance / size (> 0) beyond which an element is lumped onto its vertices; unset: never.
};

/// A rule on the reference triangle: barycentric (L1, L2) of each point and weights summing to 1/2.
struct TriangleRule {
  std::vector<Eigen::Vector2d> points;  ///< (L1, L2); L0 = 1 - L1 - L2.
  std::vector<double> weights;          ///< Sum to 1/2 (area of the reference triangle).
};

/// Collapsed (Duffy) Gauss-Legendre rule with n*n points, exact for polynomials of degree 2n-2; throws Error if n not in 1..20.
TriangleRule collapsed_gauss_rule(int n);

/// The cheapest rule exact to degree 2n-2, like collapsed_gauss_rule(n): symmetric 1, 3 and 6-point rules for n = 1..3
/// (Strang & Fix 1973; Dunavant 1985), the collapsed rule above; throws Error if n not in 1..20.
TriangleRule triangle_rule(int n);

/// Duffy rule for a 1/r singularity at reference vertex (0,0): n*n points, weights include the Duffy Jacobian.
TriangleRule duffy_rule(int n);

/// Gauss-Legendre nodes and weights on [0, 1]; throws Error if n not in 1..20.
void gauss_legendre_01(int n, std::vector<double>& nodes, std::vector<double>& weights);

/// Throws Error naming the field if a setting is out of range.
void validate_quadrature(const QuadratureOptions& options);

}  // namespace organbem
