/// @file Scene sections restoring (the organ's return to rest), simulation (time steps, duration, gravity) and
/// haptics (a device polling one instrument), with the bounds on the run's step counts.
#include <algorithm>
#include <cmath>

#include "organbem/organ_state.hpp"
#include "scene_reader.hpp"

namespace organbem::scene_io {

void read_restoring(const Reader& r, const YAML::Node& node, const std::string& path,
                    std::optional<RestoringOptions>& out) {
  const Fields f = r.fields(node, path, {"frequency_hz", "damping_ratio", "stiffness", "damping"});
  const bool by_frequency = f.count("frequency_hz") || f.count("damping_ratio");
  const bool by_constants = f.count("stiffness") || f.count("damping");
  if (by_frequency && by_constants) {
    r.fail(node.Mark(), path, "give either {frequency_hz, damping_ratio} or {stiffness, damping}, not both");
  }
  if (!by_frequency && !by_constants) {
    r.fail(node.Mark(), path, "expected {frequency_hz, damping_ratio} or {stiffness, damping}");
  }
  // The ranges are restoring_from_frequency's and validate_restoring's, reported at the key.
  if (by_frequency) {
    const double freq = r.number(r.require(f, "frequency_hz", node, path).value, child_path(path, "frequency_hz"));
    const double zeta =
        f.count("damping_ratio") ? r.number(f.at("damping_ratio").value, child_path(path, "damping_ratio")) : 1.0;
    r.validated(node, path, "restoring", [&] { out = restoring_from_frequency(freq, zeta); });
  } else {
    RestoringOptions o;
    o.stiffness = r.number(r.require(f, "stiffness", node, path).value, child_path(path, "stiffness"));
    o.damping = r.number(r.require(f, "damping", node, path).value, child_path(path, "damping"));
    r.validated(node, path, "restoring", [&] { validate_restoring(o); });
    out = o;
  }
}

void read_simulation(const Reader& r, const YAML::Node& node, Scene& scene) {
  const Fields f = r.fields(node, "simulation", {"dt", "substeps", "duration", "gravity", "surface_interval"});
  SimulationSpec& sim = scene.simulation;
  if (f.count("dt")) sim.dt = r.positive(f.at("dt").value, "simulation.dt", " s");
  if (f.count("substeps")) {
    const YAML::Node& n = f.at("substeps").value;
    sim.substeps = r.integer(n, "simulation.substeps");
    if (sim.substeps < 1) r.fail(n.Mark(), "simulation.substeps", "must be >= 1, got " + describe(n));
  }
  if (f.count("duration")) sim.duration = r.positive(f.at("duration").value, "simulation.duration", " s");
  if (f.count("surface_interval")) {
    const YAML::Node& n = f.at("surface_interval").value;
    sim.surface_interval = r.number(n, "simulation.surface_interval");
    OrganStateOptions state;  // the range is the organ state's
    state.surface_interval = sim.surface_interval;
    r.validated(node, "simulation", "organ_state", [&] { validate_organ_state_options(state); });
  }
  if (f.count("gravity")) {
    sim.gravity = r.vec3(f.at("gravity").value, "simulation.gravity");
    // Bounded so that m g h^2 and the dynamic tools' positions stay finite (1e300 gave NaN poses).
    if (!(sim.gravity.stableNorm() <= 1.0e4))
      r.fail(f.at("gravity").value.Mark(), "simulation.gravity",
           "must be at most 1e4 m/s^2 in magnitude (1000 g), got " + format_g(sim.gravity.stableNorm()) + " m/s^2");
  }
}

void finish_simulation(const Reader& r, const Fields& top, Scene& scene) {
  SimulationSpec& sim = scene.simulation;
  const bool implicit = sim.duration <= 0.0;
  if (implicit) {
    double end = 0.0;
    for (const InstrumentSpec& i : scene.instruments) end = std::max(end, i.script.end_time());
    sim.duration = end + 1.0;
  }
  // Every count derived from these numbers is bounded before a run uses it: steps and substeps (1e8 at most),
  // and a step no longer than the run.
  const YAML::Node sim_node = top.count("simulation") ? top.at("simulation").value : YAML::Node();
  auto mark_of = [&](const char* key) {
    if (sim_node && sim_node.IsMap() && sim_node[key]) return sim_node[key].Mark();
    return sim_node ? sim_node.Mark() : YAML::Mark();
  };
  const std::string length = implicit ? "the scripts' end + 1 s = " + format_g(sim.duration) + " s"
                                      : format_g(sim.duration) + " s";
  const double steps = sim.duration / sim.dt;
  if (!(steps <= 1.0e8)) {
    r.fail(mark_of(implicit ? "dt" : "duration"), implicit ? "simulation.dt" : "simulation.duration",
         "more than 1e8 steps of simulation.dt (duration " + length + ", dt " + format_g(sim.dt) + " s)");
  }
  if (!(steps * sim.substeps <= 1.0e8)) {
    r.fail(mark_of("substeps"), "simulation.substeps",
         "more than 1e8 substeps in all (duration " + length + " / dt " + format_g(sim.dt) + " s x " +
             std::to_string(sim.substeps) + ")");
  }
  if (sim.dt > sim.duration * (1.0 + 1e-12)) {
    r.fail(mark_of("dt"), "simulation.dt",
         "is longer than the simulation (duration " + length + "): the run would be one step of " +
             format_g(sim.dt) + " s");
  }
  if (top.count("output") && !scene.output.snapshots.empty()) {
    const YAML::Node& s = top.at("output").value["snapshots"];
    for (std::size_t i = 0; i < scene.output.snapshots.size(); ++i) {
      if (scene.output.snapshots[i] > sim.duration + 1e-12) {
        r.fail(s[i].Mark(), index_path("output.snapshots", i),
             "is after the end of the simulation (duration " + format_g(sim.duration) + " s)");
      }
    }
  }
}

void read_haptics(const Reader& r, const YAML::Node& node, Scene& scene) {
  const Fields f = r.fields(node, "haptics", {"instrument", "rate_hz"});
  HapticsSpec h;
  const YAML::Node& name = r.require(f, "instrument", node, "haptics").value;
  const std::string n = r.string_value(name, "haptics.instrument");
  for (std::size_t i = 0; i < scene.instruments.size(); ++i)
    if (scene.instruments[i].name == n) h.instrument = static_cast<int>(i);
  if (h.instrument < 0) r.fail(name.Mark(), "haptics.instrument", "no instrument is named '" + n + "'");
  if (f.count("rate_hz")) {
    const YAML::Node& rate = f.at("rate_hz").value;
    h.rate_hz = r.positive(rate, "haptics.rate_hz", " Hz");
    if (!(h.rate_hz * scene.simulation.duration <= 1.0e8))
      r.fail(rate.Mark(), "haptics.rate_hz", "more than 1e8 queries in the run (duration " +
                                               format_g(scene.simulation.duration) + " s)");
  }
  scene.haptics = h;
}

}  // namespace organbem::scene_io
