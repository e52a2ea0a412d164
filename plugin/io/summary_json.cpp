/// @file The JSON files the project writes (summary.json of `solve` and of `run`), through nlohmann-json: the one
/// translation unit that includes it.
#include <fstream>

#include <nlohmann/json.hpp>

#include "organbem/detail/output_file.hpp"
#include "organbem/result_io.hpp"
#include "organbem/run_summary.hpp"

namespace organbem {
namespace fs = std::filesystem;
namespace {

/// Keys in insertion order (the order the files have always had).
using Json = nlohmann::ordered_json;

Json vec3(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

/// Writes `value` with a 2-space indent and a final newline. nlohmann prints a double with the shortest digits that
/// read back to the same bits (Grisu2 with a round-trip check), a non-finite one as null; UTF-8 is kept as it is,
/// invalid bytes become U+FFFD.
void write_json_file(const fs::path& path, const Json& value) {
  const std::string text = value.dump(2, ' ', false, Json::error_handler_t::replace);
  std::ofstream out = open_output(path);
  out << text << '\n';
  finish_output(out, path);
}

Json transitions_json(const std::vector<PhaseEvent>& events) {
  Json transitions = Json::array();
  for (const PhaseEvent& e : events) {
    transitions.push_back({{"time", e.time},
                           {"from", organ_phase_name(e.from)},
                           {"to", organ_phase_name(e.to)},
                           {"cause", e.cause}});
  }
  return transitions;
}

Json warnings_json(const std::vector<NamedCount>& counts) {
  Json warnings = Json::object();
  for (const NamedCount& w : counts) warnings[w.name] = w.count;
  return warnings;
}

Json instruments_json(const std::vector<InstrumentSummary>& list) {
  Json instruments = Json::array();
  for (const InstrumentSummary& i : list) {
    instruments.push_back(
        {{"name", i.name}, {"peak_force", i.peak_force}, {"final_position", vec3(i.final_position)}});
  }
  return instruments;
}

}  // namespace

void write_summary_json(const fs::path& path, const RunSummary& summary, const std::vector<StaticSolution>& solutions) {
  Json j;
  j["scene"] = summary.scene;
  j["mesh"] = {{"source", summary.mesh_source},
               {"vertices", summary.vertices},
               {"triangles", summary.triangles},
               {"fixed_vertices", summary.fixed_vertices},
               {"loadable_vertices", summary.loadable_vertices}};
  j["model"] = {{"assembly_seconds", summary.timings.assembly_seconds},
                {"factor_seconds", summary.timings.factor_seconds},
                {"basis_seconds", summary.timings.basis_seconds},
                {"basis_columns", summary.basis_columns},
                {"from_cache", summary.timings.from_cache}};
  j["cache"] = {{"file", summary.cache_file.empty() ? Json(nullptr) : Json(summary.cache_file)},
                {"note", summary.cache_note}};
  j["solver"] = summary.solver;
  j["warnings"] = summary.warnings;
  Json loads = Json::array();
  for (const StaticSolution& s : solutions) {
    loads.push_back({{"name", s.name},
                     {"solve_seconds", s.solve_seconds},
                     {"applied_force", vec3(s.applied_force)},
                     {"reaction_force", vec3(s.reaction_force)},
                     {"residual", vec3(s.residual())},
                     {"relative_residual", relative_residual(s)},
                     {"residual_ratio", equilibrium_ratio(s)},
                     {"max_displacement", max_displacement(s.displacement)},
                     {"hash", solution_hash(s)}});
  }
  j["loads"] = std::move(loads);
  write_json_file(path, j);
}

void write_run_summary_json(const fs::path& path, const SceneRunSummary& s) {
  Json j = {{"scene", s.scene}, {"mesh_source", s.mesh_source}, {"vertices", s.vertices}, {"triangles", s.triangles},
            {"dt", s.dt}, {"substeps", s.substeps}, {"duration", s.duration}, {"steps", s.steps}, {"frames", s.frames},
            {"model_seconds", s.model_seconds}, {"model_from_cache", s.model_from_cache},
            {"cache_note", s.cache_note}, {"run_seconds", s.run_seconds}};
  Json timings = Json::object();
  for (const NamedTiming& t : s.timings) {
    timings[t.name] = {{"samples", t.timing.samples}, {"median_s", t.timing.median}, {"p99_s", t.timing.p99}};
  }
  j["timings"] = std::move(timings);
  j["timings_note"] =
      "per organ step; collision = contact queries + BVH refit; coupling = implicit Newton solves of dynamic "
      "instruments; constraint_solve = capacitance solve while deforming; surface_update = the rest of the organ step "
      "while deforming; restoring = organ step while restoring";
  j["events"] = s.events;
  j["states_visited"] = s.states_visited;
  j["transitions"] = transitions_json(s.transitions);
  j["warnings"] = warnings_json(s.warnings);
  j["messages"] = s.messages;
  j["instruments"] = instruments_json(s.instruments);
  j["equilibrium_residual"] = s.equilibrium_residual;
  j["final_max_displacement"] = s.final_max_displacement;
  j["hash"] = s.hash;
  j["final_hash"] = s.final_hash;
  if (!s.organs.empty()) {
    Json organs = Json::array();
    for (const SceneRunSummary& o : s.organs) {
      organs.push_back({{"name", o.name}, {"mesh_source", o.mesh_source}, {"vertices", o.vertices},
                        {"triangles", o.triangles}, {"model_seconds", o.model_seconds},
                        {"model_from_cache", o.model_from_cache}, {"cache_note", o.cache_note},
                        {"states_visited", o.states_visited}, {"transitions", transitions_json(o.transitions)},
                        {"warnings", warnings_json(o.warnings)}, {"instruments", instruments_json(o.instruments)},
                        {"equilibrium_residual", o.equilibrium_residual},
                        {"final_max_displacement", o.final_max_displacement}, {"final_hash", o.final_hash}});
    }
    j["organs"] = std::move(organs);
  }
  write_json_file(path, j);
}

}  // namespace organbem
