#include "organbem/detail/dense_lu.hpp"

#include <string>

#include "organbem/error.hpp"

extern "C" {
void dgetrf_(const int* m, const int* n, double* a, const int* lda, int* ipiv, int* info);
void dgetrs_(const char* trans, const int* n, const int* nrhs, const double* a, const int* lda, const int* ipiv,
             double* b, const int* ldb, int* info, std::size_t trans_len);
void dgecon_(const char* norm, const int* n, const double* a, const int* lda, const double* anorm, double* rcond,
             double* work, int* iwork, int* info, std::size_t norm_len);
}

namespace organbem {

namespace {

// dgetrf + dgecon into f; returns LAPACK's info (< 0 bad argument, > 0 the 1-based zero-pivot column).
int factor(Eigen::MatrixXd&& a, bool transposed, DenseLu& f) {
  f.transposed = transposed;
  f.rcond = 0.0;
  const int n = static_cast<int>(a.rows());
  const double anorm = n > 0 ? a.cwiseAbs().colwise().sum().maxCoeff() : 0.0;
  f.lu = std::move(a);
  f.pivots.resize(n);
  int info = 0;
  if (n > 0) dgetrf_(&n, &n, f.lu.data(), &n, f.pivots.data(), &info);
  if (info != 0) return info;
  if (n > 0) {
    std::vector<double> work(4 * static_cast<size_t>(n));
    std::vector<int> iwork(n);
    int cinfo = 0;
    dgecon_("1", &n, f.lu.data(), &n, &anorm, &f.rcond, work.data(), iwork.data(), &cinfo, 1);
  }
  return 0;
}

// dgetrs; -1 for a row-count mismatch, else LAPACK's info.
int solve(const DenseLu& f, Eigen::MatrixXd& b) {
  const int n = static_cast<int>(f.lu.rows());
  if (b.rows() != n) return -1;
  const int nrhs = static_cast<int>(b.cols());
  if (n == 0 || nrhs == 0) return 0;
  int info = 0;
  dgetrs_(f.transposed ? "T" : "N", &n, &nrhs, f.lu.data(), &n, f.pivots.data(), b.data(), &n, &info, 1);
  return info == 0 ? 0 : 1;
}

}  // namespace

DenseLu dense_lu_factor(Eigen::MatrixXd&& a, bool transposed) {
  if (a.rows() != a.cols()) throw Error("dense_lu_factor: matrix is not square");
  DenseLu f;
  const int info = factor(std::move(a), transposed, f);
  if (info < 0) throw Error("dense_lu_factor: dgetrf argument " + std::to_string(-info) + " is invalid");
  if (info > 0)
    throw Error("dense_lu_factor: the system matrix is exactly singular (zero pivot in column " +
                std::to_string(info) + ")");
  return f;
}

void dense_lu_solve(const DenseLu& f, Eigen::MatrixXd& b) {
  const int info = solve(f, b);
  if (info < 0) throw Error("dense_lu_solve: right-hand side has the wrong number of rows");
  if (info > 0) throw Error("dense_lu_solve: dgetrs failed");
}

LuStatus dense_lu_try_factor(Eigen::MatrixXd&& a, DenseLu& out, bool transposed) {
  if (a.rows() != a.cols()) return LuStatus::kNotSquare;
  const int info = factor(std::move(a), transposed, out);
  return info == 0 ? LuStatus::kOk : info > 0 ? LuStatus::kSingular : LuStatus::kFailed;
}

LuStatus dense_lu_try_solve(const DenseLu& lu, Eigen::MatrixXd& b) {
  const int info = solve(lu, b);
  return info == 0 ? LuStatus::kOk : info < 0 ? LuStatus::kSizeMismatch : LuStatus::kFailed;
}

}  // namespace organbem

extern "C" {
void openblas_set_num_threads(int num_threads);
int openblas_get_num_threads(void);
}

namespace organbem {

BlasThreadScope::BlasThreadScope(int threads) : previous_(openblas_get_num_threads()) {
  if (threads < 1) threads = 1;
  if (threads != previous_) openblas_set_num_threads(threads);
}

BlasThreadScope::~BlasThreadScope() {
  if (openblas_get_num_threads() != previous_) openblas_set_num_threads(previous_);
}

}  // namespace organbem
