// run_scene: a scripted probe on a tiny box organ; forces.csv, frames + pvd, summary.json, states, determinism.
#include <gtest/gtest.h>

#include "../json_support.hpp"
#include "../test_support.hpp"
#include "scene_goldens.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "organbem/error.hpp"
#include "organbem/scene.hpp"
#include "organbem/mesh_io.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/scene_run.hpp"

namespace organbem {
namespace {
namespace fs = std::filesystem;

// 4 x 4 x 2 box (66 vertices), top at z = 0.05 with a vertex at (0, 0, 0.05); a 10 mm probe presses 3 mm and leaves.
const std::string kRunScene = testing_support::kTinyProbeScene;

using testing_support::read_text;
using testing_support::replaced;

using testing_support::csv_rows;

int count_of(const std::string& text, const std::string& part) {
  int n = 0;
  for (std::size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + 1)) ++n;
  return n;
}

class SceneRun : public testing_support::FolderTest {
 protected:

  Scene scene(const std::string& text) const {
    const fs::path file = dir_ / "scene.yaml";
    std::ofstream(file, std::ios::binary) << text;
    return load_scene(file);
  }

};

// simulation.surface_interval in a scene run: the deforming steps between full updates update only the region the
// tools reach (counted; the scene loop must not bring the far part up to date every substep), the forces are those
// of the run without it bit for bit (the tool sees only the region), and the organ comes back to the same rest. The
// frames in between differ: the far part's velocity is its mean over the lag, which the restoring phase starts from.
TEST_F(SceneRun, SurfaceIntervalUpdatesTheRegionBetweenFramesAndChangesNoOutput) {
  RunOptions options;
  options.progress = false;
  options.snapshots = false;
  const std::string region = replaced(kRunScene, "  fixed: [", "  loadable: {box: {min: [-0.03, -0.03, 0.04], max: [0.03, 0.03, 1]}}\n  fixed: [");
  const SceneRunResult every = run_scene(scene(region), dir_ / "every", options);
  const SceneRunResult lagging = run_scene(
      scene(replaced(region, "gravity: [0, 0, -9.81]}", "gravity: [0, 0, -9.81], surface_interval: 0.05}")),
      dir_ / "lagging", options);
  EXPECT_EQ(every.region_steps, 0);
  EXPECT_GT(lagging.region_steps, 10);  // of about 50 deforming steps, full updates every 25 steps or at a frame
  EXPECT_EQ(lagging.final_hash, every.final_hash);
  EXPECT_EQ(read_text(dir_ / "lagging" / "forces.csv"), read_text(dir_ / "every" / "forces.csv"));
}

TEST_F(SceneRun, WritesForcesFramesAndSummary) {
  RunOptions options;
  options.progress = false;
  const SceneRunResult r = run_scene(scene(kRunScene), dir_ / "out", options);

  EXPECT_EQ(r.states_visited, (std::vector<std::string>{"rest", "deforming", "restoring", "rest"}));
  ASSERT_EQ(r.events.size(), 3u);
  EXPECT_EQ(r.events[0].cause, "contact");
  EXPECT_EQ(r.events[1].cause, "release");
  EXPECT_EQ(r.events[2].cause, "settled");
  EXPECT_EQ(r.steps, 150);
  EXPECT_EQ(r.frames, 16);  // steps 0, 10, ..., 150
  ASSERT_EQ(r.peak_force.size(), 1u);
  EXPECT_GT(r.peak_force[0], 0.0);
  EXPECT_EQ(r.final_max_displacement, 0.0);
  EXPECT_EQ(r.hash.size(), 16u);
  EXPECT_GT(r.collision.samples, 0);
  EXPECT_GT(r.contact_solve.samples, 0);
  EXPECT_GT(r.restoring.samples, 0);
  EXPECT_LE(r.contact_solve.median, r.contact_solve.p99);

  const auto rows = csv_rows(read_text(dir_ / "out" / "forces.csv"));
  ASSERT_EQ(rows.size(), 17u);
  EXPECT_EQ(read_text(dir_ / "out" / "forces.csv").substr(0, 79),
            "t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement\n0,probe,");
  bool saw_force = false;
  std::vector<std::string> states;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), 11u) << i;
    EXPECT_EQ(rows[i][1], "probe");
    const double f = std::hypot(std::stod(rows[i][2]), std::stod(rows[i][3]), std::stod(rows[i][4]));
    const int contacts = std::stoi(rows[i][8]);
    const std::string& state = rows[i][9];
    if (states.empty() || states.back() != state) states.push_back(state);
    if (state == "deforming") {
      if (contacts > 0) {
        EXPECT_GT(f, 0.0) << "row " << i;
        EXPECT_GT(std::stod(rows[i][4]), 0.0) << "the organ pushes the probe up, row " << i;
        saw_force = true;
      }
    } else {
      EXPECT_EQ(f, 0.0) << state << " row " << i;
      EXPECT_EQ(contacts, 0) << state << " row " << i;
    }
  }
  EXPECT_TRUE(saw_force);
  EXPECT_EQ(states, (std::vector<std::string>{"rest", "deforming", "restoring", "rest"}));

  const std::string pvd = read_text(dir_ / "out" / "frames.pvd");
  EXPECT_NE(pvd.find("<VTKFile type=\"Collection\""), std::string::npos);
  EXPECT_EQ(count_of(pvd, "<DataSet "), 16);
  EXPECT_NE(pvd.find("file=\"frames/frame_00010.vtp\""), std::string::npos) << pvd;
  for (int k = 0; k <= 150; k += 10) {
    char name[64];
    std::snprintf(name, sizeof(name), "frames/frame_%05d.vtp", k);
    ASSERT_TRUE(fs::exists(dir_ / "out" / name)) << name;
  }
  const std::string vtp = read_text(dir_ / "out" / "frames" / "frame_00020.vtp");
  EXPECT_NE(vtp.find("NumberOfPoints=\"66\""), std::string::npos);
  EXPECT_NE(vtp.find("Name=\"displacement\""), std::string::npos);
  EXPECT_NE(vtp.find("Name=\"traction\""), std::string::npos);
  EXPECT_NE(vtp.find("Name=\"contact\""), std::string::npos);

  const std::string summary = read_text(dir_ / "out" / "summary.json");
  for (const char* key : {"\"hash\": \"", "\"collision\"", "\"coupling\"", "\"constraint_solve\"",
                          "\"surface_update\"", "\"restoring\"", "\"median_s\"",
                          "\"p99_s\"", "\"transitions\"", "\"cause\": \"release\"", "\"peak_force\"",
                          "\"final_max_displacement\"", "\"constraints_dropped\""}) {
    EXPECT_NE(summary.find(key), std::string::npos) << key << "\n" << summary;
  }
  const nlohmann::ordered_json j = testing_support::read_json(dir_ / "out" / "summary.json");
  EXPECT_EQ(j["states_visited"], nlohmann::ordered_json::array({"rest", "deforming", "restoring", "rest"}));
  EXPECT_EQ(j["hash"], r.hash);
  EXPECT_EQ(j["final_hash"], r.final_hash);
  EXPECT_EQ(j["final_max_displacement"].get<double>(), r.final_max_displacement);  // bit for bit
  EXPECT_EQ(j["timings"]["collision"]["median_s"].get<double>(), r.collision.median);
  EXPECT_EQ(j["steps"], r.steps);
  EXPECT_EQ(j["frames"], r.frames);
  // The snapshot is written, or skipped with a warning when gnuplot cannot.
  EXPECT_TRUE(fs::exists(dir_ / "out" / "snapshot_0.050.png") || !r.warnings.empty());
}

