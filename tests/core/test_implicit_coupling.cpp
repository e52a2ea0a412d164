// solve_implicit_coupling without Bullet: the backward-Euler momentum balance of a free body against a force model.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/LU>

#include "organbem/implicit_coupling.hpp"

namespace organbem {
namespace {

constexpr double kH = 1.0 / 240.0;
using V3s = std::vector<Eigen::Vector3d>;
V3s unused(1);

// 50 g moving and falling from (20, 10, -10) mm: the body of the spring tests.
CoupledBody falling_body() {
  CoupledBody b;
  b.mass = 0.05;
  b.x0 = Eigen::Vector3d(0.02, 0.01, -0.01);
  b.v0 = Eigen::Vector3d(0.3, -0.1, 0.2);
  b.b = Eigen::Vector3d(0.0, 0.0, -b.mass * 9.81);
  return b;
}

// A linear spring F(y) = -K (y - yc) is a linear balance: [m/h^2 I + (1 + tau/h) L K] x1 =
// m/h^2 (x0 + h v0) + b + L K (yc + tau/h x0). Newton on it is exact after one step.
TEST(ImplicitCoupling, LinearSpringMatchesTheDirectSolveOfTheBackwardEulerBalance) {
  Eigen::Matrix3d K;
  K << 400, 30, -10, 30, 250, 20, -10, 20, 600;  // SPD (N/m)
  const Eigen::Vector3d yc(0.01, -0.02, 0.03);
  CoupledBody b = falling_body();
  CouplingOptions o;
  o.h = kH;
  o.damping_time = 0.002;
  o.tolerance = 1e-12;
  int stiffness_calls = 0;
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, const V3s&, std::vector<Eigen::Vector3d>& f, V3s&) { f[0] = -K * (y[0] - yc); };
  auto stiffness = [&](Eigen::MatrixXd& k) {
    ++stiffness_calls;
    k.topLeftCorner<3, 3>() = K;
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
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, const V3s&, std::vector<Eigen::Vector3d>& f, V3s&) { f[0] = -k * y[0]; };
  auto stiffness = [&](Eigen::MatrixXd& kk) { kk.topLeftCorner<3, 3>() = k * Eigen::Matrix3d::Identity(); };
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
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, const V3s&, std::vector<Eigen::Vector3d>& f, V3s&) {
    f[0] = Eigen::Vector3d(0, 0, fz(y[0].z()));
  };
  double last_y = 0.0;  // -dF/dy is taken at the y of the last force evaluation
  auto forces_keep = [&](const std::vector<Eigen::Vector3d>& y, const V3s&, std::vector<Eigen::Vector3d>& f, V3s&) {
    last_y = y[0].z();
    forces(y, {}, f, unused);
  };
  auto stiffness_at = [&](Eigen::MatrixXd& k) {
    k(2, 2) = last_y < 0 ? 1.5 * c * std::sqrt(-last_y) : 0.0;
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
  auto forces = [&](const std::vector<Eigen::Vector3d>& y, const V3s&, std::vector<Eigen::Vector3d>& f, V3s&) { f[0] = -K * y[0]; };
  auto stiffness = [&](Eigen::MatrixXd& k) { k.topLeftCorner<3, 3>() = K; };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces, stiffness);
  ASSERT_TRUE(r.converged);
  const double m = b.mass / (kH * kH);
  EXPECT_DOUBLE_EQ(r.x1[0].z(), b.x0.z() + kH * b.v0.z() + b.b.z() / m);
  EXPECT_NEAR(r.x1[0].x(), m * (b.x0.x() + kH * b.v0.x()) / (m + 1e3), 1e-14);
}

