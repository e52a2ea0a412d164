// The deformation basis through the compressed BEM (bem.solver: compressed): H-matrix of A, the right-hand sides B
// from element integrals and H-LU preconditioned GMRES, against the dense path (assembly + LU) on the same spec.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include <unistd.h>

#include "organbem/contact_solve.hpp"
#include "organbem/error.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

ModelOptions compressed_options(double tolerance = ModelOptions{}.tolerance) {
  ModelOptions o;
  o.solver = BemSolver::compressed;
  o.tolerance = tolerance;
  return o;
}

// Relative Frobenius difference.
double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).norm() / b.norm(); }

// The contact tests' box (100 x 100 x 50 mm, 16 x 16 x 6 cells, 898 vertices), the top face within 13 mm of its
// centre loadable (each basis column costs one GMRES solve), dense and compressed at the default tolerance; built once.
struct Pair {
  std::shared_ptr<const OrganModel> dense, compressed;
};
const Pair& box_pair() {
  static const Pair p = [] {
    OrganModelSpec spec = top_loadable_box_spec({0.1, 0.1, 0.05}, {16, 16, 6}, 1.0e4, 0.45);
    for (int v = 0; v < spec.mesh.vertices.rows(); ++v)
      if (Eigen::Vector2d(spec.mesh.vertices(v, 0), spec.mesh.vertices(v, 1)).norm() > 0.013) spec.loadable[v] = 0;
    // A load case "press": 500 Pa down on the top triangles within 7 mm of the centre.
    const SurfaceMesh& mesh = spec.mesh;
    SurfaceLoad load;
    load.name = "press";
    load.traction = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(mesh.triangles.rows(), 3);
    for (int t = 0; t < mesh.triangles.rows(); ++t) {
      const Eigen::Vector3d c = (mesh.vertices.row(mesh.triangles(t, 0)) + mesh.vertices.row(mesh.triangles(t, 1)) +
                                 mesh.vertices.row(mesh.triangles(t, 2))).transpose() / 3.0;
      if (c.z() > 0.05 - 1e-9 && c.head<2>().norm() < 0.007) load.traction(t, 2) = -500.0;
    }
    spec.loads = {load};
    Pair out;
    out.dense = build_organ_model(spec);
    spec.options = compressed_options();
    out.compressed = build_organ_model(spec);
    return out;
  }();
  return p;
}

TEST(CompressedModel, BasisEqualsTheDenseBasisWithinTenEps) {
  const Pair& p = box_pair();
  const double eps = p.compressed->spec.options.tolerance;
  ASSERT_EQ(p.compressed->basis.columns.rows(), p.dense->basis.columns.rows());
  ASSERT_EQ(p.compressed->basis.columns.cols(), p.dense->basis.columns.cols());
  EXPECT_GT(p.dense->basis.column_count(), 40);
  EXPECT_TRUE(p.compressed->compressed != nullptr);
  EXPECT_EQ(p.compressed->lu.lu.size(), 0);
  const double all = rel(p.compressed->basis.columns, p.dense->basis.columns);
  double worst = 0.0;
  for (int j = 0; j < p.dense->basis.column_count(); ++j)
    worst = std::max(worst, rel(p.compressed->basis.columns.col(j), p.dense->basis.columns.col(j)));
  std::printf("  V %d, %d columns, eps %.0e: basis |C - D|_F / |D|_F = %.2e, worst column %.2e\n",
              static_cast<int>(p.dense->spec.mesh.vertices.rows()), p.dense->basis.column_count(), eps, all, worst);
  EXPECT_LT(all, 10.0 * eps);
  EXPECT_LT(worst, 10.0 * eps);
  EXPECT_NE(p.compressed->key, p.dense->key);  // never one cache entry
}