TEST_F(SceneRun, Deterministic) {
  const RunOptions options = testing_support::quiet_options();
  const Scene s = scene(kRunScene);
  const SceneRunResult a = run_scene(s, dir_ / "a", options);
  const SceneRunResult b = run_scene(s, dir_ / "b", options);
  EXPECT_EQ(a.hash, b.hash);
  EXPECT_EQ(read_text(dir_ / "a" / "forces.csv"), read_text(dir_ / "b" / "forces.csv"));
  // ... and for any assembly thread count (bem.threads).
  for (const char* threads : {"1", "2"}) {
    const SceneRunResult c = run_scene(scene(kRunScene + std::string("bem: {threads: ") + threads + "}\n"),
                                       dir_ / (std::string("t") + threads), options);
    EXPECT_EQ(c.hash, a.hash) << threads << " threads";
  }
}

TEST_F(SceneRun, HashOfTheDeformedState) {
  // Stop while the probe is pressing: the hash covers a nonzero displacement and changes with the press depth.
  const RunOptions options = testing_support::quiet_options();
  std::string text = kRunScene;
  text = replaced(text, "duration: 0.3", "duration: 0.05");
  text = replaced(text, "snapshots: [0.05]", "snapshots: []");
  const SceneRunResult a = run_scene(scene(text), dir_ / "a", options);
  EXPECT_EQ(a.states_visited, (std::vector<std::string>{"rest", "deforming"}));
  EXPECT_GT(a.final_max_displacement, 0.001);
  text = replaced(text, "0.057]", "0.058]");
  const SceneRunResult b = run_scene(scene(text), dir_ / "b", options);
  EXPECT_NE(a.hash, b.hash);
  EXPECT_NE(a.final_hash, b.final_hash);
  EXPECT_EQ(displacement_hash(Vertices::Zero(2, 3)), displacement_hash(Vertices::Zero(2, 3)));
  // Two full runs that differ only in the middle both end at rest (same final state) but not with the same run hash.
  text = replaced(text, "duration: 0.05", "duration: 0.3");
  const SceneRunResult c = run_scene(scene(text), dir_ / "c", options);
  text = replaced(text, "0.058]", "0.057]");
  const SceneRunResult d = run_scene(scene(text), dir_ / "d", options);
  ASSERT_EQ(c.states_visited.back(), "rest");
  EXPECT_EQ(c.final_hash, d.final_hash);
  EXPECT_NE(c.hash, d.hash);
}

