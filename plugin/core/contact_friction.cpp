// Coulomb friction on the capacitance system (include/organbem/contact_solve.hpp, ContactKind::kCoulomb).
//
// Unknowns: the nodal traction of every candidate in its local frame y_i = R_i^T t_i, R_i = [n_i e1_i e2_i]
// (kStick: R_i = I), i.e. p_i = y_i0 (pressure) and tau_i = y_i(1:2). Local gap g_i = R_i^T (u_i - target_i)
// = sum_j HL_ij y_j - rl_i with the local compliance blocks HL_ij = R_i^T H_ij R_j (m/Pa, the 3x3 blocks of
// solve_contact) and rl_i = R_i^T (target_i - L base_i): w_i = g_i0 (normal gap), s_i = g_i(1:2) (slip).
//
// Equations (Alart & Curnier, Comput. Methods Appl. Mech. Engrg. 92 (1991) 353; the augmented Lagrangian form of
// the Signorini-Coulomb conditions), with rho_i = 3 / trace(H_ii) (the vertex's own stiffness, Pa/m) so that every
// residual is a traction (Pa):
//   kStick:                F_i = rho g_i                                       (bilateral)
//   else, p^ = p - rho w:  open     (p^ <= 0):                  F = y          (t = 0)
//                          contact  (p^ > 0):     F_0 = rho w
//     frictionless or mu = 0:                     F_t = tau
//     sigma = tau - rho s: stick (|sigma| <= mu p^):            F_t = rho s
//                          slip  (|sigma| >  mu p^):            F_t = tau - mu p^ sigma / |sigma|
// F = 0 is equivalent to p >= 0, w >= 0, p w = 0, |tau| <= mu p, s = 0 inside the cone, tau = -mu p s/|s| on it.
// F is piecewise smooth: the semi-smooth Newton step solves J dy = -F with J = A + B HL from the active piece
// (dF_i = A_i dy_i + B_i dg_i); components whose row is the identity (open vertices, tangential rows of frictionless
// contacts) are eliminated, so the dense solve has 1 unknown per frictionless and 3 per stick / Coulomb contact
// vertex, as the reference's. A backtracking (Armijo) line search on |F|^2 globalises it; once the pieces are
// identified the convergence is quadratic (exact in one step for stick / frictionless pieces).
//
// Cost per Newton step for k candidates of which a are in contact: (2/3) (3a)^3 flops for the LU, 27 a k for the
// Jacobian rows, 9 a k per residual evaluation (line search); columns of H are gathered lazily as in solve_contact.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "contact_candidates.hpp"

namespace organbem::detail {

namespace {

constexpr double kTolerance = 1e-10;  // |F|_inf relative to the largest traction component
constexpr int kHalvings = 12;         // line-search step halvings before the best trial (or the full step) is taken

enum State : char { kOpen, kNormal, kStickState, kSlipState, kBilateral };

struct Piece {
  Eigen::Vector3d f;  // residual (Pa, local)
  Eigen::Matrix3d a;  // dF / dy
  Eigen::Matrix3d b;  // dF / dg
  State state = kOpen;
};

class FrictionProblem {
 public:
  FrictionProblem(const OrganModel& model, const std::vector<Candidate>& cand, const Eigen::VectorXd& base)
      : model_(model), cand_(cand), k_(static_cast<int>(cand.size())) {
    frame_.resize(k_);
    rl_.resize(3 * k_);
    rho_.assign(k_, 0.0);
    have_.assign(k_, 0);
    hl_.setZero(3 * k_, 3 * k_);
    const double L = model.length_scale;
    for (int i = 0; i < k_; ++i) {
      Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
      if (!cand[i].stick) {
        const Eigen::Vector3d n = cand[i].normal;
        const Eigen::Vector3d e1 = n.unitOrthogonal();
        r.col(0) = n;
        r.col(1) = e1;
        r.col(2) = n.cross(e1);
      }
      frame_[i] = r;
      rl_.segment<3>(3 * i) = r.transpose() * (cand[i].target - L * base.segment<3>(3 * cand[i].free_index));
      // rho from the diagonal block alone (trace is frame-invariant): 3 / trace(H_ii).
      const Eigen::Matrix3d hii = physical_block(i, i);
      const double tr = hii.trace();
      rho_[i] = tr > 0.0 && std::isfinite(tr) ? 3.0 / tr : 0.0;
    }
    double rmax = 0.0;
    for (double r : rho_) rmax = std::max(rmax, r);
    for (double& r : rho_)
      if (!(r > 0.0)) r = rmax > 0.0 ? rmax : 1.0;
  }

