// Several organs in one scene (`organs:`, plugin/bullet/scene_run.cpp): one Bullet world, every instrument against
// every organ, outputs per organ. The shipped scenes/kidney_and_mass.yaml: a probe touches the kidney, then the mass,
// then both; each organ's trace is what that organ gives alone (organs do not touch each other), and a dynamic probe
// resting on two organs settles where their forces balance the hand (bullet_organ.hpp "Several organs on one world").
#include <gtest/gtest.h>

#include "scene_goldens.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;
using testing_support::read_csv;
using testing_support::read_text;

/// forces.csv rows of one organ's folder, by time: (fx, fy, fz, max_displacement).
struct ForceRow {
  double t = 0.0;
  Eigen::Vector3d f = Eigen::Vector3d::Zero();
  int contact_vertices = 0;
  double max_u = 0.0;
};
std::vector<ForceRow> force_rows(const fs::path& csv) {
  std::vector<ForceRow> rows;
  const auto table = read_csv(csv);
  for (std::size_t r = 1; r < table.size(); ++r) {
    const auto& c = table[r];
    rows.push_back({std::stod(c[0]), {std::stod(c[2]), std::stod(c[3]), std::stod(c[4])}, std::stoi(c[8]),
                    std::stod(c[10])});
  }
  return rows;
}

class Organs : public testing_support::FolderTest {};

TEST_F(Organs, KidneyAndMassInTurnAndTogether) {
  Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "kidney_and_mass.yaml");
  ASSERT_EQ(scene.organs.size(), 2u);
  for (SceneOrgan& o : scene.organs) o.cache_file = dir_ / (o.name + ".obemcache");  // the alone runs reuse them
  const fs::path out = dir_ / "both";
  const SceneRunResult r = run_scene(scene, out, testing_support::quiet_options());
  for (const char* organ : {"kidney", "mass"}) {
    testing_support::expect_matches_golden(out / organ, std::string("kidney_and_mass/") + organ, r);
  }
  // Layout: one folder per organ, one summary.json with a section per organ.
  EXPECT_FALSE(fs::exists(out / "forces.csv"));
  EXPECT_TRUE(fs::exists(out / "kidney" / "frames" / "frame_00000.vtp"));
  EXPECT_FALSE(fs::exists(out / "kidney" / "summary.json"));
  const nlohmann::json summary = nlohmann::json::parse(read_text(out / "summary.json"));
  ASSERT_EQ(summary["organs"].size(), 2u);
  EXPECT_EQ(summary["organs"][0]["name"], "kidney");
  EXPECT_EQ(summary["organs"][1]["name"], "mass");
  EXPECT_EQ(summary["organs"][1]["vertices"], 642);
  EXPECT_EQ(summary["vertices"], 1294 + 642);
  EXPECT_EQ(summary["hash"], r.hash);
  ASSERT_EQ(r.organs.size(), 2u);
  EXPECT_TRUE(r.states_visited.empty());
  const std::vector<std::string> twice = {"rest", "deforming", "restoring", "rest", "deforming", "restoring", "rest"};
  EXPECT_EQ(r.organs[0].states_visited, twice);  // the top, then the pole (with the mass)
  EXPECT_EQ(r.organs[1].states_visited, twice);  // the top, then the side (with the kidney)

  const std::vector<ForceRow> kidney = force_rows(out / "kidney" / "forces.csv");
  const std::vector<ForceRow> mass = force_rows(out / "mass" / "forces.csv");
  ASSERT_EQ(kidney.size(), mass.size());
  int kidney_only = 0, mass_only = 0, together = 0;
  double peak = 0.0;
  for (std::size_t k = 0; k < kidney.size(); ++k) {
    const double t = kidney[k].t;
    ASSERT_EQ(mass[k].t, t);
    peak = std::max(peak, (kidney[k].f + mass[k].f).norm());
    if (t < 0.3) {  // the probe on the kidney: the mass, never touched, is exactly at rest and pushes nothing
      EXPECT_EQ(mass[k].f, Eigen::Vector3d::Zero()) << t;
      EXPECT_EQ(mass[k].max_u, 0.0) << t;
      kidney_only += kidney[k].contact_vertices > 0;
    } else if (t > 0.4 && t < 0.6) {  // on the mass: the kidney has settled (zero) and pushes nothing
      EXPECT_EQ(kidney[k].f, Eigen::Vector3d::Zero()) << t;
      EXPECT_EQ(kidney[k].max_u, 0.0) << t;
      mass_only += mass[k].contact_vertices > 0;
    } else if (kidney[k].contact_vertices > 0 && mass[k].contact_vertices > 0) {  // between them: each pushes it
      // away from itself, the kidney toward +x, the mass toward -x.
      EXPECT_GT(kidney[k].f.x(), 0.0) << t;
      EXPECT_LT(mass[k].f.x(), 0.0) << t;
      ++together;
    }
  }
  EXPECT_GE(kidney_only, 3);
  EXPECT_GE(mass_only, 3);
  EXPECT_GE(together, 3);
  // The probe's reaction is the sum of the organs' (its peak over the run's steps bounds the frames' peak, which
  // forces.csv has to 10 digits).
  EXPECT_GE(r.peak_force[0], peak * (1 - 1e-9));
  EXPECT_LE(r.peak_force[0], std::max(r.organs[0].peak_force[0], r.organs[1].peak_force[0]) * 2.0);
  // Each organ's equilibrium: its support reaction balances the probe force it feels.
  for (const SceneRunResult& o : r.organs) {
    std::printf("  %s: peak force %.4f N, equilibrium residual %.2e\n", o.name.c_str(), o.peak_force[0],
                o.equilibrium_residual);
    EXPECT_LT(o.equilibrium_residual, 0.01) << o.name;
    EXPECT_GT(o.peak_force[0], 0.05) << o.name;
  }

  // Superposition: each organ alone (the same scene with only it) gives the very same trace, bit for bit: the organs
  // do not interact, so the probe's reaction with both is the sum of the reactions each gives alone.
  for (std::size_t i = 0; i < 2; ++i) {
    Scene alone = scene;
    alone.organs = {scene.organs[i]};
    const std::string& name = scene.organs[i].name;
    run_scene(alone, dir_ / ("alone_" + name), testing_support::quiet_options());
    for (const char* file : {"forces.csv", "poses.csv", "samples.csv"})
      EXPECT_EQ(read_text(dir_ / ("alone_" + name) / name / file), read_text(out / name / file)) << name << " " << file;
  }
}

