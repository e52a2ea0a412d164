// Verification of the BEM core against closed-form elastostatics (plugin/core/organ_model.cpp, verification.cpp).
// References: uniform strain (patch test) sigma = 2G E + lambda tr(E) I; thick sphere under internal pressure,
// Timoshenko & Goodier, "Theory of Elasticity", 3rd ed., section 141 (u = A r + B / r^2); the deformation-basis
// path is James & Pai, "ArtDefo", SIGGRAPH 1999.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "organbem/error.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

void print(const VerificationResult& r) {
  std::printf("  %-24s level %3d  V %5d  n %5d  error %.3e  residual %.1e  assembly %.2f s\n", r.problem.c_str(),
              r.level, r.vertices, r.unknowns, r.error, r.residual_ratio, r.timings.assembly_seconds);
}

TEST(Verification, UniformStrainOnCubeIncludingEdgesAndCorners) {
  std::vector<VerificationResult> runs;
  for (int level : {4, 8, 16}) {
    runs.push_back(verify_uniform_strain("box", level, 1.0e4, 0.3, ModelOptions{}));
    print(runs.back());
  }
  EXPECT_LE(runs.back().vertices, 2000);
  // Linear u and face-wise constant traction lie in the discrete space (one traction node per smooth face group at
  // edges and corners), so there is no discretisation error to converge: every level sits at the quadrature floor.
  for (const VerificationResult& r : runs) EXPECT_LT(r.error, 2e-4) << r.level;
  // What converges is the quadrature: a more accurate rule lowers the error at a fixed mesh.
  ModelOptions accurate;
  accurate.quadrature.near_order = 6;
  accurate.quadrature.far_order = 4;
  accurate.quadrature.far_ratio = 6.0;
  accurate.quadrature.subdivide_ratio = 3.0;
  accurate.quadrature.singular_order = 12;
  const VerificationResult fine = verify_uniform_strain("box", 8, 1.0e4, 0.3, accurate);
  print(fine);
  EXPECT_LT(fine.error, 0.2 * runs[1].error);
}

TEST(Verification, UniformStrainOnSphere) {
  std::vector<VerificationResult> runs;
  for (int level : {4, 8, 12}) {
    runs.push_back(verify_uniform_strain("sphere", level, 1.0e4, 0.3, ModelOptions{}));
    print(runs.back());
  }
  EXPECT_LE(runs.back().vertices, 2000);
  EXPECT_LT(runs.back().error, 0.01);
  // Continuous linear traction cannot follow the face-wise jumps of sigma n on the polyhedron: O(h) is expected.
  EXPECT_GT(observed_order(runs[0], runs[1]), 0.7);
  EXPECT_GT(observed_order(runs[1], runs[2]), 0.7);
}

class LameSphere : public ::testing::TestWithParam<double> {};

TEST_P(LameSphere, InnerRadialDisplacementConvergesAtSecondOrder) {
  const double nu = GetParam();
  std::vector<VerificationResult> runs;
  for (int level : {4, 8, 14}) {
    runs.push_back(verify_lame_sphere(level, nu, ModelOptions{}));
    print(runs.back());
  }
  const VerificationResult& fine = runs.back();
  EXPECT_LE(fine.vertices, 3000);
  EXPECT_LT(fine.error, 0.01);
  EXPECT_GE(observed_order(runs[0], runs[1]), 1.5);
  EXPECT_GE(observed_order(runs[1], runs[2]), 1.5);
  EXPECT_LT(fine.residual_ratio, 0.01);
  EXPECT_LT(runs[1].basis_vs_direct, 1e-9);  // the basis is built up to level 8
}

INSTANTIATE_TEST_SUITE_P(PoissonRatios, LameSphere, ::testing::Values(0.3, 0.45));

TEST(Verification, LameClosedFormMatchesHandComputation) {
  // a = 0.02, b = 0.05, p = 1 kPa, G = 10 kPa, nu = 0.3: B = p(1-2nu) / (2G(1+nu)/b^3 + 4G(1-2nu)/a^3).
  const double B = 1000.0 * 0.4 / (2e4 * 1.3 / 1.25e-4 + 4e4 * 0.4 / 8e-6);
  EXPECT_NEAR(lame_inner_displacement(0.02, 0.05, 1000.0, 1e4, 0.3), B * (1.0 / 4e-4 - 0.02 / 1.25e-4), 1e-15);
  EXPECT_EQ(lame_inner_displacement(0.02, 0.05, 1000.0, 1e4, 0.5), 0.0);  // incompressible + fixed outer wall
}

TEST(Verification, UnitsAndModulusDoNotChangeRelativeErrors) {
  const VerificationResult ref = verify_uniform_strain("box", 4, 1.0e4, 0.3, ModelOptions{});
  for (double G : {1.0, 1.0e9}) {
    const VerificationResult r = verify_uniform_strain("box", 4, G, 0.3, ModelOptions{});
    EXPECT_NEAR(r.error, ref.error, 1e-6 * ref.error) << "G = " << G;
  }
  const VerificationResult mm = verify_uniform_strain("box", 4, 1.0e4, 0.3, ModelOptions{}, 1000.0);
  EXPECT_NEAR(mm.error, ref.error, 1e-6 * ref.error);
}

