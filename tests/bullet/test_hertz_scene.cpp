// The shipped Hertz scene (scenes/hertz_indentation.yaml through plugin/bullet/scene_run.cpp): the whole run path
// (script, Bullet world, BulletOrgan contact queries, re-linearised frictionless contact every step) must reproduce
// Hertz's law like the direct contact solve of tests/core/test_hertz.cpp does on the same mesh:
// F = (4/3) E/(1 - nu^2) sqrt(R) d^1.5 within 5 %, contact radius sqrt(R d) within 10 % (tributary-area equivalent),
// and the organ's support reaction balances the tool force within 1 % (the equilibrium residual).
#include <gtest/gtest.h>

#include "../test_support.hpp"
#include "scene_goldens.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

// The 0/1 `contact` point data of a frame written by run_scene.
std::vector<int> frame_contact_flags(const fs::path& vtp, Eigen::Index n) {
  const std::string text = testing_support::read_text(vtp);
  const std::size_t start = text.find('>', text.find("Name=\"contact\"")) + 1;
  std::istringstream in(text.substr(start, text.find("</DataArray>", start) - start));
  std::vector<int> flags(static_cast<std::size_t>(n), 0);
  for (auto& f : flags) in >> f;
  return flags;
}

TEST(HertzScene, RunPathMatchesHertzForceAndContactRadius) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "hertz_indentation.yaml");
  const double G = scene.spec.material.shear_modulus, nu = scene.spec.material.poisson_ratio, R = 0.01;
  ASSERT_EQ(scene.instruments[0].shape.radius(), R);
  const fs::path out = testing_support::golden_scratch("hertz_scene");
  const SceneRunResult r = testing_support::run_against_golden(scene, out, "hertz_indentation");
  const SurfaceMesh& mesh = scene.spec.mesh;
  const Eigen::Index nv = mesh.vertices.rows();
  std::vector<double> tributary(static_cast<std::size_t>(nv), 0.0);  // A_v / 3
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(f, 0)), b = mesh.vertices.row(mesh.triangles(f, 1)),
                          c = mesh.vertices.row(mesh.triangles(f, 2));
    for (int k = 0; k < 3; ++k) tributary[static_cast<std::size_t>(mesh.triangles(f, k))] += (b - a).cross(c - a).norm() / 6;
  }
  const double e_star = 2.0 * G * (1.0 + nu) / (1.0 - nu * nu);
  const auto rows = testing_support::csv_rows(testing_support::read_text(out / "forces.csv"));
  std::printf("  mesh %s: %ld vertices\n  %-7s %-10s %-10s %-8s %-8s %-7s %-8s\n", scene.mesh_source.c_str(),
              static_cast<long>(nv), "d (mm)", "F (N)", "Hertz (N)", "error", "contact", "a (mm)", "error");
  int checked = 0;
  for (const auto& row : rows) {
    if (row.size() < 11 || row[0] == "t") continue;
    const double t = std::stod(row[0]);
    if (t < 0.2 || t > 1.0 + 1e-9) continue;  // frames at d = 0.25, 0.5, 0.75, 1 mm
    const double d = 1e-3 * t, f = std::stod(row[4]);
    const double fh = 4.0 / 3.0 * e_star * std::sqrt(R) * std::pow(d, 1.5), ah = std::sqrt(R * d);
    char name[64];
    std::snprintf(name, sizeof(name), "frames/frame_%05ld.vtp", std::lround(t / scene.simulation.dt));
    const std::vector<int> flags = frame_contact_flags(out / name, nv);
    double area = 0;
    int contacts = 0;
    for (Eigen::Index v = 0; v < nv; ++v)
      if (flags[static_cast<std::size_t>(v)]) {
        area += tributary[static_cast<std::size_t>(v)];
        ++contacts;
      }
    const double a = std::sqrt(area / M_PI);
    std::printf("  %-7.2f %-10.5f %-10.5f %+-8.4f %-8d %-7.3f %+-8.4f\n", 1e3 * d, f, fh, f / fh - 1, contacts, 1e3 * a,
                a / ah - 1);
    EXPECT_EQ(std::stoi(row[8]), contacts);
    EXPECT_NEAR(f / fh, 1.0, 0.05) << "d = " << d;
    EXPECT_NEAR(a / ah, 1.0, 0.10) << "d = " << d;
    ++checked;
  }
  EXPECT_EQ(checked, 4);
  std::printf("  equilibrium residual %.3g %%\n", 100 * r.equilibrium_residual);
  EXPECT_LT(r.equilibrium_residual, 0.01);
  EXPECT_EQ(r.states_visited, (std::vector<std::string>{"rest", "deforming", "restoring", "rest"}));
  fs::remove_all(out);
}

// Contact between vertices (issue 10 §2) on the same run: a sphere much larger than the mesh spacing touches many
// vertices, so its contact stays vertex-based; turning `between_vertices` on leaves the Hertz forces of the golden
// (vertex contact) unchanged within 0.5 % (measured: identical at d = 0.25-1 mm and through the hold).
TEST(HertzScene, BetweenVerticesLeavesTheLargeSphereContactUnchanged) {
  Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "hertz_indentation.yaml");
  scene.instruments[0].between_vertices = true;
  const fs::path out = testing_support::golden_scratch("hertz_scene_between_vertices");
  run_scene(scene, out);
  const auto got = testing_support::csv_rows(testing_support::read_text(out / "forces.csv"));
  const auto golden =
      testing_support::csv_rows(testing_support::read_text(testing_support::golden_dir("hertz_indentation") / "forces.csv"));
  ASSERT_EQ(got.size(), golden.size());
  int checked = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    if (got[i].size() < 11 || got[i][0] == "t") continue;
    const double t = std::stod(got[i][0]), f = std::stod(got[i][4]), g = std::stod(golden[i][4]);
    if (t < 0.2 || t > 1.25 + 1e-9) continue;  // d = 0.25 ... 1 mm and the hold
    worst = std::max(worst, std::abs(f / g - 1.0));
    EXPECT_NEAR(f / g, 1.0, 0.005) << "t = " << t;
    ++checked;
  }
  std::printf("  between_vertices on: largest force change against vertex contact %.2e over %d frames\n", worst, checked);
  EXPECT_EQ(checked, 5);
  fs::remove_all(out);
}

}  // namespace
}  // namespace organbem
