#pragma once
// Helpers shared by the test executables (not part of the library): reading files and a per-test folder.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace organbem::testing_support {

/// Static scene on a 4 x 4 x 2 box (66 vertices, 128 triangles): bottom fixed, a top patch and a +x pressure.
inline const char* const kTinyBoxScene = R"(organ:
  mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]
loads:
  - name: patch
    traction: [0, 0, -1000]
    region: {box: {min: [-0.026, -0.026, 0.049], max: [0.026, 0.026, 0.051]}}
  - name: squeeze
    pressure: 500
    region: [{half_space: {point: [0.04, 0, 0], normal: [1, 0, 0]}}]
)";

/// Instrument scene on the same box: a 10 mm probe over the top vertex (0, 0, 0.05) presses 3 mm in 0.05 s, leaves
/// by 0.1 s; dt 2 ms, 0.3 s, frames every 10 steps, a snapshot at 0.05 s.
inline const char* const kTinyProbeScene = R"(organ:
  mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]
instruments:
  - name: probe
    shape: {sphere: {radius: 0.01}}
    motion: kinematic
    contact: frictionless
    script:
      - {t: 0.0, position: [0, 0, 0.062]}
      - {t: 0.05, position: [0, 0, 0.057], orientation: [1, 0, 0, 0]}
      - {t: 0.1, position: [0, 0, 0.065]}
restoring: {frequency_hz: 20, damping_ratio: 1}
simulation: {dt: 0.002, substeps: 1, duration: 0.3, gravity: [0, 0, -9.81]}
output: {every: 10, vtk: true, snapshots: [0.05]}
)";

/// Two closed boxes crossing like a plus sign, merged in one OBJ (16 vertices, 24 triangles, 2 outward shells, no
/// vertex inside the other box): 6 x 2 x 2 cm along x with z in [0, 2] cm, 2 x 6 x 1 cm along y with z in [0.5, 1.5] cm.
/// check_mesh finds 20 crossing triangle pairs, the first 4/12.
inline const char* const kCrossedBoxesObj =
    "v -0.03 -0.01 0\n"
    "v 0.03 -0.01 0\n"
    "v -0.03 0.01 0\n"
    "v 0.03 0.01 0\n"
    "v -0.03 -0.01 0.02\n"
    "v 0.03 -0.01 0.02\n"
    "v -0.03 0.01 0.02\n"
    "v 0.03 0.01 0.02\n"
    "v -0.01 -0.03 0.005\n"
    "v 0.01 -0.03 0.005\n"
    "v -0.01 0.03 0.005\n"
    "v 0.01 0.03 0.005\n"
    "v -0.01 -0.03 0.015\n"
    "v 0.01 -0.03 0.015\n"
    "v -0.01 0.03 0.015\n"
    "v 0.01 0.03 0.015\n"
    "f 1 3 4\n"
    "f 1 4 2\n"
    "f 5 6 8\n"
    "f 5 8 7\n"
    "f 1 2 6\n"
    "f 1 6 5\n"
    "f 3 7 8\n"
    "f 3 8 4\n"
    "f 1 5 7\n"
    "f 1 7 3\n"
    "f 2 4 8\n"
    "f 2 8 6\n"
    "f 9 11 12\n"
    "f 9 12 10\n"
    "f 13 14 16\n"
    "f 13 16 15\n"
    "f 9 10 14\n"
    "f 9 14 13\n"
    "f 11 15 16\n"
    "f 11 16 12\n"
    "f 9 13 15\n"
    "f 9 15 11\n"
    "f 10 12 16\n"
    "f 10 16 14\n";

/// Static scene on kCrossedBoxesObj as "crossed.obj": both bottoms fixed (z <= 6 mm), a push on the top (z = 2 cm).
inline const char* const kCrossedBoxesScene = R"(organ:
  mesh: crossed.obj
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.006]}}]
loads:
  - name: push
    traction: [0, 0, -100]
    region: {box: {min: [-1, -1, 0.019], max: [1, 1, 0.021]}}
)";

/// `text` with the first occurrence of `from` replaced by `to`; a missing `from` fails the test (text unchanged).
inline std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

/// Whole file as text ("" if it cannot be read).
inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// Comma-separated rows of `text` (no quoting).
inline std::vector<std::vector<std::string>> csv_rows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::istringstream l(line);
    std::string cell;
    while (std::getline(l, cell, ',')) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

/// A fixture giving each test a fresh, empty folder dir_ (temp/organbem_<suite>_<test>_<pid>), removed afterwards.
class FolderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() / ("organbem_" + std::string(info->test_suite_name()) + "_" +
                                                     info->name() + "_" + std::to_string(static_cast<long>(::getpid())));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  /// Writes `text` to dir_/name (folders created) and returns the path.
  std::filesystem::path write(const std::string& name, const std::string& text) const {
    const std::filesystem::path path = dir_ / name;
    std::filesystem::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }

  std::filesystem::path dir_;  ///< This test's folder.
};

inline std::vector<std::vector<std::string>> read_csv(const std::filesystem::path& file) {
  return csv_rows(read_text(file));
}

// Compares two CSV tables cell by cell: numbers within rel * |golden| + abs, text exactly. Returns a readable diff
// of the first mismatches (empty when equal).
inline std::string diff_csv(const std::filesystem::path& golden, const std::filesystem::path& got, double rel,
                            double abs) {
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

/// tests/golden/NAME in the source tree.
inline std::filesystem::path golden_dir(const std::string& name) {
  return std::filesystem::path(ORGANBEM_SOURCE_DIR) / "tests" / "golden" / name;
}

/// True when ORGANBEM_UPDATE_GOLDENS is set: tests rewrite their goldens instead of comparing.
inline bool updating_goldens() { return std::getenv("ORGANBEM_UPDATE_GOLDENS") != nullptr; }

/// A scratch folder for one golden run.
inline std::filesystem::path golden_scratch(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("organbem_golden_" + name + "_" + std::to_string(::getpid()));
}

}  // namespace organbem::testing_support
