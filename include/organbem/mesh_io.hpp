#pragma once
/// @file Loading (assimp: OBJ, STL, PLY, OFF, glTF) and saving surface meshes.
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
/// was repaired and check_mesh's warnings (e.g. self-intersecting triangle pairs).
SurfaceMesh load_mesh(const std::filesystem::path& file, double scale = 1.0,
                      std::vector<std::string>* warnings = nullptr);

/// Reads and welds a mesh without validating it (for check-mesh); throws Error if the file cannot be read.
SurfaceMesh read_mesh_raw(const std::filesystem::path& file, double scale = 1.0);

/// Writes OBJ, STL (binary), PLY or OFF chosen by extension; throws Error if the extension or file is bad.
void save_mesh(const SurfaceMesh& mesh, const std::filesystem::path& file);

}  // namespace organbem
