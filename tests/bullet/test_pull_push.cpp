// The shipped pull / push experiment (scenes/kidney_pull_push.yaml through plugin/bullet/scene_run.cpp): the same
// imposed force on two shear moduli. Linear elasticity (Navier's equation is linear in 1/G for given tractions) says
// a grasped patch, whose contact area is fixed, moves exactly G_stiff / G_soft times less on the softer organ's
// scale: u_soft / u_stiff = G_stiff / G_soft. A pushing sphere's contact grows with the load (Hertz: u ~ (F/E*)^(2/3)),
// so its ratio lies between (G_stiff / G_soft)^(2/3) and G_stiff / G_soft.
#include <gtest/gtest.h>

#include "../test_support.hpp"
#include "scene_goldens.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

struct Held {
  double pull_force = 0, pull_u = 0, push_force = 0, push_u = 0;
};

// forces.csv rows at the end of the two hold phases (t = 0.5 s: grasper pulling; t = 1.15 s: probe pushing).
Held held_state(const fs::path& out) {
  Held h;
  for (const auto& row : testing_support::csv_rows(testing_support::read_text(out / "forces.csv"))) {
    if (row.size() < 11 || row[0] == "t") continue;
    const double t = std::stod(row[0]);
    if (std::abs(t - 0.5) < 1e-9 && row[1] == "grasper") {
      h.pull_force = -std::stod(row[4]);  // the organ pulls the grasper down
      h.pull_u = std::stod(row[10]);
    }
    if (std::abs(t - 1.15) < 1e-9 && row[1] == "probe") {
      h.push_force = std::stod(row[4]);  // the organ pushes the probe up
      h.push_u = std::stod(row[10]);
    }
  }
  return h;
}

TEST(PullPush, SameForceGivesDisplacementInverseToTheShearModulus) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "kidney_pull_push.yaml");
  ASSERT_EQ(scene.variants.size(), 2u);
  Held h[2];
  double g[2];
  for (std::size_t i = 0; i < 2; ++i) {
    const Scene v = scene_variant(scene, i);
    g[i] = v.spec.material.shear_modulus;
    const fs::path out = testing_support::golden_scratch("pull_push_" + v.variant);
    const SceneRunResult r = testing_support::run_against_golden(v, out, "kidney_pull_push/" + v.variant);
    h[i] = held_state(out);
    std::printf("  %s (G = %g Pa): pull %.5f N -> %.4f mm, push %.5f N -> %.4f mm, equilibrium residual %.2g %%\n",
                v.variant.c_str(), g[i], h[i].pull_force, 1e3 * h[i].pull_u, h[i].push_force, 1e3 * h[i].push_u,
                100 * r.equilibrium_residual);
    // Both holds reached static equilibrium with the scripted 0.2 N.
    EXPECT_NEAR(h[i].pull_force, 0.2, 0.002) << v.variant;
    EXPECT_NEAR(h[i].push_force, 0.2, 0.002) << v.variant;
    EXPECT_LT(r.equilibrium_residual, 0.01);
    fs::remove_all(out);
  }
  const double g_ratio = g[1] / g[0];
  ASSERT_GT(g_ratio, 1.0);
  const double pull_ratio = h[0].pull_u / h[1].pull_u, push_ratio = h[0].push_u / h[1].push_u;
  std::printf("  G ratio %.3f: pull displacement ratio %.5f (error %.3g %%), push ratio %.4f (Hertz bound %.4f)\n",
              g_ratio, pull_ratio, 100 * std::abs(pull_ratio / g_ratio - 1), push_ratio, std::pow(g_ratio, 2.0 / 3.0));
  EXPECT_NEAR(pull_ratio / g_ratio, 1.0, 0.02);
  EXPECT_GT(push_ratio, std::pow(g_ratio, 2.0 / 3.0) * 0.98);
  EXPECT_LT(push_ratio, g_ratio * 1.02);
  EXPECT_GT(h[0].pull_u, h[1].pull_u);  // the stiffer organ moves less
  EXPECT_GT(h[0].push_u, h[1].push_u);
}

}  // namespace
}  // namespace organbem
