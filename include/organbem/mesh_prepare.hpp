#pragma once
/// @file Preparing a user's organ mesh for the BEM (`organbem prepare-mesh`): safe repairs, then decimation.
#include <optional>
#include <string>
#include <vector>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Where the remeshing is finer (`--refine REGION --edge-length-in H2`): a box, or a ball when radius is set (m).
struct PrepareRefinement {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();     ///< Box corner (m).
  Eigen::Vector3d max = Eigen::Vector3d::Zero();     ///< Opposite corner (m), above min in every coordinate.
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< Ball centre (m), with radius.
  std::optional<double> radius;                      ///< Ball radius (m, > 0); unset: the box.
  double edge_length = 0.0;                          ///< Edge length inside (m, > 0, below the outside one).
  bool contains(const Eigen::Vector3d& p) const {    ///< p (m) in the region.
    return radius ? (p - center).squaredNorm() <= *radius * *radius
                  : (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
};

/// What prepare_mesh does; lengths in metres (the mesh's units after any --scale).
struct PrepareOptions {
  double weld_tolerance = 1e-9;          ///< Vertices closer than this times the bounding-box diagonal are merged (0: none).
  int max_hole_edges = 20;               ///< Holes with at most this many boundary edges are closed; larger ones refused.
  bool largest_shell = false;            ///< Keep only the shell with the largest area (else every shell is kept).
  std::optional<int> target_vertices;    ///< Decimate to this many vertices (>= 4); unset: no decimation.
  std::optional<double> edge_length;     ///< Instead of target_vertices: remesh to this edge length (m, > 0), decimating
                                         ///< first to the vertex count it gives (area / (sqrt(3)/2 L^2)); unset: none.
  std::optional<double> hausdorff;       ///< Decimation bound (m, > 0) on the distance of removed vertices; unset: 1 % of
                                         ///< the bounding-box diagonal.
  double max_normal_deviation_deg = 60;  ///< A collapse may not turn a triangle's normal by more than this (degrees).
  double max_aspect_ratio = 5.0;         ///< A collapse may not make a triangle worse than this unless it improves the ring.
  double feature_angle_deg = 40;         ///< Remeshing keeps vertices on edges whose triangles' normals differ more (degrees).
  std::optional<PrepareRefinement> refine;  ///< Remesh finer inside a region (needs a target and remeshing passes).
  int remesh_iterations = 5;             ///< Isotropic remeshing passes after decimation (0: none; only with a target,
                                         ///< also when the input has fewer vertices than the target: it refines).
};

/// Size and shape of one surface (statistics over its triangles).
struct MeshQuality {
  int vertices = 0;                 ///< #V.
  int triangles = 0;                ///< #F.
  double area = 0.0;                ///< Total area (m^2).
  double volume = 0.0;              ///< Enclosed signed volume (m^3).
  double min_angle_deg = 0.0;       ///< Smallest triangle angle (degrees).
  double worst_aspect_ratio = 0.0;  ///< Largest longest-edge / shortest-altitude ratio (as check_mesh).
};

/// What prepare_mesh repaired and measured. Vertex/triangle counts; lengths in m.
struct PrepareReport {
  MeshQuality input;                   ///< The mesh as given (after reading), before any repair.
  MeshQuality repaired;                ///< After the repairs, before decimation (the reference for hausdorff).
  MeshQuality output;                  ///< The result.
  double diagonal = 0.0;               ///< Bounding-box diagonal of the input (m).
  double weld_distance = 0.0;          ///< Absolute weld tolerance used (m).
  int welded_vertices = 0;             ///< Vertices merged into an earlier one within weld_distance.
  int unused_vertices = 0;             ///< Vertices no triangle uses, left out.
  int degenerate_triangles = 0;        ///< Triangles dropped for a repeated corner (after welding) or zero area.
  int duplicate_triangles = 0;         ///< Triangles dropped for repeating another's three vertices.
  int split_vertices = 0;              ///< Non-manifold vertices (several fans of triangles) split into one per fan.
  int flipped_triangles = 0;           ///< Triangles whose orientation was reversed (consistent and outward).
  int filled_holes = 0;                ///< Holes closed (at most PrepareOptions::max_hole_edges boundary edges each).
  int hole_triangles = 0;              ///< Triangles added to close them (a fan around each hole's centroid).
  int shells = 0;                      ///< Shells (edge-connected triangle sets) after the repairs.
  int dropped_shells = 0;              ///< Shells left out by largest_shell.
  int dropped_shell_triangles = 0;     ///< Their triangles.
  std::vector<std::string> repairs;    ///< The orientation repairs in words (repair_orientation's lines).
  std::optional<double> hausdorff_bound;  ///< Bound given to the decimation (m); unset without a target.
  std::optional<int> target_vertices;  ///< The target (given, or from edge_length); unset: none.
  bool target_reached = true;          ///< False if the bounds stopped the decimation above the target.
  int decimated_vertices = 0;          ///< Vertices after the decimation, before remeshing.
  double hausdorff = 0.0;              ///< max(hausdorff_repaired_to_output, hausdorff_output_to_repaired) (m).
  double hausdorff_repaired_to_output = 0.0;  ///< Largest distance of a repaired-mesh vertex to the output surface (m).
  double hausdorff_output_to_repaired = 0.0;  ///< Largest distance of an output vertex or triangle centroid to the repaired surface (m).
  double repair_seconds = 0.0;         ///< Wall time of the repairs (s).
  double decimate_seconds = 0.0;       ///< Wall time of the decimation (s).
  std::optional<double> edge_length;   ///< Target edge length of the isotropic remeshing (m); unset if none ran.
  bool remeshed = false;               ///< True if the remeshed surface was kept (valid, within the Hausdorff bound).
  bool remesh_valid = false;           ///< The remeshed surface passed check_mesh without crossing itself.
  double remesh_hausdorff = 0.0;       ///< Sampled Hausdorff distance of the remeshed surface (m), kept or not.
  double remesh_seconds = 0.0;         ///< Wall time of the remeshing and its check (s).
  double measure_seconds = 0.0;        ///< Wall time of the quality and Hausdorff measurement (s).
};

/// The prepared surface and what was done to it.
struct PreparedMesh {
  SurfaceMesh mesh;      ///< Closed, consistently outward, edge- and vertex-manifold; vertices renumbered.
  PrepareReport report;  ///< Counts and quality.
};

/// Area, volume, smallest angle and worst aspect ratio of `mesh` (degenerate triangles count as angle 0 and
/// aspect ratio infinity); never throws.
MeshQuality mesh_quality(const SurfaceMesh& mesh);

/// Largest distance (m) from the points of `from` (its vertices, and its triangle centroids if `centroids`) to the
/// surface of `to` (exact point-triangle distances, bounding-volume tree); 0 if `from` is empty; never throws.
double sampled_distance(const SurfaceMesh& from, const SurfaceMesh& to, bool centroids);

/// Welds, drops degenerate and duplicate triangles, splits non-manifold vertices, closes small holes, orients every
/// shell consistently and outward, optionally keeps the largest shell, then decimates (OpenMesh: quadric priority, Hausdorff bound,
/// normal-flip and aspect-ratio guards) to options.target_vertices, remeshes isotropically (edge length from the
/// target: split / collapse / flip / tangential smoothing, projected onto the repaired surface; creases over
/// feature_angle_deg kept; the remeshed surface replaces the decimated one only if valid and within the Hausdorff bound) and measures it. Throws Error, message
/// starting "cannot prepare the mesh: ", for what it does not repair: a non-manifold edge ("edge between vertices 3
/// (x, y, z) and 7 (x, y, z) is shared by 3 triangles (2, 5, 9)"), a hole larger than max_hole_edges or whose
/// boundary touches itself, a non-orientable shell, no triangle left, bad options, or an output that crosses itself. Vertex and
/// triangle numbers in messages are those of `input`.
PreparedMesh prepare_mesh(const SurfaceMesh& input, const PrepareOptions& options);

/// Throws Error "cannot prepare the mesh: ..." (a RangeError naming the PrepareOptions member) for options out of
/// range; prepare_mesh checks them so.
void validate_prepare_options(const PrepareOptions& options);

}  // namespace organbem
