// solve_implicit_coupling without Bullet: the backward-Euler momentum balance of a free body against a force model.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/LU>

#include "organbem/implicit_coupling.hpp"

namespace organbem {
namespace {

constexpr double kH = 1.0 / 240.0;

// A linear spring F(y) = -K (y - yc) is a linear balance: [m/h^2 I + (1 + tau/h) L K] x1 =
// m/h^2 (x0 + h v0) + b + L K (yc + tau/h x0). Newton on it is exact after one step.
TEST(ImplicitCoupling, LinearSpringMatchesTheDirectSolveOfTheBackwardEulerBalance) {
  Eigen::Matrix3d K;
  K << 400, 30, -10, 30, 250, 20, -10, 20, 600;  // SPD (N/m)
  const Eigen::Vector3d yc(0.01, -0.02, 0.03);
  CoupledBody b;
  b.mass = 0.05;
  b.x0 = Eigen::Vector3d(0.02, 0.01, -0.01);
  b.v0 = Eigen::Vector3d(0.3, -0.1, 0.2);
  b.b = Eigen::Vector3d(0.0, 0.0, -b.mass * 9.81);
  CouplingOptions o;
  o.h = kH;
  o.damping_time = 0.002;
  o.tolerance = 1e-12;
  int stiffness_calls = 0;
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, std::vector<Eigen::Vector3d>& f) { f[0] = -K * (y[0] - yc); };
  auto stiffness = [&](std::vector<Eigen::Matrix3d>& k) {
    ++stiffness_calls;
    k[0] = K;
  };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces, stiffness);
  const double m = b.mass / (kH * kH), lead = 1.0 + o.damping_time / kH;
  const Eigen::Matrix3d J = m * Eigen::Matrix3d::Identity() + lead * K;
  const Eigen::Vector3d rhs = m * (b.x0 + kH * b.v0) + b.b + K * (yc + (o.damping_time / kH) * b.x0);
  const Eigen::Vector3d exact = J.lu().solve(rhs);
  ASSERT_TRUE(r.converged);
  EXPECT_LE((r.x1[0] - exact).norm(), 1e-12 * exact.norm());
  EXPECT_LE((r.y[0] - (lead * exact - (o.damping_time / kH) * b.x0)).norm(), 1e-12 * exact.norm());
  EXPECT_LE((r.f[0] + K * (r.y[0] - yc)).norm(), 1e-12 * r.f[0].norm());  // forces last taken at the returned y
  EXPECT_EQ(r.evaluations, 2);  // free-flight guess, one exact Newton step, its check
  EXPECT_EQ(stiffness_calls, 1);
}

// With the last substep's linear model as the first guess, a body at rest on the spring is converged at once.
TEST(ImplicitCoupling, LastLinearModelIsExactAtRest) {
  const double k = 500.0, mass = 0.1, g = 9.81;
  const double y_rest = -mass * g / k;  // F = -k y balances -m g
  CoupledBody b;
  b.mass = mass;
  b.x0 = Eigen::Vector3d(0, 0, y_rest);
  b.b = Eigen::Vector3d(0, 0, -mass * g);
  b.have_last = true;
  b.last_y = b.x0;
  b.last_force = Eigen::Vector3d(0, 0, mass * g);
  b.last_k = k * Eigen::Matrix3d::Identity();
  CouplingOptions o;
  o.h = kH;
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, std::vector<Eigen::Vector3d>& f) { f[0] = -k * y[0]; };
  auto stiffness = [&](std::vector<Eigen::Matrix3d>& kk) { kk[0] = k * Eigen::Matrix3d::Identity(); };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces, stiffness);
  ASSERT_TRUE(r.converged);
  EXPECT_EQ(r.evaluations, 1);
  EXPECT_NEAR(r.x1[0].z(), y_rest, 1e-15);
}

