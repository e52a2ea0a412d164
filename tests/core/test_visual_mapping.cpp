// Visual mapping (plugin/core/visual_mapping.cpp): a fine visual sphere bound to a coarse physics sphere follows it.
// Exact at rest and under rigid motions (the offset lives in the triangle's frame); under a uniform stretch
// u = eps x the error is the offset not being stretched: at most eps * max_offset.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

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

// The per-frame fill (map_visual_into): the same positions as map_visual into the caller's buffers, double and float;
// the normals are the visual mesh's own at rest and turn with a rigid rotation.
TEST(VisualMapping, FillIntoCallerBuffersEqualsMapVisualAndTurnsTheNormals) {
  const SurfaceMesh physics = sphere(4, 0.05), visual = sphere(24, 0.05);
  const VisualMapping m = bind_visual(physics, visual);
  const Eigen::Index np = visual.vertices.rows();
  // Rest normals: the visual mesh's area-weighted vertex normals, which on a fine sphere are the radial direction.
  Vertices positions(np, 3), normals(np, 3);
  map_visual_into(physics, m, Vertices::Zero(physics.vertices.rows(), 3), positions, &normals);
  EXPECT_LE((positions - visual.vertices).cwiseAbs().maxCoeff(), 1e-15);
  double radial = 0.0;
  for (Eigen::Index v = 0; v < np; ++v) {
    EXPECT_NEAR(normals.row(v).norm(), 1.0, 1e-14);
    radial = std::max(radial, (normals.row(v) - visual.vertices.row(v).normalized()).norm());
  }
  EXPECT_LT(radial, 3e-3);  // 1.4e-3 measured: the area-weighted normal of the 24-frequency sphere
  // A deformation (a dent) and a rigid motion on top of it.
  Vertices dent = Vertices::Zero(physics.vertices.rows(), 3);
  for (Eigen::Index v = 0; v < dent.rows(); ++v)
    dent(v, 2) = -0.004 * std::exp(-std::pow(physics.vertices(v, 2) - 0.05, 2) / 4e-4);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.9, Eigen::Vector3d(-2, 1, 0.5).normalized()).toRotationMatrix();
  const Eigen::RowVector3d t(0.02, 0.01, -0.03);
  const Vertices deformed = physics.vertices + dent;
  const Vertices moved = ((deformed * R.transpose()).rowwise() + t) - physics.vertices;
  Vertices p_dent(np, 3), n_dent(np, 3), p_moved(np, 3), n_moved(np, 3);
  map_visual_into(physics, m, dent, p_dent, &n_dent);
  map_visual_into(physics, m, moved, p_moved, &n_moved);
  EXPECT_LE((p_dent - map_visual(physics, m, dent)).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LE((p_moved - map_visual(physics, m, moved)).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LE((p_moved - ((p_dent * R.transpose()).rowwise() + t)).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LE((n_moved - n_dent * R.transpose()).cwiseAbs().maxCoeff(), 1e-13);
  // Positions alone are the same; the float buffers hold the same values rounded to float.
  Vertices p_only(np, 3);
  map_visual_into(physics, m, moved, p_only);
  EXPECT_EQ(p_only, p_moved);
  std::vector<float> pf(3 * size_t(np)), nf(3 * size_t(np));
  map_visual_into(physics, m, moved, pf, nf);
  for (Eigen::Index v = 0; v < np; ++v)
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(pf[3 * size_t(v) + k], static_cast<float>(p_moved(v, k))) << v;
      ASSERT_EQ(nf[3 * size_t(v) + k], static_cast<float>(n_moved(v, k))) << v;
    }
  // Bound from points only, the normal is the physics face normal (the frame's third axis).
  const VisualMapping points_only = bind_visual(physics, visual.vertices);
  Vertices n_face(np, 3), p_face(np, 3);
  map_visual_into(physics, points_only, Vertices::Zero(physics.vertices.rows(), 3), p_face, &n_face);
  for (Eigen::Index v = 0; v < np; v += 97) {
    const int f = points_only.bindings[size_t(v)].triangle;
    const Eigen::Vector3d a = physics.vertices.row(physics.triangles(f, 0)), b = physics.vertices.row(physics.triangles(f, 1)),
                          c = physics.vertices.row(physics.triangles(f, 2));
    EXPECT_LE((n_face.row(v).transpose() - (b - a).cross(c - a).normalized()).norm(), 1e-14) << v;
  }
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
  Vertices small(2, 3), normals(physics.vertices.rows(), 3);
  EXPECT_EQ(message([&] { map_visual_into(physics, m, Vertices::Zero(physics.vertices.rows(), 3), small, &normals); }),
            "visual_mapping: the position and normal buffers need " + std::to_string(physics.vertices.rows()) +
                " rows, they have 2 and " + std::to_string(physics.vertices.rows()));
  std::vector<float> floats(5);
  EXPECT_EQ(message([&] { map_visual_into(physics, m, Vertices::Zero(physics.vertices.rows(), 3), floats); }),
            "visual_mapping: the position and normal buffers need " + std::to_string(3 * physics.vertices.rows()) +
                " floats, they have 5 and 0");
  SurfaceMesh bad_visual = physics;
  bad_visual.triangles(0, 1) = 100000;
  EXPECT_EQ(message([&] { bind_visual(physics, bad_visual); }),
            "visual_mapping: a visual triangle has a vertex index out of range");
}

}  // namespace
}  // namespace organbem
