#pragma once
// Internal: blocks of the BEM operator evaluated from the element integrals, without the n^2 assembly.
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "bem_assembly.hpp"
#include "mesh_topology.hpp"

namespace organbem {

/// The unregularised operator M over collocation points (rows) and extended columns: column v < #V is vertex v's
/// displacement (its H part, fixed vertices included), column #V + k is traction node k (-G). With the rigid-body
/// regularisation D (per point: minus the summed H of the non-singular elements at its own vertex or triangle
/// corners), A = (M + D) restricted to the unknown columns and prescribed_rhs = -(M + D) u_bar.
/// Optional load slots (columns #V + traction nodes + s) give -G over the free corners assigned to slot s: the
/// right-hand sides B of the deformation basis.
class BemBlockEvaluator {
 public:
  /// Keeps references to geo, layout and rules (they must outlive the evaluator). per_element (#F or empty): elements
  /// integrated one by one as assemble_system does for pressure columns; corner_slot (3 #F or empty): load slot of
  /// each free corner (-1 = none), slots 0 .. slot_count - 1.
  BemBlockEvaluator(const ScaledGeometry& geo, const BemLayout& layout, const IntegrationRules& rules,
                    const std::vector<char>& per_element = {}, const std::vector<int>& corner_slot = {},
                    int slot_count = 0);
  /// Collocation points.
  int row_count() const { return static_cast<int>(layout_.points.size()); }
  /// #V + traction nodes (+ load slots).
  int column_count() const { return nv_ + static_cast<int>(layout_.node_vertex.size()) + slot_count_; }
  /// Extended column of load slot s.
  int slot_column(int s) const { return nv_ + static_cast<int>(layout_.node_vertex.size()) + s; }
  /// out (3 nr x 3 nc) = M(points rows, extended columns cols), with the element rules of assemble_system.
  void evaluate(const int* rows, int nr, const int* cols, int nc, Eigen::MatrixXd& out) const;
  /// Per point, the 3x3 (row-major) sum of the singular elements' h over their corners.
  std::vector<double> singular_h_sums() const;
  /// Bounding box of each point (scaled).
  std::vector<Eigen::AlignedBox3d> row_boxes() const;
  /// Bounding box of each extended column's support (its incident elements; scaled).
  std::vector<Eigen::AlignedBox3d> column_boxes() const;
  /// Extended column of unknown block u (a free vertex or a traction node).
  int unknown_column(int u) const { return u < layout_.free_count ? layout_.points[u].vertex : nv_ + u - layout_.free_count; }

 private:
  const ScaledGeometry& geo_;
  const BemLayout& layout_;
  const IntegrationRules& rules_;
  int nv_ = 0;
  VertexTriangles adj_;
  RuleThresholds thresholds_;
  KernelPair kernels_;
  std::vector<char> per_element_;
  std::vector<int> corner_slot_;
  int slot_count_ = 0;
  // Elements of each extended column (CSR).
  std::vector<int> col_offset_, col_elements_;
};

}  // namespace organbem
