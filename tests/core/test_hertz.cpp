// Hertz contact of a rigid frictionless sphere on an elastic block, solved by the capacitance-matrix contact solve
// (plugin/core/contact_solve.cpp) on a graded BEM mesh.
// References: H. Hertz, "Ueber die Beruehrung fester elastischer Koerper", J. reine angew. Math. 92 (1882) 156;
// K. L. Johnson, "Contact Mechanics", CUP 1985, section 4.2: F = (4/3) E* sqrt(R) d^(3/2), a = sqrt(R d),
// E* = E / (1 - nu^2) for a rigid indenter. Finite-thickness correction for a layer bonded to a rigid base:
// Dimitriadis et al., Biophys. J. 82 (2002) 2798, eq. (12)-(13) (printed for information).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <Eigen/Geometry>

#include "organbem/contact_solve.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_io.hpp"
#include "graded_block.hpp"

#include <filesystem>

namespace organbem {
namespace {

constexpr double kR = 0.01;       // sphere radius (m)
constexpr double kG = 1.0e4;      // shear modulus (Pa)
constexpr double kNu = 0.45;      // Poisson's ratio
constexpr double kWidth = 0.2;    // 20 R
constexpr double kDepth = 0.1;    // 10 R

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

using HertzMesh = testing_support::GradedBlock;

// Box 0.2 x 0.2 x 0.1 m from the box generator (z graded toward the top); its x and y grid lines are then moved so
// that the top centre has square cells of h0 over `core` cells each side and the cells grow geometrically to the
// sides (the generator's linear grading cannot keep cells small across the whole contact with few vertices).
HertzMesh hertz_mesh() {
  // Chosen for <= ~2000 vertices: growth 1.8 per cell keeps the far field good enough for a 1% equilibrium residual
  // (growth 2.3-2.6 gave 1.5-2%), 0.4 mm cells resolve a = sqrt(R d) = 1.6 mm at d = 0.25 mm (0.5 mm cells: +8.5%).
  // Environment overrides (HERTZ_HALF, HERTZ_CORE, HERTZ_H0, HERTZ_NZ) are for mesh studies only.
  const int half = static_cast<int>(env_or("HERTZ_HALF", 14));  // cells per half width
  const int core = static_cast<int>(env_or("HERTZ_CORE", 6));   // uniform cells per half width at the centre
  const double h0 = env_or("HERTZ_H0", 0.4e-3);                  // their size (m)
  const int nz = static_cast<int>(env_or("HERTZ_NZ", 4));
  constexpr double gz = 8.0;  // z grading toward the top (the generator's; its x, y grading is overwritten)
  return testing_support::graded_block(kWidth, kDepth, half, core, h0, nz, gz);
}

double hertz_force(double d) {
  const double e_star = 2.0 * kG * (1.0 + kNu) / (1.0 - kNu * kNu);
  return 4.0 / 3.0 * e_star * std::sqrt(kR) * std::pow(d, 1.5);
}

// Dimitriadis et al. 2002, eq. (12)-(13): sphere on a layer of thickness h bonded to a rigid base, chi = sqrt(R d) / h.
double bonded_layer_factor(double d) {
  const double nu = kNu, pi = M_PI;
  const double a0 = -(1.2876 - 1.4678 * nu + 1.3442 * nu * nu) / (1.0 - nu);
  const double b0 = (0.6387 - 1.0277 * nu + 1.5164 * nu * nu) / (1.0 - nu);
  const double chi = std::sqrt(kR * d) / kDepth;
  return 1.0 - 2.0 * a0 / pi * chi + 4.0 * a0 * a0 / (pi * pi) * chi * chi -
         8.0 / (pi * pi * pi) * (a0 * a0 * a0 + 4.0 * pi * pi / 15.0 * b0) * chi * chi * chi +
         16.0 * a0 / (pi * pi * pi * pi) * (a0 * a0 * a0 + 3.0 * pi * pi / 5.0 * b0) * chi * chi * chi * chi;
}

TEST(Hertz, RigidSphereOnElasticBlockMatchesHertzForceAndContactRadius) {
  const HertzMesh hm = hertz_mesh();
  OrganModelSpec spec;
  spec.mesh = hm.mesh;
  spec.material = {kG, kNu};
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  const double r_load = env_or("HERTZ_RLOAD", 6.0e-3);  // sqrt(2 R d) = 4.5 mm at d = 1 mm: the rest intersection
  spec.bc.fixed.assign(nv, 0);
  spec.loadable.assign(nv, 0);
  std::vector<int> top;
  for (int v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = spec.mesh.vertices.row(v);
    spec.bc.fixed[v] = p.z() <= 1e-12;
    if (p.z() >= kDepth - 1e-12 && p.head<2>().norm() <= r_load) {
      spec.loadable[v] = 1;
      top.push_back(v);
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  const auto model = build_organ_model(spec);
  const double build = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const OrganModel& m = *model;
  std::printf("  mesh: %s\n  %d vertices, %d triangles, %d unknowns, %zu loadable (r <= %.1f mm), build %.1f s (assembly %.1f s, LU %.1f s, basis %.1f s)\n",
              hm.description.c_str(), nv, static_cast<int>(spec.mesh.triangles.rows()), m.layout.size(), top.size(),
              r_load * 1e3, build, m.timings.assembly_seconds, m.timings.factor_seconds, m.timings.basis_seconds);
  // A_v / 3 of the candidate vertices.
  std::vector<double> weight(nv, 0.0);
  for (int t = 0; t < spec.mesh.triangles.rows(); ++t) {
    const Eigen::Vector3d a = spec.mesh.vertices.row(spec.mesh.triangles(t, 0));
    const Eigen::Vector3d b = spec.mesh.vertices.row(spec.mesh.triangles(t, 1));
    const Eigen::Vector3d c = spec.mesh.vertices.row(spec.mesh.triangles(t, 2));
    for (int k = 0; k < 3; ++k) weight[spec.mesh.triangles(t, k)] += (b - a).cross(c - a).norm() / 6.0;
  }
  std::printf("  %-8s %-11s %-11s %-8s %-9s %-8s %-9s %-9s %-8s %-9s %-8s %-5s %s\n", "d (mm)", "F (N)", "F_Hertz (N)",
              "error", "F_layer", "error", "contact", "a (mm)", "error", "r_max", "equil.", "iter", "solve ms");
  for (double d : {0.25e-3, 0.5e-3, 0.75e-3, 1.0e-3}) {
    // Candidates: every loadable top vertex; the target puts it onto the sphere along the sphere's normal (closest
    // point, from the rest geometry: small strain), the normal points from the sphere into the block. Vertices
    // outside the sphere at rest enter with their gap; the frictionless active set decides who touches.
    const Eigen::Vector3d center(0.0, 0.0, kDepth + kR - d);
    std::vector<ContactConstraint> c;
    for (int v : top) {
      const Eigen::Vector3d p = spec.mesh.vertices.row(v);
      const Eigen::Vector3d n = (p - center).normalized();
      c.push_back({v, 0, ContactKind::kFrictionless, Eigen::Vector3d(center + kR * n - p), n});
    }
    const auto ts = std::chrono::steady_clock::now();
    const ContactSolution s = solve_contact(m, c);
    const double solve_ms = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    EXPECT_TRUE(s.converged);
    Eigen::Vector3d force, torque;
    tool_reaction(m, c, s, 0, center, force, torque);
    int active = 0;
    double area = 0.0, r_max = 0.0;
    for (size_t i = 0; i < c.size(); ++i) {
      if (!s.active[i]) continue;
      ++active;
      area += weight[c[i].vertex];
      r_max = std::max(r_max, spec.mesh.vertices.row(c[i].vertex).head<2>().norm());
      EXPECT_GE(s.traction.row(i).dot(c[i].normal), 0.0);
    }
    for (size_t i = 0; i < c.size(); ++i) {  // released vertices stay outside the sphere
      const Eigen::Vector3d p = spec.mesh.vertices.row(c[i].vertex);
      const Eigen::Vector3d u = m.length_scale * s.x.segment<3>(3 * m.layout.free_index[c[i].vertex]);
      EXPECT_GE((p + u - center).norm() - kR, -1e-3 * d) << "vertex " << c[i].vertex << " penetrates";
    }
    const double a_eq = std::sqrt(area / M_PI);  // tributary-area-equivalent contact radius
    const double fh = hertz_force(d), fl = fh * bonded_layer_factor(d), ah = std::sqrt(kR * d);
    const StaticSolution e = expand_solution(m, s.x, SurfaceLoad{});
    const double equil = (force - e.reaction_force).norm() / force.norm();
    std::printf("  %-8.2f %-11.5f %-11.5f %-+8.3f %-9.5f %-+8.3f %-9d %-9.3f %-+8.3f %-9.3f %-8.1e %-5d %.2f\n", d * 1e3,
                force.z(), fh, force.z() / fh - 1.0, fl, force.z() / fl - 1.0, active, a_eq * 1e3, a_eq / ah - 1.0,
                r_max * 1e3, equil, s.iterations, solve_ms);
    EXPECT_NEAR(force.z() / fh, 1.0, 0.05) << "d = " << d;
    EXPECT_NEAR(a_eq / ah, 1.0, 0.10) << "d = " << d;
    EXPECT_LT(equil, 0.01);
    EXPECT_LT(std::abs(force.x()) + std::abs(force.y()), 1e-3 * force.z());  // symmetric up to the diagonals
  }
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// scenes/hertz_indentation.yaml runs on exactly this test's mesh, shipped as scenes/meshes/hertz_block.obj (OBJ keeps
// the vertex order and full precision). Regenerate with ORGANBEM_UPDATE_GOLDENS=1 after changing hertz_mesh().
TEST(Hertz, ShippedSceneMeshIsTheTestMesh) {
  const HertzMesh hm = hertz_mesh();
  const std::filesystem::path file =
      std::filesystem::path(ORGANBEM_SOURCE_DIR) / "scenes" / "meshes" / "hertz_block.obj";
  if (std::getenv("ORGANBEM_UPDATE_GOLDENS")) save_mesh(hm.mesh, file);
  const SurfaceMesh shipped = load_mesh(file);
  ASSERT_EQ(shipped.vertices.rows(), hm.mesh.vertices.rows());
  EXPECT_EQ(shipped.triangles, hm.mesh.triangles);
  EXPECT_LE((shipped.vertices - hm.mesh.vertices).cwiseAbs().maxCoeff(), 1e-15);
}

}  // namespace
}  // namespace organbem