TEST_F(SceneRun, StickContactAndSubsteps) {
  const RunOptions options = testing_support::quiet_options();
  std::string text = kRunScene;
  text = replaced(text, "contact: frictionless", "contact: stick");
  text = replaced(text, "substeps: 1", "substeps: 2");
  const SceneRunResult r = run_scene(scene(text), dir_ / "out", options);
  EXPECT_EQ(r.steps, 300);
  ASSERT_GE(r.states_visited.size(), 2u);
  EXPECT_EQ(r.states_visited[1], "deforming");
  EXPECT_EQ(r.states_visited.back(), "rest");
  EXPECT_GT(r.peak_force[0], 0.0);
}

// A dynamic probe dropped onto the box comes to rest on it: the organ carries its weight (m g within 1 %), and the
// force the organ exerts on the body balances gravity (Newton's third law through the Bullet world of run_scene).
TEST_F(SceneRun, DynamicProbeComesToRestCarryingItsWeight) {
  std::string text = kRunScene;
  text = replaced(text, "motion: kinematic", "motion: {dynamic: {mass: 0.05}}");
  text = replaced(text, "      - {t: 0.05, position: [0, 0, 0.057], orientation: [1, 0, 0, 0]}\n", "");
  text = replaced(text, "      - {t: 0.1, position: [0, 0, 0.065]}\n", "");
  // A 20 mm sphere over the centre of a 25 mm top cell rests in the cup of its four corners (the coarse top has no
  // vertex under a smaller probe: see BulletOrgan's DynamicProbeSweep).
  text = replaced(text, "radius: 0.01}", "radius: 0.02}");
  text = replaced(text, "position: [0, 0, 0.062]", "position: [0.0125, 0.0125, 0.0600]");
  text = replaced(text, "duration: 0.3", "duration: 1.5");
  text = replaced(text, "substeps: 1", "substeps: 4");
  const Scene s = scene(text);
  ASSERT_EQ(s.instruments[0].motion, InstrumentMotion::kDynamic);
  const RunOptions options = testing_support::quiet_options();
  const SceneRunResult r = run_scene(s, dir_ / "out", options);
  const auto rows = csv_rows(read_text(dir_ / "out" / "forces.csv"));
  ASSERT_GT(rows.size(), 2u);
  const double mg = 0.05 * 9.81;
  const double fz = std::stod(rows.back()[4]);
  std::printf("  dynamic 50 g probe on the tiny box: final Fz %.6f N (m g %.6f N), peak %.4f N, %s contacts\n", fz, mg,
              r.peak_force[0], rows.back()[8].c_str());
  EXPECT_NEAR(fz, mg, 0.01 * mg);
  EXPECT_GT(std::stoi(rows.back()[8]), 0);
  EXPECT_EQ(rows.back()[9], "deforming");
  const auto poses = csv_rows(read_text(dir_ / "out" / "poses.csv"));
  ASSERT_EQ(poses.size(), rows.size());
  EXPECT_EQ(poses[0], (std::vector<std::string>{"t", "instrument", "x", "y", "z", "qw", "qx", "qy", "qz"}));
  const double z_end = std::stod(poses.back()[4]), z_before = std::stod(poses[poses.size() - 5][4]);
  EXPECT_LT(z_end, 0.0600);                   // it fell and sank into the organ ...
  EXPECT_GT(z_end, 0.05);                     // ... but rests on it
  EXPECT_NEAR(z_end, z_before, 1e-6);         // at rest
  EXPECT_NE(read_text(dir_ / "out" / "summary.json").find("\"final_position\": ["), std::string::npos);
}

