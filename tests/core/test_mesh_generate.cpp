// Tests of the deterministic mesh generators (counts, closedness, orientation, volumes, errors).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "organbem/error.hpp"
#include "organbem/mesh_check.hpp"
#include "organbem/mesh_generate.hpp"

namespace organbem {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string error_of(const MeshRecipe& r) {
  try {
    generate_mesh(r);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

void expect_valid(const SurfaceMesh& m, int shells = 1) {
  const MeshCheck c = check_mesh(m);
  EXPECT_TRUE(c.ok()) << (c.errors.empty() ? "" : c.errors.front());
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.edge_manifold);
  EXPECT_TRUE(c.consistently_oriented);
  EXPECT_TRUE(c.outward);
  EXPECT_EQ(c.shells, shells);
  EXPECT_EQ(c.self_intersecting_pairs, 0);
  EXPECT_EQ(c.triangles, 2 * c.vertices - 4 * shells);  // closed genus-0 shells
}

TEST(MeshGenerate, BoxDefaultCountsAndExactVolume) {
  const SurfaceMesh m = generate_mesh({"box", {}});
  // V = 2(nx ny + ny nz + nz nx) + 2 with 8, 8, 4
  EXPECT_EQ(m.vertices.rows(), 2 * (64 + 32 + 32) + 2);
  EXPECT_EQ(m.triangles.rows(), 4 * (64 + 32 + 32));
  expect_valid(m);
  const MeshCheck c = check_mesh(m);
  EXPECT_NEAR(c.volume, 0.1 * 0.1 * 0.05, 1e-17);
  EXPECT_NEAR(c.area, 2 * (0.01 + 0.005 + 0.005), 1e-15);
  EXPECT_DOUBLE_EQ(m.vertices.col(0).minCoeff(), -0.05);
  EXPECT_DOUBLE_EQ(m.vertices.col(0).maxCoeff(), 0.05);
  EXPECT_DOUBLE_EQ(m.vertices.col(2).minCoeff(), 0.0);
  EXPECT_DOUBLE_EQ(m.vertices.col(2).maxCoeff(), 0.05);
  EXPECT_NEAR(c.worst_aspect_ratio, 2.0, 1e-12);  // right isosceles triangles of square cells
  EXPECT_NEAR(c.smallest_angle_deg, 45.0, 1e-9);
}

TEST(MeshGenerate, BoxCustomDivisions) {
  for (const std::vector<double>& d : {std::vector<double>{1, 1, 1}, {3, 2, 5}, {1, 4, 2}}) {
    const SurfaceMesh m = generate_mesh({"box", {{"size", {0.3, 0.2, 0.1}}, {"divisions", d}}});
    const int nx = static_cast<int>(d[0]), ny = static_cast<int>(d[1]), nz = static_cast<int>(d[2]);
    EXPECT_EQ(m.vertices.rows(), 2 * (nx * ny + ny * nz + nz * nx) + 2);
    expect_valid(m);
    EXPECT_NEAR(check_mesh(m).volume, 0.3 * 0.2 * 0.1, 1e-15);
  }
}

TEST(MeshGenerate, BoxGradedTowardTopCentre) {
  const SurfaceMesh m =
      generate_mesh({"box", {{"divisions", {8, 8, 8}}, {"grade_toward", {0, 0, 0.05}}, {"grading", {4}}}});
  expect_valid(m);
  EXPECT_NEAR(check_mesh(m).volume, 0.1 * 0.1 * 0.05, 1e-16);
  std::set<double> zs(m.vertices.col(2).data(), m.vertices.col(2).data() + m.vertices.rows());
  std::vector<double> z(zs.begin(), zs.end());
  ASSERT_EQ(z.size(), 9u);
  std::vector<double> h;
  for (size_t i = 0; i + 1 < z.size(); ++i) h.push_back(z[i + 1] - z[i]);
  // Cells shrink monotonically toward z = 0.05; largest / smallest about the grading.
  for (size_t i = 0; i + 1 < h.size(); ++i) EXPECT_GT(h[i], h[i + 1]);
  const double ratio = h.front() / h.back();
  EXPECT_GT(ratio, 3.0);
  EXPECT_LT(ratio, 4.5);
  // x clusters toward 0 symmetrically.
  std::set<double> xs(m.vertices.col(0).data(), m.vertices.col(0).data() + m.vertices.rows());
  std::vector<double> x(xs.begin(), xs.end());
  ASSERT_EQ(x.size(), 9u);
  EXPECT_NEAR(x[4], 0.0, 1e-15);
  EXPECT_GT(x[1] - x[0], x[4] - x[3]);
  EXPECT_EQ(error_of({"box", {{"grading", {2}}}}), "box: parameter 'grading' needs 'grade_toward' [x,y,z]");
}

TEST(MeshGenerate, IcosphereCountsAndRadius) {
  for (int n = 1; n <= 6; ++n) {
    const SurfaceMesh m =
        generate_mesh({"icosphere", {{"radius", {0.02}}, {"center", {0.1, -0.2, 0.3}}, {"frequency", {double(n)}}}});
    EXPECT_EQ(m.vertices.rows(), 10 * n * n + 2);
    EXPECT_EQ(m.triangles.rows(), 20 * n * n);
    expect_valid(m);
    for (Eigen::Index i = 0; i < m.vertices.rows(); ++i)
      EXPECT_NEAR((m.vertices.row(i) - Eigen::RowVector3d(0.1, -0.2, 0.3)).norm(), 0.02, 1e-15);
  }
}

TEST(MeshGenerate, IcosphereVolumeConverges) {
  const double exact = 4.0 / 3.0 * kPi;
  double prev_err = 1e9;
  for (int n : {2, 4, 8, 16}) {
    const double v = check_mesh(generate_mesh({"icosphere", {{"frequency", {double(n)}}}})).volume;
    const double err = exact - v;
    EXPECT_GT(err, 0.0);  // inscribed polyhedron
    EXPECT_LT(err, prev_err / 3.0) << n;
    prev_err = err;
  }
  EXPECT_LT(prev_err / exact, 0.005);
}

TEST(MeshGenerate, IcosphereSubdivisionsEqualsPowerOfTwoFrequency) {
  const SurfaceMesh a = generate_mesh({"icosphere", {{"subdivisions", {3}}}});
  const SurfaceMesh b = generate_mesh({"icosphere", {{"frequency", {8}}}});
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(error_of({"icosphere", {{"subdivisions", {3}}, {"frequency", {8}}}}),
            "icosphere: give either 'frequency' or 'subdivisions', not both");
}

TEST(MeshGenerate, ShellHasOuterAndCavityShells) {
  const SurfaceMesh m = generate_mesh(
      {"shell", {{"outer_radius", {0.05}}, {"inner_radius", {0.03}}, {"outer_frequency", {12}}, {"inner_frequency", {8}}}});
  EXPECT_EQ(m.vertices.rows(), (10 * 144 + 2) + (10 * 64 + 2));
  expect_valid(m, 2);
  const double exact = 4.0 / 3.0 * kPi * (std::pow(0.05, 3) - std::pow(0.03, 3));
  EXPECT_NEAR(check_mesh(m).volume, exact, 0.02 * exact);
  // The inner shell alone is inside out (faces into the cavity).
  SurfaceMesh inner;
  inner.vertices = m.vertices;
  inner.triangles = m.triangles.bottomRows(20 * 64);
  EXPECT_LT(check_mesh(inner).volume, 0.0);
  EXPECT_EQ(error_of({"shell", {{"outer_radius", {0.02}}, {"inner_radius", {0.03}}}}),
            "shell: parameter 'inner_radius' must be < outer_radius (got 0.03 >= 0.02)");
}

TEST(MeshGenerate, CapsuleVolumeAndExtent) {
  const double r = 0.01, len = 0.04;
  const SurfaceMesh m = generate_mesh({"capsule", {{"radius", {r}}, {"length", {len}}, {"segments", {64}}, {"rings", {16}}}});
  expect_valid(m);
  const double exact = kPi * r * r * len + 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(check_mesh(m).volume, exact, 0.01 * exact);
  EXPECT_NEAR(m.vertices.col(2).maxCoeff(), len / 2 + r, 1e-15);
  EXPECT_NEAR(m.vertices.col(2).minCoeff(), -len / 2 - r, 1e-15);
  expect_valid(generate_mesh({"capsule", {{"length", {0}}}}));  // a UV sphere
  expect_valid(generate_mesh({"capsule", {}}));
}

TEST(MeshGenerate, OrganShapesHaveTable1Counts) {
  struct Expect {
    const char* kind;
    int v, f;
    double sx, sy, sz;
  };
  for (const Expect& e : {Expect{"tissue", 230, 456, 0.06, 0.04, 0.015}, Expect{"tumor", 482, 960, 0, 0, 0},
                          Expect{"kidney", 1294, 2584, 0.11, 0.06, 0.05}}) {
    SCOPED_TRACE(e.kind);
    const SurfaceMesh m = generate_mesh({e.kind, {}});
    EXPECT_EQ(m.vertices.rows(), e.v);
    EXPECT_EQ(m.triangles.rows(), e.f);
    expect_valid(m);
    const MeshCheck c = check_mesh(m);
    EXPECT_GT(c.smallest_angle_deg, 7.0);
    EXPECT_LT(c.worst_aspect_ratio, 8.0);
    const Eigen::RowVector3d lo = m.vertices.colwise().minCoeff(), hi = m.vertices.colwise().maxCoeff();
    if (e.sx > 0) {
      EXPECT_NEAR(hi[0] - lo[0], e.sx, 1e-12);
      EXPECT_NEAR(hi[1] - lo[1], e.sy, 1e-12);
      EXPECT_NEAR(hi[2] - lo[2], e.sz, 1e-12);
      EXPECT_NEAR((hi + lo).norm(), 0.0, 1e-12);  // centred
    } else {
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(hi[k] - lo[k], 0.03, 0.004);
    }
  }
}

TEST(MeshGenerate, KidneyHasConcaveHilumSide) {
  const SurfaceMesh m = generate_mesh({"kidney", {}});
  // On the x = 0 cross-section the -y side is indented: the lowest y there is well above the overall lowest y.
  double ymin_mid = 1e9;
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i)
    if (std::abs(m.vertices(i, 0)) < 0.004 && std::abs(m.vertices(i, 2)) < 0.004) ymin_mid = std::min(ymin_mid, m.vertices(i, 1));
  EXPECT_GT(ymin_mid, m.vertices.col(1).minCoeff() + 0.007);
}

TEST(MeshGenerate, DeterministicAndScaled) {
  for (const char* kind : {"box", "icosphere", "shell", "capsule", "tissue", "tumor", "kidney"}) {
    const SurfaceMesh a = generate_mesh({kind, {}}), b = generate_mesh({kind, {}});
    EXPECT_EQ(a.vertices, b.vertices) << kind;  // bit-identical
    EXPECT_EQ(a.triangles, b.triangles) << kind;
  }
  const SurfaceMesh k1 = generate_mesh({"kidney", {}});
  const SurfaceMesh k2 = generate_mesh({"kidney", {{"scale", {2}}, {"center", {1, 2, 3}}}});
  EXPECT_TRUE(k2.vertices.isApprox((2.0 * k1.vertices).rowwise() + Eigen::RowVector3d(1, 2, 3), 1e-12));
  const SurfaceMesh t2 = generate_mesh({"tumor", {{"scale", {2}}}});
  EXPECT_NEAR(check_mesh(t2).volume, 8.0 * check_mesh(generate_mesh({"tumor", {}})).volume, 1e-15);
}

TEST(MeshGenerate, ErrorsNameKindAndParameter) {
  EXPECT_EQ(error_of({"box", {{"sise", {1}}}}),
            "box: unknown parameter 'sise' (expected size, divisions, grade_toward, grading)");
  EXPECT_EQ(error_of({"cube", {}}),
            "unknown mesh generator 'cube' (expected box, icosphere, shell, capsule, tissue, tumor, kidney)");
  EXPECT_EQ(error_of({"icosphere", {{"radius", {-1}}}}), "icosphere: parameter 'radius' must be > 0 (got -1)");
  EXPECT_EQ(error_of({"box", {{"divisions", {8, 0, 4}}}}),
            "box: parameter 'divisions' must be a whole number in [1, 10000] (got 0)");
  EXPECT_EQ(error_of({"box", {{"size", {0.1, 0.2}}}}), "box: parameter 'size' must have 1 or 3 values (got 2)");
  EXPECT_EQ(error_of({"icosphere", {{"frequency", {2.5}}}}),
            "icosphere: parameter 'frequency' must be a whole number in [1, 512] (got 2.5)");
  EXPECT_EQ(error_of({"kidney", {{"scale", {0}}}}), "kidney: parameter 'scale' must be > 0 (got 0)");
  EXPECT_EQ(error_of({"tumor", {{"radius", {1}}}}), "tumor: unknown parameter 'radius' (expected scale, center)");
}

TEST(MeshGenerate, KindsAndHelp) {
  const std::vector<std::string> kinds = mesh_generator_kinds();
  EXPECT_EQ(kinds, (std::vector<std::string>{"box", "icosphere", "shell", "capsule", "tissue", "tumor", "kidney"}));
  for (const std::string& k : kinds) {
    const std::string h = mesh_generator_help(k);
    EXPECT_EQ(h.rfind(k + ":", 0), 0u) << h;
  }
  EXPECT_THROW(mesh_generator_help("sphere"), Error);
}

}  // namespace
}  // namespace organbem
