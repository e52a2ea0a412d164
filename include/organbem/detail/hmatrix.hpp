#pragma once
/// @file Hierarchical matrix: dense near-field blocks and low-rank (ACA + SVD recompression) admissible blocks.
#include <cstddef>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "organbem/detail/cluster_tree.hpp"

namespace organbem {

/// Dense entries of a matrix whose rows and columns come in items of `components` scalars: fills out
/// (components |rows|) x (components |cols|) with the entries of items rows[0..row_count) x cols[0..col_count)
/// (item-major, component-minor); called concurrently from several threads.
using BlockGenerator =
    std::function<void(const int* rows, int row_count, const int* cols, int col_count, Eigen::MatrixXd& out)>;

/// Compression settings.
struct HMatrixOptions {
  double tolerance = 1e-6;  ///< Relative Frobenius accuracy eps of each low-rank block (-), in (0, 1).
  double eta = 2.0;         ///< Admissibility min(diam) <= eta dist (-), > 0.
  int leaf_size = 48;       ///< Items per leaf cluster, >= 1.
  int components = 3;       ///< Scalars per item, >= 1.
  int threads = 0;          ///< OpenMP threads (0 = default).
};

/// One block in tree order: a dense matrix, or u v^T (u: rows x rank, v: cols x rank).
struct HBlock {
  int row_begin = 0;        ///< First scalar row (row tree order).
  int rows = 0;             ///< Scalar rows.
  int col_begin = 0;        ///< First scalar column (column tree order).
  int cols = 0;             ///< Scalar columns.
  bool low_rank = false;    ///< u v^T when true, else dense.
  Eigen::MatrixXd dense;    ///< rows x cols when dense.
  Eigen::MatrixXd u;        ///< rows x rank when low rank.
  Eigen::MatrixXd v;        ///< cols x rank when low rank.
};

/// A compressed matrix over row and column items with their cluster trees.
struct HMatrix {
  int components = 3;         ///< Scalars per item.
  int rows = 0;               ///< Scalar rows (components x row items).
  int cols = 0;               ///< Scalar columns (components x column items).
  ClusterTree row_tree;       ///< Over the row items.
  ClusterTree col_tree;       ///< Over the column items.
  std::vector<HBlock> blocks; ///< Tile the matrix once.
  /// y = M x for x (cols x k) in the original item order; y is rows x k.
  Eigen::MatrixXd apply(const Eigen::MatrixXd& x, int threads = 0) const;
  /// Bytes held by the blocks' entries.
  std::size_t memory_bytes() const;
  /// memory_bytes() / (8 rows cols): the fraction of the dense storage (-).
  double storage_ratio() const;
  /// Largest rank of a low-rank block.
  int max_rank() const;
};

/// Builds the H-matrix of the generator over row and column items (their bounding boxes; an item's box should hold
/// every point its entries depend on, e.g. a basis function's support): cluster trees, partition, ACA with
/// partial pivoting on item blocks (with a sampled-row safeguard) for admissible blocks, truncated-SVD
/// recompression (each block to tolerance times its own norm or times |near field|_F sqrt(its share of the
/// entries), the looser), dense near field: |M - H|_F <~ tolerance |M|_F. Throws Error on bad options or a non-finite entry.
HMatrix build_hmatrix(const std::vector<Eigen::AlignedBox3d>& row_items, const std::vector<Eigen::AlignedBox3d>& col_items,
                      const BlockGenerator& generator, const HMatrixOptions& options);

/// Block ACA of rows x cols (item lists) to Frobenius accuracy max(eps |block|, absolute): u (m x r), v (n x r)
/// with block ~ u v^T; returns false (u, v undefined) when the rank would exceed max_rank scalars.
bool aca_block(const BlockGenerator& generator, const std::vector<int>& rows, const std::vector<int>& cols,
               int components, double eps, int max_rank, Eigen::MatrixXd& u, Eigen::MatrixXd& v, double absolute = 0.0);

/// Recompresses u v^T (QR of both factors, SVD of the small core) to the smallest rank whose discarded singular
/// values have Frobenius norm <= max(eps |u v^T|, absolute); u and v are replaced.
void recompress(Eigen::MatrixXd& u, Eigen::MatrixXd& v, double eps, double absolute = 0.0);

}  // namespace organbem