SurfaceLoad squeeze_load(const OrganModelSpec& spec) {
  SurfaceLoad s;
  s.name = "squeeze";
  const auto nf = spec.mesh.triangles.rows();
  s.pressure = Eigen::VectorXd::Zero(nf);
  for (Eigen::Index t = 0; t < nf; ++t) {
    const double cx = (spec.mesh.vertices(spec.mesh.triangles(t, 0), 0) + spec.mesh.vertices(spec.mesh.triangles(t, 1), 0) +
                       spec.mesh.vertices(spec.mesh.triangles(t, 2), 0)) / 3.0;
    if (cx >= 0.04) s.pressure[t] = 500.0;
  }
  return s;
}

TEST(DeformationBasis, BasisPathEqualsDirectSolve) {
  OrganModelSpec spec = box_patch_spec(8, 1.0e4, 0.45, ModelOptions{});
  spec.loads.push_back(squeeze_load(spec));
  const auto model = build_organ_model(spec);
  for (const SurfaceLoad& load : spec.loads) {
    const StaticSolution direct = solve_static_direct(*model, load);
    const StaticSolution basis = solve_static_by_basis(*model, load);
    const double du = (basis.displacement - direct.displacement).norm() / direct.displacement.norm();
    const double dt = (basis.traction - direct.traction).norm() / direct.traction.norm();
    EXPECT_LT(du, 1e-9) << load.name;
    EXPECT_LT(dt, 1e-9) << load.name;
    EXPECT_LT(direct.residual_ratio(), 0.01) << load.name;
    EXPECT_GT(direct.displacement.cwiseAbs().maxCoeff(), 0.0);
  }
  // The patch load carries exactly traction times the area of its triangles: 2 x 2 cells of 12.5 mm here.
  const StaticSolution patch = solve_static_direct(*model, spec.loads[0]);
  EXPECT_NEAR(patch.applied_force.z(), -1000.0 * 4 * 0.0125 * 0.0125, 1e-12);
  EXPECT_NEAR(patch.applied_force.head<2>().norm(), 0.0, 1e-15);
}

TEST(DeformationBasis, LoadOutsideTheLoadableSetIsRejected) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.3, ModelOptions{});
  spec.loadable.assign(spec.mesh.vertices.rows(), 0);
  const auto model = build_organ_model(spec);
  EXPECT_EQ(model->basis.column_count(), 0);
  try {
    solve_static_by_basis(*model, spec.loads[0]);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("load 'patch': acts on vertex "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(", which is not loadable in this model (add it to organ.loadable)"),
              std::string::npos);
  }
  // The direct path still works.
  EXPECT_LT(solve_static_direct(*model, spec.loads[0]).residual_ratio(), 0.05);
}

TEST(Verification, NearIncompressibleBlockConvergesWithoutLocking) {
  // Mixed problem of the scene example: displacements must converge smoothly as nu -> 0.5 (no blow-up, no locking).
  std::vector<double> peak;
  const std::vector<double> nus = {0.49, 0.499, 0.4999, 0.5};
  for (double nu : nus) {
    OrganModelSpec spec = box_patch_spec(6, 1.0e4, nu, ModelOptions{});
    const auto model = build_organ_model(spec);
    const StaticSolution s = solve_static_direct(*model, spec.loads[0]);
    ASSERT_TRUE(s.displacement.allFinite());
    peak.push_back(-s.displacement.col(2).minCoeff());
    std::printf("  nu %.4f  peak indentation %.6e m  residual %.1e\n", nu, peak.back(), s.residual_ratio());
    EXPECT_LT(s.residual_ratio(), 0.01);
  }
  // Differences to the incompressible limit shrink about tenfold per decade of (0.5 - nu).
  const double d1 = std::abs(peak[0] - peak[3]), d2 = std::abs(peak[1] - peak[3]), d3 = std::abs(peak[2] - peak[3]);
  EXPECT_GT(peak[3], 0.0);
  EXPECT_LT(d2, 0.3 * d1);
  EXPECT_LT(d3, 0.3 * d2);
  EXPECT_LT(d1, 0.2 * peak[3]);
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

TEST(Verification, LumpedFarFieldStaysConsistentAndBounded) {
  // Option quadrature.lump_ratio: elements beyond that many sizes use the vertex rule, shared per vertex. The direct
  // path must integrate loads the same way (basis = direct), and the error must stay bounded.
  ModelOptions lumped;
  lumped.quadrature.lump_ratio = 6.0;
  OrganModelSpec spec = box_patch_spec(8, 1.0e4, 0.45, lumped);
  const auto model = build_organ_model(spec);
  const StaticSolution direct = solve_static_direct(*model, spec.loads[0]);
  const StaticSolution basis = solve_static_by_basis(*model, spec.loads[0]);
  EXPECT_LT((basis.displacement - direct.displacement).norm(), 1e-9 * direct.displacement.norm());
  const VerificationResult exact = verify_uniform_strain("sphere", 8, 1.0e4, 0.3, ModelOptions{});
  const VerificationResult fast = verify_uniform_strain("sphere", 8, 1.0e4, 0.3, lumped);
  print(exact);
  print(fast);
  EXPECT_LT(fast.error, 0.01);
  EXPECT_GT(fast.error, exact.error);  // the vertex rule is only degree 1: a real trade, not free
}

}  // namespace
}  // namespace organbem
