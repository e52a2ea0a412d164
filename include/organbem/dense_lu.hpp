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

/// Solves A X = B in place for all columns of `b` (n by m), A being the matrix given to dense_lu_factor.
void dense_lu_solve(const DenseLu& lu, Eigen::MatrixXd& b);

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
