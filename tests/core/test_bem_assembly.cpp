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

// Reference assembly, one element integral at a time (integrate_regular / integrate_singular): the production path
// sums far and near elements' kernel moments per vertex, four far elements per vector, and must equal it to rounding.
Eigen::MatrixXd reference_at(const ScaledGeometry& geo, const BemLayout& layout, const IntegrationRules& rules) {
  const Triangles& tri = geo.mesh.triangles;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(layout.size(), layout.size());
  for (size_t i = 0; i < layout.points.size(); ++i) {
    const CollocationPoint& cp = layout.points[i];
    Eigen::Vector3d xs = Eigen::Vector3d::Zero();
    if (cp.vertex >= 0) {
      xs = geo.mesh.vertices.row(cp.vertex).transpose();
    } else {
      for (int k = 0; k < 3; ++k) xs += cp.barycentric[k] * geo.mesh.vertices.row(tri(cp.triangle, k)).transpose();
    }
    Eigen::Matrix3d hsum = Eigen::Matrix3d::Zero();
    auto add_h = [&](int v, const Eigen::Matrix3d& h) {
      if (layout.free_index[v] >= 0) a.block<3, 3>(3 * i, 3 * layout.free_index[v]) += h;
    };
    for (Eigen::Index t = 0; t < tri.rows(); ++t) {
      Eigen::Vector3d bx = Eigen::Vector3d::Zero();
      bool singular = false;
      for (int k = 0; k < 3; ++k)
        if (cp.vertex >= 0 && tri(t, k) == cp.vertex) singular = true, bx[k] = 1.0;
      if (cp.vertex < 0 && cp.triangle == t) singular = true, bx = cp.barycentric;
      ElementIntegrals ei;
      if (singular) {
        integrate_singular(xs, bx, geo.elements[t], rules, ei);
      } else {
        integrate_regular(xs, geo.elements[t], rules, ei);
      }
      for (int c = 0; c < 3; ++c) {
        const Eigen::Matrix3d h = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(ei.h[c]);
        const Eigen::Matrix3d g = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(ei.g[c]);
        add_h(tri(t, c), h);
        if (!singular) hsum += h;
        const int node = layout.corner_node[3 * t + c];
        if (node >= 0) a.block<3, 3>(3 * i, 3 * (layout.free_count + node)) -= g;
      }
    }
    if (cp.vertex >= 0) {
      add_h(cp.vertex, -hsum);
    } else {
      for (int k = 0; k < 3; ++k) add_h(tri(cp.triangle, k), -cp.barycentric[k] * hsum);
    }
  }
  return a.transpose();
}

TEST(Assembly, SummedFarFieldEqualsElementByElementIntegration) {
  // A box (sharp edges: several traction nodes per fixed corner vertex) with its bottom fixed, at the default far
  // rule (3 points, the specialised kernel) and at far order 3 (6 points, the general one); 1 and 2 threads.
  const SurfaceMesh mesh = generate_mesh({"box", {{"divisions", {5, 4, 3}}}});
  BoundaryConditions bc;
  bc.fixed.assign(mesh.vertices.rows(), 0);
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) bc.fixed[v] = mesh.vertices(v, 2) < 1e-9;
  const BemLayout layout = make_bem_layout(mesh, bc, 40.0);
  ASSERT_GT(static_cast<int>(layout.node_vertex.size()), 0);
  for (const int far_order : {2, 3}) {
    QuadratureOptions q;
    q.far_order = far_order;
    q.far_ratio = 2.0;  // most elements far on this small mesh
    const IntegrationRules rules = make_integration_rules(q, 0.3);
    const ScaledGeometry geo = make_scaled_geometry(mesh, 0.1, rules);
    const Eigen::MatrixXd ref = reference_at(geo, layout, rules);
    for (const int threads : {1, 2}) {
      const AssembledSystem sys = assemble_system(geo, layout, {}, rules, nullptr, 0, threads);
      const double err = (sys.at - ref).cwiseAbs().maxCoeff() / ref.cwiseAbs().maxCoeff();
      std::printf("  far order %d, %d thread(s): max |A - A_ref| / max |A_ref| = %.1e\n", far_order, threads, err);
      EXPECT_LT(err, 1e-13) << "far order " << far_order << ", threads " << threads;
    }
  }
}

}  // namespace
}  // namespace organbem