// A light probe falling onto a very stiff Hertz-like contact, F_z = c p^(3/2) with p = max(0, -y_z): Newton from the
// contact side can land outside it, where F = 0 sends it back (the cycle the bracket breaks). The balance
// g(z) = m/h^2 (z - z_free) - c p(z)^(3/2) = 0 is monotone in z: its root by bisection is the reference.
TEST(ImplicitCoupling, StiffOneSidedContactConvergesToTheBisectedRoot) {
  const double mass = 1e-3, c = 1e9;
  CoupledBody b;
  b.mass = mass;
  b.x0 = Eigen::Vector3d(0, 0, 1e-4);
  b.v0 = Eigen::Vector3d(0, 0, -0.5);
  b.b = Eigen::Vector3d(0, 0, -mass * 9.81);
  CouplingOptions o;
  o.h = kH;
  o.max_iterations = 60;
  o.tolerance = 1e-10;
  auto fz = [&](double y) { return y < 0 ? c * std::pow(-y, 1.5) : 0.0; };
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, std::vector<Eigen::Vector3d>& f) {
    f[0] = Eigen::Vector3d(0, 0, fz(y[0].z()));
  };
  double last_y = 0.0;  // -dF/dy is taken at the y of the last force evaluation
  auto forces_keep = [&](const std::vector<Eigen::Vector3d>& y, std::vector<Eigen::Vector3d>& f) {
    last_y = y[0].z();
    forces(y, f);
  };
  auto stiffness_at = [&](std::vector<Eigen::Matrix3d>& k) {
    k[0].setZero();
    k[0](2, 2) = last_y < 0 ? 1.5 * c * std::sqrt(-last_y) : 0.0;
  };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces_keep, stiffness_at);
  const double m = mass / (kH * kH), z_free = b.x0.z() + kH * b.v0.z() + b.b.z() / m;
  auto g = [&](double z) { return m * (z - z_free) - fz(z); };
  double lo = z_free, hi = 0.0;  // g(z_free) < 0 (in contact), g(0) > 0
  ASSERT_LT(g(lo), 0.0);
  ASSERT_GT(g(hi), 0.0);
  for (int i = 0; i < 200; ++i) (g(0.5 * (lo + hi)) < 0 ? lo : hi) = 0.5 * (lo + hi);
  ASSERT_TRUE(r.converged) << r.evaluations << " evaluations";
  EXPECT_NEAR(r.x1[0].z(), lo, 1e-9 * std::abs(z_free));
  EXPECT_LT(r.y[0].z(), 0.0);  // at rest inside the contact, carrying the balance force
  EXPECT_NEAR(r.f[0].z(), fz(r.y[0].z()), 0.0);
  EXPECT_EQ(r.x1[0].x(), 0.0);
}

// Bullet's linear factor locks an axis: the contact force does not act along it, the body flies freely there.
TEST(ImplicitCoupling, LockedAxisFeelsNoContactForce) {
  const Eigen::Matrix3d K = 1e3 * Eigen::Matrix3d::Identity();
  CoupledBody b;
  b.mass = 0.2;
  b.x0 = Eigen::Vector3d(0.01, 0.02, -0.01);
  b.v0 = Eigen::Vector3d(0.1, 0.0, -0.2);
  b.b = Eigen::Vector3d(0.0, 0.0, -0.2 * 9.81);
  b.linear_factor = Eigen::Vector3d(1, 1, 0).asDiagonal();
  CouplingOptions o;
  o.h = kH;
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, std::vector<Eigen::Vector3d>& f) { f[0] = -K * y[0]; };
  auto stiffness = [&](std::vector<Eigen::Matrix3d>& k) { k[0] = K; };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces, stiffness);
  ASSERT_TRUE(r.converged);
  const double m = b.mass / (kH * kH);
  EXPECT_DOUBLE_EQ(r.x1[0].z(), b.x0.z() + kH * b.v0.z() + b.b.z() / m);
  EXPECT_NEAR(r.x1[0].x(), m * (b.x0.x() + kH * b.v0.x()) / (m + 1e3), 1e-14);
}

TEST(ImplicitCoupling, NoBodiesCallsNothing) {
  int calls = 0;
  const CouplingResult r = solve_implicit_coupling(
      {}, CouplingOptions{}, [&](const std::vector<Eigen::Vector3d>&, std::vector<Eigen::Vector3d>&) { ++calls; },
      [&](std::vector<Eigen::Matrix3d>&) { ++calls; });
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(calls, 0);
  EXPECT_TRUE(r.y.empty());
}

}  // namespace
}  // namespace organbem
