#pragma once
// Internal: assembly of the scaled mixed system A x = b (G = 1, coordinates divided by L).
#include <vector>

#include <Eigen/Core>

#include "bem_integrals.hpp"
#include "organbem/detail/bem_layout.hpp"
#include "organbem/surface_mesh.hpp"

namespace organbem {

namespace detail {
class PhaseProgress;
}  // namespace detail

/// Right-hand-side columns driven by known tractions on free triangle corners (CSR over the 3 #F corners).
struct CornerColumns {
  std::vector<int> offset;  ///< 3 #F + 1.
  std::vector<int> column;  ///< Column index.
  std::vector<int> kind;    ///< 0, 1, 2: unit traction along x, y, z; 3: unit pressure (along -n).
};

/// Scaled geometry shared by assembly passes.
struct ScaledGeometry {
  SurfaceMesh mesh;                      ///< Coordinates divided by L.
  std::vector<ElementGeometry> elements; ///< Per triangle.
  FarBlocks far_blocks;                  ///< The elements' far-rule points, four elements per block.
};

/// Builds the scaled geometry with the rules mapped onto every element.
ScaledGeometry make_scaled_geometry(const SurfaceMesh& mesh, double length_scale, const IntegrationRules& rules);

/// Is collocation point p on triangle t? Sets bx to its barycentric coordinates there.
bool on_element(const CollocationPoint& p, const Triangles& tri, int t, Eigen::Vector3d& bx);

/// Collocation point in scaled coordinates (a vertex, or its barycentric point in its triangle).
Eigen::Vector3d scaled_position(const ScaledGeometry& geo, const CollocationPoint& cp);

/// OpenMP threads for a requested count (0 = OpenMP's default), never more than processors.
int thread_count(int threads);

/// How the assembly integrates one element seen from one collocation point.
enum class ElementRule { singular, lumped, far, near, subdivided, regular };

/// Squared distance thresholds of the far and near rules per element (scaled units), and the lumping settings.
struct RuleThresholds {
  std::vector<double> far2;   ///< #F: (far_ratio size)^2.
  std::vector<double> near2;  ///< #F: (subdivide_ratio size)^2.
  std::optional<double> lump_ratio;  ///< As QuadratureOptions (unset: never lumped).
  int max_depth = 0;          ///< As QuadratureOptions.
};

/// Precomputes the thresholds of every element.
RuleThresholds make_rule_thresholds(const ScaledGeometry& geo, const IntegrationRules& rules);

/// The rule for element t (e) seen from xs; per_element forces integrate_regular where moments would be summed.
ElementRule element_rule(const RuleThresholds& r, const ElementGeometry& e, int t, const Eigen::Vector3d& xs,
                         bool singular, bool per_element);

/// System matrix, basis right-hand sides and the prescribed-displacement right-hand side, stored transposed so
/// that each collocation row block is contiguous while it is assembled (a row of A spans 3n columns: written in
/// place it would touch one cache line per column and thrash the cache).
struct AssembledSystem {
  Eigen::MatrixXd at;  ///< n by n: A transposed.
  Eigen::MatrixXd bt;  ///< columns by n: B transposed (unit scaled traction / pressure per column).
  Eigen::VectorXd prescribed_rhs;  ///< n: -H u_bar (scaled).
};

/// Assembles A, B and the prescribed right-hand side in parallel over collocation rows (deterministic); progress
/// (optional) counts the rows (collocation points) done.
AssembledSystem assemble_system(const ScaledGeometry& geo, const BemLayout& layout,
                                const Eigen::Matrix<double, Eigen::Dynamic, 3>& scaled_displacement,
                                const IntegrationRules& rules, const CornerColumns* columns, int column_count,
                                int threads, detail::PhaseProgress* progress = nullptr);

/// Right-hand side of a known scaled traction per triangle (#F by 3), integrated per triangle on free corners.
Eigen::VectorXd assemble_traction_rhs(const ScaledGeometry& geo, const BemLayout& layout,
                                      const Eigen::Matrix<double, Eigen::Dynamic, 3>& scaled_traction,
                                      const IntegrationRules& rules, int threads);

}  // namespace organbem
