// Backward-Euler coupling of free bodies with a contact force model (include/organbem/implicit_coupling.hpp).
#include "organbem/implicit_coupling.hpp"

#include <cmath>

#include <Eigen/LU>

namespace organbem {

CouplingResult solve_implicit_coupling(const std::vector<CoupledBody>& bodies, const CouplingOptions& options,
                                       const CouplingForces& forces, const CouplingStiffness& stiffness) {
  CouplingResult r;
  const size_t nb = bodies.size();
  if (nb == 0) {
    r.converged = true;
    return r;
  }
  const double h = options.h, tau = options.damping_time;
  const double lead = 1.0 + tau / h;  // dy/dx1
  std::vector<double> big_m(nb);
  r.x1.resize(nb);
  r.y.resize(nb);
  r.f.assign(nb, Eigen::Vector3d::Zero());
  std::vector<Eigen::Matrix3d> k(nb, Eigen::Matrix3d::Zero());

  // First guess: the linear model of the last solve (exact at rest), else free flight.
  for (size_t i = 0; i < nb; ++i) {
    const CoupledBody& d = bodies[i];
    big_m[i] = d.mass / (h * h);
    Eigen::Matrix3d j = big_m[i] * Eigen::Matrix3d::Identity();
    Eigen::Vector3d rhs = big_m[i] * (d.x0 + h * d.v0) + d.b;
    if (d.have_last) {
      j += lead * d.linear_factor * d.last_k;
      rhs += d.linear_factor * (d.last_force + d.last_k * (d.last_y + (tau / h) * d.x0));
    }
    r.x1[i] = j.partialPivLu().solve(rhs);
    if (!r.x1[i].allFinite()) r.x1[i] = d.x0 + h * d.v0 + d.b / big_m[i];
  }
  auto y_of = [&](size_t i) -> Eigen::Vector3d { return lead * r.x1[i] - (tau / h) * bodies[i].x0; };
  auto residual_at = [&](size_t i, const Eigen::Vector3d& x) -> Eigen::Vector3d {
    const CoupledBody& d = bodies[i];
    return big_m[i] * (x - d.x0 - h * d.v0) - d.b - d.linear_factor * r.f[i];
  };
  auto residual = [&](size_t i) -> Eigen::Vector3d { return residual_at(i, r.x1[i]); };
  auto scale_of = [&](size_t i) {
    const CoupledBody& d = bodies[i];
    return d.b.norm() + r.f[i].norm() + big_m[i] * (r.x1[i] - d.x0 - h * d.v0).norm() + 1e-300;
  };
  auto evaluate = [&]() {
    for (size_t i = 0; i < nb; ++i) r.y[i] = y_of(i);
    ++r.evaluations;
    forces(r.y, r.f);
  };

  // Safeguard for one body: Newton from the contact side can land just outside the contact (the equilibrium
  // penetration of a light probe on a stiff organ is far below the linearisation error), where K = 0 sends it back to
  // free flight: a cycle. Once an iterate with contact (a) and one without (b) are known, the root is bracketed on
  // the segment a-b (g is monotone: J = m/h^2 + (1 + tau/h) K is positive definite) and found by the Illinois variant
  // of regula falsi on phi(s) = (b - a) . g(a + s (b - a)).
  const bool single = nb == 1;
  bool have_a = false, bracket = false;
  Eigen::Vector3d xa = Eigen::Vector3d::Zero(), xb = Eigen::Vector3d::Zero(), dir = Eigen::Vector3d::Zero();
  double phi_a = 0, phi_b = 0, s_a = 0, s_b = 1;
  int side = 0;
  bool converged = false;
  const double tol = options.tolerance;
  for (int it = 0; it < options.max_iterations; ++it) {
    evaluate();
    converged = true;
    for (size_t i = 0; i < nb; ++i)
      if (!(residual(i).norm() <= tol * scale_of(i))) converged = false;
    if (converged || it + 1 == options.max_iterations) break;
    if (single) {
      Eigen::Vector3d& x1 = r.x1[0];
      const bool contact = r.f[0].squaredNorm() > 0.0;
      if (bracket) {
        const double phi = dir.dot(residual(0));
        const double s_now = (x1 - xa).dot(dir) / dir.squaredNorm();
        if (std::abs(phi) <= tol * scale_of(0) * dir.norm()) {
          converged = true;
          break;
        }
        if (phi < 0) {
          s_a = s_now, phi_a = phi;
          if (side == -1) phi_b *= 0.5;
          side = -1;
        } else {
          s_b = s_now, phi_b = phi;
          if (side == 1) phi_a *= 0.5;
          side = 1;
        }
        const double s_new = s_a - phi_a * (s_b - s_a) / (phi_b - phi_a);
        x1 = xa + s_new * dir;
        continue;
      }
      if (!contact && have_a) {  // bracketed
        xb = x1;
        dir = xb - xa;
        phi_b = dir.dot(residual(0));
        s_a = 0, s_b = 1, side = 0;
        bracket = dir.squaredNorm() > 0 && phi_a < 0 && phi_b > 0;
        if (bracket) {
          x1 = xa + (phi_a / (phi_a - phi_b)) * dir;
          continue;
        }
      }
      if (contact) {
        xa = x1;
        have_a = true;
      }
    }
    stiffness(k);  // at the poses just evaluated: f unchanged
    for (size_t i = 0; i < nb; ++i) {
      const Eigen::Vector3d g = residual(i);
      const Eigen::Matrix3d j = big_m[i] * Eigen::Matrix3d::Identity() + lead * bodies[i].linear_factor * k[i];
      const Eigen::Vector3d dx = j.partialPivLu().solve(g);
      if (dx.allFinite()) r.x1[i] -= dx;
    }
    if (single && have_a) phi_a = (r.x1[0] - xa).dot(residual_at(0, xa));  // along the step just taken
  }
  r.converged = converged;
  if (!converged && single && have_a && r.f[0].squaredNorm() == 0.0) {
    // Out of iterations on the free side of a bracket (a near-massless body on a stiff organ: the root lies closer to
    // the contact onset than positions resolve): end on the contact side, so the body is stopped, not let through.
    // The caller limits the energy that force may give (BulletOrgan: energy_injection).
    r.x1[0] = xa;
    evaluate();
  }
  for (size_t i = 0; i < nb; ++i) r.y[i] = y_of(i);
  return r;
}

}  // namespace organbem
