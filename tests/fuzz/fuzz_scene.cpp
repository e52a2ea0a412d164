// Fuzz target: the scene parser (parse_scene). The text is parsed as if it were a file in the shipped scenes/
// folder, so relative mesh paths such as meshes/hertz_block.obj resolve as in the shipped scenes; every variant is
// expanded too. Nothing is built or run.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_common.hpp"
#include "organbem/scene.hpp"

#ifndef ORGANBEM_SOURCE_DIR
#error "define ORGANBEM_SOURCE_DIR"
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  static const std::filesystem::path file = std::filesystem::path(ORGANBEM_SOURCE_DIR) / "scenes" / "fuzz_input.yaml";
  return organbem_fuzz::expect_error_or_success([&] {
    const organbem::Scene scene = organbem::parse_scene(text, file);
    for (std::size_t i = 0; i < scene.variants.size(); ++i) (void)organbem::scene_variant(scene, i);
  });
}