// A grasper closes on the top of the box and lifts it: the grasped vertices follow the tool (pulled up), the organ
// pulls the tool back down, and after the release the surface restores.
TEST_F(SceneRun, GraspPullsTheTissueUntilRelease) {
  std::string text = kRunScene;
  text = replaced(text, "contact: frictionless",
                  "contact: grasp\n    jaws: {box: {min: [-0.015, -0.015, -0.02], max: [0.015, 0.015, 0.0]}}");
  const std::string script = text.substr(text.find("    script:"), text.find("restoring:") - text.find("    script:"));
  text = replaced(text, script,
                  "    script:\n      - {t: 0.0, position: [0, 0, 0.0601]}\n"
                  "      - {t: 0.01, position: [0, 0, 0.0601], event: grasp}\n"
                  "      - {t: 0.1, position: [0, 0, 0.0631]}\n      - {t: 0.15, event: release}\n");
  const Scene s = scene(text);
  ASSERT_EQ(s.instruments[0].contact, InstrumentContact::kGrasp);
  const RunOptions options = testing_support::quiet_options();
  const SceneRunResult r = run_scene(s, dir_ / "out", options);
  ASSERT_EQ(r.event_log.size(), 2u);
  EXPECT_EQ(r.event_log[0].rfind("probe grasp at t = 0.01 s: ", 0), 0u) << r.event_log[0];
  EXPECT_EQ(r.event_log[0].find(": 0 vertices"), std::string::npos);
  const auto rows = csv_rows(read_text(dir_ / "out" / "forces.csv"));
  // Frame at t = 0.1 s (every 10 steps of 2 ms): lifted 3 mm.
  const auto& lifted = rows[6];
  ASSERT_EQ(lifted[0], "0.1");
  EXPECT_LT(std::stod(lifted[4]), 0.0);  // the organ pulls the tool down
  EXPECT_NEAR(std::stod(lifted[10]), 0.003, 1e-9);  // the grasped vertex (0, 0, 0.05) follows the tool exactly
  EXPECT_EQ(r.states_visited, (std::vector<std::string>{"rest", "deforming", "restoring", "rest"}));
  EXPECT_LT(r.final_max_displacement, 1e-4 * 0.1);
}

