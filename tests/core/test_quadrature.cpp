// Quadrature rules (plugin/core/quadrature.cpp): exactness on polynomials, the origin of the collapsed rule is
// Stroud, "Approximate Calculation of Multiple Integrals" (1971), conical product formulas.
#include <gtest/gtest.h>

#include <cmath>

#include "organbem/error.hpp"
#include "organbem/quadrature.hpp"

namespace organbem {
namespace {

// Exact integral of L1^a L2^b over the reference triangle: a! b! / (a + b + 2)!.
double monomial(int a, int b) {
  return std::tgamma(a + 1.0) * std::tgamma(b + 1.0) / std::tgamma(a + b + 3.0);
}

TEST(Quadrature, GaussLegendreIntegratesPolynomialsExactly) {
  for (int n = 1; n <= 20; ++n) {
    std::vector<double> x, w;
    gauss_legendre_01(n, x, w);
    for (int p = 0; p <= 2 * n - 1; ++p) {
      double s = 0.0;
      for (int i = 0; i < n; ++i) s += w[i] * std::pow(x[i], p);
      EXPECT_NEAR(s, 1.0 / (p + 1), 1e-14) << "n=" << n << " p=" << p;
    }
  }
}

TEST(Quadrature, CollapsedRuleIsExactToDegree2nMinus2) {
  for (int n = 1; n <= 8; ++n) {
    const TriangleRule r = collapsed_gauss_rule(n);
    ASSERT_EQ(r.points.size(), static_cast<size_t>(n * n));
    for (int a = 0; a + 0 <= 2 * n - 2; ++a)
      for (int b = 0; a + b <= 2 * n - 2; ++b) {
        double s = 0.0;
        for (size_t q = 0; q < r.points.size(); ++q)
          s += r.weights[q] * std::pow(r.points[q][0], a) * std::pow(r.points[q][1], b);
        EXPECT_NEAR(s, monomial(a, b), 1e-14) << "n=" << n << " a=" << a << " b=" << b;
      }
  }
}

TEST(Quadrature, SymmetricRulesMatchTheCollapsedDegreeWithFewerPoints) {
  for (int n = 1; n <= 6; ++n) {
    const TriangleRule r = triangle_rule(n);
    if (n <= 3) EXPECT_LT(r.points.size(), static_cast<size_t>(n * n + (n == 1 ? 1 : 0))) << n;
    for (int a = 0; a <= 2 * n - 2; ++a)
      for (int b = 0; a + b <= 2 * n - 2; ++b) {
        double s = 0.0;
        for (size_t q = 0; q < r.points.size(); ++q)
          s += r.weights[q] * std::pow(r.points[q][0], a) * std::pow(r.points[q][1], b);
        EXPECT_NEAR(s, monomial(a, b), 1e-14) << "n=" << n << " a=" << a << " b=" << b;
      }
  }
}

TEST(Quadrature, DuffyRuleIntegratesInverseDistanceAtVertex) {
  // Integral of 1/r over the right triangle (0,0),(1,0),(0,1) from the origin, in polar coordinates:
  // int_0^{pi/2} d(theta) / (cos + sin) = sqrt(2) ln(1 + sqrt(2)).
  const double exact = std::sqrt(2.0) * std::log(1.0 + std::sqrt(2.0));
  // The Jacobian cancels 1/r; what is left is smooth, so the error falls exponentially with the order.
  auto integrate = [](int n) {
    const TriangleRule r = duffy_rule(n);
    double s = 0.0;
    for (size_t q = 0; q < r.points.size(); ++q) s += r.weights[q] / r.points[q].norm();
    return s;
  };
  EXPECT_NEAR(integrate(8), exact, 1e-6);
  EXPECT_NEAR(integrate(16), exact, 1e-12);
}

TEST(Quadrature, RejectsOutOfRangeSettingsWithTheFieldName) {
  QuadratureOptions q;
  q.near_order = 0;
  try {
    validate_quadrature(q);
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "quadrature.near_order: must be in 1..20, got 0");
  }
  q = QuadratureOptions{};
  q.max_depth = 13;
  EXPECT_THROW(validate_quadrature(q), Error);
}

}  // namespace
}  // namespace organbem
