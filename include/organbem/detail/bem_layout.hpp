#pragma once
/// @file Unknowns and collocation points of the mixed BEM system (displacement at free vertices, traction nodes at fixed ones).
#include <vector>

#include <Eigen/Core>

#include "organbem/boundary_conditions.hpp"
#include "organbem/surface_mesh.hpp"

namespace organbem {

/// A collocation point: a vertex, or a point shifted into one triangle next to a sharp fixed vertex.
struct CollocationPoint {
  Eigen::Vector3d position;  ///< Location (m).
  int vertex = -1;           ///< Vertex it sits on, or -1 when shifted into `triangle`.
  int triangle = -1;         ///< Triangle containing a shifted point.
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();  ///< Shifted point's barycentric coordinates in `triangle`.
};

/// Maps vertices and triangle corners to unknown blocks (3 scalars each) and lists the collocation points.
struct BemLayout {
  int vertex_count = 0;               ///< #V.
  std::vector<int> free_index;        ///< #V: displacement block of a free vertex, -1 if fixed.
  std::vector<int> corner_node;       ///< 3 #F: traction node of (triangle, corner) if that corner is fixed, else -1.
  std::vector<int> node_vertex;       ///< Per traction node: its vertex.
  std::vector<CollocationPoint> points;  ///< One per unknown block, in unknown order (free vertices then traction nodes).
  int free_count = 0;                 ///< Number of free vertices (first unknown blocks).
  /// Total scalar unknowns: 3 * (free vertices + traction nodes).
  int size() const { return 3 * static_cast<int>(points.size()); }
};

/// Builds the layout: one traction node per smooth face group (dihedral below feature_angle_deg, in (0, 180]: see
/// validate_model_options) at each fixed vertex.
BemLayout make_bem_layout(const SurfaceMesh& mesh, const BoundaryConditions& bc, double feature_angle_deg);

}  // namespace organbem
