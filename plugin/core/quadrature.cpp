#include "organbem/quadrature.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include "organbem/detail/range_error.hpp"

namespace organbem {

namespace {

// Legendre polynomial P_n(x) and its derivative by the three-term recurrence.
void legendre(int n, double x, double& p, double& dp) {
  double p0 = 1.0, p1 = x;
  for (int k = 2; k <= n; ++k) {
    const double p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
    p0 = p1;
    p1 = p2;
  }
  if (n == 0) p1 = 1.0;
  p = p1;
  dp = n * (x * p1 - p0) / (x * x - 1.0);
}

}  // namespace

void gauss_legendre_01(int n, std::vector<double>& nodes, std::vector<double>& weights) {
  if (n < 1 || n > 20) throw Error("quadrature: order must be in 1..20, got " + std::to_string(n));
  nodes.assign(n, 0.0);
  weights.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    double x = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));  // Newton from the asymptotic root
    double p = 0.0, dp = 1.0;
    for (int iter = 0; iter < 100; ++iter) {
      legendre(n, x, p, dp);
      const double dx = p / dp;
      x -= dx;
      if (std::abs(dx) < 1e-16) break;
    }
    legendre(n, x, p, dp);
    nodes[i] = 0.5 * (1.0 - x);
    weights[i] = 1.0 / ((1.0 - x * x) * dp * dp);  // 2/((1-x^2)P'^2) halved for [0, 1]
  }
}

TriangleRule collapsed_gauss_rule(int n) {
  std::vector<double> t, w;
  gauss_legendre_01(n, t, w);
  TriangleRule rule;
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      const double u = t[a], v = t[b];
      rule.points.emplace_back(u * (1.0 - v), u * v);
      rule.weights.push_back(w[a] * w[b] * u);
    }
  }
  return rule;
}

TriangleRule triangle_rule(int n) {
  if (n < 1 || n > 20) throw Error("quadrature: order must be in 1..20, got " + std::to_string(n));
  TriangleRule r;
  auto orbit = [&r](double a, double w) {  // the three points (a, a, 1 - 2a) with weight w (of area 1/2 in total)
    r.points.emplace_back(a, a);
    r.points.emplace_back(a, 1.0 - 2.0 * a);
    r.points.emplace_back(1.0 - 2.0 * a, a);
    for (int i = 0; i < 3; ++i) r.weights.push_back(0.5 * w);
  };
  switch (n) {
    case 1:  // centroid, degree 1
      r.points.emplace_back(1.0 / 3.0, 1.0 / 3.0);
      r.weights.push_back(0.5);
      return r;
    case 2:  // degree 2, interior 3-point rule
      orbit(1.0 / 6.0, 1.0 / 3.0);
      return r;
    case 3:  // degree 4, Dunavant's 6-point rule
      orbit(0.445948490915965, 0.223381589678011);
      orbit(0.091576213509771, 0.109951743655322);
      return r;
    default:
      return collapsed_gauss_rule(n);
  }
}

TriangleRule duffy_rule(int n) {
  // The collapsed map (L1, L2) = (u(1-v), uv) sends the edge u = 0 to vertex 0; its Jacobian u cancels a 1/r there.
  return collapsed_gauss_rule(n);
}

void validate_quadrature(const QuadratureOptions& q) {
  // "quadrature.NAME: RULE[, got VALUE]"; the scene parser reports the same rule at the value's line and column.
  const auto refuse = [](const char* name, const char* rule, const std::string& got) {
    const std::string field = std::string("quadrature.") + name;
    throw RangeError(field, rule, field + ": " + rule + got);
  };
  const auto order = [&](int v, const char* name) {
    if (v < 1 || v > 20) refuse(name, "must be in 1..20", ", got " + std::to_string(v));
  };
  order(q.near_order, "near_order");
  order(q.far_order, "far_order");
  order(q.singular_order, "singular_order");
  if (!(q.far_ratio > 0.0) || !std::isfinite(q.far_ratio)) refuse("far_ratio", "must be a positive number", "");
  if (!(q.subdivide_ratio >= 0.0) || !std::isfinite(q.subdivide_ratio))
    refuse("subdivide_ratio", "must be a number >= 0", "");
  if (q.lump_ratio && (!(*q.lump_ratio > 0.0) || !std::isfinite(*q.lump_ratio)))
    refuse("lump_ratio", "must be a positive number (leave it unset never to lump)", "");
  if (q.max_depth < 0 || q.max_depth > 12)
    refuse("max_depth", "must be in 0..12", ", got " + std::to_string(q.max_depth));
}

}  // namespace organbem
