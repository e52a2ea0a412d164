// The shipped palpation demo (scenes/kidney_palpation.yaml, plugin/io/scene_run.cpp + plugin/core/organ_state.cpp):
// rest -> deforming -> restoring -> rest, each transition within one step of where the geometry puts it.
#include <gtest/gtest.h>

#include "scene_goldens.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <unistd.h>

#include <fstream>
#include <sstream>

#include "organbem/restoring.hpp"
#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

TEST(Palpation, StatesFollowTheProbe) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "kidney_palpation.yaml");
  ASSERT_EQ(scene.instruments.size(), 1u);
  const InstrumentSpec& probe = scene.instruments[0];
  const double dt = scene.simulation.dt;
  const SurfaceMesh& mesh = scene.spec.mesh;
  const double L = (mesh.vertices.colwise().maxCoeff() - mesh.vertices.colwise().minCoeff()).maxCoeff();
  // Contact: the first step at which some loadable rest vertex lies inside the probe. Release: the contact is
  // frictionless Signorini contact on a quasi-static organ, so the surface follows a retracting probe (pushing on it
  // with a force that falls smoothly to zero, no jump for a haptic device) until the probe leaves the rest surface:
  // the first step after the hold at which no loadable rest vertex is inside it. Rest: from then on the restoring
  // spring (critically damped) brings the remaining displacement below 1e-4 L and the speed below 1e-3 L/s
  // (organ_state.hpp defaults); the held displacement, released at rest, bounds how long that can take.
  const long steps = std::lround(scene.simulation.duration / dt);
  const auto inside_rest_surface = [&](long k) {
    const Pose pose = probe.script.pose(k * dt);
    for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
      if (!scene.spec.loadable.empty() && !scene.spec.loadable[v]) continue;
      if (probe.shape.signed_distance(pose, mesh.vertices.row(v).transpose()) <= 1e-6 * L) return true;
    }
    return false;
  };
  long first = -1, away = -1, exit = -1;
  for (long k = 1; k <= steps && first < 0; ++k)
    if (inside_rest_surface(k)) first = k;
  for (long k = first + 1; k <= steps && away < 0; ++k)
    if (probe.script.position(k * dt).z() > probe.script.position((k - 1) * dt).z() + 1e-12) away = k;
  for (long k = away; k <= steps && exit < 0; ++k)
    if (!inside_rest_surface(k)) exit = k;
  ASSERT_GT(first, 0);
  ASSERT_GT(away, first);
  ASSERT_GT(exit, away);
  const fs::path out = fs::temp_directory_path() / ("organbem_palpation_" + std::to_string(::getpid()));
  const SceneRunResult r = testing_support::run_against_golden(scene, out, "kidney_palpation");
  ASSERT_EQ(r.states_visited, (std::vector<std::string>{"rest", "deforming", "restoring", "rest"}));
  ASSERT_EQ(r.events.size(), 3u);
  // Held surface at the end of the hold: max |u| of the forces.csv frame just before the release.
  std::ifstream csv(out / "forces.csv");
  std::string line;
  double held = 0.0;
  std::getline(csv, line);
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<std::string> cells;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (std::stod(cells[0]) <= (away - 1) * dt + 1e-9) held = std::stod(cells.back());
  }
  ASSERT_TRUE(scene.restoring.has_value());
  const Eigen::Matrix2d step_map = restoring_propagator(scene.restoring->stiffness, scene.restoring->damping, dt);
  Eigen::Vector2d uv(held, 0.0);
  long rest = -1;
  for (long k = exit; k <= steps; ++k) {
    uv = step_map * uv;
    if (std::abs(uv[0]) < 1e-4 * L && std::abs(uv[1]) < 1e-3 * L) {
      rest = k;
      break;
    }
  }
  std::printf("  contact at %.3f s (geometry %.3f s), release at %.3f s (probe retracts at %.3f s, leaves the rest "
              "surface at %.3f s), rest at %.3f s (bound: oscillator from the held %.3g m: %.3f s)\n",
              r.events[0].time, first * dt, r.events[1].time, away * dt, exit * dt, r.events[2].time, held,
              rest * dt);
  EXPECT_EQ(r.events[0].cause, "contact");
  EXPECT_NEAR(r.events[0].time, first * dt, 1.01 * dt);
  EXPECT_EQ(r.events[1].cause, "release");
  EXPECT_GE(r.events[1].time, away * dt);               // not before the probe retracts
  EXPECT_NEAR(r.events[1].time, exit * dt, 3.01 * dt);  // the last contact vertex's force fades out near the exit
  EXPECT_EQ(r.events[2].cause, "settled");
  ASSERT_GT(rest, 0);
  EXPECT_GT(r.events[2].time, r.events[1].time);
  EXPECT_LE(r.events[2].time, rest * dt + 1.01 * dt);
  EXPECT_LT(r.final_max_displacement, 1e-4 * L + 1e-15);
  EXPECT_GT(r.peak_force[0], 0.1);
  std::printf("  equilibrium residual (support reaction vs probe force, worst frame): %.2e\n", r.equilibrium_residual);
  EXPECT_LT(r.equilibrium_residual, 0.01);
  fs::remove_all(out);
}

}  // namespace
}  // namespace organbem
