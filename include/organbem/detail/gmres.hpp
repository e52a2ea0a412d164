#pragma once
/// @file Restarted GMRES with right preconditioning for a matrix-free operator (one or many right-hand sides).
#include <functional>
#include <vector>

#include <Eigen/Core>

namespace organbem {

/// y = Op x for vectors of the system's size n (y is resized by the callee).
using LinearOperator = std::function<void(const Eigen::VectorXd& x, Eigen::VectorXd& y)>;

/// Y = Op X for blocks of vectors (n x k; Y is resized by the callee).
using BlockOperator = std::function<void(const Eigen::MatrixXd& x, Eigen::MatrixXd& y)>;

/// GMRES settings.
struct GmresOptions {
  double tolerance = 1e-10;  ///< Stop at |b - A x| <= tolerance |b| (-), in (0, 1).
  int restart = 60;          ///< Krylov vectors per cycle, >= 1.
  int max_iterations = 1000; ///< Total iterations (operator applications), >= 1.
};

/// Outcome of a solve.
struct GmresResult {
  int iterations = 0;              ///< Operator applications.
  double relative_residual = 0.0;  ///< |b - A x| / |b| at exit (true residual, recomputed) (-).
  bool converged = false;          ///< relative_residual <= tolerance.
};

/// Solves A x = b by GMRES(restart) with right preconditioner M (A M^-1 y = b, x = M^-1 y; an empty M is the
/// identity); x holds the initial guess on entry (resized to zero if its size differs). Throws Error on bad options,
/// a size mismatch or a non-finite residual; an unconverged solve is reported, not thrown.
GmresResult gmres(const LinearOperator& a, const LinearOperator& m_inverse, const Eigen::VectorXd& b,
                  Eigen::VectorXd& x, const GmresOptions& options);

/// Solves A X = B (n x k) column by column as gmres does, with the k Krylov spaces built in lockstep so that each
/// step applies A and M^-1 to all unconverged columns at once (a matrix product, not k vector products); X holds the
/// initial guesses (resized to zero if its shape differs). Returns one result per column; throws as gmres does.
std::vector<GmresResult> gmres_many(const BlockOperator& a, const BlockOperator& m_inverse, const Eigen::MatrixXd& b,
                                    Eigen::MatrixXd& x, const GmresOptions& options);

}  // namespace organbem
