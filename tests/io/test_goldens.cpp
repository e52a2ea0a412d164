// Contact regression: each shipped scene is rerun and compared with its golden trace under tests/golden/.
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
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

std::vector<std::vector<std::string>> read_csv(const fs::path& file) {
  return testing_support::csv_rows(testing_support::read_text(file));
}

// Compares two CSV tables cell by cell: numbers within rel * |golden| + abs, text exactly. Returns a readable diff
// of the first mismatches (empty when equal).
std::string diff_csv(const fs::path& golden, const fs::path& got, double rel, double abs) {
  const auto a = read_csv(golden), b = read_csv(got);
  std::ostringstream out;
  int shown = 0;
  if (a.size() != b.size()) out << "row count: golden " << a.size() << ", got " << b.size() << "\n";
  for (size_t r = 0; r < std::min(a.size(), b.size()) && shown < 10; ++r) {
    if (a[r].size() != b[r].size()) {
      out << "row " << r << ": " << a[r].size() << " vs " << b[r].size() << " columns\n";
      ++shown;
      continue;
    }
    for (size_t c = 0; c < a[r].size() && shown < 10; ++c) {
      char* end_a = nullptr;
      char* end_b = nullptr;
      const double x = std::strtod(a[r][c].c_str(), &end_a), y = std::strtod(b[r][c].c_str(), &end_b);
      const bool numbers = *end_a == '\0' && *end_b == '\0' && !a[r][c].empty();
      const bool same = numbers ? std::abs(x - y) <= rel * std::abs(x) + abs : a[r][c] == b[r][c];
      if (!same) {
        out << "row " << r << " (" << a[r][0] << "), column '" << (a.empty() ? "" : a[0][c]) << "': golden "
            << a[r][c] << ", got " << b[r][c] << "\n";
        ++shown;
      }
    }
  }
  return out.str();
}

fs::path golden_dir(const std::string& name) { return fs::path(ORGANBEM_SOURCE_DIR) / "tests" / "golden" / name; }

bool updating() { return std::getenv("ORGANBEM_UPDATE_GOLDENS") != nullptr; }

fs::path scratch(const std::string& name) {
  return fs::temp_directory_path() / ("organbem_golden_" + name + "_" + std::to_string(::getpid()));
}

TEST(Golden, KidneyPalpationForceTrace) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "kidney_palpation.yaml");
  const fs::path out = scratch("palpation");
  RunOptions quiet;
  quiet.progress = false;
  quiet.snapshots = false;
  const SceneRunResult r = run_scene(scene, out, quiet);
  const fs::path golden = golden_dir("kidney_palpation");
  if (updating()) {
    fs::create_directories(golden);
    fs::copy_file(out / "forces.csv", golden / "forces.csv", fs::copy_options::overwrite_existing);
    std::ofstream(golden / "hash.txt") << r.hash << "\n";
    GTEST_SKIP() << "goldens regenerated in " << golden;
  }
  ASSERT_TRUE(fs::exists(golden / "forces.csv")) << "no golden; run with ORGANBEM_UPDATE_GOLDENS=1";
  // Tolerance, not bits: BLAS kernels and the AVX2/baseline kernel clone differ per CPU in the last digits.
  EXPECT_EQ(diff_csv(golden / "forces.csv", out / "forces.csv", 1e-9, 1e-12), "");
  std::ifstream hash(golden / "hash.txt");
  std::string expected;
  hash >> expected;
  if (r.hash != expected) std::printf("  note: final-state hash %s differs from the golden's %s (other CPU/BLAS)\n",
                                      r.hash.c_str(), expected.c_str());
  fs::remove_all(out);
}

TEST(Golden, BoxPatchStaticSolution) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "box_patch.yaml");
  const auto model = build_organ_model(scene.spec);
  const fs::path out = scratch("box_patch");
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
    const fs::path golden = golden_dir("box_patch") / (load.name + ".csv");
    if (updating()) {
      fs::create_directories(golden.parent_path());
      fs::copy_file(file, golden, fs::copy_options::overwrite_existing);
      continue;
    }
    ASSERT_TRUE(fs::exists(golden)) << "no golden; run with ORGANBEM_UPDATE_GOLDENS=1";
    EXPECT_EQ(diff_csv(golden, file, 1e-9, 1e-15), "") << load.name;
  }
  fs::remove_all(out);
}

}  // namespace
}  // namespace organbem