TEST(CompressedModel, StaticAndContactSolvesGiveTheDenseDisplacements) {
  const Pair& p = box_pair();
  const double eps = p.compressed->spec.options.tolerance;
  const SurfaceLoad& load = p.dense->spec.loads[0];
  const StaticSolution bd = solve_static_by_basis(*p.dense, load);
  const StaticSolution bc = solve_static_by_basis(*p.compressed, load);
  EXPECT_LT(rel(bc.displacement, bd.displacement), 10.0 * eps);
  const StaticSolution dd = solve_static_direct(*p.dense, load);
  const StaticSolution dc = solve_static_direct(*p.compressed, load);
  EXPECT_LT(rel(dc.displacement, dd.displacement), 10.0 * eps);
  EXPECT_LT(rel(dc.reaction_force, dd.reaction_force), 10.0 * eps);
  // A 15 mm sphere pressed 3 mm into the top: same active set, tractions and displacements.
  std::vector<ContactConstraint> cons;
  const Eigen::Vector3d c(0.002, -0.001, 0.05 + 0.015 - 0.003);
  const Vertices& x = p.dense->spec.mesh.vertices;
  for (int v = 0; v < x.rows(); ++v) {
    const Eigen::Vector3d r = x.row(v).transpose() - c;
    if (r.norm() > 0.015 + 1e-3) continue;
    ContactConstraint k;
    k.vertex = v;
    k.normal = r.normalized();
    k.target = -(r.norm() - 0.015) * k.normal;
    cons.push_back(k);
  }
  const ContactSolution sd = solve_contact(*p.dense, cons);
  const ContactSolution sc = solve_contact(*p.compressed, cons);
  ASSERT_EQ(sc.active, sd.active);
  int active = 0;
  for (char a : sd.active) active += a;
  EXPECT_GE(active, 3);
  std::printf("  %d contacts: |x_C - x_D| / |x_D| = %.2e, tractions %.2e\n", active, rel(sc.x, sd.x),
              rel(sc.traction, sd.traction));
  EXPECT_LT(rel(sc.x, sd.x), 10.0 * eps);
  EXPECT_LT(rel(sc.traction, sd.traction), 10.0 * eps);
}

TEST(CompressedModel, PressureColumnsAndPrescribedDisplacementMatchDense) {
  // The scene-format block: a pressure load case (per-element pressure columns) and all free vertices loadable;
  // a prescribed displacement of the fixed face as well.
  OrganModelSpec spec = box_patch_spec(8, 1.0e4, 0.45, ModelOptions{});
  spec.bc.displacement = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(spec.mesh.vertices.rows(), 3);
  for (int v = 0; v < spec.mesh.vertices.rows(); ++v)
    if (spec.bc.fixed[v]) spec.bc.displacement.row(v) << 1e-4 * spec.mesh.vertices(v, 1), 0.0, 2e-4;
  for (SurfaceLoad& l : spec.loads) l.pressure = l.traction.rowwise().norm();
  const auto dense = build_organ_model(spec);
  spec.options = compressed_options();
  const auto comp = build_organ_model(spec);
  const double eps = spec.options.tolerance;
  int pressure = 0;
  for (int c : dense->basis.node_pressure_column) pressure += c >= 0;
  EXPECT_GT(pressure, 0);
  EXPECT_LT(rel(comp->basis.columns, dense->basis.columns), 10.0 * eps);
  EXPECT_LT(rel(comp->basis.prescribed_response, dense->basis.prescribed_response), 10.0 * eps);
  const StaticSolution a = solve_static_by_basis(*dense, spec.loads[0]);
  const StaticSolution b = solve_static_by_basis(*comp, spec.loads[0]);
  EXPECT_LT(rel(b.displacement, a.displacement), 10.0 * eps);
}

// Errors of the verification problems, as `organbem report` prints them (%.3e), for one options value.
std::string verification_errors(const ModelOptions& o, double* residual) {
  char buf[160];
  const VerificationResult lame = verify_lame_sphere(10, 0.3, o);  // above level 8: no basis, the direct solve
  const VerificationResult cube = verify_uniform_strain("box", 8, 1.0e4, 0.3, o);
  const VerificationResult sphere = verify_uniform_strain("sphere", 8, 1.0e4, 0.3, o);
  std::snprintf(buf, sizeof buf, "lame %.3e, cube %.3e, sphere %.3e", lame.error, cube.error, sphere.error);
  if (residual) *residual = lame.residual_ratio;
  return buf;
}

