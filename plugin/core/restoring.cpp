// Exact damped-oscillator step of the restoring dynamics (include/organbem/restoring.hpp).
#include "organbem/restoring.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <utility>

#include "organbem/detail/range_error.hpp"

namespace organbem {

namespace {

// "FIELD: RULE, got VALUE"; the scene parser reports the same rule at the value's line and column.
[[noreturn]] void refuse(const char* field, const char* rule, double value) {
  throw RangeError::got(field, rule, error_number(value));
}

}  // namespace

void validate_restoring(const RestoringOptions& options) {
  if (!std::isfinite(options.stiffness) || options.stiffness <= 0.0)
    refuse("restoring.stiffness", "must be finite and > 0 (1/s^2)", options.stiffness);
  if (!std::isfinite(options.damping) || options.damping < 0.0)
    refuse("restoring.damping", "must be finite and >= 0 (1/s)", options.damping);
}

RestoringOptions restoring_from_frequency(double frequency_hz, double damping_ratio) {
  if (!std::isfinite(frequency_hz) || frequency_hz <= 0.0)
    refuse("restoring.frequency_hz", "must be finite and > 0 (Hz)", frequency_hz);
  if (!std::isfinite(damping_ratio) || damping_ratio < 0.0)
    refuse("restoring.damping_ratio", "must be finite and >= 0", damping_ratio);
  const double omega = 2.0 * std::numbers::pi * frequency_hz;
  RestoringOptions o;
  o.stiffness = omega * omega;
  o.damping = 2.0 * damping_ratio * omega;
  validate_restoring(o);  // overflow of omega^2 for absurd frequencies
  return o;
}

double restoring_frequency_hz(const RestoringOptions& options) {
  return std::sqrt(options.stiffness) / (2.0 * std::numbers::pi);
}

double restoring_damping_ratio(const RestoringOptions& options) {
  return options.damping / (2.0 * std::sqrt(options.stiffness));
}

RestoringOptions default_restoring(const OrganModel& model, double density) {
  if (!std::isfinite(density) || density <= 0.0)
    throw Error("density: must be finite and > 0 (kg/m^3), got " + error_number(density));
  const double G = model.spec.material.shear_modulus;
  const double L = model.length_scale;
  if (!std::isfinite(G) || G <= 0.0) throw Error("material.shear_modulus: must be finite and > 0 (Pa)");
  if (!std::isfinite(L) || L <= 0.0) throw Error("mesh: organ size (largest bounding-box extent) must be > 0 (m)");
  const double frequency = std::sqrt(G / density) / (2.0 * L);  // fundamental shear-wave mode of a body of size L
  return restoring_from_frequency(frequency, 1.0);              // critical damping: no overshoot
}

Eigen::Matrix2d restoring_propagator(double k, double c, double dt) {
  Eigen::Matrix2d P = Eigen::Matrix2d::Identity();
  if (!(dt > 0.0) || !std::isfinite(dt)) return P;
  const double t = dt;
  const double a = 0.5 * c;
  const double D = std::fma(a, a, -k);  // (c^2 - 4k) / 4 with a single rounding
  if (D >= 0.0) {
    // Over- or critically damped: real roots r1 = -a + s (slow, computed without cancellation), r2 = -a - s.
    // u(t) = e1 u0 + (v0 - r1 u0) S,  v(t) = r1 u(t) + (v0 - r1 u0) e2,  S = (e1 - e2) / (r1 - r2)
    //      = e1 t phi(2 s t), phi(x) = (1 - e^-x) / x  (phi(0) = 1: the critical case t e^-at, no division by s).
    const double s = std::sqrt(D);
    const double sum = a + s;
    const double r1 = sum > 0.0 ? -k / sum : 0.0;
    const double r2 = -sum;
    const double e1 = std::exp(r1 * t);
    const double e2 = std::exp(r2 * t);
    const double x = 2.0 * s * t;
    const double phi = x > 0.0 ? -std::expm1(-x) / x : 1.0;
    const double S = e1 * (t * phi);
    P(0, 0) = e1 - r1 * S;
    P(0, 1) = S;
    P(1, 0) = -k * S;  // r1 r2 = k
    P(1, 1) = e2 + r1 * S;
  } else {
    // Under-damped: w = sqrt(k - a^2); u(t) = E [u0 cos wt + (v0 + a u0) S], v(t) = E [v0 cos wt - (a v0 + k u0) S],
    // E = e^-at, S = sin(wt) / w = t sinc(wt) (bounded by t, no division by a vanishing w).
    const double w = std::sqrt(-D);
    const double E = std::exp(-a * t);
    const double th = w * t;
    const double C = std::cos(th);
    const double sinc = th != 0.0 ? std::sin(th) / th : 1.0;
    const double S = t * sinc;
    P(0, 0) = E * (C + a * S);
    P(0, 1) = E * S;
    P(1, 0) = -k * (E * S);
    P(1, 1) = E * (C - a * S);
  }
  return P;
}

void oscillator_step(double k, double c, double dt, double& u, double& v) {
  if (!(dt > 0.0) || !std::isfinite(dt)) return;
  const Eigen::Matrix2d P = restoring_propagator(k, c, dt);
  const double un = P(0, 0) * u + P(0, 1) * v;
  const double vn = P(1, 0) * u + P(1, 1) * v;
  u = un;
  v = vn;
}

void restore_step(const RestoringOptions& options, double dt, Vertices& u, Vertices& v) {
  if (v.rows() != u.rows()) v = Vertices::Zero(u.rows(), 3);
  if (!(dt > 0.0) || !std::isfinite(dt)) return;
  const Eigen::Matrix2d P = restoring_propagator(options.stiffness, options.damping, dt);
  Vertices un = P(0, 0) * u + P(0, 1) * v;
  v = P(1, 0) * u + P(1, 1) * v;
  u = std::move(un);
}

}  // namespace organbem
