#include "organbem/detail/gmres.hpp"

#include <cmath>
#include <string>
#include <vector>

#include "organbem/error.hpp"

namespace organbem {

namespace {

void check_options(const GmresOptions& o) {
  if (!(o.tolerance > 0.0 && o.tolerance < 1.0))
    throw Error("gmres: tolerance must be in (0, 1), got " + error_number(o.tolerance));
  if (o.restart < 1 || o.max_iterations < 1) throw Error("gmres: restart and max_iterations must be at least 1");
}

// Givens rotations and the next rotation of column k of the Hessenberg h (one right-hand side); g is the rotated
// residual. Returns false on a zero pivot (breakdown).
bool rotate_column(Eigen::MatrixXd& h, Eigen::Ref<Eigen::VectorXd> cs, Eigen::Ref<Eigen::VectorXd> sn,
                   Eigen::Ref<Eigen::VectorXd> g, int k) {
  for (int j = 0; j < k; ++j) {
    const double t = cs[j] * h(j, k) + sn[j] * h(j + 1, k);
    h(j + 1, k) = -sn[j] * h(j, k) + cs[j] * h(j + 1, k);
    h(j, k) = t;
  }
  const double rho = std::hypot(h(k, k), h(k + 1, k));
  if (rho == 0.0) return false;
  cs[k] = h(k, k) / rho;
  sn[k] = h(k + 1, k) / rho;
  h(k, k) = rho;
  h(k + 1, k) = 0.0;
  g[k + 1] = -sn[k] * g[k];
  g[k] *= cs[k];
  if (!std::isfinite(g[k + 1])) throw Error("gmres: the residual is not finite");
  return true;
}

}  // namespace

GmresResult gmres(const LinearOperator& a, const LinearOperator& m_inverse, const Eigen::VectorXd& b,
                  Eigen::VectorXd& x, const GmresOptions& o) {
  check_options(o);
  const Eigen::Index n = b.size();
  if (x.size() != n) x = Eigen::VectorXd::Zero(n);
  GmresResult res;
  const double bnorm = b.norm();
  if (bnorm == 0.0) {
    x.setZero();
    res.converged = true;
    return res;
  }
  const int m = o.restart;
  Eigen::MatrixXd v(n, m + 1);
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(m + 1, m);
  Eigen::VectorXd cs(m), sn(m), g(m + 1), w, z, ax;
  auto precondition = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
    if (m_inverse) {
      m_inverse(in, out);
    } else {
      out = in;
    }
  };
  while (true) {
    a(x, ax);
    Eigen::VectorXd r = b - ax;
    double beta = r.norm();
    if (!std::isfinite(beta)) throw Error("gmres: the residual is not finite");
    res.relative_residual = beta / bnorm;
    if (res.relative_residual <= o.tolerance) {
      res.converged = true;
      return res;
    }
    if (res.iterations >= o.max_iterations) return res;
    v.col(0) = r / beta;
    g.setZero();
    g[0] = beta;
    h.setZero();
    int k = 0;
    for (; k < m && res.iterations < o.max_iterations; ++k) {
      precondition(v.col(k), z);
      a(z, w);
      ++res.iterations;
      for (int j = 0; j <= k; ++j) {  // modified Gram-Schmidt
        h(j, k) = v.col(j).dot(w);
        w -= h(j, k) * v.col(j);
      }
      h(k + 1, k) = w.norm();
      if (h(k + 1, k) > 0.0) v.col(k + 1) = w / h(k + 1, k);
      if (!rotate_column(h, cs, sn, g, k)) break;
      if (std::abs(g[k + 1]) <= o.tolerance * bnorm) {
        ++k;
        break;
      }
    }
    if (k == 0) return res;  // breakdown before any step
    // y = H^-1 g (upper triangular k x k), x += M^-1 V y.
    const Eigen::VectorXd y = h.topLeftCorner(k, k).triangularView<Eigen::Upper>().solve(g.head(k));
    precondition(v.leftCols(k) * y, z);
    x += z;
  }
}

