#pragma once
/// @file Validation and safe repair of closed triangle surfaces.
#include <string>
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
  int self_intersecting_pairs = 0;     ///< Pairs of non-adjacent triangles that cross each other.
  std::vector<std::string> errors;     ///< Problems that make the mesh unusable (each names a triangle/edge/vertex).
  std::vector<std::string> warnings;   ///< Problems tolerated (e.g. self-intersections).
  /// True if the mesh can be used by the BEM.
  bool ok() const { return errors.empty(); }
};

/// Computes the verdict and statistics; never throws.
MeshCheck check_mesh(const SurfaceMesh& mesh);

/// Makes orientation consistent per shell and outward (global flips); appends what it did to `repairs`.
SurfaceMesh repair_orientation(const SurfaceMesh& mesh, std::vector<std::string>* repairs);

}  // namespace organbem