  int size() const { return k_; }
  const Eigen::VectorXd& rl() const { return rl_; }
  const Eigen::MatrixXd& hl() const { return hl_; }
  const Eigen::Matrix3d& frame(int i) const { return frame_[i]; }
  double rho(int i) const { return rho_[i]; }
  bool gathered(int j) const { return have_[j]; }

  // Physical compliance block (m/Pa): displacement of candidate i per unit hat traction at candidate j.
  Eigen::Matrix3d physical_block(int i, int j) const {
    const DeformationBasis& basis = model_.basis;
    const int v = cand_[j].vertex, fi = cand_[i].free_index;
    Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
    double buf[3];
    for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
      const int c0 = basis.node_column[basis.vertex_nodes[q]];
      for (int d = 0; d < 3; ++d) b.col(d) += Eigen::Map<const Eigen::Vector3d>(basis_rows(basis, c0 + d, fi, buf));
    }
    return (model_.length_scale / model_.traction_scale) * b;
  }

  // Local column blocks HL_ij, i = 0..k-1, of candidate j (read from the basis once).
  void gather(int j) {
    if (have_[j]) return;
    Eigen::Matrix<double, Eigen::Dynamic, 3> h;
    gather_compliance(model_, cand_, j, h);
    for (int i = 0; i < k_; ++i)
      hl_.block<3, 3>(3 * i, 3 * j).noalias() = frame_[i].transpose() * h.middleRows<3>(3 * i) * frame_[j];
    have_[j] = 1;
  }

  // g = HL y - rl over the gathered columns (the others carry no traction).
  void gap(const Eigen::VectorXd& y, Eigen::VectorXd& g) const {
    g = -rl_;
    for (int j = 0; j < k_; ++j)
      if (have_[j] && !y.segment<3>(3 * j).isZero(0.0)) g.noalias() += hl_.middleCols<3>(3 * j) * y.segment<3>(3 * j);
  }

  // The active piece of candidate i at (y_i, g_i).
  Piece piece(int i, const Eigen::Vector3d& y, const Eigen::Vector3d& g) const {
    Piece pc;
    pc.a.setZero();
    pc.b.setZero();
    const double rho = rho_[i];
    const Candidate& c = cand_[i];
    if (c.stick) {
      pc.state = kBilateral;
      pc.f = rho * g;
      pc.b.diagonal().setConstant(rho);
      return pc;
    }
    const double ph = y[0] - rho * g[0];
    if (!(ph > 0.0)) {
      pc.state = kOpen;
      pc.f = y;
      pc.a.setIdentity();
      return pc;
    }
    pc.f[0] = rho * g[0];
    pc.b(0, 0) = rho;
    const Eigen::Vector2d tau = y.tail<2>(), s = g.tail<2>();
    const double mu = c.coulomb ? c.mu : 0.0;
    if (mu == 0.0) {
      pc.state = c.coulomb && !s.isZero(0.0) ? kSlipState : kNormal;
      pc.f.tail<2>() = tau;
      pc.a.bottomRightCorner<2, 2>().setIdentity();
      return pc;
    }
    const Eigen::Vector2d sigma = tau - rho * s;
    const double ns = sigma.norm(), radius = mu * ph;
    if (ns <= radius) {
      pc.state = kStickState;
      pc.f.tail<2>() = rho * s;
      pc.b.bottomRightCorner<2, 2>().diagonal().setConstant(rho);
      return pc;
    }
    pc.state = kSlipState;
    const Eigen::Vector2d h = sigma / ns;
    pc.f.tail<2>() = tau - radius * h;
    const Eigen::Matrix2d p = (radius / ns) * (Eigen::Matrix2d::Identity() - h * h.transpose());
    // dF_t = dtau - mu h dp^ - P dsigma, dp^ = dp - rho dw, dsigma = dtau - rho ds.
    pc.a.block<2, 1>(1, 0) = -mu * h;
    pc.a.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() - p;
    pc.b.block<2, 1>(1, 0) = mu * rho * h;
    pc.b.bottomRightCorner<2, 2>() = rho * p;
    return pc;
  }

