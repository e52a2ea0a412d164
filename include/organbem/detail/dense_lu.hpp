#pragma once
/// @file Dense LU factorisation (OpenBLAS LAPACK dgetrf/dgetrs) with a condition estimate.
#include <vector>

#include <Eigen/Core>

namespace organbem {

/// LU factors of a square matrix with partial pivoting.
struct DenseLu {
  Eigen::MatrixXd lu;          ///< n by n packed L and U factors.
  std::vector<int> pivots;     ///< n LAPACK pivot indices (1-based).
  double rcond = 0.0;          ///< Reciprocal 1-norm condition estimate (of the stored matrix).
  bool transposed = false;     ///< True if `lu` factors A^T (solves then use A = (A^T)^T).
};

/// Factors `a` (consumed), or A given as its transpose when `transposed`; throws Error if it is exactly singular.
DenseLu dense_lu_factor(Eigen::MatrixXd&& a, bool transposed = false);

/// Solves A X = B in place for all columns of `b` (n by m), A being the matrix given to dense_lu_factor; throws Error
/// on a row-count mismatch or a LAPACK failure.
void dense_lu_solve(const DenseLu& lu, Eigen::MatrixXd& b);

/// Outcome of the non-throwing variants below (for step loops, where nothing throws).
enum class LuStatus {
  kOk,            ///< Done.
  kNotSquare,     ///< The matrix is not square.
  kSingular,      ///< Exactly singular (a zero pivot).
  kSizeMismatch,  ///< The right-hand side has the wrong number of rows.
  kFailed,        ///< LAPACK reported an invalid argument or a failure.
};

/// As dense_lu_factor without throwing: kOk with `out` set, or why not (`out` then unspecified).
LuStatus dense_lu_try_factor(Eigen::MatrixXd&& a, DenseLu& out, bool transposed = false);

/// As dense_lu_solve without throwing: kOk, or why not (`b` then unspecified).
LuStatus dense_lu_try_solve(const DenseLu& lu, Eigen::MatrixXd& b);

}  // namespace organbem

namespace organbem {

/// Sets OpenBLAS's thread count for the lifetime of the scope and restores it after (for small factorisations inside
/// a step loop, where spinning BLAS threads cost more than they bring). Not thread-safe: OpenBLAS's count is global.
class BlasThreadScope {
 public:
  /// Uses `threads` BLAS threads (>= 1) until destruction.
  explicit BlasThreadScope(int threads);
  ~BlasThreadScope();
  BlasThreadScope(const BlasThreadScope&) = delete;
  BlasThreadScope& operator=(const BlasThreadScope&) = delete;

 private:
  int previous_ = 0;
};

}  // namespace organbem
