// Rigid-body invariants of the assembled boundary integral operator (plugin/core/bem_assembly.cpp).
// Origin: for a closed bounded body, Somigliana's identity with a rigid displacement and zero traction gives
// H r = 0 for translations and rotations (Brebbia & Dominguez, "Boundary Elements", 2nd ed., 1992, ch. 5).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "../../plugin/core/bem_assembly.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_io.hpp"
#include "organbem/organ_model.hpp"

namespace organbem {
namespace {

// Relative size of H r: ||H r||_inf / (||H||_inf ||r||_inf), H assembled with every vertex free.
double rigid_residual(const SurfaceMesh& mesh, const Eigen::Vector3d& translation, const Eigen::Vector3d& rotation,
                      const QuadratureOptions& q) {
  BoundaryConditions bc;
  bc.fixed.assign(mesh.vertices.rows(), 0);
  const BemLayout layout = make_bem_layout(mesh, bc, 40.0);
  const double L = (mesh.vertices.colwise().maxCoeff() - mesh.vertices.colwise().minCoeff()).maxCoeff();
  const IntegrationRules rules = make_integration_rules(q, 0.3);
  const ScaledGeometry geo = make_scaled_geometry(mesh, L, rules);
  const AssembledSystem sys = assemble_system(geo, layout, {}, rules, nullptr, 0, 0);
  Eigen::VectorXd r(layout.size());
  const Eigen::Vector3d c = geo.mesh.vertices.colwise().mean();
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    const Eigen::Vector3d x = geo.mesh.vertices.row(v).transpose() - c;
    r.segment<3>(3 * layout.free_index[v]) = translation + rotation.cross(x);
  }
  const Eigen::MatrixXd h = sys.at.transpose();
  const double hnorm = h.cwiseAbs().rowwise().sum().maxCoeff();
  return (h * r).cwiseAbs().maxCoeff() / (hnorm * r.cwiseAbs().maxCoeff());
}

std::vector<std::pair<std::string, SurfaceMesh>> corpus() {
  std::vector<std::pair<std::string, SurfaceMesh>> meshes;
  meshes.emplace_back("icosphere", generate_mesh({"icosphere", {{"radius", {0.05}}, {"frequency", {4}}}}));
  meshes.emplace_back("box", generate_mesh({"box", {{"divisions", {4, 4, 2}}}}));
  meshes.emplace_back("shell", generate_mesh({"shell", {{"outer_radius", {0.05}}, {"inner_radius", {0.02}}, {"frequency", {3}}}}));
  const std::filesystem::path liver = std::filesystem::path(ORGANBEM_SHARED_DIR) / "meshes" / "liver.obj";
  if (std::filesystem::exists(liver)) meshes.emplace_back("liver.obj", load_mesh(liver, 0.01));
  return meshes;
}

TEST(RigidMotion, TranslationIsAnnihilatedExactly) {
  for (const auto& [name, mesh] : corpus())
    EXPECT_LT(rigid_residual(mesh, {1.0, -2.0, 0.5}, Eigen::Vector3d::Zero(), QuadratureOptions{}), 1e-13) << name;
}

TEST(RigidMotion, RotationIsAnnihilatedToQuadratureAccuracy) {
  // Translation is exact by construction (the free term comes from it); rotation tests the quadrature itself.
  QuadratureOptions accurate;
  accurate.near_order = 8;
  accurate.far_order = 6;
  accurate.far_ratio = 8.0;
  accurate.subdivide_ratio = 4.0;
  accurate.max_depth = 12;
  accurate.singular_order = 14;
  for (const auto& [name, mesh] : corpus()) {
    const double dflt = rigid_residual(mesh, Eigen::Vector3d::Zero(), {0.3, -0.2, 1.0}, QuadratureOptions{});
    const double fine = rigid_residual(mesh, Eigen::Vector3d::Zero(), {0.3, -0.2, 1.0}, accurate);
    std::printf("  %-10s rotation residual: default quadrature %.2e, accurate %.2e\n", name.c_str(), dflt, fine);
    EXPECT_LT(fine, 1e-9) << name;
    EXPECT_LT(dflt, 1e-5) << name;
  }
}

TEST(RigidMotion, PrescribedRigidDisplacementGivesZeroTraction) {
  OrganModelSpec spec;
  spec.mesh = generate_mesh({"icosphere", {{"radius", {0.05}}, {"frequency", {6}}}});
  spec.material = {1.0e4, 0.45};
  const auto nv = spec.mesh.vertices.rows();
  spec.bc.fixed.assign(nv, 0);
  spec.bc.displacement = Vertices::Zero(nv, 3);
  const Eigen::Vector3d t(1e-3, -2e-3, 5e-4), w(0.01, 0.02, -0.015);  // small rigid motion (m, rad)
  for (Eigen::Index v = 0; v < nv; ++v) {
    if (spec.mesh.vertices(v, 2) > -0.03) continue;
    spec.bc.fixed[v] = 1;
    spec.bc.displacement.row(v) = (t + w.cross(Eigen::Vector3d(spec.mesh.vertices.row(v)))).transpose();
  }
  const auto model = build_organ_model(spec);
  const StaticSolution s = solve_static_direct(*model, SurfaceLoad{});
  double umax = 0.0, uerr = 0.0;
  for (Eigen::Index v = 0; v < nv; ++v) {
    const Eigen::Vector3d exact = t + w.cross(Eigen::Vector3d(spec.mesh.vertices.row(v)));
    uerr = std::max(uerr, (Eigen::Vector3d(s.displacement.row(v)) - exact).norm());
    umax = std::max(umax, exact.norm());
  }
  // Traction scale of a comparable strain: G * |w|.
  const double tmax = s.traction.rowwise().norm().maxCoeff();
  std::printf("  rigid: max displacement error %.2e (of %.2e), max traction %.2e Pa (G|w| = %.0f Pa)\n", uerr, umax,
              tmax, 1e4 * w.norm());
  EXPECT_LT(uerr, 1e-6 * umax);
  EXPECT_LT(tmax, 1e-4 * 1e4 * w.norm());
}

}  // namespace
}  // namespace organbem
