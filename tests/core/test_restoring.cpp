// Restoring dynamics u'' = -k u - c u' (plugin/core/restoring.cpp): exactness against the analytic oscillator in all
// damping regimes (near-critical included), the semigroup property, an unconditional-stability sweep and the defaults.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "organbem/error.hpp"
#include "organbem/restoring.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

/// Textbook analytic solution, per regime (power series near critical), in long double: a different formulation
/// from the library's.
struct State {
  long double u, v;
};

State analytic(double k_, double c_, double t_, double u0_, double v0_) {
  const long double k = k_, a = static_cast<long double>(c_) / 2, t = t_, u0 = u0_, v0 = v0_;
  const long double D = a * a - k;
  if (std::abs(D) * t * t <= 1) {
    // Near-critical: the closed forms divide by sqrt|D| (cancellation), so sum the power series in D instead:
    // cosh(sqrt(D) t) = sum D^n t^2n / (2n)!,  sinh(sqrt(D) t) / sqrt(D) = sum D^n t^(2n+1) / (2n+1)!.
    long double C = 0, S = 0, term_c = 1, term_s = t;
    for (int n = 0; n < 40; ++n) {
      C += term_c;
      S += term_s;
      term_c *= D * t * t / ((2 * n + 1) * (2 * n + 2));
      term_s *= D * t * t / ((2 * n + 2) * (2 * n + 3));
    }
    const long double E = std::exp(-a * t);
    return {E * (u0 * C + (v0 + a * u0) * S), E * (v0 * C - (a * v0 + k * u0) * S)};
  }
  if (D > 0) {
    const long double s = std::sqrt(D);
    const long double r2 = -a - s;
    const long double r1 = -k / (a + s);  // = -a + s, Vieta form for accuracy when k << a^2
    const long double A = (v0 - r2 * u0) / (r1 - r2), B = (r1 * u0 - v0) / (r1 - r2);
    const long double e1 = std::exp(r1 * t), e2 = std::exp(r2 * t);
    return {A * e1 + B * e2, r1 * A * e1 + r2 * B * e2};
  }
  const long double E = std::exp(-a * t);
  if (D == 0) return {E * (u0 + (v0 + a * u0) * t), E * (v0 - (a * v0 + k * u0) * t)};
  const long double w = std::sqrt(-D);
  const long double C = std::cos(w * t), S = std::sin(w * t) / w;
  return {E * (u0 * C + (v0 + a * u0) * S), E * (v0 * C - (a * v0 + k * u0) * S)};
}

/// Energy-norm distance sqrt(k du^2 + dv^2) relative to the reference's energy norm.
double relative_error(double k, double u, double v, const State& ref) {
  const long double du = u - ref.u, dv = v - ref.v;
  const long double n = std::sqrt(k * ref.u * ref.u + ref.v * ref.v);
  return static_cast<double>(std::sqrt(k * du * du + dv * dv) / n);
}

struct Case {
  std::string name;
  double k, c;
};

/// k = 1e4 1/s^2 (omega = 100 rad/s) in every regime, exact and near-critical (c^2 - 4k = +-1e-12 relative) included.
std::vector<Case> regimes() {
  const double k = 1.0e4;
  std::vector<Case> cases = {{"undamped", k, 0.0},          {"under zeta=0.1", k, 20.0},
                             {"under zeta=0.7", k, 140.0},  {"critical exact", k, 200.0},
                             {"over zeta=1.5", k, 300.0},   {"over zeta=10", k, 2000.0},
                             {"over zeta=1e3", k, 2.0e5}};
  cases.push_back({"near-critical over (+1e-12)", k, 200.0 * std::sqrt(1.0 + 1e-12)});
  cases.push_back({"near-critical under (-1e-12)", k, 200.0 * std::sqrt(1.0 - 1e-12)});
  return cases;
}

