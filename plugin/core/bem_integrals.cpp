#include "bem_integrals.hpp"

#include <cmath>
#include <cstring>
#include <numbers>

namespace organbem {

IntegrationRules make_integration_rules(const QuadratureOptions& options, double poisson_ratio) {
  validate_quadrature(options);
  IntegrationRules r;
  r.options = options;
  r.near_rule = collapsed_gauss_rule(options.near_order);
  r.far_rule = collapsed_gauss_rule(options.far_order);
  r.singular_rule = duffy_rule(options.singular_order);
  r.poisson_ratio = poisson_ratio;
  return r;
}

ElementGeometry make_element(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  ElementGeometry e;
  e.p = {a, b, c};
  const Eigen::Vector3d cr = (b - a).cross(c - a);
  e.area = 0.5 * cr.norm();
  e.n = cr.normalized();
  e.size = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
  e.centroid = (a + b + c) / 3.0;
  return e;
}

namespace {

struct KernelConstants {
  double cu, cp, a, b;  // u* scale, p* scale, (1-2nu), (3-4nu)
  explicit KernelConstants(double nu)
      : cu(1.0 / (16.0 * std::numbers::pi * (1.0 - nu))),
        cp(-1.0 / (8.0 * std::numbers::pi * (1.0 - nu))),
        a(1.0 - 2.0 * nu),
        b(3.0 - 4.0 * nu) {}
};

// Accumulates w * N_k * kernel at one point; beta are the parent barycentrics of y, shift is subtracted from N_k for h.
template <bool WithH>
inline void accumulate(const KernelConstants& kc, const Eigen::Vector3d& x, const Eigen::Vector3d& y,
                       const Eigen::Vector3d& n, double w, const double beta[3], const double shift[3],
                       ElementIntegrals& out) {
  const double dx = y[0] - x[0], dy = y[1] - x[1], dz = y[2] - x[2];
  const double r2 = dx * dx + dy * dy + dz * dz;
  const double r = std::sqrt(r2);
  const double ir = 1.0 / r;
  const double rh[3] = {dx * ir, dy * ir, dz * ir};
  double U[9];
  const double su = kc.cu * ir * w;
  for (int l = 0; l < 3; ++l)
    for (int k = 0; k < 3; ++k) U[3 * l + k] = su * ((l == k ? kc.b : 0.0) + rh[l] * rh[k]);
  for (int c = 0; c < 3; ++c) {
    const double nk = beta[c];
    for (int i = 0; i < 9; ++i) out.g[c][i] += nk * U[i];
  }
  if constexpr (WithH) {
    const double drdn = rh[0] * n[0] + rh[1] * n[1] + rh[2] * n[2];
    const double sp = kc.cp * ir * ir * w;
    double P[9];
    for (int l = 0; l < 3; ++l)
      for (int k = 0; k < 3; ++k)
        P[3 * l + k] = sp * (drdn * ((l == k ? kc.a : 0.0) + 3.0 * rh[l] * rh[k]) -
                             kc.a * (rh[l] * n[k] - rh[k] * n[l]));
    for (int c = 0; c < 3; ++c) {
      const double nk = beta[c] - shift[c];
      for (int i = 0; i < 9; ++i) out.h[c][i] += nk * P[i];
    }
  }
}

// Applies `rule` on the sub-triangle with parent barycentric corners B0, B1, B2 (and physical area `area`).
template <bool WithH>
void apply_rule(const KernelConstants& kc, const Eigen::Vector3d& x, const ElementGeometry& e, const TriangleRule& rule,
                const Eigen::Vector3d& B0, const Eigen::Vector3d& B1, const Eigen::Vector3d& B2, double area,
                const double shift[3], ElementIntegrals& out) {
  const double scale = 2.0 * area;
  for (size_t q = 0; q < rule.points.size(); ++q) {
    const double l1 = rule.points[q][0], l2 = rule.points[q][1], l0 = 1.0 - l1 - l2;
    const Eigen::Vector3d beta = l0 * B0 + l1 * B1 + l2 * B2;
    const Eigen::Vector3d y = beta[0] * e.p[0] + beta[1] * e.p[1] + beta[2] * e.p[2];
    const double b[3] = {beta[0], beta[1], beta[2]};
    accumulate<WithH>(kc, x, y, e.n, rule.weights[q] * scale, b, shift, out);
  }
}

template <bool WithH>
void adaptive(const KernelConstants& kc, const Eigen::Vector3d& x, const ElementGeometry& e,
              const IntegrationRules& rules, const Eigen::Vector3d& B0, const Eigen::Vector3d& B1,
              const Eigen::Vector3d& B2, double area, int depth, ElementIntegrals& out) {
  const Eigen::Vector3d q0 = B0[0] * e.p[0] + B0[1] * e.p[1] + B0[2] * e.p[2];
  const Eigen::Vector3d q1 = B1[0] * e.p[0] + B1[1] * e.p[1] + B1[2] * e.p[2];
  const Eigen::Vector3d q2 = B2[0] * e.p[0] + B2[1] * e.p[1] + B2[2] * e.p[2];
  const double size = std::max({(q1 - q0).norm(), (q2 - q1).norm(), (q0 - q2).norm()});
  const double dist = (x - (q0 + q1 + q2) / 3.0).norm();
  const double ratio = dist / size;
  const QuadratureOptions& o = rules.options;
  static constexpr double kNoShift[3] = {0.0, 0.0, 0.0};
  if (ratio < o.subdivide_ratio && depth < o.max_depth) {
    const Eigen::Vector3d m01 = 0.5 * (B0 + B1), m12 = 0.5 * (B1 + B2), m20 = 0.5 * (B2 + B0);
    const double a4 = 0.25 * area;
    adaptive<WithH>(kc, x, e, rules, B0, m01, m20, a4, depth + 1, out);
    adaptive<WithH>(kc, x, e, rules, m01, B1, m12, a4, depth + 1, out);
    adaptive<WithH>(kc, x, e, rules, m20, m12, B2, a4, depth + 1, out);
    adaptive<WithH>(kc, x, e, rules, m01, m12, m20, a4, depth + 1, out);
    return;
  }
  const TriangleRule& rule = ratio >= o.far_ratio ? rules.far_rule : rules.near_rule;
  apply_rule<WithH>(kc, x, e, rule, B0, B1, B2, area, kNoShift, out);
}

const Eigen::Vector3d kE0(1, 0, 0), kE1(0, 1, 0), kE2(0, 0, 1);

}  // namespace

void integrate_regular(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                       ElementIntegrals& out) {
  std::memset(&out, 0, sizeof(out));
  const KernelConstants kc(rules.poisson_ratio);
  adaptive<true>(kc, x, e, rules, kE0, kE1, kE2, e.area, 0, out);
}

void integrate_regular_g(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                         double g[3][9]) {
  ElementIntegrals tmp;
  std::memset(&tmp, 0, sizeof(tmp));
  const KernelConstants kc(rules.poisson_ratio);
  adaptive<false>(kc, x, e, rules, kE0, kE1, kE2, e.area, 0, tmp);
  std::memcpy(g, tmp.g, sizeof(tmp.g));
}

void integrate_singular(const Eigen::Vector3d& x, const Eigen::Vector3d& bx, const ElementGeometry& e,
                        const IntegrationRules& rules, ElementIntegrals& out) {
  std::memset(&out, 0, sizeof(out));
  const KernelConstants kc(rules.poisson_ratio);
  const double shift[3] = {bx[0], bx[1], bx[2]};
  const Eigen::Vector3d B[3] = {kE0, kE1, kE2};
  // Split into sub-triangles with apex x (skip degenerate ones when x is a corner); the Duffy rule's apex is vertex 0.
  for (int s = 0; s < 3; ++s) {
    const Eigen::Vector3d& b1 = B[s];
    const Eigen::Vector3d& b2 = B[(s + 1) % 3];
    const Eigen::Vector3d y1 = e.p[s], y2 = e.p[(s + 1) % 3];
    const double area = 0.5 * (y1 - x).cross(y2 - x).norm();
    if (area <= 1e-14 * e.area) continue;
    apply_rule<true>(kc, x, e, rules.singular_rule, bx, b1, b2, area, shift, out);
  }
}

}  // namespace organbem