// A dynamic probe pushed down by the hand between two equal spheres comes to rest on both: the two organs' forces are
// mirror images (the scene is symmetric in x) and balance the hand. Organ 1's coupling uses organ 2's force of the
// last substep (the predictor of the world hook); without it the first organ sees the probe h^2 F / m deeper than
// it is (F: the second organ's force) and, measured, pushes 0.2554 N against the second's 0.2446 N at rest.
TEST_F(Organs, DynamicProbeOnTwoOrgansRestsSymmetrically) {
  const std::string text = R"(organs:
  - name: left
    mesh: {generate: icosphere, radius: 0.02, center: [-0.021, 0, 0], subdivisions: 2}
    material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
    fixed: {half_space: {point: [0, 0, -0.012], normal: [0, 0, -1]}}
  - name: right
    mesh: {generate: icosphere, radius: 0.02, center: [0.021, 0, 0], subdivisions: 2}
    material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
    fixed: {half_space: {point: [0, 0, -0.012], normal: [0, 0, -1]}}
instruments:
  - name: probe
    shape: {sphere: {radius: 0.01}}
    motion: {dynamic: {mass: 0.02, linear_factor: [0, 0, 1], angular_factor: [0, 0, 0]}}
    script:
      - {t: 0.0, position: [0, 0, 0.028], force: [0, 0, -0.5]}
restoring: {frequency_hz: 8, damping_ratio: 1}
simulation: {dt: 0.001, duration: 0.6, gravity: [0, 0, 0]}
output: {every: 50, vtk: false}
)";
  const Scene scene = parse_scene(text, write("two.yaml", text));
  const SceneRunResult r = run_scene(scene, dir_ / "out", testing_support::quiet_options());
  const std::vector<ForceRow> left = force_rows(dir_ / "out" / "left" / "forces.csv");
  const std::vector<ForceRow> right = force_rows(dir_ / "out" / "right" / "forces.csv");
  ASSERT_FALSE(left.empty());
  const ForceRow& a = left.back();
  const ForceRow& b = right.back();
  std::printf("  at rest: left (%.6g, %.6g, %.6g) N, right (%.6g, %.6g, %.6g) N\n", a.f.x(), a.f.y(), a.f.z(),
              b.f.x(), b.f.y(), b.f.z());
  ASSERT_GT(a.contact_vertices, 0);
  ASSERT_GT(b.contact_vertices, 0);
  EXPECT_NEAR(a.f.z() + b.f.z(), 0.5, 1e-6);                 // the hand's 0.5 N, shared
  EXPECT_NEAR(a.f.z(), b.f.z(), 1e-6 * 0.5);                  // equally
  EXPECT_NEAR(a.f.x(), -b.f.x(), 1e-6 * 0.5);                 // mirrored
  EXPECT_EQ(r.organs[0].states_visited, (std::vector<std::string>{"rest", "deforming"}));
  EXPECT_EQ(r.organs[1].states_visited, (std::vector<std::string>{"rest", "deforming"}));
}

}  // namespace
}  // namespace organbem