  // Residual of every candidate at (y, g); returns |F|^2 (pieces optional).
  double residual(const Eigen::VectorXd& y, const Eigen::VectorXd& g, std::vector<Piece>* pieces,
                  double* fmax) const {
    double sum = 0.0, mx = 0.0;
    if (pieces) pieces->resize(k_);
    for (int i = 0; i < k_; ++i) {
      Piece pc = piece(i, y.segment<3>(3 * i), g.segment<3>(3 * i));
      sum += pc.f.squaredNorm();
      mx = std::max(mx, pc.f.cwiseAbs().maxCoeff());
      if (pieces) (*pieces)[i] = pc;
    }
    if (fmax) *fmax = mx;
    return std::isfinite(sum) ? sum : std::numeric_limits<double>::infinity();
  }

 private:
  const OrganModel& model_;
  const std::vector<Candidate>& cand_;
  int k_;
  std::vector<Eigen::Matrix3d> frame_;
  Eigen::VectorXd rl_;
  std::vector<double> rho_;
  std::vector<char> have_;
  Eigen::MatrixXd hl_;  // 3k x 3k local compliance, column blocks valid where have_
};

// A row c of a piece is the identity on its own unknown (eliminated: dy_c = -F_c).
bool identity_row(const Piece& pc, int c) {
  for (int e = 0; e < 3; ++e)
    if (pc.a(c, e) != (e == c ? 1.0 : 0.0) || pc.b(c, e) != 0.0) return false;
  return true;
}

}  // namespace

