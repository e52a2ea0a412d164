// Implicit (backward-Euler) coupling of dynamic tools with the organ's contact force, as a pure function.
#pragma once

#include <functional>
#include <vector>

#include <Eigen/Core>

namespace organbem {

/// One free body in a substep of length h: Bullet's state at the start and the last substep's linear force model.
struct CoupledBody {
  double mass = 1.0;                                       ///< Mass (kg), > 0.
  Eigen::Vector3d x0 = Eigen::Vector3d::Zero();            ///< Position at the start of the substep (m).
  Eigen::Vector3d v0 = Eigen::Vector3d::Zero();            ///< Velocity at the start of the substep (m/s).
  Eigen::Vector3d b = Eigen::Vector3d::Zero();             ///< External force over the substep (N), as Bullet holds it.
  Eigen::Matrix3d linear_factor = Eigen::Matrix3d::Identity();  ///< Diagonal 0/1 per axis: locked axes feel no contact.
  bool have_last = false;                                  ///< True if the last_* model below is valid.
  Eigen::Vector3d last_force = Eigen::Vector3d::Zero();    ///< Contact force at last_y (N).
  Eigen::Vector3d last_y = Eigen::Vector3d::Zero();        ///< Contact position of the last substep (m).
  Eigen::Matrix3d last_k = Eigen::Matrix3d::Zero();        ///< -dF/dy there (N/m); zero: force-only model.
  // Rotation (backward Euler like the translation): used only when `rotates` is true.
  bool rotates = false;  ///< Free in rotation: the substep's rotation theta is solved with the translation.
  Eigen::Matrix3d inverse_inertia = Eigen::Matrix3d::Zero();  ///< World inverse inertia at the start (1/(kg m^2)),
                                                              ///< symmetric positive definite when `rotates`.
  Eigen::Vector3d w0 = Eigen::Vector3d::Zero();               ///< Angular velocity at the start (rad/s).
  Eigen::Vector3d torque_b = Eigen::Vector3d::Zero();         ///< External torque (N m), as Bullet holds it.
  Eigen::Matrix3d angular_factor = Eigen::Matrix3d::Identity();  ///< Diagonal 0/1 per axis, applied to the contact
                                                                 ///< torque (as btRigidBody::applyTorque does).
  Eigen::Vector3d last_torque = Eigen::Vector3d::Zero();  ///< Contact torque (N m, about last_y) with last_force.
  double radius = 0.0;  ///< Size of the body (m): the torque residual is judged against |force| * radius.
};

/// A 6 x 6 stiffness -d[F; torque] / d[y; theta] (N/m, N; N, N m/rad).
using CouplingStiffness6 = Eigen::Matrix<double, 6, 6>;

/// Substep and iteration settings of the coupling.
struct CouplingOptions {
  double h = 1.0 / 240.0;     ///< Substep (s), > 0.
  double damping_time = 0.0;  ///< Kelvin–Voigt time tau (s): the contact sees y = x1 + tau (x1 - x0) / h.
  int max_iterations = 8;     ///< Force evaluations at most, >= 1.
  double tolerance = 1e-9;    ///< Relative residual of the momentum balance that counts as converged.
};

/// The contact forces f (N) and torques (N m, about y) of every body with its centre at the contact position y (m)
/// and turned by the contact rotation theta (rad, rotation vector, world frame, from the start of the substep; zero
/// for a body that does not rotate, whose torque is not read): the organ's evaluate phase.
using CouplingForces = std::function<void(const std::vector<Eigen::Vector3d>& y, const std::vector<Eigen::Vector3d>& theta,
                                          std::vector<Eigen::Vector3d>& f, std::vector<Eigen::Vector3d>& torque)>;
/// -d[F_i; torque_i]/d[y_j; theta_j] of the bodies at the last CouplingForces call (from the factor it used), in the
/// 6 x 6 block (i, j) of k (6 n by 6 n, zero on entry). Without a rotating body only the top-left 3 x 3 block of
/// each diagonal block (-dF_i/dy_i, N/m) is read: the bodies' Newton steps are taken one by one. With one, every
/// block is read (rows and columns of the rotation of a body that does not rotate excepted) and the bodies' steps
/// are taken together, their coupling through the organ included.
using CouplingStiffness = std::function<void(Eigen::MatrixXd& k)>;

/// Result of one coupled substep.
struct CouplingResult {
  std::vector<Eigen::Vector3d> x1;  ///< End positions (m).
  std::vector<Eigen::Vector3d> y;   ///< Contact positions at x1 (m): the poses the organ step commits at.
  std::vector<Eigen::Vector3d> f;   ///< Contact forces of the last evaluation (N), taken at y.
  std::vector<Eigen::Vector3d> theta;    ///< End rotation vectors of the substep (rad, world); zero if not rotating.
  std::vector<Eigen::Vector3d> theta_c;  ///< Contact rotations at theta (rad): the rotations the organ commits at.
  std::vector<Eigen::Vector3d> torque;   ///< Contact torques of the last evaluation (N m, about y), at theta_c.
  bool converged = false;           ///< False if max_iterations was reached first (counted by the caller).
  int evaluations = 0;              ///< Calls of CouplingForces.
};

/// Solves m (x1 - x0 - h v0) / h^2 = b + L F(y(x1)) for every body by Newton on the given force model, and for a
/// body that rotates also I (theta - h w0) / h^2 = torque_b + A T(y, theta_c) (I = inverse_inertia^-1, A the angular
/// factor, theta_c = (1 + tau / h) theta): Bullet's own update w1 = w0 + h I^-1 (torque_b + A T), R1 = exp(h w1) R0
/// then reaches exactly the rotation the organ was solved at (the gyroscopic term is left out: second order in w).
///
/// The first guess is the last substep's linear model (exact at rest), else free flight. For one body a bracketed
/// Illinois regula falsi safeguards the contact/no-contact cycle of a light probe on a stiff organ; if the iterations
/// run out on the free side of that bracket, the result is its contact side (the body is stopped, not let through). The forces are
/// last evaluated at the returned y (so the caller commits that evaluation); the stiffness is only evaluated inside
/// the iteration, at earlier iterates, so no stiffness at y is returned. Never throws (an empty body list returns at once; a non-finite Newton step is
/// skipped); the callbacks may throw, which propagates.
CouplingResult solve_implicit_coupling(const std::vector<CoupledBody>& bodies, const CouplingOptions& options,
                                       const CouplingForces& forces, const CouplingStiffness& stiffness);

}  // namespace organbem
