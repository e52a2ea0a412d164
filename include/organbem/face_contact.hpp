#pragma once
/// @file Contact between vertices (issue 10 section 2): the deepest point of a surface triangle inside a tool whose
/// core is a point or a segment (sphere, capsule), and the face contacts a small tool makes where vertex contact
/// misses it (a needle tip between vertices). Eigen only (no FCL, no Bullet).
///
/// Conventions as in contact_detection.hpp: world frame, metres; `distance` < 0 inside the tool; `normal` is the
/// tool's outward unit normal at the contact, pointing into the organ; point = the triangle point moved by
/// -distance * normal (on the tool surface).
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "organbem/contact_solve.hpp"
#include "organbem/surface_mesh.hpp"
#include "organbem/tool_shape.hpp"

namespace organbem {

/// The deepest point of one triangle inside (or nearest to) a tool.
struct FaceContact {
  int triangle = -1;                                  ///< Mesh triangle index.
  Eigen::Vector3d weights = Eigen::Vector3d::Zero();  ///< Barycentric weights of the point on the triangle's corners.
  double distance = 0.0;                              ///< Signed distance of the point to the tool (m), < 0 inside.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    ///< Tool-surface point the triangle point must reach (world).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< Tool outward unit normal there (world, into the organ).
};

/// True if face contacts are computed for `tool`: a sphere or a capsule (rounded or not), or a compound whose every
/// leaf is one. Other shapes keep vertex contact only.
bool has_face_contact(const ToolShape& tool);

/// The point of triangle (a, b, c) (world, counter-clockwise seen from outside the organ) deepest inside `tool`
/// posed by `pose`: its closest point to the tool's core (the sphere's centre, the capsule's axis segment; for a
/// compound, the deepest over its leaves). A core that has crossed to the organ side of the triangle's plane over
/// its interior counts as inside by the core distance plus the radius (the point must go below the core). `triangle`
/// is left as it is. False (out untouched) for a shape without face contacts or a degenerate triangle. Never throws.
bool triangle_contact(const ToolShape& tool, const Pose& pose, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c, FaceContact& out);

/// The face contacts of one tool on the surface `triangles` at current positions `x` (#V by 3, m), among the
/// candidate triangle indices `candidates` (e.g. OrganCollider::candidate_triangles of the tool grown by `margin`):
/// none when the tool has no face contacts or at least two vertices penetrate it (`penetrating_vertices`: its contact
/// then spans the mesh spacing and vertex contact resolves it); else every candidate's deepest point with distance
/// <= `margin` (m; those outside the tool are Signorini gap candidates, as vertices within the contact margin are),
/// deepest first, a triangle sharing a corner with one already taken skipped (ties: lower index first). `held`
/// (sorted): the triangles of the tool's face contacts at the last step; one of them ranks as if 1 % of the tool's
/// radius deeper (hysteresis: a point on a crease between two equally deep triangles of a dimple stays on one instead
/// of hopping between them from step to step). Sorted by triangle. Never throws (out-of-range candidates are skipped).
std::vector<FaceContact> between_vertex_contacts(const Triangles& triangles, const Vertices& x,
                                                 const std::vector<int>& candidates, const ToolShape& tool,
                                                 const Pose& pose, int penetrating_vertices, double margin,
                                                 const std::vector<int>& held = {});

/// Appends `faces` (between_vertex_contacts of tool `tool`) to `constraints` as frictionless face contacts on the
/// triangles' corners, target = the point's interpolated displacement `u` (#V by 3, m) - distance * normal (as a
/// vertex's: u - d n), and removes the vertex constraints on their corners from constraints[first...] (the face contact
/// is the contact of those corners, at its point). A face with a corner for which `keep_vertex` is true (a fixed or a
/// grasped one) is left out. Never throws.
void append_face_constraints(const std::vector<FaceContact>& faces, const Triangles& triangles, const Vertices& u,
                             int tool, size_t first, std::vector<ContactConstraint>& constraints,
                             const std::function<bool(int)>& keep_vertex);

}  // namespace organbem