void solve_friction(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                    const std::vector<Candidate>& cand, const Eigen::VectorXd& base, int max_iterations,
                    ContactSolution& sol, const Eigen::Matrix<double, Eigen::Dynamic, 3>* warm, bool response) {
  (void)constraints;
  FrictionProblem pb(model, cand, base);
  const int k = pb.size();
  const int cap = std::max(1, max_iterations);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(3 * k), g, dy(3 * k), dg, yt, gt;
  if (warm && warm->rows() == k && warm->allFinite())
    for (int i = 0; i < k; ++i) {
      const Eigen::Vector3d t = warm->row(i).transpose();
      if (t.isZero(0.0)) continue;
      Eigen::Vector3d yl = pb.frame(i).transpose() * t;
      pb.gather(i);
      y.segment<3>(3 * i) = yl;
    }
  pb.gap(y, g);
  std::vector<Piece> pieces;
  double fmax = 0.0;
  double theta = pb.residual(y, g, &pieces, &fmax);
  sol.converged = false;
  sol.iterations = 0;
  std::vector<int> free_rows;
  std::vector<char> free_flag(3 * k);
  for (int it = 0;; ++it) {
    const double ymax = y.size() ? y.cwiseAbs().maxCoeff() : 0.0;
    if (fmax <= kTolerance * ymax || fmax == 0.0) {
      sol.converged = true;
      break;
    }
    if (it >= cap || !std::isfinite(theta)) break;
    // Newton step: eliminated components first, then the dense system on the others.
    for (int i = 0; i < k; ++i)
      if (pieces[i].state != kOpen) pb.gather(i);
    free_rows.clear();
    for (int i = 0; i < k; ++i)
      for (int c = 0; c < 3; ++c) {
        const int u = 3 * i + c;
        free_flag[u] = !identity_row(pieces[i], c);
        if (free_flag[u]) free_rows.push_back(u);
        else dy[u] = -pieces[i].f[c];
      }
    const int mf = static_cast<int>(free_rows.size());
    Eigen::MatrixXd jm(mf, mf);
    Eigen::VectorXd rhs(mf);
    const Eigen::MatrixXd& hl = pb.hl();
    Eigen::RowVectorXd row(3 * k);
    for (int a = 0; a < mf; ++a) {
      const int u = free_rows[a], i = u / 3, c = u % 3;
      const Piece& pc = pieces[i];
      // Row c of B_i HL_i. (over the gathered columns; others are open with dy = -y = 0) plus A_i.
      row.noalias() = pc.b.row(c) * hl.middleRows<3>(3 * i);
      row.segment<3>(3 * i) += pc.a.row(c);
      double r = -pc.f[c];
      for (int j = 0; j < k; ++j) {
        if (!pb.gathered(j) && j != i) continue;
        for (int e = 0; e < 3; ++e) {
          const int v = 3 * j + e;
          if (!free_flag[v] && dy[v] != 0.0) r -= row[v] * dy[v];
        }
      }
      rhs[a] = r;
      for (int b = 0; b < mf; ++b) jm(a, b) = row[free_rows[b]];
    }
    ++sol.iterations;
    Eigen::VectorXd step;
    if (!solve_small(jm, rhs, step, sol.regularized)) break;
    for (int a = 0; a < mf; ++a) dy[free_rows[a]] = step[a];
    // Every vertex with a nonzero step is in contact now or was (gathered), so dg = HL dy is exact.
    dg.setZero(3 * k);
    for (int j = 0; j < k; ++j)
      if (!dy.segment<3>(3 * j).isZero(0.0)) {
        pb.gather(j);
        dg.noalias() += hl.middleCols<3>(3 * j) * dy.segment<3>(3 * j);
      }
    // Armijo backtracking on |F|^2 (the Newton direction descends wherever F is differentiable).
    double alpha = 1.0, best_alpha = 1.0, best_theta = std::numeric_limits<double>::infinity();
    bool accepted = false;
    for (int h = 0; h <= kHalvings; ++h, alpha *= 0.5) {
      yt = y + alpha * dy;
      gt = g + alpha * dg;
      const double th = pb.residual(yt, gt, nullptr, nullptr);
      if (th < best_theta) {
        best_theta = th;
        best_alpha = alpha;
      }
      if (th <= (1.0 - 2e-4 * alpha) * theta) {
        best_alpha = alpha;
        accepted = true;
        break;
      }
    }
    // No sufficient decrease: the best trial if it decreases at all, else the full step (leaves a kink's cycle).
    if (!accepted && !(best_theta < theta)) best_alpha = 1.0;
    yt = y + best_alpha * dy;
    gt = g + best_alpha * dg;
    if (!yt.allFinite() || !gt.allFinite()) break;
    y = yt;
    pb.gap(y, g);  // recomputed, not updated, so that round-off does not accumulate
    theta = pb.residual(y, g, &pieces, &fmax);
  }

  // Output: world tractions of the contact vertices (open ones exactly zero, frictionless ones exactly normal).
  const DeformationBasis& basis = model.basis;
  const double s = 1.0 / model.traction_scale;
  if (response) sol.x = base;
  BasisTerms terms;  // a compressed basis adds them at the end, through its blocks
  for (int i = 0; i < k; ++i) {
    const Piece& pc = pieces[i];
    if (pc.state == kOpen) continue;
    const int ci = cand[i].constraint;
    const Eigen::Matrix3d& r = pb.frame(i);
    Eigen::Vector3d yl = y.segment<3>(3 * i);
    if (pc.state == kNormal) yl.tail<2>().setZero();
    const Eigen::Vector3d t = r * yl;
    sol.active[ci] = 1;
    sol.traction.row(ci) = t.transpose();
    if (pc.state == kSlipState) {
      sol.sliding[ci] = 1;
      sol.slip.row(ci) = (r.rightCols<2>() * g.segment<2>(3 * i + 1)).transpose();
    }
    if (response) add_vertex_load(basis, cand[i].vertex, t, s, terms, sol.x);
  }
  if (response && basis.compressed) add_basis_columns(basis, terms, {}, sol.x);
}

}  // namespace organbem::detail
