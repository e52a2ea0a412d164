// The shipped friction scene (scenes/kidney_drag.yaml): a Coulomb probe presses, drags sideways, holds and lets go.
// Golden traces, and what Coulomb friction must show against the same scene run frictionless: the drag force opposes
// the motion; at the hold the dragged tissue keeps pulling back (stick: the history Coulomb friction carries); the
// tangential force never exceeds what the cone allows; the organ ends at rest.
#include <gtest/gtest.h>

#include "scene_goldens.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

struct Row {
  double t = 0, fx = 0, fz = 0;
};

std::vector<Row> read_forces(const fs::path& file) {
  std::ifstream csv(file);
  std::string line;
  std::vector<Row> rows;
  std::getline(csv, line);
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<std::string> c;
    while (std::getline(ss, cell, ',')) c.push_back(cell);
    rows.push_back({std::stod(c[0]), std::stod(c[2]), std::stod(c[4])});
  }
  return rows;
}

TEST(KidneyDrag, CoulombProbeDragsTheTissueHoldsItAndLetsGo) {
  Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "kidney_drag.yaml");
  ASSERT_EQ(scene.instruments.size(), 1u);
  ASSERT_EQ(scene.instruments[0].contact, InstrumentContact::kCoulomb);
  const double mu = scene.instruments[0].mu;
  const fs::path out = fs::temp_directory_path() / ("organbem_drag_" + std::to_string(::getpid()));
  const SceneRunResult r = testing_support::run_against_golden(scene, out / "coulomb", "kidney_drag");
  EXPECT_EQ(r.states_visited, (std::vector<std::string>{"rest", "deforming", "restoring", "rest"}));
  scene.instruments[0].contact = InstrumentContact::kFrictionless;
  const SceneRunResult free = run_scene(scene, out / "frictionless", testing_support::quiet_options());
  const std::vector<Row> c = read_forces(out / "coulomb" / "forces.csv"), f = read_forces(out / "frictionless" / "forces.csv");
  ASSERT_EQ(c.size(), f.size());
  double worst_ratio = 0, drag_min = 1e300, hold_fx = 0, free_max = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    if (c[i].fz <= 0) continue;
    const double t = c[i].t;
    worst_ratio = std::max(worst_ratio, std::abs(c[i].fx) / c[i].fz);
    if (t > 0.3 && t < 0.6) {                  // sliding along +x at constant depth
      drag_min = std::min(drag_min, -c[i].fx);  // opposes the motion: fx < 0
      free_max = std::max(free_max, std::abs(f[i].fx));
    }
    if (t > 0.62 && t < 0.7) hold_fx = c[i].fx;  // probe still: the stuck tissue still pulls back
  }
  std::printf("  kidney_drag: drag force >= %.4f N while sliding (frictionless |fx| <= %.4f N), |fx|/fz <= %.3f "
              "(mu %.2f), held fx %.4f N, equilibrium residual %.2e\n",
              drag_min, free_max, worst_ratio, mu, hold_fx, r.equilibrium_residual);
  EXPECT_GT(drag_min, 0.0);
  EXPECT_GT(drag_min, 3.0 * free_max);
  EXPECT_LT(hold_fx, -0.5 * drag_min);
  // Coulomb's cone holds per vertex about the tool normal there; summed over a curved contact the x share may exceed
  // mu by the tilt of the normals (here up to about 0.4 rad at 3 mm on an 8 mm probe): bounded by mu + sin(0.4).
  EXPECT_LT(worst_ratio, mu + std::sin(0.4));
  EXPECT_LT(r.equilibrium_residual, 0.01);
  EXPECT_LT(r.final_max_displacement, 1e-5);
  fs::remove_all(out);
}

}  // namespace
}  // namespace organbem
