#pragma once
// Golden traces of the shipped instrument scenes (tests/golden/SCENE[/VARIANT]/): the test that runs a scene for its
// physics also compares the run's forces.csv, poses.csv and samples.csv with the goldens (one run serves both).
// With ORGANBEM_UPDATE_GOLDENS set the goldens are rewritten instead: see tests/golden/regenerate.sh.
#include <gtest/gtest.h>

#include "../test_support.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "organbem/scene_run.hpp"

namespace organbem::testing_support {

/// Options of a test run: no progress bar, no PNG snapshots.
inline RunOptions quiet_options() {
  RunOptions quiet;
  quiet.progress = false;
  quiet.snapshots = false;
  return quiet;
}

/// Compares (or, when updating, rewrites) the golden trace `name` with the outputs of a run in `out`.
inline void expect_matches_golden(const std::filesystem::path& out, const std::string& name, const SceneRunResult& r) {
  namespace fs = std::filesystem;
  const fs::path golden = golden_dir(name);
  const char* files[] = {"forces.csv", "poses.csv", "samples.csv"};
  if (updating_goldens()) {
    fs::create_directories(golden);
    for (const char* f : files) fs::copy_file(out / f, golden / f, fs::copy_options::overwrite_existing);
    std::ofstream(golden / "hash.txt") << r.hash << "\n";
    std::printf("  golden %s regenerated\n", name.c_str());
    return;
  }
  for (const char* f : files) {
    ASSERT_TRUE(fs::exists(golden / f)) << golden / f << ": no golden; see tests/golden/regenerate.sh";
    // Tolerance, not bits: BLAS kernels and the AVX2/baseline kernel clone differ per CPU in the last digits.
    EXPECT_EQ(diff_csv(golden / f, out / f, 1e-8, 1e-12), "") << "golden " << name << "/" << f;
  }
  std::ifstream hash(golden / "hash.txt");
  std::string expected;
  hash >> expected;
  std::printf("  golden %s: run hash %s%s\n", name.c_str(), r.hash.c_str(),
              r.hash == expected ? " (= golden)" : " (golden's differs: other CPU / BLAS; traces agree)");
}

/// Runs the scene quietly (no progress bar, no PNG) into `out` and checks the traces against golden `name`.
inline SceneRunResult run_against_golden(const Scene& scene, const std::filesystem::path& out, const std::string& name) {
  SceneRunResult r = run_scene(scene, out, quiet_options());
  expect_matches_golden(out, name, r);
  return r;
}

}  // namespace organbem::testing_support
