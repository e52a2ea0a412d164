// Static regression: the static scenes' solutions (box_patch, kidney_static) against tests/golden/ (run scenes: tests/bullet).
// Regenerate on purpose with:  ORGANBEM_UPDATE_GOLDENS=1 ./build/tests/organbem_io_tests --gtest_filter='Golden*'
#include <gtest/gtest.h>

#include "../test_support.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "organbem/result_io.hpp"
#include "organbem/scene.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

using testing_support::diff_csv;
using testing_support::golden_dir;
using testing_support::golden_scratch;
using testing_support::updating_goldens;

// Solves every load case of scenes/NAME.yaml directly and compares every 16th vertex's displacement and traction
// with tests/golden/NAME/<load>.csv (or rewrites them when updating).
void check_static_scene(const std::string& name) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / (name + ".yaml"));
  const auto model = build_organ_model(scene.spec);
  const fs::path out = golden_scratch(name);
  fs::create_directories(out);
  for (const SurfaceLoad& load : scene.spec.loads) {
    const StaticSolution s = solve_static_direct(*model, load);
    // Every 16th vertex keeps the golden small but spread over the whole surface.
    SurfaceMesh sampled;
    StaticSolution part = s;
    const Eigen::Index n = (scene.spec.mesh.vertices.rows() + 15) / 16;
    sampled.vertices.resize(n, 3);
    part.displacement.resize(n, 3);
    part.traction.resize(n, 3);
    for (Eigen::Index i = 0; i < n; ++i) {
      sampled.vertices.row(i) = scene.spec.mesh.vertices.row(16 * i);
      part.displacement.row(i) = s.displacement.row(16 * i);
      part.traction.row(i) = s.traction.row(16 * i);
    }
    sampled.triangles.resize(0, 3);
    const fs::path file = out / (load.name + ".csv");
    write_displacement_csv(file, sampled, part);
    const fs::path golden = golden_dir(name) / (load.name + ".csv");
    if (updating_goldens()) {
      fs::create_directories(golden.parent_path());
      fs::copy_file(file, golden, fs::copy_options::overwrite_existing);
      continue;
    }
    ASSERT_TRUE(fs::exists(golden)) << "no golden; see tests/golden/regenerate.sh";
    EXPECT_EQ(diff_csv(golden, file, 1e-9, 1e-15), "") << name << "/" << load.name;
  }
  fs::remove_all(out);
}

TEST(Golden, BoxPatchStaticSolution) { check_static_scene("box_patch"); }

TEST(Golden, KidneyStaticSolution) { check_static_scene("kidney_static"); }

}  // namespace
}  // namespace organbem