TEST(Restoring, NearCriticalCasesHaveTheIntendedDiscriminant) {
  for (const Case& cs : regimes()) {
    const double a = 0.5 * cs.c;
    const double rel = std::fma(a, a, -cs.k) / cs.k;  // (c^2 - 4k) / 4k
    if (cs.name == "critical exact") {
      EXPECT_EQ(rel, 0.0);
    }
    if (cs.name.starts_with("near-critical over")) {
      EXPECT_GT(rel, 0.9e-12);
      EXPECT_LT(rel, 1.1e-12);
    }
    if (cs.name.starts_with("near-critical under")) {
      EXPECT_LT(rel, -0.9e-12);
      EXPECT_GT(rel, -1.1e-12);
    }
  }
}

TEST(Restoring, ExactStepEqualsAnalyticOscillatorInAllRegimes) {
  const std::vector<double> dts = {1e-7, 1e-4, 1e-3, 1e-2, 0.05, 0.2};  // omega dt from 1e-5 to 20
  const std::vector<std::pair<double, double>> starts = {{1.0, 0.0}, {0.0, 100.0}, {1.0, -150.0}, {-0.3, 40.0}};
  double worst = 0.0;
  for (const Case& cs : regimes())
    for (double dt : dts)
      for (auto [u0, v0] : starts) {
        double u = u0, v = v0;
        oscillator_step(cs.k, cs.c, dt, u, v);
        ASSERT_TRUE(std::isfinite(u) && std::isfinite(v));
        const double e = relative_error(cs.k, u, v, analytic(cs.k, cs.c, dt, u0, v0));
        worst = std::max(worst, e);
        EXPECT_LT(e, 1e-12) << cs.name << " dt=" << dt << " u0=" << u0 << " v0=" << v0;
      }
  std::printf("worst relative error of one exact step: %.3g\n", worst);
}

TEST(Restoring, OneLargeStepEqualsManySmallSteps) {
  double worst = 0.0;
  for (const Case& cs : regimes())
    for (double T : {0.01, 0.1, 0.2})
      for (int n : {10, 1000}) {
        double u1 = 1.0, v1 = -50.0, un = 1.0, vn = -50.0;
        oscillator_step(cs.k, cs.c, T, u1, v1);
        for (int i = 0; i < n; ++i) oscillator_step(cs.k, cs.c, T / n, un, vn);
        const State one{u1, v1};
        const double e = relative_error(cs.k, un, vn, one);
        const double ea = relative_error(cs.k, un, vn, analytic(cs.k, cs.c, T, 1.0, -50.0));
        worst = std::max({worst, e, ea});
        EXPECT_LT(e, 1e-12) << cs.name << " T=" << T << " n=" << n;
        EXPECT_LT(ea, 1e-12) << cs.name << " T=" << T << " n=" << n << " (against the analytic solution)";
      }
  std::printf("worst relative difference, one step vs n steps / analytic: %.3g\n", worst);
}

TEST(Restoring, PropagatorIsIdentityForZeroOrBadTimeStep) {
  for (double dt : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()})
    EXPECT_TRUE(restoring_propagator(1e4, 200.0, dt).isIdentity(0.0)) << dt;
  double u = 0.3, v = -2.0;
  oscillator_step(1e4, 200.0, 0.0, u, v);
  EXPECT_EQ(u, 0.3);
  EXPECT_EQ(v, -2.0);
  // k = 0 (pure damping) and k = c = 0 (free motion) are finite limits, not divisions by zero.
  const Eigen::Matrix2d free = restoring_propagator(0.0, 0.0, 2.0);
  EXPECT_TRUE(free.isApprox((Eigen::Matrix2d() << 1, 2, 0, 1).finished(), 1e-15));
  const Eigen::Matrix2d damp = restoring_propagator(0.0, 3.0, 2.0);
  EXPECT_NEAR(damp(0, 1), -std::expm1(-6.0) / 3.0, 1e-15);
  EXPECT_NEAR(damp(1, 1), std::exp(-6.0), 1e-15);
}

