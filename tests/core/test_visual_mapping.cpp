// Visual mapping (plugin/core/visual_mapping.cpp): a fine visual sphere bound to a coarse physics sphere follows it.
// Exact at rest and under rigid motions (the offset lives in the triangle's frame); under a uniform stretch
// u = eps x the error is the offset not being stretched: at most eps * max_offset.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "organbem/error.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/organ_model.hpp"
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
    const Eigen::Vector3d a = physics.vertices.row(physics.triangles(f, 0));
    const Eigen::Vector3d b = physics.vertices.row(physics.triangles(f, 1));
    const Eigen::Vector3d c = physics.vertices.row(physics.triangles(f, 2));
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


// ---- mapping error against the visual mesh's own BEM (issue 12 §2) ----------------------------------------------

// A soft sphere (radius 5 cm, G = 5 kPa, nu = 0.45) fixed on a bottom cap and pressed on its upper half by a
// pressure rising linearly from 0 at the equator to 2 kPa at the top (at each triangle's centroid): no load edge whose
// position depends on the mesh.
StaticSolution pressed_sphere(const SurfaceMesh& mesh, const std::vector<char>& fixed) {
  OrganModelSpec spec;
  spec.mesh = mesh;
  spec.material.shear_modulus = 5e3;
  spec.material.poisson_ratio = 0.45;
  spec.bc.fixed = fixed;
  SurfaceLoad load;
  load.name = "press";
  load.pressure = Eigen::VectorXd::Zero(mesh.triangles.rows());
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    double z = 0.0;
    for (int k = 0; k < 3; ++k) z += mesh.vertices(mesh.triangles(t, k), 2) / 3.0;
    load.pressure[t] = 2e3 * std::max(0.0, z / 0.05);
  }
  return solve_static_full(spec, load);
}

// Relative L2 (over vertices) and max |a - b| / max |b| of two displacement fields, rows `rows` (all when empty).
std::pair<double, double> relative_errors(const Vertices& a, const Vertices& b, const std::vector<Eigen::Index>& rows) {
  double num = 0.0, den = 0.0, worst = 0.0, scale = 0.0;
  const auto one = [&](Eigen::Index v) {
    num += (a.row(v) - b.row(v)).squaredNorm();
    den += b.row(v).squaredNorm();
    worst = std::max(worst, (a.row(v) - b.row(v)).norm());
  };
  if (rows.empty())
    for (Eigen::Index v = 0; v < a.rows(); ++v) one(v);
  for (Eigen::Index v : rows) one(v);
  for (Eigen::Index v = 0; v < b.rows(); ++v) scale = std::max(scale, b.row(v).norm());
  return {std::sqrt(num / den), worst / scale};
}

