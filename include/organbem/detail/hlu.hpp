#pragma once
/// @file Hierarchical LU factorisation (H-LU) of a square H-matrix by truncated H-arithmetic, for preconditioning.
#include <cstddef>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "organbem/detail/cluster_tree.hpp"
#include "organbem/detail/hmatrix.hpp"
#include "organbem/error.hpp"

namespace organbem {

/// Settings of hlu_factor.
struct HluOptions {
  double tolerance = 1e-3;  ///< Relative Frobenius accuracy eps of every low-rank block and truncation (-), in (0, 1).
  double eta = 2.0;         ///< Admissibility min(diam) <= eta dist (-), > 0.
  int leaf_size = 32;       ///< Items per leaf cluster, >= 1.
  int components = 3;       ///< Scalars per item, >= 1.
  int threads = 0;          ///< OpenMP threads (0 = default).
  /// A product that lands in a low-rank block is formed dense and truncated once up to this many entries, else by
  /// quadrants (recursively, each quadrant truncated, then their sum) (-), >= 0.
  double dense_product_entries = 512.0 * 512.0;
};

/// Thrown by hlu_factor when the factorisation breaks down (a singular diagonal leaf, factors that are not finite,
/// or memory running out while factoring); the caller may fall back to another preconditioner. Bad options and
/// inputs throw a plain Error.
class HluBreakdown : public Error {
 public:
  using Error::Error;
};

struct HluNode;

/// Factors L U of a square matrix A over items (one cluster tree for rows and columns): an approximate inverse,
/// exact for eps -> 0. Movable, not copyable; solve is safe to call from several threads at once.
class HluFactor {
 public:
  HluFactor();
  ~HluFactor();
  HluFactor(HluFactor&&) noexcept;
  HluFactor& operator=(HluFactor&&) noexcept;
  /// x <- (L U)^-1 x for x (n x k) in the original item order (n = components x items); threads splits the columns.
  void solve(Eigen::MatrixXd& x, int threads = 1) const;
  /// Scalar rows n.
  int size() const { return size_; }
  /// Bytes of the factors' entries (dense blocks, low-rank factors, leaf LUs).
  std::size_t memory_bytes() const;
  /// Largest rank of a low-rank block of the factors.
  int max_rank() const;
  double seconds_build = 0.0;   ///< Wall time of the H-matrix of A (ACA) (s).
  double seconds_factor = 0.0;  ///< Wall time of the H-LU (s).

 private:
  friend HluFactor hlu_factor(const std::vector<Eigen::AlignedBox3d>&, const std::vector<Eigen::AlignedBox3d>&,
                              const BlockGenerator&, const HluOptions&);
  ClusterTree tree_;
  int components_ = 3;
  int size_ = 0;
  std::unique_ptr<HluNode> root_;
};

/// H-LU of the square matrix the generator gives over items (row i and column i are item i): one cluster tree over
/// row_items (the collocation points), admissibility of a row cluster against the union of its items' col_items boxes
/// (the columns' supports), ACA + SVD recompression of admissible blocks to options.tolerance, dense near field; then
/// the block LU (dense leaves by partial pivoting, off-diagonal blocks by H-triangular solves, Schur complements by
/// truncated H-matrix products, every truncation to options.tolerance). Throws Error on bad options (tolerance, eta,
/// leaf size, components), item lists of different sizes or a non-finite generated entry, and HluBreakdown when a
/// diagonal leaf is singular, the factors are not finite or memory runs out while factoring (no exception leaves
/// its OpenMP tasks: each keeps the first one, rethrown after the factorisation).
HluFactor hlu_factor(const std::vector<Eigen::AlignedBox3d>& row_items, const std::vector<Eigen::AlignedBox3d>& col_items,
                     const BlockGenerator& generator, const HluOptions& options);

}  // namespace organbem