TEST_F(SceneRun, UsesTheBasisCache) {
  const RunOptions options = testing_support::quiet_options();
  const Scene s = scene(kRunScene + "cache: true\n");
  const SceneRunResult a = run_scene(s, dir_ / "a", options);
  EXPECT_TRUE(fs::exists(dir_ / "scene.obemcache"));
  const SceneRunResult b = run_scene(s, dir_ / "b", options);
  EXPECT_NE(b.cache_note, "");
  EXPECT_NE(read_text(dir_ / "b" / "summary.json").find("\"model_from_cache\": true"), std::string::npos);
  EXPECT_EQ(a.hash, b.hash);
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// Issue 11, class 2: the snapshot's gnuplot once ran through a shell with the output path inside quotes. A scene and
// an output folder whose names close the quote and chain commands must still give the PNG and run nothing.
TEST_F(SceneRun, SnapshotWithHostileFolderNamesRunsNoCommand) {
  const std::string hostile = "o'; touch PWNED; echo '$(touch PWNED2)`touch PWNED3`";
  const fs::path scene_dir = dir_ / ("scene " + hostile);
  fs::create_directories(scene_dir);
  const fs::path file = scene_dir / "probe's scene.yaml";
  std::ofstream(file, std::ios::binary) << kRunScene;
  const fs::path out = dir_ / hostile;
  RunOptions options;
  options.progress = false;
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);  // a relative `touch PWNED` would land here
  const SceneRunResult r = run_scene(load_scene(file), out, options);
  fs::current_path(cwd);
  for (const char* f : {"PWNED", "PWNED2", "PWNED3"}) {
    EXPECT_FALSE(fs::exists(dir_ / f)) << f;
    EXPECT_FALSE(fs::exists(out / f)) << f;
  }
  if (r.warnings.empty()) {
    EXPECT_GT(fs::file_size(out / "snapshot_0.050.png"), 1000u);
  } else {  // no gnuplot here: the warning says so, and nothing is left behind
    EXPECT_NE(r.warnings.front().find("gnuplot"), std::string::npos) << r.warnings.front();
  }
  for (const auto& e : fs::directory_iterator(out)) {
    const std::string ext = e.path().extension().string();
    EXPECT_TRUE(ext != ".gp" && ext != ".dat" && ext != ".log") << e.path();
  }
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// Issue 9, section 3: `haptics:` polls the probe's force between world steps at its own rate; at the step times the
// answer is the step's force (haptic_probe.hpp), and summary.json has the query timings.
TEST_F(SceneRun, HapticsPollsBetweenStepsAndMatchesTheStepForce) {
  RunOptions options = testing_support::quiet_options();
  const SceneRunResult r =
      run_scene(scene(kRunScene + std::string("haptics: {instrument: probe, rate_hz: 2000}\n")), dir_ / "out", options);
  const auto haptic = csv_rows(read_text(dir_ / "out" / "haptics.csv"));
  const auto forces = csv_rows(read_text(dir_ / "out" / "forces.csv"));
  ASSERT_EQ(haptic.front(), (std::vector<std::string>{"t", "fx", "fy", "fz"}));
  EXPECT_EQ(static_cast<long>(haptic.size()) - 1, 601);  // 0.3 s at 2 kHz: t = 0, 0.5 ms, ..., 300 ms
  EXPECT_EQ(r.haptic_query.samples, 601);
  int compared = 0, touching = 0;
  for (size_t i = 1; i < forces.size(); ++i) {
    const double t = std::stod(forces[i][0]);
    const long q = std::lround(t * 2000.0);
    if (q < 0 || q + 1 >= static_cast<long>(haptic.size())) continue;
    ASSERT_NEAR(std::stod(haptic[q + 1][0]), t, 1e-9);
    const double fz = std::stod(forces[i][4]), hz = std::stod(haptic[q + 1][3]);
    EXPECT_NEAR(hz, fz, 1e-9 * std::abs(fz) + 1e-15) << "t = " << t;
    ++compared;
    touching += std::abs(fz) > 0.0;
  }
  EXPECT_GE(compared, 15);
  EXPECT_GE(touching, 2);
  const std::string summary = read_text(dir_ / "out" / "summary.json");
  EXPECT_EQ(testing_support::read_json(dir_ / "out" / "summary.json")["timings"]["haptic_query"]["samples"], 601)
      << summary;
}

TEST_F(SceneRun, HapticsErrors) {
  const auto error_of = [&](const std::string& text) -> std::string {
    try {
      scene(text);
    } catch (const Error& e) {
      return replaced(e.what(), (dir_ / "scene.yaml").string(), "SCENE");
    }
    return "(no error)";
  };
  EXPECT_EQ(error_of(kRunScene + std::string("haptics: {instrument: needle}\n")),
            "SCENE:17:23: haptics.instrument: no instrument is named 'needle'");
  EXPECT_EQ(error_of(kRunScene + std::string("haptics: {instrument: probe, rate_hz: 1.0e12}\n")),
            "SCENE:17:39: haptics.rate_hz: more than 1e8 queries in the run (duration 0.3 s)");
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// Issue 11, class 8: a reused output folder keeps nothing of the earlier run (a run with fewer frames and no
// snapshot leaves no stale frame, snapshot or summary).
TEST_F(SceneRun, ReusedOutputFolderKeepsNothingStale) {
  RunOptions options = testing_support::quiet_options();
  options.snapshots = true;
  run_scene(scene(kRunScene), dir_ / "out", options);
  ASSERT_TRUE(fs::exists(dir_ / "out" / "frames" / "frame_00150.vtp"));
  const std::string shorter = replaced(replaced(kRunScene, "duration: 0.3", "duration: 0.1"), "snapshots: [0.05]",
                                       "snapshots: []");
  run_scene(scene(shorter), dir_ / "out", options);
  EXPECT_FALSE(fs::exists(dir_ / "out" / "frames" / "frame_00150.vtp"));
  EXPECT_TRUE(fs::exists(dir_ / "out" / "frames" / "frame_00050.vtp"));
  EXPECT_FALSE(fs::exists(dir_ / "out" / "snapshot_0.050.png"));
  EXPECT_NE(read_text(dir_ / "out" / "summary.json").find("\"duration\": 0.1"), std::string::npos);
}

// organ.visual: a finer box bound to the physics box is written beside every frame (part 1 of frames.pvd); at rest it
// is where the file puts it, pressed it moves with the physics surface (its largest displacement within the physics
// one's, and nonzero), and it costs the run nothing else (same forces).
/// kRunScene with `visual: fine.obj`, a box of the organ's size and n x n x n/2 divisions written to `dir`.
std::string with_fine_visual(const fs::path& dir, double n) {
  MeshRecipe fine;
  fine.kind = "box";
  fine.params["size"] = {0.1, 0.1, 0.05};
  fine.params["divisions"] = {n, n, n / 2};
  save_mesh(generate_mesh(fine), dir / "fine.obj");
  return replaced(kRunScene, "  material: {shear_modulus", "  visual: fine.obj\n  material: {shear_modulus");
}

TEST_F(SceneRun, VisualMeshFollowsThePhysicsSurfaceInTheFrames) {
  const std::string with_visual = with_fine_visual(dir_, 12);
  RunOptions options;
  options.progress = false;
  options.snapshots = false;
  const Scene sv = scene(with_visual);
  ASSERT_TRUE(sv.visual.has_value());
  const SceneRunResult rv = run_scene(sv, dir_ / "visual", options);
  const SceneRunResult r = run_scene(scene(kRunScene), dir_ / "plain", options);
  EXPECT_EQ(rv.hash, r.hash);
  const std::string pvd = read_text(dir_ / "visual" / "frames.pvd");
  EXPECT_EQ(count_of(pvd, "part=\"1\""), rv.frames);
  // Largest displacement of a frame file: the "displacement" point data.
  auto max_u = [](const std::string& vtp) {
    const size_t a = vtp.find("Name=\"displacement\""), b = vtp.find("</DataArray>", a);
    std::istringstream in(vtp.substr(vtp.find('\n', a) + 1, b - vtp.find('\n', a) - 1));
    double x, y, z, m = 0;
    while (in >> x >> y >> z) m = std::max(m, std::sqrt(x * x + y * y + z * z));
    return m;
  };
  EXPECT_LE(max_u(read_text(dir_ / "visual" / "frames" / "visual_00000.vtp")), 1e-15);  // at rest (round-off)
  const double pressed_visual = max_u(read_text(dir_ / "visual" / "frames" / "visual_00030.vtp"));
  const double pressed = max_u(read_text(dir_ / "visual" / "frames" / "frame_00030.vtp"));
  EXPECT_GT(pressed_visual, 0.1 * pressed);
  EXPECT_LE(pressed_visual, pressed * (1 + 1e-9));
}

// output.mesh: visual writes the visual surface only (frames and snapshots), physics the physics surface only, both
// (the default with a visual mesh) both, the visual snapshot as snapshot_T_visual.png; the physics never changes.
TEST_F(SceneRun, OutputMeshPicksTheSurfaceOfFramesAndSnapshots) {
  const std::string with_visual = with_fine_visual(dir_, 8);
  RunOptions options;
  options.progress = false;
  const auto run = [&](const std::string& mesh) {
    const std::string text =
        mesh.empty() ? with_visual : replaced(with_visual, "output: {", "output: {mesh: " + mesh + ", ");
    return run_scene(scene(text), dir_ / (mesh.empty() ? "default" : mesh), options);
  };
  const SceneRunResult both = run(""), visual = run("visual"), physics = run("physics");
  EXPECT_EQ(visual.hash, both.hash);
  EXPECT_EQ(physics.hash, both.hash);
  const fs::path frame = fs::path("frames") / "frame_00030.vtp", shown = fs::path("frames") / "visual_00030.vtp";
  EXPECT_TRUE(fs::exists(dir_ / "default" / frame));
  EXPECT_TRUE(fs::exists(dir_ / "default" / shown));
  EXPECT_FALSE(fs::exists(dir_ / "visual" / frame));
  EXPECT_EQ(read_text(dir_ / "visual" / shown), read_text(dir_ / "default" / shown));
  EXPECT_TRUE(fs::exists(dir_ / "physics" / frame));
  EXPECT_FALSE(fs::exists(dir_ / "physics" / shown));
  EXPECT_EQ(read_text(dir_ / "physics" / frame), read_text(dir_ / "default" / frame));
  // frames.pvd: one part per surface shown, the visual one part 0 when alone.
  EXPECT_EQ(count_of(read_text(dir_ / "default" / "frames.pvd"), "part=\"1\""), both.frames);
  EXPECT_EQ(count_of(read_text(dir_ / "visual" / "frames.pvd"), "part=\"1\""), 0);
  EXPECT_EQ(count_of(read_text(dir_ / "visual" / "frames.pvd"), "visual_"), visual.frames);
  EXPECT_EQ(count_of(read_text(dir_ / "physics" / "frames.pvd"), "visual_"), 0);
  // Snapshots (when gnuplot can draw them): the visual surface's picture is not the physics one's.
  if (both.snapshots_written == 0) GTEST_SKIP() << "no snapshots here (gnuplot): " << both.warnings.back();
  EXPECT_EQ(both.snapshots_written, 2);
  EXPECT_EQ(visual.snapshots_written, 1);
  EXPECT_EQ(physics.snapshots_written, 1);
  EXPECT_EQ(read_text(dir_ / "default" / "snapshot_0.050.png"), read_text(dir_ / "physics" / "snapshot_0.050.png"));
  EXPECT_EQ(read_text(dir_ / "default" / "snapshot_0.050_visual.png"),
            read_text(dir_ / "visual" / "snapshot_0.050.png"));
  EXPECT_NE(read_text(dir_ / "visual" / "snapshot_0.050.png"), read_text(dir_ / "physics" / "snapshot_0.050.png"));
  EXPECT_FALSE(fs::exists(dir_ / "visual" / "snapshot_0.050_visual.png"));
}

}  // namespace
}  // namespace organbem