// Mapping error of a physics sphere of frequency f (10 f^2 + 2 vertices) solved by BEM and mapped onto the visual
// sphere of frequency 2 f (every physics vertex among its vertices), against the visual sphere's own BEM solution of
// the same problem. The reference for the bound is the physics mesh's own discretisation error, measured where the
// mapping is the identity (at the shared vertices the mapped displacement is the physics solution): mapping adds
// interpolation error between them, and the test holds it to a fraction of that.
void expect_mapping_error_within_physics_error(int f) {
  const SurfaceMesh physics = sphere(f, 0.05), visual = sphere(2 * f, 0.05);
  const VisualMapping m = bind_visual(physics, visual.vertices);
  // The same fixed cap on both: the physics vertices below z = -3.5 cm, and on the visual mesh the part of the surface
  // they span (a vertex on a physics edge or corner whose every corner of weight > 5 % is fixed), so that the fixed
  // region's border is the same polyline on both meshes (99 and 363 fixed vertices at f = 8). Selecting z < -3.5 cm
  // on each mesh instead moves the visual cap's border by up to half a physics edge, a first-order difference of the
  // two problems rather than of the mapping (measured then at f = 8: mapped L2 2.96e-2, max 1.34e-1, at the border).
  std::vector<char> fixed_physics(size_t(physics.vertices.rows())), fixed_visual(size_t(visual.vertices.rows()), 1);
  for (Eigen::Index v = 0; v < physics.vertices.rows(); ++v) fixed_physics[size_t(v)] = physics.vertices(v, 2) < -0.035;
  for (Eigen::Index v = 0; v < visual.vertices.rows(); ++v) {
    const VisualBinding& b = m.bindings[size_t(v)];
    for (int k = 0; k < 3; ++k)
      if (b.weights[k] > 0.05 && !fixed_physics[size_t(physics.triangles(b.triangle, k))]) fixed_visual[size_t(v)] = 0;
  }
  const StaticSolution coarse = pressed_sphere(physics, fixed_physics), fine = pressed_sphere(visual, fixed_visual);
  const Vertices mapped = map_visual(physics, m, coarse.displacement) - visual.vertices;
  // The visual vertices that are physics vertices (the frequency-2f grid contains the frequency-f one).
  std::vector<Eigen::Index> shared;
  for (Eigen::Index v = 0; v < visual.vertices.rows(); ++v)
    if (m.bindings[size_t(v)].weights.maxCoeff() > 1.0 - 1e-9 && m.bindings[size_t(v)].offset.norm() < 1e-12)
      shared.push_back(v);
  ASSERT_EQ(Eigen::Index(shared.size()), physics.vertices.rows());
  const auto [l2_all, max_all] = relative_errors(mapped, fine.displacement, {});
  const auto [l2_shared, max_shared] = relative_errors(mapped, fine.displacement, shared);
  std::printf("  physics %d V, visual %d V: mapped vs visual BEM: relative L2 %.3e, max %.3e; at the %d shared "
              "vertices (the physics discretisation error): L2 %.3e, max %.3e\n",
              int(physics.vertices.rows()), int(visual.vertices.rows()), l2_all, max_all, int(shared.size()),
              l2_shared, max_shared);
  // The interpolation part alone: the visual mesh's own solution sampled at the physics vertices and mapped back.
  Vertices sampled(physics.vertices.rows(), 3);
  for (size_t k = 0; k < shared.size(); ++k) {
    const VisualBinding& b = m.bindings[size_t(shared[k])];
    int corner = 0;
    b.weights.maxCoeff(&corner);
    sampled.row(physics.triangles(b.triangle, corner)) = fine.displacement.row(shared[k]);
  }
  const Vertices interpolated = map_visual(physics, m, sampled) - visual.vertices;
  const auto [l2_interp, max_interp] = relative_errors(interpolated, fine.displacement, {});
  std::printf("  the visual BEM solution interpolated on the physics triangles: L2 %.3e, max %.3e\n", l2_interp,
              max_interp);
  // Bounds: in L2 the mapping adds at most a quarter to the physics mesh's own discretisation error; the worst vertex
  // is at most that error plus the interpolation error (mapped - u_fine = I(u_physics - u_fine) + (I u_fine - u_fine)
  // for the linear interpolation I on the physics triangles, whose maximum is at a corner; 2 % for the offsets turned
  // with their triangles).
  EXPECT_GT(l2_shared, 1e-3);  // a real discretisation error, not two copies of one solution
  EXPECT_LE(l2_all, 1.25 * l2_shared);
  EXPECT_LE(max_all, 1.02 * (max_shared + max_interp));
  EXPECT_LT(l2_all, 0.1);
}

// 642 physics vertices on 2562 visual ones. Measured (Release): mapped L2 6.65e-2, max 1.05e-1; physics own error L2
// 6.32e-2, max 6.15e-2; interpolation alone L2 1.26e-2, max 7.61e-2 (at the fixed cap's border, where u grows like the
// square root of the distance).
TEST(VisualMapping, MappedDisplacementAgainstTheVisualMeshsOwnBem) { expect_mapping_error_within_physics_error(8); }

// The pair: 1442 physics vertices on 5762 visual ones (the visual mesh's own solve is a dense 17286-unknown
// LU: 2.4 GB peak and 85 s on 2 busy cores). Measured (Release): mapped L2 4.37e-2, max 8.18e-2; physics own error
// L2 4.16e-2, max 5.38e-2; interpolation alone L2 8.17e-3, max 5.94e-2: both errors fall with the mesh size, and the
// mapping still adds 5 % to the physics mesh's own L2 error.
TEST(VisualMapping, MappedDisplacementAgainstTheVisualMeshsOwnBem1442To5762) {
  expect_mapping_error_within_physics_error(12);
}

}  // namespace
}  // namespace organbem
