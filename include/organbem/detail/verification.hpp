#pragma once
/// @file Analytic verification problems shared by the test suite and `organbem report`.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/organ_model.hpp"

namespace organbem {

/// One verification run: error against the closed-form solution and the time each path took.
struct VerificationResult {
  std::string problem;          ///< Problem name.
  int level = 0;                ///< Mesh level parameter (divisions or icosphere frequency).
  int vertices = 0;             ///< #V.
  int unknowns = 0;             ///< Scalar unknowns n.
  double error = 0.0;           ///< Relative rms error against the analytic solution (-).
  double residual_ratio = 0.0;  ///< |applied + reaction| / (integral of |known traction|) (-).
  ModelTimings timings;         ///< Assembly, factor and basis seconds.
  double direct_seconds = 0.0;  ///< One solve with the cached LU (s).
  double basis_seconds = 0.0;   ///< One update by the deformation basis (s); NaN when the basis was not built.
  double full_seconds = 0.0;    ///< Assemble + factor + solve from scratch (s); 0 when not measured.
  double basis_vs_direct = 0.0; ///< Relative difference between the basis and the direct solution (-); NaN if not built.
};

/// Dirichlet uniform strain u = E x on a cube (shape "box", level = divisions per edge) or sphere ("sphere", level =
/// icosphere frequency); error = rms traction error against sigma n. `unit` scales the mesh (1 = m, 1000 = mm).
VerificationResult verify_uniform_strain(const std::string& shape, int level, double shear_modulus,
                                         double poisson_ratio, const ModelOptions& options, double unit = 1.0);

/// Thick sphere (Lame): inner radius 0.02 m, outer 0.05 m fixed, inner pressure 1 kPa, G = 10 kPa; error = rms
/// relative error of the inner radial displacement (level = icosphere frequency of the cavity, half of it outside).
VerificationResult verify_lame_sphere(int level, double poisson_ratio, const ModelOptions& options,
                                      bool measure_full = false);

/// Closed-form inner radial displacement of the thick sphere with fixed outer surface (m).
double lame_inner_displacement(double inner_radius, double outer_radius, double pressure, double shear_modulus,
                               double poisson_ratio);

/// The scene-format example block: box 0.1 x 0.1 x 0.05 m, bottom fixed, 1 kPa patch load on top (divisions n x n x n/2).
OrganModelSpec box_patch_spec(int divisions, double shear_modulus, double poisson_ratio, const ModelOptions& options);

/// The contact tests' and benchmarks' organ: a box of `size` (m, x and y centred, z in [0, size.z]) with `divisions`
/// cells, its bottom face fixed and its top face loadable; material G (Pa), nu; no loads. Throws Error on bad sizes.
OrganModelSpec top_loadable_box_spec(const Eigen::Vector3d& size, const Eigen::Vector3i& divisions, double shear_modulus,
                                     double poisson_ratio);

/// The compressed-BEM benchmarks' organ: a 50 mm icosphere of `frequency` (10 f^2 + 2 vertices), its bottom quarter
/// (z < -25 mm) fixed and the `loadable` vertices nearest the top pole loadable (the highest); material
/// G (Pa), nu; no loads. Throws Error as generate_mesh does for a bad frequency.
OrganModelSpec pole_loadable_sphere_spec(int frequency, int loadable, double shear_modulus, double poisson_ratio);

/// Downward traction on the triangles nearest the top vertex, taken by centroid distance while their corners number
/// at most `max_vertices` (Pa); `loaded_vertices` (optional) receives the corner count.
SurfaceLoad top_patch_load(const SurfaceMesh& mesh, int max_vertices, double traction, int* loaded_vertices = nullptr);

/// The source paper's Table 1 setting on a generated organ (tissue, tumor, kidney): G = 10 kPa, nu = 0.45, bottom 15 %
/// of the height fixed, every free vertex loadable, one load case "top_patch" of 1 kPa on 10 vertices at the top.
OrganModelSpec table1_spec(const std::string& organ, int* loaded_vertices = nullptr);

/// Observed convergence order between two levels: log(e1/e2) / log(h1/h2) with h ~ 1/sqrt(#V).
double observed_order(const VerificationResult& coarse, const VerificationResult& fine);

}  // namespace organbem
