// Backward-Euler coupling of free bodies with a contact force model (include/organbem/implicit_coupling.hpp).
#include "organbem/implicit_coupling.hpp"

#include <algorithm>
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
  std::vector<Eigen::Matrix3d> inertia(nb, Eigen::Matrix3d::Zero());  // world inertia of the rotating bodies
  std::vector<char> rot(nb, 0);
  r.x1.resize(nb);
  r.y.resize(nb);
  r.f.assign(nb, Eigen::Vector3d::Zero());
  r.theta.assign(nb, Eigen::Vector3d::Zero());
  r.theta_c.assign(nb, Eigen::Vector3d::Zero());
  r.torque.assign(nb, Eigen::Vector3d::Zero());
  Eigen::MatrixXd k;

  // First guess: the linear model of the last solve (exact at rest), else free flight; the rotation from the last
  // torque (force-only model).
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
    if (d.rotates && d.inverse_inertia.allFinite()) {
      Eigen::Matrix3d inv;
      bool ok = false;
      d.inverse_inertia.computeInverseWithCheck(inv, ok);
      if (ok && inv.allFinite()) {
        rot[i] = 1;
        inertia[i] = inv;
        const Eigen::Vector3d t = d.torque_b + (d.have_last ? Eigen::Vector3d(d.angular_factor * d.last_torque)
                                                            : Eigen::Vector3d::Zero());
        r.theta[i] = h * d.w0 + h * h * (d.inverse_inertia * t);
        if (!r.theta[i].allFinite()) r.theta[i].setZero();
      }
    }
  }
  const bool any_rot = std::any_of(rot.begin(), rot.end(), [](char c) { return c != 0; });
  std::vector<int> offset(nb, 0);  // first unknown of each body in the joint Newton step (rotating sets)
  int unknowns = 0;
  for (size_t i = 0; i < nb; ++i) {
    offset[i] = unknowns;
    unknowns += rot[i] ? 6 : 3;
  }
  auto y_of = [&](size_t i) -> Eigen::Vector3d { return lead * r.x1[i] - (tau / h) * bodies[i].x0; };
  auto residual_at = [&](size_t i, const Eigen::Vector3d& x) -> Eigen::Vector3d {
    const CoupledBody& d = bodies[i];
    return big_m[i] * (x - d.x0 - h * d.v0) - d.b - d.linear_factor * r.f[i];
  };
  auto residual = [&](size_t i) -> Eigen::Vector3d { return residual_at(i, r.x1[i]); };
  // The angular balance in torque units (N m), so that it adds to the linear one in a work (N m) along a step.
  auto residual_rot_at = [&](size_t i, const Eigen::Vector3d& theta) -> Eigen::Vector3d {
    const CoupledBody& d = bodies[i];
    return inertia[i] * (theta - h * d.w0) / (h * h) - d.torque_b - d.angular_factor * r.torque[i];
  };
  auto residual_rot = [&](size_t i) -> Eigen::Vector3d { return residual_rot_at(i, r.theta[i]); };
  auto scale_of = [&](size_t i) {
    const CoupledBody& d = bodies[i];
    return d.b.norm() + r.f[i].norm() + big_m[i] * (r.x1[i] - d.x0 - h * d.v0).norm() + 1e-300;
  };
  auto scale_rot_of = [&](size_t i) {  // torques, and forces times the body's size
    const CoupledBody& d = bodies[i];
    return d.torque_b.norm() + r.torque[i].norm() + (inertia[i] * (r.theta[i] - h * d.w0)).norm() / (h * h) +
           std::max(d.radius, 0.0) * scale_of(i);
  };
  auto evaluate = [&]() {
    for (size_t i = 0; i < nb; ++i) {
      r.y[i] = y_of(i);
      r.theta_c[i] = lead * r.theta[i];
    }
    ++r.evaluations;
    forces(r.y, r.theta_c, r.f, r.torque);
  };

  // Safeguard for one body: Newton from the contact side can land just outside the contact (the equilibrium
  // penetration of a light probe on a stiff organ is far below the linearisation error), where K = 0 sends it back to
  // free flight: a cycle. Once an iterate with contact (a) and one without (b) are known, the root is bracketed on
  // the segment a-b (g is monotone: J = m/h^2 + (1 + tau/h) K is positive definite) and found by the Illinois variant
  // of regula falsi on phi(s) = (b - a) . g(a + s (b - a)). A rotating body's segment has 6 components: phi is then
  // the work of the linear and angular residuals along it.
  const bool single = nb == 1;
  const bool single_rot = single && rot[0];
  bool have_a = false, bracket = false;
  Eigen::Vector3d xa = Eigen::Vector3d::Zero(), xb = Eigen::Vector3d::Zero(), dir = Eigen::Vector3d::Zero();
  Eigen::Vector3d ta = Eigen::Vector3d::Zero(), dir_t = Eigen::Vector3d::Zero();
  double phi_a = 0, phi_b = 0, s_a = 0, s_b = 1;
  int side = 0;
  bool converged = false;
  const double tol = options.tolerance;
  auto phi_along = [&]() {  // dir . g at the current iterate
    double phi = dir.dot(residual(0));
    if (single_rot) phi += dir_t.dot(residual_rot(0));
    return phi;
  };
  auto dir_norm2 = [&]() { return dir.squaredNorm() + (single_rot ? dir_t.squaredNorm() : 0.0); };
  for (int it = 0; it < options.max_iterations; ++it) {
    evaluate();
    converged = true;
    for (size_t i = 0; i < nb; ++i) {
      if (!(residual(i).norm() <= tol * scale_of(i))) converged = false;
      if (rot[i] && !(residual_rot(i).norm() <= tol * scale_rot_of(i))) converged = false;
    }
    if (converged || it + 1 == options.max_iterations) break;
    if (single) {
      Eigen::Vector3d& x1 = r.x1[0];
      Eigen::Vector3d& th = r.theta[0];
      const bool contact = r.f[0].squaredNorm() > 0.0;
      if (bracket) {
        const double phi = phi_along();
        double s_now = (x1 - xa).dot(dir);
        if (single_rot) s_now += (th - ta).dot(dir_t);
        s_now /= dir_norm2();
        const double dir_len = single_rot ? std::sqrt(dir_norm2()) : dir.norm();
        if (std::abs(phi) <= tol * (scale_of(0) + (single_rot ? scale_rot_of(0) : 0.0)) * dir_len) {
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
        if (single_rot) th = ta + s_new * dir_t;
        continue;
      }
      if (!contact && have_a) {  // bracketed
        xb = x1;
        dir = xb - xa;
        if (single_rot) dir_t = th - ta;
        phi_b = phi_along();
        s_a = 0, s_b = 1, side = 0;
        bracket = dir_norm2() > 0 && phi_a < 0 && phi_b > 0;
        if (bracket) {
          x1 = xa + (phi_a / (phi_a - phi_b)) * dir;
          if (single_rot) th = ta + (phi_a / (phi_a - phi_b)) * dir_t;
          continue;
        }
      }
      if (contact) {
        xa = x1;
        ta = th;
        have_a = true;
      }
    }
    k.setZero(6 * nb, 6 * nb);
    stiffness(k);  // at the poses just evaluated: f unchanged
    if (!any_rot) {
      for (size_t i = 0; i < nb; ++i) {
        const Eigen::Vector3d g = residual(i);
        const Eigen::Matrix3d j = big_m[i] * Eigen::Matrix3d::Identity() +
                                  lead * bodies[i].linear_factor * k.block<3, 3>(6 * i, 6 * i);
        const Eigen::Vector3d dx = j.partialPivLu().solve(g);
        if (dx.allFinite()) r.x1[i] -= dx;
      }
    } else {
      // All bodies in one step: J = diag(m/h^2, I/h^2) + (1 + tau/h) diag(L, A) K over the unknowns (the translation
      // of every body, the rotation of the rotating ones), the organ's coupling between bodies included.
      Eigen::MatrixXd j = Eigen::MatrixXd::Zero(unknowns, unknowns);
      Eigen::VectorXd rhs(unknowns);
      for (size_t a = 0; a < nb; ++a) {
        const int ra = offset[a];
        const int na = rot[a] ? 6 : 3;
        j.block<3, 3>(ra, ra) = big_m[a] * Eigen::Matrix3d::Identity();
        rhs.segment<3>(ra) = residual(a);
        if (rot[a]) {
          // The rotation of a body far lighter than the organ is stiff: its inertia (I / h^2) can lie below the
          // rounding of the contact's rotational stiffness (~1e-16 K r^2), and a sphere's is zero in exact arithmetic.
          // A floor at 1e-12 K r^2 keeps that rounding from steering the step; above it, it changes nothing.
          const double floor =
              1e-12 * k.block<3, 3>(6 * a, 6 * a).norm() * std::max(bodies[a].radius * bodies[a].radius, 0.0);
          j.block<3, 3>(ra + 3, ra + 3) = inertia[a] / (h * h) + floor * Eigen::Matrix3d::Identity();
          rhs.segment<3>(ra + 3) = residual_rot(a);
        }
        for (size_t b = 0; b < nb; ++b) {
          const int nbk = rot[b] ? 6 : 3;
          const Eigen::MatrixXd kab = k.block(6 * a, 6 * b, na, nbk);
          j.block(ra, offset[b], 3, nbk) += lead * bodies[a].linear_factor * kab.topRows(3);
          if (rot[a]) j.block(ra + 3, offset[b], 3, nbk) += lead * bodies[a].angular_factor * kab.bottomRows(3);
        }
      }
      const Eigen::VectorXd dz = j.partialPivLu().solve(rhs);
      if (dz.allFinite())
        for (size_t a = 0; a < nb; ++a) {
          r.x1[a] -= dz.segment<3>(offset[a]);
          if (rot[a]) r.theta[a] -= dz.segment<3>(offset[a] + 3);
        }
    }
    if (single && have_a) {  // along the step just taken
      phi_a = (r.x1[0] - xa).dot(residual_at(0, xa));
      if (single_rot) phi_a += (r.theta[0] - ta).dot(residual_rot_at(0, ta));
    }
  }
  r.converged = converged;
  if (!converged && nb > 1) {
    // Several bodies: the joint Newton step has no safeguard for the contact/no-contact cycle of a light body on a
    // stiff organ (the bracket is one body's). Block Gauss-Seidel instead: each body in turn by the safeguarded
    // one-body solve, the others held where they are, until every balance holds (or the sweeps run out).
    const int sweeps = std::max(2, options.max_iterations / 4);
    CouplingOptions one = options;
    for (int sweep = 0; sweep < sweeps && !converged; ++sweep) {
      for (size_t i = 0; i < nb; ++i) {
        std::vector<Eigen::Vector3d> y_all(nb), th_all(nb), f_all(nb), t_all(nb);
        for (size_t j = 0; j < nb; ++j) {
          y_all[j] = y_of(j);
          th_all[j] = lead * r.theta[j];
        }
        CoupledBody bi = bodies[i];
        bi.rotates = rot[i] != 0;
        auto forces_i = [&](const std::vector<Eigen::Vector3d>& y, const std::vector<Eigen::Vector3d>& th,
                            std::vector<Eigen::Vector3d>& f, std::vector<Eigen::Vector3d>& t) {
          y_all[i] = y[0];
          th_all[i] = th[0];
          forces(y_all, th_all, f_all, t_all);
          f[0] = f_all[i];
          t[0] = t_all[i];
        };
        auto stiffness_i = [&](Eigen::MatrixXd& ki) {
          Eigen::MatrixXd kall = Eigen::MatrixXd::Zero(6 * nb, 6 * nb);
          stiffness(kall);
          ki = kall.block<6, 6>(6 * i, 6 * i);
        };
        const CouplingResult ri = solve_implicit_coupling({bi}, one, forces_i, stiffness_i);
        r.evaluations += ri.evaluations;
        r.x1[i] = ri.x1[0];
        r.theta[i] = ri.theta[0];
      }
      evaluate();  // every body at its new place: the forces the caller commits, and the balances checked
      converged = true;
      for (size_t i = 0; i < nb; ++i) {
        if (!(residual(i).norm() <= tol * scale_of(i))) converged = false;
        if (rot[i] && !(residual_rot(i).norm() <= tol * scale_rot_of(i))) converged = false;
      }
    }
    r.converged = converged;
  }
  if (!converged && single && have_a && r.f[0].squaredNorm() == 0.0) {
    // Out of iterations on the free side of a bracket (a near-massless body on a stiff organ: the root lies closer to
    // the contact onset than positions resolve): end on the contact side, so the body is stopped, not let through.
    // The caller limits the energy that force may give (BulletOrgan: energy_injection).
    r.x1[0] = xa;
    r.theta[0] = ta;
    evaluate();
  }
  for (size_t i = 0; i < nb; ++i) {
    r.y[i] = y_of(i);
    r.theta_c[i] = lead * r.theta[i];
  }
  return r;
}

}  // namespace organbem
