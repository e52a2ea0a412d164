// Fuzz target: the mesh readers, one binary per format (ORGANBEM_FUZZ_EXT: ".obj", ".stl", ".ply", ".off",
// ".gltf", ".glb"). The input is written to a scratch file with that extension and loaded with load_mesh (read,
// weld, validate, repair); a glTF may name external buffers beside it (none exist in the scratch folder).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_common.hpp"
#include "organbem/mesh_io.hpp"

#ifndef ORGANBEM_FUZZ_EXT
#error "define ORGANBEM_FUZZ_EXT, e.g. \".obj\""
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = organbem_fuzz::write_input(std::string("input") + ORGANBEM_FUZZ_EXT, data, size);
  return organbem_fuzz::expect_error_or_success([&] {
    std::vector<std::string> warnings;
    const organbem::SurfaceMesh mesh = organbem::load_mesh(file, 1.0, &warnings);
    if (mesh.vertices.rows() == 0) std::abort();  // load_mesh promises a valid closed surface or an Error
  });
}
