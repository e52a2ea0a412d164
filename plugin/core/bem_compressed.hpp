#pragma once
// Internal: the mixed BEM system A x = b as a hierarchical matrix, with a GMRES solve preconditioned by an H-LU of A
// (or block-Jacobi).
#include <functional>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>

#include "bem_assembly.hpp"
#include "organbem/detail/gmres.hpp"
#include "organbem/detail/hlu.hpp"
#include "organbem/detail/hmatrix.hpp"

namespace organbem {

/// A = (M + D) on the unknown columns (see BemBlockEvaluator), M compressed, D block sparse.
struct CompressedSystem {
  HMatrix m;                          ///< M: 3 points x 3 extended columns (scaled, G = 1).
  std::vector<double> regularisation; ///< 9 per point: D's 3x3 block (row-major), minus the non-singular summed H.
  std::vector<int> reg_offset;        ///< Points + 1: CSR into reg_column / reg_weight.
  std::vector<int> reg_column;        ///< Extended column the point's D block acts on (own vertex or triangle corners).
  std::vector<double> reg_weight;     ///< Its weight (1, or the barycentric coordinate).
  std::vector<int> unknown_column;    ///< Per unknown block: its extended column.
  Eigen::VectorXd prescribed_rhs;     ///< n: -(M + D) u_bar (scaled), as AssembledSystem::prescribed_rhs.
  std::vector<std::vector<int>> leaf_unknowns;            ///< Per preconditioner cluster: its unknown blocks (= points).
  std::vector<Eigen::PartialPivLU<Eigen::MatrixXd>> leaf_lu;  ///< Per preconditioner cluster: LU of A on its unknowns.
  std::shared_ptr<const HluFactor> hlu; ///< When set: the preconditioner is this H-LU of A (leaf_lu is then empty).
  double seconds_compress = 0.0;      ///< Wall time of the H-matrix (s).
  double seconds_preconditioner = 0.0;///< Wall time of the preconditioner: the H-LU, or the leaf LUs (s).
  bool hlu_fallback = false;          ///< The H-LU broke down (HluBreakdown) and block-Jacobi took its place.

  /// Unknown count n (3 per block).
  int size() const { return static_cast<int>(3 * unknown_column.size()); }
  /// y = A x (n-vectors, unknown order).
  void apply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const;
  /// Y = A X for n x k blocks.
  void apply(const Eigen::MatrixXd& x, Eigen::MatrixXd& y) const;
  /// r <- P^-1 r with P the H-LU of A when hlu is set, else the block diagonal of A over the row leaves.
  void precondition(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;
  /// Z = P^-1 R for n x k blocks.
  void precondition(const Eigen::MatrixXd& r, Eigen::MatrixXd& z) const;
  /// Solves A x = b by preconditioned GMRES to the relative residual `tolerance`; throws Error if it does not converge.
  Eigen::VectorXd solve(const Eigen::VectorXd& b, double tolerance, GmresResult* result = nullptr) const;
  /// Solves A X = B (n x k) by gmres_many in batches of columns sized to hold the Krylov vectors in about
  /// `krylov_bytes`; throws Error naming the first column that does not converge. iterations (optional): the most
  /// iterations a column took. batch_done (optional) is called with the columns solved after each batch.
  Eigen::MatrixXd solve_many(const Eigen::MatrixXd& b, double tolerance, int* iterations = nullptr,
                             double krylov_bytes = 256e6,
                             const std::function<void(Eigen::Index)>& batch_done = {}) const;
};

/// Compresses the system of assemble_system (A and prescribed_rhs, without B) from element integrals only;
/// per_element (#F or empty) as in BemBlockEvaluator (the elements assemble_system integrates one by one); the
/// block-Jacobi preconditioner takes the largest row clusters of at most preconditioner_points points (0: leaves);
/// hlu_tolerance > 0 replaces it by an H-LU of A (a second, coarser compression) at that relative accuracy.
CompressedSystem compress_system(const ScaledGeometry& geo, const BemLayout& layout,
                                 const Eigen::Matrix<double, Eigen::Dynamic, 3>& scaled_displacement,
                                 const IntegrationRules& rules, const HMatrixOptions& options,
                                 const std::vector<char>& per_element = {}, int preconditioner_points = 0,
                                 double hlu_tolerance = 0.0);

}  // namespace organbem