// A rotating body on a linear 6-D spring [F; T] = -K ([y; theta_c] - [yc; 0]) (K SPD with translation-rotation
// coupling, a general world inertia): both backward-Euler balances are linear,
// [diag(m, I) / h^2 + (1 + tau/h) K] [x1; theta] = diag(m, I) / h^2 [x0 + h v0; h w0] + [b; T_b] + K [yc + tau/h x0; 0],
// and Newton on them is exact after one step.
TEST(ImplicitCoupling, RotatingBodyOnASpringMatchesTheDirectSolveOfBothBalances) {
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Zero();
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) a(i, j) = std::sin(1.0 + 3 * i + 7 * j);
  const CouplingStiffness6 K = 200.0 * a * a.transpose() + 50.0 * CouplingStiffness6::Identity();
  const Eigen::Vector3d yc(0.01, -0.02, 0.03);
  CoupledBody b = falling_body();
  Eigen::Matrix3d inertia;
  inertia << 2e-4, 3e-5, -1e-5, 3e-5, 3e-4, 2e-5, -1e-5, 2e-5, 1.5e-4;  // SPD (kg m^2)
  b.rotates = true;
  b.inverse_inertia = inertia.inverse();
  b.w0 = Eigen::Vector3d(0.5, -1.0, 2.0);
  b.torque_b = Eigen::Vector3d(1e-3, 0.0, -2e-3);
  CouplingOptions o;
  o.h = kH;
  o.damping_time = 0.002;
  o.tolerance = 1e-12;
  int stiffness_calls = 0;
  auto forces = [&](const V3s& y, const V3s& theta, V3s& f, V3s& t) {
    Eigen::Matrix<double, 6, 1> q;
    q << y[0] - yc, theta[0];
    const Eigen::Matrix<double, 6, 1> w = -K * q;
    f[0] = w.head<3>();
    t[0] = w.tail<3>();
  };
  auto stiffness = [&](Eigen::MatrixXd& k) {
    ++stiffness_calls;
    k.topLeftCorner<6, 6>() = K;
  };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces, stiffness);
  const double lead = 1.0 + o.damping_time / kH;
  CouplingStiffness6 M = CouplingStiffness6::Zero();
  M.topLeftCorner<3, 3>() = b.mass * Eigen::Matrix3d::Identity();
  M.bottomRightCorner<3, 3>() = inertia;
  M /= kH * kH;
  Eigen::Matrix<double, 6, 1> start, shift = Eigen::Matrix<double, 6, 1>::Zero(), ext;
  start << b.x0 + kH * b.v0, kH * b.w0;
  shift.head<3>() = yc + (o.damping_time / kH) * b.x0;
  ext << b.b, b.torque_b;
  const Eigen::Matrix<double, 6, 1> exact = (M + lead * K).lu().solve(M * start + ext + K * shift);
  ASSERT_TRUE(r.converged);
  EXPECT_LE((r.x1[0] - exact.head<3>()).norm(), 1e-12 * exact.head<3>().norm());
  EXPECT_LE((r.theta[0] - exact.tail<3>()).norm(), 1e-11 * exact.tail<3>().norm());
  EXPECT_LE((r.theta_c[0] - lead * r.theta[0]).norm(), 1e-15 * r.theta_c[0].norm());
  Eigen::Matrix<double, 6, 1> q;
  q << r.y[0] - yc, r.theta_c[0];
  EXPECT_LE((r.torque[0] + (K * q).tail<3>()).norm(), 1e-12 * r.torque[0].norm());  // last taken at the result
  EXPECT_EQ(r.evaluations, 2);
  EXPECT_EQ(stiffness_calls, 1);
}

