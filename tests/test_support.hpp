#pragma once
// Helpers shared by the test executables (not part of the library): reading files and a per-test folder.
#include <gtest/gtest.h>

#include <unistd.h>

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

}  // namespace organbem::testing_support
