#pragma once
/// @file Deformation basis: precomputed response of every unknown to unit tractions at loadable vertices (columns of A^-1 B).
#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace organbem {

/// Internal (detail/compressed_basis.hpp): the basis columns as a hierarchical matrix.
struct CompressedBasis;

/// Columns of A^-1 B for the loadable vertices; each load node owns 3 traction columns (x, y, z) and maybe 1 pressure column.
///
/// A load node is a loadable vertex, or one group of its triangles when static loads of the scene jump across it.
struct DeformationBasis {
  std::vector<int> node_vertex;         ///< Per load node: its vertex.
  std::vector<int> node_column;         ///< Per load node: first of its 3 traction columns.
  std::vector<int> node_pressure_column;  ///< Per load node: its pressure column, or -1.
  std::vector<int> corner_node;         ///< 3 #F: load node of a free (triangle, corner), -1 if not loadable.
  std::vector<int> vertex_node_offset;  ///< #V + 1 offsets into vertex_nodes (CSR).
  std::vector<int> vertex_nodes;        ///< Load nodes of each vertex.
  Eigen::MatrixXd columns;              ///< n unknowns by m: scaled response to 1 Pa (traction) or 1 Pa (pressure);
                                        ///< 0 by m when the basis is compressed.
  Eigen::MatrixXf single_columns;       ///< n by m: `columns` in float for the full-surface update
                                        ///< (bem.surface_precision: single, dense basis), else 0 by 0.
  std::shared_ptr<const CompressedBasis> compressed;  ///< The columns compressed (bem.basis: compressed), else null.
  Eigen::VectorXd prescribed_response;  ///< n: scaled response to the prescribed displacements.
  /// Number of basis columns.
  int column_count() const { return static_cast<int>(columns.cols()); }
};

/// A load expressed on basis columns: nonzero (column, value) pairs, values in Pa.
struct BasisLoad {
  std::vector<int> columns;   ///< Basis column indices.
  std::vector<double> values; ///< Traction component or pressure (Pa) of each column.
};

/// (column, factor) pairs of a sparse load on the basis columns (factor: traction or pressure / G, scaled).
using BasisTerms = std::vector<std::pair<int, double>>;

/// basis_rows of a compressed basis: buf (3 doubles) filled from its blocks. No bounds checks; never throws.
const double* compressed_basis_rows(const DeformationBasis& basis, int column, int block, double* buf);

/// Rows 3 b .. 3 b + 2 (unknown block b) of basis column `column`, scaled: a pointer into `columns` (dense basis) or
/// into buf (3 doubles) filled from the compressed form (within its tolerance). No bounds checks; never throws.
/// Inline: the compliance gathers call it in their innermost loops.
inline const double* basis_rows(const DeformationBasis& basis, int column, int block, double* buf) {
  if (!basis.compressed) return basis.columns.col(column).data() + 3 * static_cast<Eigen::Index>(block);
  return compressed_basis_rows(basis, column, block, buf);
}

/// x += sum of factor * column over the terms, on the scalar row ranges [first, second) of x (every row when
/// `ranges` is empty); x has n entries. Dense: detail::add_scaled_columns (eight columns per pass, in term order,
/// bit-identical to column-by-column axpys), on single_columns for a full-surface update (full_surface) when the basis
/// has them (accumulated in double); compressed: O((n + m) r) through the blocks. No bounds checks on the columns;
/// never throws.
void add_basis_columns(const DeformationBasis& basis, const BasisTerms& terms,
                       const std::vector<std::pair<Eigen::Index, Eigen::Index>>& ranges, Eigen::VectorXd& x,
                       bool full_surface = false);

/// The response of traction t (3, Pa) at vertex v's load nodes, times f (1 / G, times a corner weight): a dense basis
/// adds f t_d column(node, d) to x at once, column by column; a compressed one appends the (column, f t_d) terms for
/// one add_basis_columns call at the end. Zero components add nothing. No bounds checks; never throws.
void add_vertex_load(const DeformationBasis& basis, int v, const Eigen::Vector3d& t, double f, BasisTerms& terms,
                     Eigen::VectorXd& x);

/// Scaled unknowns x = prescribed_response + sum of columns * values / traction_scale (n entries, resized).
void apply_basis(const DeformationBasis& basis, double traction_scale, const BasisLoad& load, Eigen::VectorXd& x);

}  // namespace organbem