// Two bodies coupled through the organ (a 9-unknown linear spring over body 0's translation and rotation and body
// 1's translation; body 1 does not rotate), strongly: the joint Newton step uses the blocks between the bodies, so it
// is exact after one step and equals the direct solve of both balances together.
TEST(ImplicitCoupling, TwoBodiesCoupledThroughTheOrganMatchTheJointDirectSolve) {
  Eigen::MatrixXd a(9, 9);
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j) a(i, j) = std::cos(0.5 + 2 * i + 5 * j);
  const Eigen::MatrixXd K = 300.0 * a * a.transpose() + 20.0 * Eigen::MatrixXd::Identity(9, 9);  // SPD, coupled
  CoupledBody b0, b1;
  b0.mass = 0.02;
  b0.x0 = Eigen::Vector3d(0.01, 0.0, 0.02);
  b0.v0 = Eigen::Vector3d(0.1, -0.2, 0.0);
  b0.b = Eigen::Vector3d(0, 0, -0.02 * 9.81);
  b0.rotates = true;
  const Eigen::Matrix3d inertia = Eigen::Vector3d(1e-4, 2e-4, 1.5e-4).asDiagonal();
  b0.inverse_inertia = inertia.inverse();
  b0.w0 = Eigen::Vector3d(1.0, 0.5, -0.5);
  b1.mass = 0.05;
  b1.x0 = Eigen::Vector3d(-0.02, 0.01, 0.0);
  b1.b = Eigen::Vector3d(0, 0, -0.05 * 9.81);
  CouplingOptions o;
  o.h = kH;
  o.damping_time = 0.001;
  o.tolerance = 1e-12;
  const double lead = 1.0 + o.damping_time / kH;
  // q = [y0 - x0_0; theta_c0; y1 - x0_1] (the spring rests at the start positions).
  auto q_of = [&](const V3s& y, const V3s& theta) {
    Eigen::VectorXd q(9);
    q << y[0] - b0.x0, theta[0], y[1] - b1.x0;
    return q;
  };
  auto forces = [&](const V3s& y, const V3s& theta, V3s& f, V3s& t) {
    const Eigen::VectorXd w = -K * q_of(y, theta);
    f[0] = w.segment<3>(0);
    t[0] = w.segment<3>(3);
    f[1] = w.segment<3>(6);
    t[1].setZero();
  };
  auto stiffness = [&](Eigen::MatrixXd& k) {
    const int map[9] = {0, 1, 2, 3, 4, 5, 6, 7, 8};  // body 0: rows 0..5, body 1: rows 6..8 (its rotation unused)
    for (int i = 0; i < 9; ++i)
      for (int j = 0; j < 9; ++j) k(map[i], map[j]) = K(i, j);
  };
  const CouplingResult r = solve_implicit_coupling({b0, b1}, o, forces, stiffness);
  // Direct: diag(m0, I0, m1) / h^2 (z - z_start) = ext - K q, q = lead (z - z0) for z = [x1_0; theta_0; x1_1].
  Eigen::VectorXd mdiag(9);
  mdiag << Eigen::Vector3d::Constant(b0.mass), inertia.diagonal(), Eigen::Vector3d::Constant(b1.mass);
  const Eigen::MatrixXd M = mdiag.asDiagonal();
  Eigen::VectorXd start(9), ext(9), z0(9);
  start << b0.x0 + kH * b0.v0, kH * b0.w0, b1.x0 + kH * b1.v0;
  ext << b0.b, b0.torque_b, b1.b;
  z0 << b0.x0, Eigen::Vector3d::Zero(), b1.x0;
  const Eigen::MatrixXd J = M / (kH * kH) + lead * K;
  const Eigen::VectorXd exact = J.lu().solve(M / (kH * kH) * start + ext + lead * K * z0);
  ASSERT_TRUE(r.converged);
  Eigen::VectorXd z(9);
  z << r.x1[0], r.theta[0], r.x1[1];
  EXPECT_LE((z - exact).norm(), 1e-11 * exact.norm());
  EXPECT_EQ(r.evaluations, 2);
}

// Bullet's angular factor applies to the contact torque (applyTorque scales it): a locked axis turns only under the
// external torque, w1 = w0 + h I^-1 T_b there (I diagonal here, so the axes do not mix).
TEST(ImplicitCoupling, LockedAngularAxisFeelsNoContactTorque) {
  const double kr = 2.0;  // N m / rad
  CoupledBody b;
  b.mass = 0.1;
  b.rotates = true;
  b.inverse_inertia = Eigen::Vector3d(1e4, 2e4, 5e3).asDiagonal();
  b.w0 = Eigen::Vector3d(1.0, -2.0, 3.0);
  b.torque_b = Eigen::Vector3d(0.0, 0.0, 1e-4);
  b.angular_factor = Eigen::Vector3d(1, 1, 0).asDiagonal();
  CouplingOptions o;
  o.h = kH;
  o.tolerance = 1e-13;
  auto forces = [&](const V3s&, const V3s& theta, V3s& f, V3s& t) {
    f[0].setZero();
    t[0] = -kr * theta[0];
  };
  auto stiffness = [&](Eigen::MatrixXd& k) {
    k.block<3, 3>(3, 3) = kr * Eigen::Matrix3d::Identity();
  };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces, stiffness);
  ASSERT_TRUE(r.converged);
  EXPECT_NEAR(r.theta[0].z(), kH * b.w0.z() + kH * kH * 5e3 * 1e-4, 1e-15);
  const double ix = 1e-4, mi = ix / (kH * kH);  // x: I (theta - h w0) / h^2 = -kr theta
  EXPECT_NEAR(r.theta[0].x(), mi * kH * b.w0.x() / (mi + kr), 1e-14);
}