TEST(Restoring, StabilitySweepNoNanNoEnergyGrowthNoOvershoot) {
  const double dt = 1.0;  // only k dt^2 and c dt matter
  std::vector<double> kdt2, cdt = {0.0};
  for (int e = -12; e <= 16; ++e) kdt2.push_back(std::pow(10.0, 0.5 * e));  // 1e-6 .. 1e8
  for (int e = -12; e <= 12; ++e) cdt.push_back(std::pow(10.0, 0.5 * e));   // 0, 1e-6 .. 1e6
  const int steps = 200;
  double max_energy_ratio = 0.0, max_overshoot = -1.0, max_deviation = 0.0, max_overshoot_damped = -1.0;
  double max_overshoot_per_radian = -1.0;
  long cases = 0;
  for (double k : kdt2) {
    std::vector<double> cs = cdt;
    cs.push_back(2.0 * std::sqrt(k));  // critical
    for (double c : cs)
      for (auto [u0, v0] : std::vector<std::pair<double, double>>{{1.0, 0.0}, {0.0, 1.0}, {1.0, -std::sqrt(k)}}) {
        ++cases;
        const double amplitude = std::sqrt(u0 * u0 + v0 * v0 / k);  // sqrt(2 E0 / k): the largest |u| possible
        const bool no_crossing = c >= 2.0 * std::sqrt(k) && v0 == 0.0;  // analytic u stays > 0, decreasing
        double u = u0, v = v0;
        double energy = 0.5 * (v * v + k * u * u);
        const double step_tol = 1e-14;
        for (int n = 1; n <= steps; ++n) {
          const double u_prev = u;
          oscillator_step(k, c, dt, u, v);
          ASSERT_TRUE(std::isfinite(u) && std::isfinite(v)) << "k dt^2=" << k << " c dt=" << c << " n=" << n;
          const double e = 0.5 * (v * v + k * u * u);
          if (energy > 0.0) max_energy_ratio = std::max(max_energy_ratio, e / energy);
          ASSERT_LE(e, energy * (1.0 + step_tol)) << "energy grew: k dt^2=" << k << " c dt=" << c << " n=" << n;
          energy = e;
          const State ref = analytic(k, c, n * dt, u0, v0);
          const double overshoot = static_cast<double>((std::abs(u) - std::abs(ref.u)) / amplitude);
          max_overshoot = std::max(max_overshoot, overshoot);
          max_overshoot_per_radian = std::max(max_overshoot_per_radian, overshoot / (1.0 + n * std::sqrt(k) * dt));
          if (c >= 2.0 * std::sqrt(k)) max_overshoot_damped = std::max(max_overshoot_damped, overshoot);
          const double deviation = static_cast<double>(std::abs(u - ref.u) / amplitude);
          max_deviation = std::max(max_deviation, deviation);
          // Phase rounding grows with the number of radians travelled (omega n dt): the only inexactness.
          const double tol = 1e-13 * (1.0 + n * std::sqrt(k) * dt);
          ASSERT_LE(overshoot, tol) << "overshoot: k dt^2=" << k << " c dt=" << c << " n=" << n;
          ASSERT_LE(deviation, tol) << "deviation: k dt^2=" << k << " c dt=" << c << " n=" << n;
          if (no_crossing) {
            ASSERT_GE(u, 0.0) << "crossed zero: k dt^2=" << k << " c dt=" << c << " n=" << n;
            ASSERT_LE(u, u_prev) << "not monotone: k dt^2=" << k << " c dt=" << c << " n=" << n;
          }
        }
      }
  }
  std::printf("stability sweep: %ld cases x %d steps; max per-step energy ratio %.17g; max overshoot %.3g of the "
              "amplitude (%.3g per radian travelled, %.3g when critically/over-damped); max deviation from analytic "
              "%.3g of the amplitude\n",
              cases, steps, max_energy_ratio, max_overshoot, max_overshoot_per_radian, max_overshoot_damped,
              max_deviation);
  EXPECT_LE(max_energy_ratio, 1.0 + 1e-14);
}