std::vector<GmresResult> gmres_many(const BlockOperator& a, const BlockOperator& m_inverse, const Eigen::MatrixXd& b,
                                    Eigen::MatrixXd& x, const GmresOptions& o) {
  check_options(o);
  const Eigen::Index n = b.rows();
  const int nc = static_cast<int>(b.cols());
  if (x.rows() != n || x.cols() != nc) x = Eigen::MatrixXd::Zero(n, nc);
  std::vector<GmresResult> res(nc);
  const Eigen::VectorXd bnorm = b.colwise().norm().transpose();
  auto precondition = [&](const Eigen::MatrixXd& in, Eigen::MatrixXd& out) {
    if (m_inverse) {
      m_inverse(in, out);
    } else {
      out = in;
    }
  };
  // Columns of `from` listed in `which`.
  auto gather = [n](const Eigen::MatrixXd& from, const std::vector<int>& which) {
    Eigen::MatrixXd out(n, static_cast<Eigen::Index>(which.size()));
    for (size_t q = 0; q < which.size(); ++q) out.col(static_cast<Eigen::Index>(q)) = from.col(which[q]);
    return out;
  };
  std::vector<int> active;
  for (int j = 0; j < nc; ++j) {
    if (bnorm[j] == 0.0) {
      x.col(j).setZero();
      res[j].converged = true;
    } else {
      active.push_back(j);
    }
  }
  const int m = o.restart;
  Eigen::MatrixXd ax, z, w;
  while (!active.empty()) {
    a(gather(x, active), ax);
    const Eigen::MatrixXd r = gather(b, active) - ax;
    std::vector<int> run, run_row;  // columns that take another cycle, and their row in r
    std::vector<double> beta;
    for (size_t q = 0; q < active.size(); ++q) {
      const int j = active[q];
      const double bt = r.col(static_cast<Eigen::Index>(q)).norm();
      if (!std::isfinite(bt)) throw Error("gmres: the residual is not finite");
      res[j].relative_residual = bt / bnorm[j];
      if (res[j].relative_residual <= o.tolerance) {
        res[j].converged = true;
      } else if (res[j].iterations < o.max_iterations) {
        run.push_back(j);
        run_row.push_back(static_cast<int>(q));
        beta.push_back(bt);
      }
    }
    const int nr = static_cast<int>(run.size());
    if (nr == 0) break;
    std::vector<Eigen::MatrixXd> v(m + 1, Eigen::MatrixXd(n, nr));
    std::vector<Eigen::MatrixXd> h(nr, Eigen::MatrixXd::Zero(m + 1, m));
    Eigen::MatrixXd cs(m, nr), sn(m, nr), g = Eigen::MatrixXd::Zero(m + 1, nr);
    for (int q = 0; q < nr; ++q) {
      v[0].col(q) = r.col(run_row[q]) / beta[q];
      g(0, q) = beta[q];
    }
    std::vector<int> steps(nr, 0);
    std::vector<char> going(nr, 1);
    for (int k = 0; k < m; ++k) {
      std::vector<int> go;
      for (int q = 0; q < nr; ++q) {
        if (going[q] && res[run[q]].iterations >= o.max_iterations) going[q] = 0;
        if (going[q]) go.push_back(q);
      }
      if (go.empty()) break;
      precondition(gather(v[k], go), z);
      a(z, w);
      for (size_t i = 0; i < go.size(); ++i) {
        const int q = go[i];
        ++res[run[q]].iterations;
        auto wq = w.col(static_cast<Eigen::Index>(i));
        for (int j = 0; j <= k; ++j) {  // modified Gram-Schmidt
          h[q](j, k) = v[j].col(q).dot(wq);
          wq -= h[q](j, k) * v[j].col(q);
        }
        h[q](k + 1, k) = wq.norm();
        if (h[q](k + 1, k) > 0.0) v[k + 1].col(q) = wq / h[q](k + 1, k);
        if (!rotate_column(h[q], cs.col(q), sn.col(q), g.col(q), k)) {
          going[q] = 0;
          continue;
        }
        steps[q] = k + 1;
        if (std::abs(g(k + 1, q)) <= o.tolerance * bnorm[run[q]]) going[q] = 0;
      }
    }
    // x += M^-1 V y per column, y = H^-1 g (upper triangular steps x steps).
    Eigen::MatrixXd update = Eigen::MatrixXd::Zero(n, nr);
    active.clear();
    for (int q = 0; q < nr; ++q) {
      const int k = steps[q];
      if (k == 0) continue;  // breakdown before any step: reported unconverged
      const Eigen::VectorXd y = h[q].topLeftCorner(k, k).triangularView<Eigen::Upper>().solve(g.col(q).head(k));
      for (int i = 0; i < k; ++i) update.col(q) += y[i] * v[i].col(q);
      active.push_back(q);
    }
    precondition(update, z);
    for (int& q : active) {
      x.col(run[q]) += z.col(q);
      q = run[q];
    }
  }
  return res;
}

}  // namespace organbem
