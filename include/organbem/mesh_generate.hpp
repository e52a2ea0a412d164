#pragma once
/// @file Deterministic surface-mesh generators (box, icosphere, spherical shell, capsule, tissue, tumor, kidney).
#include <map>
#include <string>
#include <vector>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// A generator name and its named numeric parameters, as written in a scene (`{generate: box, size: [...]}`) or on the CLI.
struct MeshRecipe {
  std::string kind;                                     ///< box, icosphere, shell, capsule, tissue, tumor, kidney.
  std::map<std::string, std::vector<double>> params;    ///< Parameter name -> values (lengths in m).
};

/// Builds the mesh (deterministic, bit-identical across runs); throws Error naming the kind and the unknown /
/// out-of-range parameter, e.g. "box: unknown parameter 'sise' (expected size, divisions, grade_toward, grading)".
/// Parameters and defaults of each kind: mesh_generator_help(kind). tissue, tumor and kidney have the paper's
/// Table 1 sizes (230/456, 482/960, 1294/2584 vertices/triangles).
SurfaceMesh generate_mesh(const MeshRecipe& recipe);

/// Names of the generator kinds, for help texts.
std::vector<std::string> mesh_generator_kinds();

/// One-line description of a kind's parameters and defaults, for help texts; throws Error for an unknown kind.
std::string mesh_generator_help(const std::string& kind);

}  // namespace organbem