TEST(Restoring, RestoreStepMatchesScalarStepPerComponent) {
  const RestoringOptions o = restoring_from_frequency(12.0, 0.8);
  Vertices u(3, 3), v(3, 3);
  u << 1, -2, 0.5, 0, 0, 0, 1e-3, 4, -1;
  v << 0, 3, -7, 1, 2, 3, 0, 0, 0;
  Vertices uu = u, vv = v;
  restore_step(o, 0.013, uu, vv);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double a = u(i, j), b = v(i, j);
      oscillator_step(o.stiffness, o.damping, 0.013, a, b);
      EXPECT_DOUBLE_EQ(uu(i, j), a);
      EXPECT_DOUBLE_EQ(vv(i, j), b);
    }
  Vertices bad_v(1, 3);
  bad_v.setOnes();
  restore_step(o, 0.01, uu, bad_v);  // mismatched velocity: reset to zero, no throw
  EXPECT_EQ(bad_v.rows(), 3);
}

TEST(Restoring, FrequencyHelpersRoundTripAndValidate) {
  const RestoringOptions o = restoring_from_frequency(15.0, 0.5);
  EXPECT_NEAR(o.stiffness, std::pow(2 * M_PI * 15.0, 2), 1e-9);
  EXPECT_NEAR(o.damping, 2 * 0.5 * 2 * M_PI * 15.0, 1e-12);
  EXPECT_NEAR(restoring_frequency_hz(o), 15.0, 1e-12);
  EXPECT_NEAR(restoring_damping_ratio(o), 0.5, 1e-12);
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_TRUE(message([] { restoring_from_frequency(0.0, 1.0); }).starts_with("restoring.frequency_hz"));
  EXPECT_TRUE(message([] { restoring_from_frequency(NAN, 1.0); }).starts_with("restoring.frequency_hz"));
  EXPECT_TRUE(message([] { restoring_from_frequency(10.0, -0.1); }).starts_with("restoring.damping_ratio"));
  EXPECT_TRUE(message([] { validate_restoring({-1.0, 1.0}); }).starts_with("restoring.stiffness"));
  EXPECT_TRUE(message([] { validate_restoring({1.0, INFINITY}); }).starts_with("restoring.damping"));
  EXPECT_EQ(message([] { validate_restoring({1.0, 0.0}); }), "");
}

TEST(Restoring, DefaultsFromTheModelAreTheShearWaveFrequencyCriticallyDamped) {
  const auto model = build_organ_model(box_patch_spec(4, 1.0e4, 0.45, ModelOptions{}));
  const RestoringOptions o = default_restoring(*model);
  ASSERT_TRUE(std::isfinite(o.stiffness) && std::isfinite(o.damping));
  EXPECT_NO_THROW(validate_restoring(o));
  const double L = model->length_scale;  // 0.1 m: the box's largest extent
  EXPECT_NEAR(L, 0.1, 1e-12);
  const double f = std::sqrt(1.0e4 / 1000.0) / (2.0 * L);  // 15.8 Hz
  EXPECT_NEAR(restoring_frequency_hz(o), f, 1e-9 * f);
  EXPECT_NEAR(restoring_damping_ratio(o), 1.0, 1e-12);
  std::printf("default restoring of box_patch_spec(4, 10 kPa): f = %.4g Hz, k = %.6g 1/s^2, c = %.6g 1/s\n",
              restoring_frequency_hz(o), o.stiffness, o.damping);
  // A denser organ restores more slowly: f ~ 1 / sqrt(rho).
  EXPECT_NEAR(restoring_frequency_hz(default_restoring(*model, 4000.0)), f / 2, 1e-9 * f);
  EXPECT_THROW(default_restoring(*model, 0.0), Error);
}

}  // namespace
}  // namespace organbem
