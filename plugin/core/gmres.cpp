#include "organbem/detail/gmres.hpp"

#include <cmath>
#include <string>
#include <vector>

#include "organbem/error.hpp"

namespace organbem {

GmresResult gmres(const LinearOperator& a, const LinearOperator& m_inverse, const Eigen::VectorXd& b,
                  Eigen::VectorXd& x, const GmresOptions& o) {
  if (!(o.tolerance > 0.0 && o.tolerance < 1.0))
    throw Error("gmres: tolerance must be in (0, 1), got " + error_number(o.tolerance));
  if (o.restart < 1 || o.max_iterations < 1) throw Error("gmres: restart and max_iterations must be at least 1");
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
      for (int j = 0; j < k; ++j) {  // previous Givens rotations
        const double t = cs[j] * h(j, k) + sn[j] * h(j + 1, k);
        h(j + 1, k) = -sn[j] * h(j, k) + cs[j] * h(j + 1, k);
        h(j, k) = t;
      }
      const double rho = std::hypot(h(k, k), h(k + 1, k));
      if (rho == 0.0) break;
      cs[k] = h(k, k) / rho;
      sn[k] = h(k + 1, k) / rho;
      h(k, k) = rho;
      h(k + 1, k) = 0.0;
      g[k + 1] = -sn[k] * g[k];
      g[k] *= cs[k];
      if (!std::isfinite(g[k + 1])) throw Error("gmres: the residual is not finite");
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

}  // namespace organbem
