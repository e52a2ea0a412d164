#pragma once
/// @file Writing static results: per-vertex CSV, VTK XML PolyData (ParaView) and a JSON run summary.
#include <filesystem>
#include <string>
#include <vector>

#include "organbem/organ_model.hpp"
#include "organbem/static_solution.hpp"
#include "organbem/surface_mesh.hpp"

namespace organbem {

/// What a run summary reports besides the solutions (filled from the scene and the model).
struct RunSummary {
  std::string scene;                 ///< Scene file as given.
  std::string mesh_source;           ///< "generate: KIND" or the mesh file path.
  int vertices = 0;                  ///< #V.
  int triangles = 0;                 ///< #F.
  int fixed_vertices = 0;            ///< Vertices with a prescribed displacement.
  int loadable_vertices = 0;         ///< Vertices a load may touch.
  int basis_columns = 0;             ///< Columns of the deformation basis.
  ModelTimings timings;              ///< Precompute timings (and whether the model came from a cache).
  std::string cache_file;            ///< Basis cache file, empty when caching is off.
  std::string cache_note;            ///< What happened with the cache (loaded / rebuilt and why), empty when off.
  std::string solver;                ///< "direct" or "basis".
  std::vector<std::string> warnings; ///< Scene warnings (repairs done while loading).
};

/// Fills the model part of a summary (counts, timings) from a model.
RunSummary make_run_summary(const OrganModel& model);

/// Largest row norm of a #V by 3 displacement (m); 0 when empty, NaN rows ignored. Never throws.
double max_displacement(const Vertices& displacement);

/// |residual| / |applied force|, or NaN when no force is applied.
double relative_residual(const StaticSolution& solution);

/// Scale-robust equilibrium measure: StaticSolution::residual_ratio() where the solver provides it (|residual| over
/// the larger of the applied / reaction magnitudes), else relative_residual().
double equilibrium_ratio(const StaticSolution& solution);

/// CSV, header `vertex,x,y,z,ux,uy,uz,tx,ty,tz`, one row per vertex (rest position, displacement, traction), round-trip
/// precision; creates parent folders; throws Error if the sizes disagree or the file cannot be written.
void write_displacement_csv(const std::filesystem::path& path, const SurfaceMesh& mesh, const StaticSolution& solution);

/// VTK XML PolyData (ASCII .vtp): rest points, triangles, point data "displacement" and "traction" (Float64 x 3);
/// creates parent folders; throws Error like write_displacement_csv.
void write_vtp(const std::filesystem::path& path, const SurfaceMesh& mesh, const StaticSolution& solution);

/// VTK XML PolyData (ASCII .vtp) of one run frame: points at mesh.vertices + displacement (9 significant digits),
/// triangles, point data "displacement" (m), "traction" (Pa) and "contact" (0/1). traction (#V by 3) and contact (#V)
/// may be empty: then zero. Creates parent folders; throws Error if the file cannot be written.
void write_frame_vtp(const std::filesystem::path& path, const SurfaceMesh& mesh, const Vertices& displacement,
                     const Vertices& traction, const std::vector<char>& contact);

/// One file of a ParaView collection (.pvd).
struct PvdDataSet {
  double timestep = 0.0;  ///< Time (s).
  int part = 0;           ///< Part number (0: the first surface written, 1: the second: with output.mesh both, the
                          ///< physics surface and the visual one; with visual, the visual one alone is part 0).
  std::string file;       ///< File name relative to the .pvd.
};

/// ParaView collection (.pvd) listing `data_sets` in order; creates parent folders; throws Error if it cannot be
/// written.
void write_pvd(const std::filesystem::path& path, const std::vector<PvdDataSet>& data_sets);

/// JSON summary (nlohmann-json, 2-space indent): scene, mesh {source, vertices, triangles, fixed_vertices,
/// loadable_vertices}, model {assembly_seconds, factor_seconds, basis_seconds, basis_columns, from_cache}, cache
/// {file (null when off), note}, solver, warnings, loads [{name, solve_seconds, applied_force, reaction_force,
/// residual, relative_residual, residual_ratio, max_displacement, hash}]; doubles read back to the same bits,
/// non-finite numbers are written as null (relative_residual without an applied force). Throws Error on write failure.
void write_summary_json(const std::filesystem::path& path, const RunSummary& summary,
                        const std::vector<StaticSolution>& solutions);

/// Determinism hash: 16 hex digits of FNV-1a 64 over the displacement and traction bits (equal for any thread count).
std::string solution_hash(const StaticSolution& solution);

/// Shortest text that reads back to the same double (std::to_chars), as messages and .pvd timesteps print a number;
/// "null" if not finite.
std::string json_number(double value);

}  // namespace organbem
