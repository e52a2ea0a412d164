#pragma once
/// @file Scene files (YAML): organ, static load cases and numerics, parsed into an OrganModelSpec.
#include <filesystem>
#include <string>
#include <vector>

#include "organbem/organ_model.hpp"

namespace organbem {

/// A parsed static scene.
struct Scene {
  std::filesystem::path file;            ///< Scene file (relative paths resolve against its folder).
  OrganModelSpec spec;                   ///< Mesh, material, boundary conditions, load cases, loadable set, numerics.
  std::string mesh_source;               ///< "generate: KIND" or the mesh file path.
  std::filesystem::path cache_file;      ///< Basis cache file, empty when caching is off.
  std::vector<std::string> warnings;     ///< Repairs done while loading (e.g. flipped normals).
};

/// Reads and validates a scene file; throws Error "FILE:LINE:COLUMN: FIELD: what is wrong".
Scene load_scene(const std::filesystem::path& file);

/// Parses scene text as if read from `file` (used for errors and relative paths); throws like load_scene.
Scene parse_scene(const std::string& text, const std::filesystem::path& file);

}  // namespace organbem
