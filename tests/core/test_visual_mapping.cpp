// Visual mapping (plugin/core/visual_mapping.cpp): a fine visual sphere bound to a coarse physics sphere follows it.
// Exact at rest and under rigid motions (the offset lives in the triangle's frame); under a uniform stretch
// u = eps x the error is the offset not being stretched: at most eps * max_offset.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "organbem/error.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/visual_mapping.hpp"

namespace organbem {
namespace {

SurfaceMesh sphere(int frequency, double radius) {
  MeshRecipe r;
  r.kind = "icosphere";
  r.params["frequency"] = {double(frequency)};
  r.params["radius"] = {radius};
  return generate_mesh(r);
}

TEST(VisualMapping, FineSphereFollowsACoarseOneExactlyAtRestAndUnderRigidMotion) {
  const SurfaceMesh physics = sphere(4, 0.05), visual = sphere(24, 0.05);
  const VisualMapping m = bind_visual(physics, visual.vertices);
  ASSERT_EQ(m.bindings.size(), size_t(visual.vertices.rows()));
  // The fine sphere lies outside the coarse chords by at most the sagitta: r (1 - cos(edge / 2r)), ~ 0.6 mm here.
  EXPECT_GT(m.max_offset, 0.0);
  EXPECT_LT(m.max_offset, 1e-3);
  for (const VisualBinding& b : m.bindings) {
    EXPECT_NEAR(b.weights.sum(), 1.0, 1e-12);
    EXPECT_GE(b.weights.minCoeff(), -1e-12);
    EXPECT_GE(b.offset.z(), -1e-12);  // outside the coarse surface: along the outward face normal
  }
  // The grid search finds the nearest triangle: against a dense barycentric sampling of every triangle (independent
  // of the closest-point routine), no sampled point is closer than the binding's offset.
  for (Eigen::Index v = 0; v < visual.vertices.rows(); v += 37) {
    const Eigen::Vector3d p = visual.vertices.row(v).transpose();
    double best = 1e300;
    for (Eigen::Index f = 0; f < physics.triangles.rows(); ++f)
      for (int i = 0; i <= 40; ++i)
        for (int j = 0; i + j <= 40; ++j) {
          const Eigen::Vector3d q = (i / 40.0) * physics.vertices.row(physics.triangles(f, 0)).transpose() +
                                    (j / 40.0) * physics.vertices.row(physics.triangles(f, 1)).transpose() +
                                    (1 - (i + j) / 40.0) * physics.vertices.row(physics.triangles(f, 2)).transpose();
          best = std::min(best, (p - q).norm());
        }
    EXPECT_LE(m.bindings[size_t(v)].offset.norm(), best + 1e-15) << v;  // no sampled point is closer
  }
  const Vertices zero = Vertices::Zero(physics.vertices.rows(), 3);
  EXPECT_LE((map_visual(physics, m, zero) - visual.vertices).cwiseAbs().maxCoeff(), 1e-15);
  // Rigid motion: rotation by 0.7 rad about (1, 2, 3) and a translation.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::RowVector3d t(0.01, -0.02, 0.03);
  const Vertices u = (physics.vertices * R.transpose()).rowwise() + t - physics.vertices;
  const Vertices expected = (visual.vertices * R.transpose()).rowwise() + t;
  EXPECT_LE((map_visual(physics, m, u) - expected).cwiseAbs().maxCoeff(), 1e-14);
  // Uniform stretch u = eps x: the bound point stretches with its triangle, the offset does not.
  const double eps = 1e-3;
  const Vertices stretched = map_visual(physics, m, eps * physics.vertices);
  const double err = ((stretched - (1 + eps) * visual.vertices).rowwise().norm()).maxCoeff();
  EXPECT_LE(err, eps * m.max_offset * (1 + 1e-9) + 1e-15);
}

TEST(VisualMapping, BadInputIsAnError) {
  const SurfaceMesh physics = sphere(2, 0.05);
  Vertices bad = physics.vertices.topRows(3);
  bad(1, 2) = std::nan("");
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message([&] { bind_visual(physics, bad); }), "visual_mapping: visual vertex 1 is not finite");
  EXPECT_EQ(message([&] { bind_visual(SurfaceMesh{}, physics.vertices); }),
            "visual_mapping: the physics mesh has no triangles");
  const VisualMapping m = bind_visual(physics, physics.vertices);
  EXPECT_EQ(message([&] { map_visual(physics, m, Vertices::Zero(2, 3)); }),
            "visual_mapping: the displacement has 2 rows, the physics mesh " +
                std::to_string(physics.vertices.rows()) + " vertices");
}

}  // namespace
}  // namespace organbem
