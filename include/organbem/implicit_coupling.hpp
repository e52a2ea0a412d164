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
};

/// Substep and iteration settings of the coupling.
struct CouplingOptions {
  double h = 1.0 / 240.0;     ///< Substep (s), > 0.
  double damping_time = 0.0;  ///< Kelvin–Voigt time tau (s): the contact sees y = x1 + tau (x1 - x0) / h.
  int max_iterations = 8;     ///< Force evaluations at most, >= 1.
  double tolerance = 1e-9;    ///< Relative residual of the momentum balance that counts as converged.
};

/// The contact forces (N) of every body at contact positions y (m): the organ's evaluate phase.
using CouplingForces = std::function<void(const std::vector<Eigen::Vector3d>& y, std::vector<Eigen::Vector3d>& f)>;
/// -dF/dy (N/m) of every body at the y of the last CouplingForces call (from the factor it used).
using CouplingStiffness = std::function<void(std::vector<Eigen::Matrix3d>& k)>;

/// Result of one coupled substep.
struct CouplingResult {
  std::vector<Eigen::Vector3d> x1;  ///< End positions (m).
  std::vector<Eigen::Vector3d> y;   ///< Contact positions at x1 (m): the poses the organ step commits at.
  std::vector<Eigen::Vector3d> f;   ///< Contact forces of the last evaluation (N), taken at y.
  bool converged = false;           ///< False if max_iterations was reached first (counted by the caller).
  int evaluations = 0;              ///< Calls of CouplingForces.
};

/// Solves m (x1 - x0 - h v0) / h^2 = b + L F(y(x1)) for every body by Newton on the given force model.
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
