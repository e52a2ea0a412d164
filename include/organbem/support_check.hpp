#pragma once
/// @file Geometric check that the fixed vertices of every body of a mesh stop its six rigid motions.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Rigid motions that the fixed vertices of a body leave free.
enum class FreeMotion {
  none,              ///< Held at three or more non-collinear points: no rigid motion is free.
  all_six,           ///< No fixed vertex: three translations and three rotations are free.
  three_rotations,   ///< Fixed vertices all at one point: the rotations about it are free.
  axis_rotation,     ///< Fixed vertices on one line: the rotation about that line is free.
};

/// Support of one body: a closed shell with the cavity shells directly inside it (they move with it).
struct BodySupport {
  int shell = 0;                ///< Index of the outer shell (0-based, shells ordered by their smallest vertex).
  int cavities = 0;             ///< Shells directly inside the outer one (cavities of this body).
  int vertices = 0;             ///< Vertices of the body (outer shell and cavities).
  int first_vertex = 0;         ///< Smallest vertex index of the outer shell.
  int fixed = 0;                ///< Fixed vertices of the body.
  double size = 0.0;            ///< Largest bounding-box extent of the outer shell (m).
  FreeMotion free = FreeMotion::none;  ///< What the fixed vertices leave free.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< Centroid of the fixed vertices (m); zero without any.
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();   ///< Unit direction of the free rotation axis (axis_rotation only).
};

/// Supports of a mesh: its shells grouped into bodies.
struct SupportReport {
  int shells = 0;                   ///< Vertex-connected triangle sets of the mesh.
  std::vector<BodySupport> bodies;  ///< One per outer shell (at even nesting depth), ordered by shell index.
};

/// Relative tolerance of analyse_support: a singular value of the centred fixed points below it times the body size
/// counts as zero (1e-6: a point 1 um off the line of the others on a 1 m organ still holds the axis).
inline constexpr double kSupportTolerance = 1e-6;

/// Finds the shells (triangles sharing vertices), nests them into bodies by winding number and classifies the rigid
/// motions each body's fixed vertices (#V flags) leave free; `tolerance` is relative to the body size (-).
/// Vertices in no triangle belong to no shell. Throws Error if `fixed` does not have #V flags.
SupportReport analyse_support(const SurfaceMesh& mesh, const std::vector<char>& fixed,
                              double tolerance = kSupportTolerance);

/// The "organ.fixed: shell ..." message for a body that is not fully supported ("" when free == none).
std::string support_message(const BodySupport& body, int shells);

/// Throws Error with support_message for the first body whose fixed vertices leave a rigid motion free.
void check_support(const SurfaceMesh& mesh, const std::vector<char>& fixed);

}  // namespace organbem
