// The shipped compressibility experiment (scenes/compressibility.yaml through plugin/bullet/scene_run.cpp): a nearly
// incompressible block (nu = 0.45) pushed 2 mm and pulled 2 mm by a plate. Expected from linear elasticity: the
// lateral faces bulge out under the push and draw in under the pull (Poisson effect), and the volume changes by far
// less than the height does: dV/V lies between (1 - 2 nu) eps = 0.1 eps (free uniaxial stress) and eps (confined
// compression, no lateral motion at all); the fixed bottom and the plate confine the ends, so it is above 0.1 eps,
// and a nearly incompressible block stays far below eps (< 0.5 eps asserted).
#include <gtest/gtest.h>

#include "../test_support.hpp"
#include "scene_goldens.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>

#include <Eigen/Core>

#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

// The deformed points of a frame written by run_scene (the first Float64 DataArray of the .vtp).
Eigen::MatrixXd frame_points(const fs::path& vtp, Eigen::Index n) {
  const std::string text = testing_support::read_text(vtp);
  const std::size_t start = text.find('>', text.find("<DataArray", text.find("<Points>"))) + 1;
  std::istringstream in(text.substr(start, text.find("</DataArray>", start) - start));
  Eigen::MatrixXd p(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) in >> p(i, 0) >> p(i, 1) >> p(i, 2);
  return p;
}

double volume(const Eigen::MatrixXd& p, const Triangles& t) {
  double v = 0;
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Eigen::Vector3d a = p.row(t(f, 0)), b = p.row(t(f, 1)), c = p.row(t(f, 2));
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

TEST(Compressibility, PushBulgesAndPullDrawsInAtNearlyConstantVolume) {
  const Scene scene = load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "compressibility.yaml");
  ASSERT_DOUBLE_EQ(scene.spec.material.poisson_ratio, 0.45);
  const fs::path out = testing_support::golden_scratch("compressibility");
  const SceneRunResult r = testing_support::run_against_golden(scene, out, "compressibility");
  const SurfaceMesh& mesh = scene.spec.mesh;
  const Eigen::Index nv = mesh.vertices.rows();
  const double v0 = volume(mesh.vertices, mesh.triangles), height = 0.04;
  // Frames at the end of the push hold (t = 0.3 s, step 150) and of the pull hold (t = 0.8 s, step 400).
  const struct {
    const char* name;
    const char* frame;
    double stroke;  // plate travel (m), + up
  } holds[] = {{"push", "frames/frame_00150.vtp", -0.002}, {"pull", "frames/frame_00400.vtp", +0.002}};
  for (const auto& hold : holds) {
    const Eigen::MatrixXd p = frame_points(out / hold.frame, nv);
    const double dv = volume(p, mesh.triangles) / v0 - 1.0;
    // Mid-height vertices of the four lateral faces: outward normal displacement.
    double bulge = 0;
    int count = 0;
    for (Eigen::Index v = 0; v < nv; ++v) {
      const Eigen::Vector3d x = mesh.vertices.row(v);
      if (std::abs(x.z() - 0.02) > 1e-9) continue;
      for (int axis = 0; axis < 2; ++axis) {
        if (std::abs(std::abs(x(axis)) - 0.03) < 1e-9 && std::abs(x(1 - axis)) < 0.02) {
          bulge += (p(v, axis) - x(axis)) * (x(axis) > 0 ? 1 : -1);
          ++count;
        }
      }
    }
    ASSERT_GT(count, 0);
    bulge /= count;
    const double strain = hold.stroke / height;
    std::printf("  %s %+.1f mm (strain %+.3f): mean lateral bulge %+.4f mm over %d mid-height vertices, dV/V %+.5f "
                "(%.3f of the strain)\n",
                hold.name, 1e3 * hold.stroke, strain, 1e3 * bulge, count, dv, dv / strain);
    if (hold.stroke < 0) {
      EXPECT_GT(bulge, 0.0) << "the sides bulge out under the push";
    } else {
      EXPECT_LT(bulge, 0.0) << "the sides draw in under the pull";
    }
    EXPECT_GT(dv / strain, 1.0 - 2.0 * 0.45) << hold.name << ": at least the free uniaxial (1 - 2 nu) eps";
    EXPECT_LT(dv / strain, 0.5) << hold.name << ": far from the confined eps";
  }
  // Push, let go (restoring while the plate is clear of the surface), grasp and pull, release, rest.
  EXPECT_EQ(r.states_visited,
            (std::vector<std::string>{"rest", "deforming", "restoring", "deforming", "restoring", "rest"}));
  fs::remove_all(out);
}

}  // namespace
}  // namespace organbem
