// Contact regression (plugin/bullet/scene_run.cpp): every shipped instrument scene is rerun and its force trace,
// tool poses and sampled vertex displacements are compared with the golden copies under tests/golden/SCENE/ (per
// variant in a subfolder). A mismatch prints a readable cell-by-cell diff.
// Regenerate on purpose with:  ORGANBEM_UPDATE_GOLDENS=1 ./build/tests/organbem_bullet_tests --gtest_filter='Golden*'
#include <gtest/gtest.h>

#include "../test_support.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;
using testing_support::diff_csv;
using testing_support::golden_dir;
using testing_support::golden_scratch;
using testing_support::updating_goldens;

// Runs one scene (or one variant) and compares / regenerates its goldens.
void check_run(const Scene& scene, const std::string& golden_name) {
  const fs::path out = golden_scratch(golden_name == "" ? "run" : fs::path(golden_name).filename().string());
  RunOptions quiet;
  quiet.progress = false;
  quiet.snapshots = false;
  const SceneRunResult r = run_scene(scene, out, quiet);
  const fs::path golden = golden_dir(golden_name);
  const char* files[] = {"forces.csv", "poses.csv", "samples.csv"};
  if (updating_goldens()) {
    fs::create_directories(golden);
    for (const char* f : files) fs::copy_file(out / f, golden / f, fs::copy_options::overwrite_existing);
    std::ofstream(golden / "hash.txt") << r.hash << "\n";
    fs::remove_all(out);
    return;
  }
  for (const char* f : files) {
    ASSERT_TRUE(fs::exists(golden / f)) << golden / f << ": no golden; run with ORGANBEM_UPDATE_GOLDENS=1";
    // Tolerance, not bits: BLAS kernels and the AVX2/baseline kernel clone differ per CPU in the last digits.
    EXPECT_EQ(diff_csv(golden / f, out / f, 1e-8, 1e-12), "") << golden_name << "/" << f;
  }
  std::ifstream hash(golden / "hash.txt");
  std::string expected;
  hash >> expected;
  std::printf("  %s: %ld steps, peak force %.4g N, final-state hash %s%s\n", golden_name.c_str(), r.steps,
              r.peak_force.empty() ? 0.0 : r.peak_force[0], r.hash.c_str(),
              r.hash == expected ? " (= golden)" : " (golden differs: other CPU / BLAS)");
  fs::remove_all(out);
}

void check_scene(const std::string& name) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / (name + ".yaml"));
  if (scene.variants.empty()) {
    check_run(scene, name);
    return;
  }
  for (std::size_t i = 0; i < scene.variants.size(); ++i) {
    check_run(scene_variant(scene, i), name + "/" + scene.variants[i].name);
  }
  if (updating_goldens()) GTEST_SKIP() << "goldens regenerated in " << golden_dir(name);
}

TEST(Golden, KidneyPalpation) { check_scene("kidney_palpation"); }

}  // namespace
}  // namespace organbem
