#pragma once
/// @file Validation and safe repair of closed triangle surfaces.
#include <string>
#include <utility>
#include <vector>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Verdict and statistics of a surface mesh.
struct MeshCheck {
  bool closed = false;                 ///< Every edge is in exactly two triangles.
  bool edge_manifold = false;          ///< No edge in more than two triangles.
  bool consistently_oriented = false;  ///< Each interior edge is used once in each direction.
  bool outward = false;                ///< Outer shells have positive, inner (cavity) shells negative signed volume.
  int shells = 0;                      ///< Connected components.
  int vertices = 0;                    ///< #V.
  int triangles = 0;                   ///< #F.
  double area = 0.0;                   ///< Total area (m^2).
  double volume = 0.0;                 ///< Enclosed signed volume (m^3).
  double worst_aspect_ratio = 0.0;     ///< Largest longest-edge / shortest-altitude ratio.
  double smallest_angle_deg = 0.0;     ///< Smallest triangle angle (degrees).
  int self_intersecting_pairs = 0;     ///< Pairs of triangles sharing no vertex whose interiors cross (coplanar overlaps not counted).
  std::vector<std::pair<int, int>> self_intersections;  ///< Those pairs (first < second), sorted.
  std::vector<std::string> errors;     ///< Problems that make the mesh unusable (each names a triangle/edge/vertex).
  std::vector<std::string> warnings;   ///< Problems ok() tolerates (self-intersections: load_mesh refuses them unless
                                       ///< allowed, see self_intersection_example).
  /// True if the mesh can be used by the BEM.
  bool ok() const { return errors.empty(); }
};

/// Computes the verdict and statistics; never throws. Shells are edge-connected triangle sets numbered by their first
/// triangle; a closed shell nested inside an odd number of other closed shells is a cavity and must face inward.
MeshCheck check_mesh(const SurfaceMesh& mesh);

/// One crossing pair of `check` described with its triangles' vertex indices and positions, e.g. "triangle 3
/// (vertices 1 (0, 0, 0), 2 (1, 0, 0), 5 (0, 1, 0)) crosses triangle 9 (vertices ...)"; empty if there is none.
std::string self_intersection_example(const SurfaceMesh& mesh, const MeshCheck& check);

/// Makes orientation consistent per shell (propagation across manifold edges, flipping the minority) and outward
/// (global flip of a closed shell: outer shells outward, cavity shells inward); appends what it did to `repairs`,
/// e.g. "flipped all 960 triangles of shell 0 to face outward". Vertices are never changed.
SurfaceMesh repair_orientation(const SurfaceMesh& mesh, std::vector<std::string>* repairs);

}  // namespace organbem