// A light bar (two contact points at +-a along x) dropped tilted onto a stiff one-sided Hertz-like contact,
// f_i = c p_i^(3/2): the lower end touches first, the bar is pushed and turned. Newton on the 6-D balance with the
// bracket as safeguard ends where both balances hold to the tolerance, in contact, with the torque of the forces it
// was given (checked here from the contact model itself).
TEST(ImplicitCoupling, TiltedLightBarOnStiffContactSatisfiesBothBalances) {
  const double mass = 2e-3, c = 1e9, a = 0.02;
  CoupledBody b;
  b.mass = mass;
  b.x0 = Eigen::Vector3d(0, 0, 2e-5);
  b.v0 = Eigen::Vector3d(0, 0, -0.3);
  b.b = Eigen::Vector3d(0, 0, -mass * 9.81);
  b.rotates = true;
  const double iy = mass * a * a / 3.0;
  b.inverse_inertia = Eigen::Vector3d(1.0 / iy, 1.0 / iy, 1.0 / iy).asDiagonal();
  b.w0 = Eigen::Vector3d(0, 0.4, 0);  // turning: the +x end goes down
  b.radius = a;
  CouplingOptions o;
  o.h = kH;
  o.max_iterations = 60;
  o.tolerance = 1e-10;
  // Ends at R(theta) (+-a, 0, 0) from y; rotation about y only (theta = (0, t, 0)): z_i = y_z -+ a sin t.
  struct Eval {
    Eigen::Vector3d f, t;
    CouplingStiffness6 k;
  };
  auto model = [&](const Eigen::Vector3d& y, const Eigen::Vector3d& theta) {
    Eval e{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), CouplingStiffness6::Zero()};
    const double t = theta.y();
    for (double s : {1.0, -1.0}) {
      const double zi = y.z() - s * a * std::sin(t), xi = s * a * std::cos(t);
      if (zi >= 0) continue;
      const double p = -zi, fi = c * std::pow(p, 1.5), dfi = 1.5 * c * std::sqrt(p);  // dfi = -dfi/dzi
      e.f.z() += fi;
      e.t.y() += -xi * fi;  // (arm x F)_y = arm_z F_x - arm_x F_z
      // -d/dq: dzi/dy_z = 1, dzi/dt = -s a cos t; d(xi)/dt = -s a sin t.
      e.k(2, 2) += dfi;
      e.k(2, 4) += dfi * (-s * a * std::cos(t));
      e.k(4, 2) += -xi * dfi;
      e.k(4, 4) += -xi * dfi * (-s * a * std::cos(t)) - (s * a * std::sin(t)) * fi;
    }
    return e;
  };
  Eigen::Vector3d last_y = Eigen::Vector3d::Zero(), last_theta = Eigen::Vector3d::Zero();
  auto forces = [&](const V3s& y, const V3s& theta, V3s& f, V3s& t) {
    last_y = y[0];
    last_theta = theta[0];
    const Eval e = model(y[0], theta[0]);
    f[0] = e.f;
    t[0] = e.t;
  };
  auto stiffness = [&](Eigen::MatrixXd& k) { k.topLeftCorner<6, 6>() = model(last_y, last_theta).k; };
  const CouplingResult r = solve_implicit_coupling({b}, o, forces, stiffness);
  ASSERT_TRUE(r.converged) << r.evaluations << " evaluations";
  const Eval e = model(r.y[0], r.theta_c[0]);
  EXPECT_GT(e.f.z(), 0.0);
  EXPECT_EQ(r.f[0], e.f);
  EXPECT_EQ(r.torque[0], e.t);
  const double m = mass / (kH * kH);
  const Eigen::Vector3d g_lin = m * (r.x1[0] - b.x0 - kH * b.v0) - b.b - e.f;
  const Eigen::Vector3d g_rot = iy * (r.theta[0] - kH * b.w0) / (kH * kH) - e.t;
  const double scale = b.b.norm() + e.f.norm();
  EXPECT_LE(g_lin.norm(), 1e-9 * scale);
  EXPECT_LE(g_rot.norm(), 1e-9 * (scale * a + e.t.norm()));
}

TEST(ImplicitCoupling, NoBodiesCallsNothing) {
  int calls = 0;
  const CouplingResult r = solve_implicit_coupling(
      {}, CouplingOptions{}, [&](const V3s&, const V3s&, V3s&, V3s&) { ++calls; },
      [&](Eigen::MatrixXd&) { ++calls; });
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(calls, 0);
  EXPECT_TRUE(r.y.empty());
}

}  // namespace
}  // namespace organbem
