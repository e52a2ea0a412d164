#pragma once
/// @file Running a scene's instruments (part of organbem::bullet): the step loop and its outputs.
///
/// The instruments are btRigidBody objects of a private btDiscreteDynamicsWorld (gravity = simulation.gravity) and
/// the organ is a BulletOrgan in it, so a scene run goes through exactly the coupling a Bullet trainer uses. One Bullet
/// step (stepSimulation(dt / substeps, 0)) is one organ step. Before each: script events in (t_old, t_new] (grasp:
/// the vertices inside `jaws`, or within the grasp margin of the tool; release), then kinematic instruments are put
/// at their scripted pose at t_new (double precision, BulletOrgan::set_pose) and dynamic ones get their scripted
/// hand force (applyCentralForce; Bullet adds gravity). Bodies do not collide with one another (the organ is their
/// only contact partner); a dynamic body's inertia is that of its sphere, or of its local bounding box.
///
/// Outputs in out_dir, written by a RunRecorder (run_recorder.hpp, organbem::io) from plain records:
/// - forces.csv: `t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement`, one row per instrument
///   per output frame (force the organ exerts on the tool, N; torque about the tool origin, N m);
/// - frames/frame_NNNNN.vtp (NNNNN = dt step) every output.every steps when output.vtk, points at the CURRENT
///   (deformed) positions, point data displacement (m), traction (Pa, nonzero at active contacts only) and contact
///   (0/1); frames.pvd indexes them (ParaView collection);
/// - poses.csv: `t,instrument,x,y,z,qw,qx,qy,qz`, the tool poses of the same frames (position as the organ saw it);
/// - samples.csv: `t,vertex,ux,uy,uz`, the displacement of six loadable vertices (spread over the loadable list) at
///   the same frames, for regression traces;
/// - summary.json: phase timings (median, p99), script events, states visited, transitions, warnings, peak forces, final max
///   displacement, the determinism hash of the run (every output frame) and the hash of the final displacement;
/// - snapshot_T.png at the requested output.snapshots times (gnuplot, vertices coloured by |u|), skipped with a
///   warning when gnuplot fails.
/// output.mesh (output_mesh()) picks the surface of the frames and snapshots: physics (frame_NNNNN.vtp), visual
/// (visual_NNNNN.vtp, the visual mesh mapped onto the physics one) or both (both frames, and snapshot_T_visual.png).
///
/// Several organs (`organs:`): one BulletOrgan per organ on the one world, every instrument added to each (organs do
/// not touch one another; bullet_organ.hpp "Several organs on one world" for dynamic instruments). Each organ's files
/// above except summary.json go to out_dir/NAME/ (forces.csv: the force of THAT organ on each instrument; the force
/// on an instrument is their sum); out_dir/summary.json is the run's, with an `organs` section (per organ: states,
/// warnings, peak forces, equilibrium, final displacement). The one-organ `organ:` form writes into out_dir itself.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "organbem/organ_state.hpp"
#include "organbem/run_summary.hpp"
#include "organbem/scene.hpp"

namespace organbem {

/// How run_scene behaves.
struct RunOptions {
  bool progress = true;   ///< Progress bar on stderr (drawn only when stderr is a terminal).
  bool snapshots = true;  ///< Write the PNG snapshots the scene asks for.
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
  std::string hash;                             ///< Determinism hash of the run: FNV-1a 64 over the bits of every
                                                ///< output frame's displacement and tool forces (16 hex digits).
  std::string final_hash;                       ///< displacement_hash of the final displacement.
  PhaseTiming collision;                        ///< Collider refit + find_contacts (all tools).
  PhaseTiming coupling;                         ///< Implicit coupling of dynamic instruments (Newton contact solves).
  PhaseTiming contact_solve;                    ///< Capacitance constraint solve of the organ step while deforming.
  PhaseTiming surface_update;                   ///< The rest of the organ step while deforming (surface, forces).
  PhaseTiming restoring;                        ///< step() while restoring (or at rest).
  PhaseTiming haptic_query;                     ///< Each BulletOrgan::haptic_force call of `haptics:` (samples =
                                                ///< queries; haptics.csv has their forces).
  double model_seconds = 0.0;                   ///< Model build or cache load.
  double run_seconds = 0.0;                     ///< Step loop with outputs.
  long steps = 0;                               ///< Organ steps.
  long region_steps = 0;                        ///< Deforming organ steps that updated only the region the tools
                                                ///< reach (simulation.surface_interval > 0; the far part lagging),
                                                ///< summed over the organs (steps counts substeps once).
  int frames = 0;                               ///< Output frames.
  int snapshots_written = 0;                    ///< PNG files written.
  OrganWarnings organ_warnings;                 ///< Counted problems of the organ state.
  std::vector<std::string> warnings;            ///< Scene and run warnings (e.g. gnuplot missing, empty grasp).
  std::vector<std::string> event_log;           ///< Script events as they happened ("jaw grasp at t = 0.2 s: 12
                                                ///< vertices").
  std::string cache_note;                       ///< What happened with the basis cache, empty when off.
  std::string name;                             ///< An entry of `organs`: the organ's name.
  std::vector<SceneRunResult> organs;           ///< Several organs: per organ, its states_visited, events,
                                                ///< peak_force (its own force), final_max_displacement,
                                                ///< equilibrium_residual, final_hash, organ_warnings,
                                                ///< model_seconds, cache_note; the run's peak_force is then of the
                                                ///< summed force, final_max_displacement and equilibrium_residual
                                                ///< the largest over the organs, final_hash of all the organs'
                                                ///< final displacements, organ_warnings their sum, states_visited
                                                ///< and events empty. Empty for one organ.
};

/// Hash of a displacement field: 16 hex digits of FNV-1a 64 over its bits.
std::string displacement_hash(const Vertices& displacement);

/// Runs the scene's instruments for simulation.duration and writes the outputs into out_dir (created). Throws Error
/// for a scene without instruments, one with variants (run scene_variant(scene, i) each) or an output that cannot be
/// written.
SceneRunResult run_scene(const Scene& scene, const std::filesystem::path& out_dir, const RunOptions& options = {});

}  // namespace organbem
