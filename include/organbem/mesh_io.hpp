#pragma once
/// @file Loading (OBJ, STL, glTF through assimp; PLY and OFF with own readers) and saving surface meshes.
#include <filesystem>
#include <string>
#include <vector>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Loads, welds (across sub-meshes, normals dropped), scales, validates and safely repairs a mesh.
///
/// Vertex order is the file's own for OBJ, PLY and OFF (vertices unused by any triangle, or repeating an earlier
/// vertex's exact position, are left out and reported in `warnings`); first-occurrence order for STL and glTF.
/// `scale` multiplies the coordinates (0.001 for a mm file). Throws Error starting with "<path>: " if the file cannot
/// be read or the mesh is not a valid closed surface after repair_orientation; `warnings` (optional) receives what
/// was repaired and check_mesh's warnings.
///
/// A surface that crosses itself (check_mesh's self_intersecting_pairs > 0) is an Error unless
/// `allow_self_intersection` (a scene's `organ.allow_self_intersection: true`): "<path>: the surface intersects
/// itself: 5 pairs of triangles cross, e.g. triangle 811 (vertices 400 (x, y, z), ...) crosses triangle 1951 (...);
/// repair the mesh (organbem check-mesh lists the pairs) or set organ.allow_self_intersection: true to solve it
/// anyway". Allowed, the pairs are a warning ("5 pairs of triangles intersect each other (811/1951, ...)").
///
/// Hostile files give an Error quickly, with memory bounded by a small multiple of the file size:
/// - only regular files are read ("<path>: file not found", "<path>: is a directory, not a mesh file",
///   "... is a named pipe (FIFO), not a mesh file", "... is a character device, not a mesh file", "... the file is
///   empty"); a FIFO or device is never opened, also not as an OBJ material library or glTF buffer;
/// - PLY (ASCII, binary little/big endian) and OFF are read by OrganBEM itself, not assimp: header counts are
///   checked against the file size ("<path>: PLY header: face count N needs at least B bytes, the file has M after
///   the header"), truncation, oversized lists and out-of-range vertex indices are errors ("<path>: PLY data: face 3
///   has vertex index 99 out of range (the file has 8 vertices)");
/// - a binary STL must be exactly 84 + 50 n bytes; a glTF accessor count may not exceed the bytes of the file and
///   its buffers; what assimp returns may not have more vertices or triangles than that size allows;
/// - a vertex used by a triangle with a NaN or infinite coordinate (or one beyond the float range) is an error.
/// Repairs, as before for every format: polygons are triangulated (for PLY and OFF exactly as assimp's
/// TriangulateProcess did), triangles with two corners at one position are dropped; PLY/OFF faces with fewer than
/// 3 corners are left out and reported in `warnings`.
SurfaceMesh load_mesh(const std::filesystem::path& file, double scale = 1.0,
                      std::vector<std::string>* warnings = nullptr, bool allow_self_intersection = false);

/// Throws Error (a RangeError on "scale") "NAME: scale must be a positive finite number (got S)" for a scale that is
/// not; load_mesh and read_mesh_raw check their scale so, NAME being the file.
void validate_mesh_scale(double scale, const std::string& name);

/// Reads and welds a mesh without validating it (for check-mesh); throws Error if the file cannot be read (the same
/// file checks and messages as load_mesh).
SurfaceMesh read_mesh_raw(const std::filesystem::path& file, double scale = 1.0);

/// Writes OBJ, STL (binary), PLY or OFF chosen by extension; throws Error if the extension or file is bad.
void save_mesh(const SurfaceMesh& mesh, const std::filesystem::path& file);

}  // namespace organbem
