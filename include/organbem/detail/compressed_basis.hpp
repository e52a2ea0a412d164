#pragma once
/// @file The deformation basis in compressed form (bem.basis: compressed): a hierarchical matrix whose rows are the
/// collocation points (3 scalars each, unknown order) and whose columns are the basis columns (each at its load
/// node's vertex); a block between a row cluster and a column cluster far from it is u vt of low rank, the others are
/// dense. A sparse load (a few columns) costs O((n + m) r) instead of n per column.
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace organbem {

/// One block in tree order: dense (rows x cols) or q vt, q the orthonormal far-field basis of its row cluster (shared
/// by every low-rank block of that cluster), vt = q^T block (rank x cols).
struct BasisBlock {
  int row_begin = 0;       ///< First scalar row in row tree order (3 per point).
  int rows = 0;            ///< Scalar rows (a multiple of 3).
  int col_begin = 0;       ///< First column in column tree order.
  int cols = 0;            ///< Columns.
  int basis = -1;          ///< Low rank: index into CompressedBasis::row_bases (same rows); -1: dense.
  Eigen::MatrixXd dense;   ///< rows x cols when dense.
  Eigen::MatrixXd vt;      ///< rank x cols when low rank.
  /// True for q vt.
  bool low_rank() const { return basis >= 0; }
};

/// The far-field basis of one row cluster: orthonormal columns spanning its admissible blocks to the tolerance.
struct RowBasis {
  int row_begin = 0;       ///< First scalar row in row tree order.
  int rows = 0;            ///< Scalar rows.
  Eigen::MatrixXd q;       ///< rows x rank, orthonormal columns.
};

/// Compression settings of a basis.
struct CompressedBasisOptions {
  double tolerance = 1e-8;  ///< eps: every low-rank block within eps |block|_F (Frobenius), so |B - C|_F <= eps |B|_F.
  double eta = 2.0;         ///< Admissibility min(diam) <= eta dist (-), > 0.
  int row_leaf = 32;        ///< Points per row leaf cluster, >= 1.
  int col_leaf = 64;        ///< Columns per column leaf cluster, >= 1.
  int threads = 1;          ///< OpenMP threads of the compression (>= 1, capped at the processors: bem.threads
                            ///< resolved); the result does not depend on it.
};

/// A basis of n scaled unknowns (rows) by m columns as a hierarchical matrix.
struct CompressedBasis {
  int rows = 0;                    ///< n: scalar rows, 3 per point.
  int cols = 0;                    ///< m: columns.
  std::vector<int> row_order;      ///< Row tree position -> point (n / 3 entries).
  std::vector<int> col_order;      ///< Column tree position -> column (m entries).
  std::vector<BasisBlock> blocks;  ///< Tile the n x m matrix once.
  std::vector<RowBasis> row_bases; ///< Far-field bases of the row clusters with low-rank blocks.

  /// (column, factor) pairs: a sparse load on the columns.
  using Terms = std::vector<std::pair<int, double>>;
  /// Scalar row ranges [first, second) of x.
  using Ranges = std::vector<std::pair<Eigen::Index, Eigen::Index>>;

  /// Makes the lookup tables from row_order, col_order and the blocks' places; throws Error (the reason) if the
  /// orders are not permutations or the blocks do not tile the matrix exactly once. build and load call it.
  void index();
  /// Rows 3 p .. 3 p + 2 of column `column` (scaled): 3 r flops in a low-rank block. No bounds checks.
  Eigen::Vector3d entries(int column, int point) const;
  /// x += sum of factor * column over the terms, on the row ranges (every row when `ranges` is empty); x has n entries.
  /// Single-threaded, deterministic. No bounds checks on the columns.
  void add(const Terms& terms, const Ranges& ranges, Eigen::VectorXd& x) const;
  /// Multiply-adds add(terms, {}, x) does: rank x rows per row basis it touches, rank per loaded column of a low-rank
  /// block, rows per loaded column of a dense one (the dense basis: n per term). Diagnostics; no bounds checks.
  double add_cost(const Terms& terms) const;
  /// The dense n x m matrix (tests and diagnostics).
  Eigen::MatrixXd to_dense() const;
  /// Bytes held by the blocks' entries.
  std::size_t memory_bytes() const;
  /// Largest rank of a row basis (0 if none).
  int max_rank() const;
  /// Number of low-rank blocks.
  int low_rank_blocks() const;

  /// The structure as integers (sizes, orders, per row basis its rows and rank, per block its place and row basis,
  /// -1 for dense), for the model cache.
  std::vector<std::int64_t> structure() const;
  /// The basis of a structure with unset entries (blocks sized), index() done; false (why set) if it is not one that
  /// structure() could have written for an n x m basis. Never throws.
  static bool from_structure(const std::vector<std::int64_t>& s, int n, int m, CompressedBasis& out,
                             std::string* why);

  // Lookup tables (index()).
  std::vector<int> row_position;     ///< Point -> row tree position.
  std::vector<int> col_position;     ///< Column -> column tree position.
  std::vector<int> col_interval;     ///< Column tree position -> elementary column interval (no block edge inside).
  std::vector<int> interval_offset;  ///< Intervals + 1: CSR into interval_blocks.
  std::vector<int> interval_blocks;  ///< Blocks over each interval, by row_begin (they tile its rows).
};

/// Compresses a dense basis (n x m, n = 3 row_points.size(), m = col_points.size()): cluster trees over the points
/// and the columns' points, a block partition that splits the larger cluster of an inadmissible pair, per row cluster
/// one far-field basis of its admissible blocks side by side (adaptive blocked column-pivoted projection, then SVD
/// truncation) to options.tolerance of their Frobenius norm (kept dense where that does not save memory), the rest
/// dense (exact): |B - C|_F <= tolerance |B|_F.
/// Throws Error on bad options, sizes that do not match, or non-finite points or entries.
CompressedBasis compress_basis(const Eigen::MatrixXd& columns, const std::vector<Eigen::Vector3d>& row_points,
                               const std::vector<Eigen::Vector3d>& col_points, const CompressedBasisOptions& options);

}  // namespace organbem
