#pragma once
/// @file Running a scene with scripted (kinematic) instruments: the step loop and its outputs.
///
/// Per organ step (dt / substeps): tool poses from the scripts, collider refit with the state's displacement,
/// find_contacts per tool, one ContactConstraint per loadable vertex inside (or within 1e-6 L of) the tool surface
/// (target = total displacement that puts it on the tool; normal = tool's outward normal), step(). Stick tools keep a
/// vertex attached at the tool-frame point where it first touched until its last traction pulls on the tool.
///
/// Outputs in out_dir:
/// - forces.csv: `t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement`, one row per instrument
///   per output frame (force the organ exerts on the tool, N; torque about the tool origin, N m);
/// - frames/frame_NNNNN.vtp (NNNNN = dt step) every output.every steps when output.vtk, points at the CURRENT
///   (deformed) positions, point data displacement (m), traction (Pa, nonzero at active contacts only) and contact
///   (0/1); <scene>.pvd indexes them (ParaView collection);
/// - summary.json: phase timings (median, p99), states visited, transitions, warnings, peak forces, final max
///   displacement and the determinism hash of the final displacement;
/// - snapshot_T.png at the requested output.snapshots times (gnuplot, vertices coloured by |u|), skipped with a
///   warning when gnuplot fails.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "organbem/organ_state.hpp"
#include "organbem/scene.hpp"

namespace organbem {

/// How run_scene behaves.
struct RunOptions {
  bool progress = true;   ///< Progress bar on stderr (drawn only when stderr is a terminal).
  bool snapshots = true;  ///< Write the PNG snapshots the scene asks for.
};

/// Median and 99th percentile of one phase's per-step wall time.
struct PhaseTiming {
  long samples = 0;      ///< Steps in which the phase ran.
  double median = 0.0;   ///< s.
  double p99 = 0.0;      ///< s.
};

/// What a run produced.
struct SceneRunResult {
  std::vector<std::string> instruments;         ///< Names, in scene order.
  std::vector<std::string> states_visited;      ///< Phase names in order, starting with the initial one.
  std::vector<PhaseEvent> events;               ///< Transitions (state.events).
  std::vector<double> peak_force;               ///< Per instrument: largest |force| (N).
  double final_max_displacement = 0.0;          ///< m.
  double equilibrium_residual = 0.0;            ///< Largest |support reaction - sum of tool forces| / |sum of tool
                                                ///< forces| over the output frames while deforming (-).
  std::string hash;                             ///< FNV-1a 64 of the final displacement bits (16 hex digits).
  PhaseTiming collision;                        ///< Collider refit + find_contacts (all tools).
  PhaseTiming contact_solve;                    ///< step() while deforming: constraint solve + surface update.
  PhaseTiming restoring;                        ///< step() while restoring (or at rest).
  double model_seconds = 0.0;                   ///< Model build or cache load.
  double run_seconds = 0.0;                     ///< Step loop with outputs.
  long steps = 0;                               ///< Organ steps.
  int frames = 0;                               ///< Output frames.
  int snapshots_written = 0;                    ///< PNG files written.
  OrganWarnings organ_warnings;                 ///< Counted problems of the organ state.
  std::vector<std::string> warnings;            ///< Scene and run warnings (e.g. gnuplot missing).
  std::string cache_note;                       ///< What happened with the basis cache, empty when off.
};

/// Hash of a displacement field: 16 hex digits of FNV-1a 64 over its bits.
std::string displacement_hash(const Vertices& displacement);

/// Runs the scene's instruments for simulation.duration and writes the outputs into out_dir (created). Throws Error
/// for a scene without instruments, a dynamic instrument ("FILE:L:C: instruments[i].motion: dynamic instruments are
/// not supported yet by `organbem run`") or an output that cannot be written.
SceneRunResult run_scene(const Scene& scene, const std::filesystem::path& out_dir, const RunOptions& options = {});

}  // namespace organbem
