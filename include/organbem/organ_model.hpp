#pragma once
/// @file OrganModel: mesh, material, boundary conditions and deformation basis, built once and shared read-only.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "organbem/detail/bem_layout.hpp"
#include "organbem/boundary_conditions.hpp"
#include "organbem/deformation_basis.hpp"
#include "organbem/detail/dense_lu.hpp"
#include "organbem/material.hpp"
#include "organbem/precompute_estimate.hpp"
#include "organbem/progress.hpp"
#include "organbem/quadrature.hpp"
#include "organbem/static_solution.hpp"
#include "organbem/surface_mesh.hpp"

namespace organbem {

/// How the BEM system is solved for the basis (bem.solver).
enum class BemSolver {
  dense,       ///< Dense assembly and LU: exact, O(n^2) memory and O(n^3) time.
  compressed,  ///< Hierarchical matrix (ACA) and H-LU preconditioned GMRES to ModelOptions::tolerance.
  automatic,   ///< dense below kCompressedCrossoverVertices vertices, else compressed.
};

/// Vertex count from which BemSolver::automatic takes the compressed solver: where the dense A (72 V^2 bytes) passes
/// 7 GB. The dense build is faster at every size measured (2-core machine, 300 basis columns: 6 s vs 58 s at 1962 V,
/// 54 s vs 250 s at 4842 V; compressed 887 s at 10242 V); the compressed one needs less memory from about 4000 V
/// (1.7 GB vs 1.2 GB at 4842 V; 2.6 GB at 10242 V against the dense 7.5 GB).
inline constexpr int kCompressedCrossoverVertices = 10000;

/// How the deformation basis is stored (bem.basis).
enum class BasisStorage {
  dense,       ///< n x m doubles, exact: a full-surface update reads n entries per loaded column.
  compressed,  ///< Hierarchical matrix to ModelOptions::tolerance: O((n + m) r) memory and full-surface update.
  automatic,   ///< compressed for a compressed solver or from kCompressedBasisVertices vertices, else dense.
};

/// Vertex count from which BasisStorage::automatic compresses the basis of a dense model: the solver's crossover. At
/// 4842 vertices and 3000 columns (BM_CompressedBasisUpdate) the compressed basis at 1e-8 holds a third of the dense
/// one's memory, but its full-surface update at 250 contacts is no faster (1.5x at 1e-6, 2.4x at 1e-4).
inline constexpr int kCompressedBasisVertices = kCompressedCrossoverVertices;

/// Which copy of a dense basis the full-surface update reads (bem.surface_precision).
enum class SurfacePrecision {
  double_precision,  ///< The double columns, as the contact solve and the region update.
  single_precision,  ///< A float copy of the columns (half the bytes), accumulated in double: adds < 1e-6 relative.
};

/// Numerical settings of a model.
struct ModelOptions {
  QuadratureOptions quadrature;     ///< Boundary integration settings.
  double feature_angle_deg = 40.0;  ///< Dihedral angle (degrees) above which traction is discontinuous.
  std::optional<int> threads;       ///< Assembly threads (>= 1, capped at the processors); unset: all cores. Results do not depend on it.
  BemSolver solver = BemSolver::dense;  ///< bem.solver.
  double tolerance = 1e-8;          ///< bem.tolerance: relative accuracy eps of the compressed solver (and of a
                                    ///< compressed basis unless basis_tolerance is set) (-), [1e-12, 1e-2].
  BasisStorage basis = BasisStorage::dense;  ///< bem.basis.
  std::optional<double> basis_tolerance;  ///< bem.basis_tolerance: relative accuracy eps of a compressed basis (-),
                                          ///< [1e-12, 1e-2]; unset: bem.tolerance.
  /// bem.surface_precision: what the full-surface update reads (a dense basis only; not hashed: the float copy is
  /// derived from the double columns at build and load, so the cache file is the same).
  SurfacePrecision surface_precision = SurfacePrecision::double_precision;
  ProgressCallback progress;        ///< Precompute progress (empty = none); not hashed, not kept in the built model.
};

/// Throws organbem::Error for options out of range (a RangeError naming the field): the quadrature
/// (validate_quadrature), bem.tolerance in [1e-12, 0.01], bem.solver, bem.basis, bem.basis_tolerance in
/// [1e-12, 0.01] when set, bem.surface_precision, bem.feature_angle in (0, 180] degrees and bem.threads >= 1 when
/// set. build_organ_model checks them so; the scene parser reports them at the scene file's line.
void validate_model_options(const ModelOptions& options);

/// The solver a spec's options select for its mesh (automatic resolved by the vertex count); never automatic.
BemSolver resolved_solver(const ModelOptions& options, int vertex_count);

/// The tolerance of a compressed basis: basis_tolerance, or tolerance when it is unset. Never throws.
double resolved_basis_tolerance(const ModelOptions& options);

/// The basis storage a spec's options select for its mesh (automatic resolved by the solver and the vertex count);
/// never automatic. Never throws.
BasisStorage resolved_basis(const ModelOptions& options, int vertex_count);

/// Internal (bem_compressed.hpp): A as a hierarchical matrix with its GMRES solver.
struct CompressedSystem;

/// Everything a model depends on (and its cache key is computed from).
struct OrganModelSpec {
  SurfaceMesh mesh;                 ///< Closed, outward-oriented surface (m).
  Material material;                ///< Elastic constants.
  BoundaryConditions bc;            ///< Fixed vertices and their prescribed displacement.
  std::vector<SurfaceLoad> loads;   ///< Static load cases (their borders get their own load nodes).
  std::vector<char> loadable;       ///< #V flags of vertices a load or tool may touch; empty = every free vertex.
  ModelOptions options;             ///< Numerics.
};

/// Wall times of the precompute phases (s).
struct ModelTimings {
  double assembly_seconds = 0.0;  ///< Boundary integration (compressed: the H-matrix and the right-hand sides B).
  double factor_seconds = 0.0;    ///< LU factorisation (compressed: the H-LU preconditioner).
  double basis_seconds = 0.0;     ///< Basis columns (LU solves; compressed: GMRES).
  bool from_cache = false;        ///< True when loaded from a cache file.
};

/// The part of the surface tools can reach (triangles with a loadable corner, see vertex_loadable) and the rest.
struct ReachableRegion {
  std::vector<char> triangles;                    ///< #F: 1 if a corner is loadable.
  std::vector<int> vertices;                      ///< Vertices of those triangles, sorted.
  std::vector<int> far_vertices;                  ///< Every other vertex, sorted.
  std::vector<std::pair<int, int>> rows;          ///< Displacement unknowns of `vertices` as [first, second) ranges.
  std::vector<std::pair<int, int>> far_rows;      ///< ... and of far_vertices.
};

/// Immutable precomputed organ; share it as std::shared_ptr<const OrganModel>.
struct OrganModel {
  OrganModelSpec spec;         ///< Inputs.
  BemLayout layout;            ///< Unknowns and collocation points.
  DenseLu lu;                  ///< LU of the scaled system matrix A (dense solver; empty when compressed).
  std::shared_ptr<const CompressedSystem> compressed;  ///< Compressed A (compressed solver; null when dense or cached).
  DeformationBasis basis;      ///< Scaled columns of A^-1 B.
  double length_scale = 1.0;   ///< L (m): coordinates are divided by it.
  double traction_scale = 1.0; ///< G (Pa): tractions are divided by it.
  Eigen::VectorXd vertex_areas;  ///< #V hat areas (m^2, a third of each adjacent triangle's area): the area a
                                 ///< vertex's nodal traction acts on (contact forces, reactions, energies).
  ReachableRegion reachable;   ///< Where contacts can act (the collider's surface; the per-step region update).
  ModelTimings timings;        ///< Precompute timings.
  std::uint64_t key = 0;       ///< Hash of spec and format version.
};

/// What build_organ_model(spec) will need (unknowns, basis columns, peak memory, expected time): the spec validated
/// and its layout made, nothing assembled. Throws as build_organ_model does for a bad spec.
PrecomputeEstimate estimate_organ_model(const OrganModelSpec& spec);

/// Validates the spec and precomputes the model; throws Error (field named) on bad input (also G outside
/// [1e-300, 1e300] Pa, a mesh spanning outside [1e-30, 1e30] m, a traction whose force over the organ area or ratio
/// to G exceeds 1e300), on a body whose fixed vertices leave a rigid motion free ("organ.fixed: shell ...", see
/// check_support), or on a system matrix with a reciprocal condition estimate below 1e-7 (at default quadrature
/// well-posed models measure 5e-6 .. 2e-3, under-constrained ones 3e-11 .. 3e-8).
std::shared_ptr<const OrganModel> build_organ_model(const OrganModelSpec& spec);

/// True if vertex v can carry a contact traction: in range, free (not fixed) and with at least one load node in the
/// basis (the loadable region). Never throws.
bool vertex_loadable(const OrganModel& model, int v);


/// 64-bit hash of everything the model depends on (mesh, material, bc, loads, loadable set, options, format version).
std::uint64_t organ_model_key(const OrganModelSpec& spec);

/// Writes the model to a binary cache file through a temporary of its own (FILE.tmp.<pid>.<n>.<random>) renamed into
/// place, so concurrent writers never clash and readers see a whole file; throws Error ("FILE: cannot write the model
/// cache: ...") if it cannot, leaving no temporary behind.
void save_organ_model(const OrganModel& model, const std::filesystem::path& file);

/// Loads a cache file if it matches the spec; returns null and sets `why` if missing, stale or corrupt (checksum,
/// sizes, header fields rcond and timings out of range, pivots, NaN); throws Error only for an invalid spec.
std::shared_ptr<const OrganModel> load_organ_model(const OrganModelSpec& spec, const std::filesystem::path& file,
                                                   std::string* why);

/// Loads from the cache when valid, else builds and rewrites it; `note` says which happened and why. Failing to write
/// the cache is not an error: the note says "cache not written: ..." and `warning` (optional) receives the reason.
/// Throws Error only as build_organ_model does.
std::shared_ptr<const OrganModel> load_or_build_organ_model(const OrganModelSpec& spec,
                                                            const std::filesystem::path& file, std::string* note,
                                                            std::string* warning = nullptr);

/// Standard BEM: integrates the load per triangle and solves with the cached LU; throws Error on a size mismatch or a
/// non-finite result (see expand_solution).
StaticSolution solve_static_direct(const OrganModel& model, const SurfaceLoad& load);

/// Deformation-basis path: a product of the basis with the load's nonzero nodal values; throws Error if the load
/// touches a non-loadable vertex or the result is not finite (see expand_solution).
StaticSolution solve_static_by_basis(const OrganModel& model, const SurfaceLoad& load);

/// Expresses a load on the basis columns; throws Error if it touches a non-loadable vertex or varies inside a load node.
BasisLoad basis_load(const OrganModel& model, const SurfaceLoad& load);

/// Turns scaled unknowns into nodal displacement (m) / traction (Pa) and forces (N); throws Error ("load 'NAME': the
/// displacement at vertex V is not finite ...", "the solution: ..." for an unnamed load) if any of them overflowed.
StaticSolution expand_solution(const OrganModel& model, const Eigen::VectorXd& x, const SurfaceLoad& load);

/// Standard BEM without any cache: assembles, factors and solves for one load (the paper's baseline).
StaticSolution solve_static_full(const OrganModelSpec& spec, const SurfaceLoad& load);

}  // namespace organbem