TEST(CompressedModel, VerificationErrorsUnchangedAtPrintedDigitsAtTheDefaultTolerance) {
  double rd = 0.0, rc = 0.0;
  const std::string d = verification_errors(ModelOptions{}, &rd);
  const std::string c = verification_errors(compressed_options(), &rc);
  std::printf("  dense:      %s, Lame equilibrium residual %.1e\n  compressed: %s, Lame equilibrium residual %.1e\n",
              d.c_str(), rd, c.c_str(), rc);
  EXPECT_EQ(d, c);
  // Equilibrium: round-off for the dense LU, the GMRES / compression level for the compressed solve.
  EXPECT_LT(rc, 10.0 * ModelOptions{}.tolerance);
}

TEST(CompressedModel, CacheKeysOnTheSolverAndStoresTheBasis) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  const std::uint64_t dense_key = organ_model_key(spec);
  spec.options.solver = BemSolver::automatic;  // below the crossover: the dense model, one entry
  EXPECT_EQ(organ_model_key(spec), dense_key);
  EXPECT_EQ(resolved_solver(spec.options, static_cast<int>(spec.mesh.vertices.rows())), BemSolver::dense);
  EXPECT_EQ(resolved_solver(spec.options, kCompressedCrossoverVertices), BemSolver::compressed);
  spec.options.tolerance = 1e-3;  // no effect on a dense model
  EXPECT_EQ(organ_model_key(spec), dense_key);
  spec.options = compressed_options();
  const std::uint64_t compressed_key = organ_model_key(spec);
  EXPECT_NE(compressed_key, dense_key);
  spec.options.tolerance = 1e-6;
  EXPECT_NE(organ_model_key(spec), compressed_key);
  spec.options.tolerance = compressed_options().tolerance;

  const fs::path file = fs::temp_directory_path() / ("organbem_compressed_" + std::to_string(::getpid()) + ".obemcache");
  fs::remove(file);
  std::string note;
  const auto built = load_or_build_organ_model(spec, file, &note);
  EXPECT_EQ(note, "built (no cache file), cache written to " + file.string());
  const auto loaded = load_or_build_organ_model(spec, file, &note);
  EXPECT_EQ(note, "loaded from cache " + file.string());
  EXPECT_TRUE((loaded->basis.columns.array() == built->basis.columns.array()).all());
  EXPECT_TRUE(loaded->compressed == nullptr);
  // The direct solve of a cached compressed model compresses A again.
  const StaticSolution a = solve_static_direct(*built, spec.loads[0]);
  const StaticSolution b = solve_static_direct(*loaded, spec.loads[0]);
  EXPECT_LT(rel(b.displacement, a.displacement), 1e-12);
  // A dense spec does not read the compressed entry.
  OrganModelSpec dense = spec;
  dense.options = ModelOptions{};
  std::string why;
  EXPECT_EQ(load_organ_model(dense, file, &why), nullptr);
  EXPECT_EQ(why, "stale cache (the scene or mesh changed)");
  fs::remove(file);
}

TEST(CompressedModel, BadOptionsAreRejected) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  auto message = [&](const ModelOptions& o) {
    OrganModelSpec s = spec;
    s.options = o;
    try {
      build_organ_model(s);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  ModelOptions o = compressed_options(0.0);
  EXPECT_EQ(message(o),
            "bem.tolerance: must be in [1e-12, 0.01] (relative accuracy of the compressed solver), got 0");
  o.tolerance = 0.5;
  EXPECT_EQ(message(o),
            "bem.tolerance: must be in [1e-12, 0.01] (relative accuracy of the compressed solver), got 0.5");
  o.tolerance = 1e-8;
  o.solver = static_cast<BemSolver>(7);
  EXPECT_EQ(message(o), "bem.solver: must be dense, compressed or auto, got 7");
}

}  // namespace
}  // namespace organbem
