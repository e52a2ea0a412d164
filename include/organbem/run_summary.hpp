#pragma once
/// @file The summary of a scene run (summary.json): plain values a run hands over, and the JSON writer.
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/organ_state.hpp"

namespace organbem {

/// Median and 99th percentile of one phase's per-step wall time.
struct PhaseTiming {
  long samples = 0;      ///< Steps in which the phase ran.
  double median = 0.0;   ///< s.
  double p99 = 0.0;      ///< s.
};

/// One named phase timing of summary.json's "timings" object.
struct NamedTiming {
  std::string name;    ///< Key in "timings" (e.g. "collision").
  PhaseTiming timing;  ///< Its samples, median and p99 (s).
};

/// One named warning counter of summary.json's "warnings" object.
struct NamedCount {
  std::string name;  ///< Key in "warnings" (e.g. "constraints_dropped").
  long count = 0;    ///< How often it happened.
};

/// One instrument's line of summary.json's "instruments" array.
struct InstrumentSummary {
  std::string name;                                          ///< Instrument name.
  double peak_force = 0.0;                                   ///< Largest |force| over the run (N).
  Eigen::Vector3d final_position = Eigen::Vector3d::Zero();  ///< Position the organ saw at the end (m).
};

/// Everything summary.json of a scene run holds, in its key order.
struct SceneRunSummary {
  std::string scene;                          ///< Scene file as given.
  std::string mesh_source;                    ///< "generate: KIND" or the mesh file path.
  long vertices = 0;                          ///< #V of the physics surface.
  long triangles = 0;                         ///< #F of the physics surface.
  double dt = 0.0;                            ///< Output step (s).
  int substeps = 1;                           ///< Organ steps per dt.
  double duration = 0.0;                      ///< Simulated time (s).
  long steps = 0;                             ///< Organ steps done.
  int frames = 0;                             ///< Output frames written.
  double model_seconds = 0.0;                 ///< Model build or cache load (s).
  bool model_from_cache = false;              ///< The model was loaded from the basis cache.
  std::string cache_note;                     ///< What happened with the cache, empty when off.
  double run_seconds = 0.0;                   ///< Step loop with outputs (s).
  std::vector<NamedTiming> timings;           ///< Per-step phase timings, in output order.
  std::vector<std::string> events;            ///< Script events as they happened.
  std::vector<std::string> states_visited;    ///< Phase names in order, starting with the initial one.
  std::vector<PhaseEvent> transitions;        ///< Phase transitions (time s, from, to, cause).
  std::vector<NamedCount> warnings;           ///< Problem counters, in output order.
  std::vector<std::string> messages;          ///< Scene and run warnings (text).
  std::vector<InstrumentSummary> instruments; ///< Per instrument, in scene order.
  double equilibrium_residual = 0.0;          ///< Worst |support reaction - tool forces| / |tool forces| (-).
  double final_max_displacement = 0.0;        ///< Largest |u| at the end (m).
  std::string hash;                           ///< Determinism hash of the run (16 hex digits).
  std::string final_hash;                     ///< Hash of the final displacement (16 hex digits).
  std::string name;                           ///< An entry of `organs`: the organ's name.
  std::vector<SceneRunSummary> organs;        ///< A run of several organs: one entry per organ (its name, mesh_source,
                                              ///< vertices, triangles, model_*, cache_note, states_visited,
                                              ///< transitions, warnings, instruments with this organ's peak force,
                                              ///< equilibrium_residual, final_max_displacement, final_hash); empty
                                              ///< for one organ.
};

/// Writes `summary` as JSON (nlohmann-json, 2-space indent, UTF-8 kept, invalid UTF-8 bytes replaced by U+FFFD)
/// with the keys scene, mesh_source, vertices, triangles, dt, substeps, duration, steps, frames, model_seconds,
/// model_from_cache, cache_note, run_seconds, timings {NAME: {samples, median_s, p99_s}}, timings_note, events,
/// states_visited, transitions [{time, from, to, cause}], warnings {NAME: count}, messages, instruments [{name,
/// peak_force, final_position}], equilibrium_residual, final_max_displacement, hash, final_hash and, for several
/// organs, organs [{name, mesh_source, vertices, triangles, model_seconds, model_from_cache, cache_note,
/// states_visited, transitions, warnings, instruments, equilibrium_residual, final_max_displacement, final_hash}]
/// (SceneRunSummary::organs). Doubles are written
/// so that they read back to the same bits; non-finite ones as null (JSON has no NaN). Creates parent folders; throws
/// Error if the file cannot be written.
void write_run_summary_json(const std::filesystem::path& path, const SceneRunSummary& summary);

}  // namespace organbem
