// RunRecorder (organbem::io, no Bullet): a small record set written to a folder and read back: the CSV headers and
// rows, the VTK frames and frames.pvd, summary.json parsed by nlohmann-json equal to the values given.
#include <gtest/gtest.h>

#include "../json_support.hpp"
#include "../test_support.hpp"

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "organbem/error.hpp"
#include "organbem/run_recorder.hpp"

namespace organbem {
namespace {
namespace fs = std::filesystem;
using testing_support::csv_rows;
using testing_support::read_json;
using testing_support::read_text;
using Json = nlohmann::ordered_json;
using Rows = std::vector<std::vector<std::string>>;

class RunRecorderTest : public testing_support::FolderTest {};

/// A unit square in z = 0 (4 vertices, 2 triangles).
SurfaceMesh square() {
  SurfaceMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 0, 2, 3;
  return m;
}

/// Frame k of a made-up run: vertex v moved by (0, 0, -k (v + 1) / 1000) m, two tools.
FrameRecord frame_at(long k, Vertices& u) {
  u = Vertices::Zero(4, 3);
  for (int v = 0; v < 4; ++v) u(v, 2) = -static_cast<double>(k * (v + 1)) / 1000.0;
  FrameRecord r;
  r.step = k;
  r.t = static_cast<double>(k) / 100.0;
  r.state = k == 0 ? "rest" : "deforming";
  ToolFrame a;
  a.force = Eigen::Vector3d(0.0, 0.0, 0.5 * static_cast<double>(k));
  a.torque = Eigen::Vector3d(1e-3, -2e-3, 0.0);
  a.contact_vertices = static_cast<int>(k);
  a.position = Eigen::Vector3d(0.5, 0.5, 0.25);
  ToolFrame b;
  b.position = Eigen::Vector3d(2.0, 0.0, 1.0);
  b.orientation = Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0);
  r.tools = {a, b};
  r.traction = Vertices::Zero(4, 3);
  r.traction(1, 2) = 250.0;
  r.contact = {0, 1, 0, 0};
  return r;
}

RecorderOptions two_tools() {
  RecorderOptions o;
  o.instruments = {"probe", "jaw"};
  o.sampled_vertices = {1, 3};
  o.vtk = true;
  o.haptics = true;
  return o;
}

TEST_F(RunRecorderTest, WritesTheCsvTracesRowByRow) {
  const SurfaceMesh mesh = square();
  const fs::path out = dir_ / "out";
  {
    RunRecorder recorder(out, mesh, two_tools());
    Vertices u;
    for (long k : {0L, 2L}) recorder.frame(frame_at(k, u), u);
    recorder.haptic(0.0, Eigen::Vector3d(0.0, 0.0, 0.0));
    recorder.haptic(0.0005, Eigen::Vector3d(0.1, -0.2, 1.0 / 3.0));
    recorder.finish(SceneRunSummary{});
  }
  EXPECT_EQ(csv_rows(read_text(out / "forces.csv")),
            (Rows{{"t", "instrument", "fx", "fy", "fz", "tx", "ty", "tz", "contact_vertices", "state", "max_displacement"},
                  {"0", "probe", "0", "0", "0", "0.001", "-0.002", "0", "0", "rest", "0"},
                  {"0", "jaw", "0", "0", "0", "0", "0", "0", "0", "rest", "0"},
                  {"0.02", "probe", "0", "0", "1", "0.001", "-0.002", "0", "2", "deforming", "0.008"},
                  {"0.02", "jaw", "0", "0", "0", "0", "0", "0", "0", "deforming", "0.008"}}));
  EXPECT_EQ(csv_rows(read_text(out / "poses.csv")),
            (Rows{{"t", "instrument", "x", "y", "z", "qw", "qx", "qy", "qz"},
                  {"0", "probe", "0.5", "0.5", "0.25", "1", "0", "0", "0"},
                  {"0", "jaw", "2", "0", "1", "0", "1", "0", "0"},
                  {"0.02", "probe", "0.5", "0.5", "0.25", "1", "0", "0", "0"},
                  {"0.02", "jaw", "2", "0", "1", "0", "1", "0", "0"}}));
  EXPECT_EQ(csv_rows(read_text(out / "samples.csv")),
            (Rows{{"t", "vertex", "ux", "uy", "uz"},
                  {"0", "1", "0", "0", "-0"},
                  {"0", "3", "0", "0", "-0"},
                  {"0.02", "1", "0", "0", "-0.004"},
                  {"0.02", "3", "0", "0", "-0.008"}}));
  // 10 significant digits, as scene_run.hpp documents.
  EXPECT_EQ(csv_rows(read_text(out / "haptics.csv")),
            (Rows{{"t", "fx", "fy", "fz"}, {"0", "0", "0", "0"}, {"0.0005", "0.1", "-0.2", "0.3333333333"}}));
}

TEST_F(RunRecorderTest, FramesAndTheirCollection) {
  const SurfaceMesh mesh = square();
  const SurfaceMesh visual = square();  // a visual surface on the physics one: same displacement
  RecorderOptions options = two_tools();
  options.visual = &visual;
  const fs::path out = dir_ / "out";
  RunRecorder recorder(out, mesh, options);
  ASSERT_TRUE(recorder.writes_vtk());
  Vertices u;
  for (long k : {0L, 5L}) recorder.frame(frame_at(k, u), u);
  recorder.finish(SceneRunSummary{});
  const std::string pvd = read_text(out / "frames.pvd");
  EXPECT_EQ(pvd,
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
            "<Collection>\n"
            "  <DataSet timestep=\"0\" group=\"\" part=\"0\" file=\"frames/frame_00000.vtp\"/>\n"
            "  <DataSet timestep=\"0\" group=\"\" part=\"1\" file=\"frames/visual_00000.vtp\"/>\n"
            "  <DataSet timestep=\"0.05\" group=\"\" part=\"0\" file=\"frames/frame_00005.vtp\"/>\n"
            "  <DataSet timestep=\"0.05\" group=\"\" part=\"1\" file=\"frames/visual_00005.vtp\"/>\n"
            "</Collection>\n</VTKFile>\n");
  const std::string vtp = read_text(out / "frames" / "frame_00005.vtp");
  EXPECT_NE(vtp.find("NumberOfPoints=\"4\" NumberOfPolys=\"2\""), std::string::npos) << vtp;
  // Points at the deformed positions; the traction and contact flag of vertex 1.
  EXPECT_NE(vtp.find("format=\"ascii\">\n0 0 -0.005\n1 0 -0.01\n1 1 -0.015\n0 1 -0.02\n"), std::string::npos) << vtp;
  EXPECT_NE(vtp.find("Name=\"traction\" NumberOfComponents=\"3\" format=\"ascii\">\n0 0 0\n0 0 250\n0 0 0\n0 0 0\n"),
            std::string::npos)
      << vtp;
  EXPECT_NE(vtp.find("Name=\"contact\" format=\"ascii\">\n0\n1\n0\n0\n"), std::string::npos) << vtp;
  // The visual frame: the same points, no contact fields.
  const std::string shown = read_text(out / "frames" / "visual_00005.vtp");
  EXPECT_NE(shown.find("format=\"ascii\">\n0 0 -0.005\n1 0 -0.01\n1 1 -0.015\n0 1 -0.02\n"), std::string::npos)
      << shown;
  EXPECT_NE(shown.find("Name=\"contact\" format=\"ascii\">\n0\n0\n0\n0\n"), std::string::npos) << shown;
}

TEST_F(RunRecorderTest, WithoutVtkNoFramesAndNoHapticsFile) {
  const SurfaceMesh mesh = square();
  RecorderOptions options = two_tools();
  options.vtk = false;
  options.haptics = false;
  const fs::path out = dir_ / "out";
  RunRecorder recorder(out, mesh, options);
  EXPECT_FALSE(recorder.writes_vtk());
  Vertices u;
  recorder.frame(frame_at(1, u), u);
  recorder.haptic(0.0, Eigen::Vector3d::Ones());  // ignored
  recorder.finish(SceneRunSummary{});
  EXPECT_FALSE(fs::exists(out / "frames"));
  EXPECT_FALSE(fs::exists(out / "frames.pvd"));
  EXPECT_FALSE(fs::exists(out / "haptics.csv"));
  EXPECT_EQ(csv_rows(read_text(out / "forces.csv")).size(), 3u);
}

// A folder used before: the files of the earlier run go, anything else stays.
TEST_F(RunRecorderTest, ClearsWhatAnEarlierRunLeft) {
  for (const char* name : {"out/summary.json", "out/forces.csv", "out/haptics.csv", "out/frames.pvd",
                           "out/frames/frame_00099.vtp", "out/snapshot_0.500.png"})
    write(name, "old");
  write("out/notes.txt", "mine");
  write("out/snapshot_notes.txt", "mine too");
  const SurfaceMesh mesh = square();
  RecorderOptions options = two_tools();
  options.vtk = false;
  options.haptics = false;
  RunRecorder recorder(dir_ / "out", mesh, options);
  for (const char* name : {"summary.json", "haptics.csv", "frames.pvd", "frames", "snapshot_0.500.png"})
    EXPECT_FALSE(fs::exists(dir_ / "out" / name)) << name;
  recorder.finish(SceneRunSummary{});
  EXPECT_EQ(read_text(dir_ / "out" / "forces.csv"), "t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement\n");
  EXPECT_EQ(read_text(dir_ / "out" / "notes.txt"), "mine");
  EXPECT_EQ(read_text(dir_ / "out" / "snapshot_notes.txt"), "mine too");
}

TEST_F(RunRecorderTest, AnOutputFolderThatIsAFileIsRefused) {
  write("taken", "a file");
  const SurfaceMesh mesh = square();
  EXPECT_THROW(RunRecorder(dir_ / "taken", mesh, two_tools()), fs::filesystem_error);
  write("out/forces.csv/x", "a folder where forces.csv goes");
  try {
    RunRecorder recorder(dir_ / "out", mesh, two_tools());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), (dir_ / "out" / "forces.csv").string() + ": cannot open for writing");
  }
}

SceneRunSummary some_summary() {
  SceneRunSummary s;
  s.scene = "scenes/\"odd\".yaml";
  s.mesh_source = "generate: box";
  s.vertices = 66;
  s.triangles = 128;
  s.dt = 0.001;
  s.substeps = 4;
  s.duration = 0.1 + 0.2;  // 0.30000000000000004: needs 17 digits
  s.steps = 1200;
  s.frames = 31;
  s.model_seconds = 1.0 / 3.0;
  s.model_from_cache = true;
  s.cache_note = "loaded";
  s.run_seconds = 5e-324;  // the smallest subnormal
  s.timings = {{"collision", {1200, 1.25e-6, 3.5e-6}}, {"haptic_query", {601, 2e-7, std::nextafter(4e-7, 1.0)}}};
  s.events = {"jaw grasp at t = 0.2 s: 12 vertices"};
  s.states_visited = {"rest", "deforming", "rest"};
  s.transitions = {{0.05, OrganPhase::kRest, OrganPhase::kDeforming, "contact"},
                   {0.25, OrganPhase::kDeforming, OrganPhase::kRest, "settled"}};
  s.warnings = {{"contact_not_converged", 0}, {"constraints_dropped", 7}};
  s.messages = {"caf\xc3\xa9 \"quoted\"\n", "bad byte \xff"};
  s.instruments = {{"probe", 1.7976931348623157e308, Eigen::Vector3d(0.1, -0.2, 1e-300)}};
  s.equilibrium_residual = std::numeric_limits<double>::quiet_NaN();
  s.final_max_displacement = 0.0123456789012345678;
  s.hash = "0123456789abcdef";
  s.final_hash = "fedcba9876543210";
  return s;
}

// summary.json read back by nlohmann-json equals the values given: keys in order, nesting, doubles to the bit (17
// significant digits where needed), UTF-8 kept, an invalid byte as U+FFFD, NaN as null.
TEST_F(RunRecorderTest, SummaryJsonReadsBackToTheValuesGiven) {
  const SurfaceMesh mesh = square();
  const SceneRunSummary s = some_summary();
  {
    RunRecorder recorder(dir_ / "out", mesh, two_tools());
    recorder.finish(s);
  }
  const fs::path file = dir_ / "out" / "summary.json";
  const std::string text = read_text(file);
  const Json j = read_json(file);
  using Keys = std::vector<std::string>;
  EXPECT_EQ(testing_support::keys_of(j),
            (Keys{"scene", "mesh_source", "vertices", "triangles", "dt", "substeps", "duration", "steps", "frames",
                  "model_seconds", "model_from_cache", "cache_note", "run_seconds", "timings", "timings_note", "events",
                  "states_visited", "transitions", "warnings", "messages", "instruments", "equilibrium_residual",
                  "final_max_displacement", "hash", "final_hash"}));
  EXPECT_EQ(j["scene"], s.scene);
  EXPECT_EQ(j["mesh_source"], s.mesh_source);
  EXPECT_EQ(j["vertices"], 66);
  EXPECT_EQ(j["triangles"], 128);
  EXPECT_EQ(j["dt"].get<double>(), 0.001);
  EXPECT_EQ(j["substeps"], 4);
  EXPECT_EQ(j["duration"].get<double>(), 0.1 + 0.2);
  EXPECT_NE(text.find("\"duration\": 0.30000000000000004"), std::string::npos) << text;
  EXPECT_EQ(j["steps"], 1200);
  EXPECT_EQ(j["frames"], 31);
  EXPECT_EQ(j["model_seconds"].get<double>(), 1.0 / 3.0);
  EXPECT_EQ(j["model_from_cache"], true);
  EXPECT_EQ(j["cache_note"], "loaded");
  EXPECT_EQ(j["run_seconds"].get<double>(), 5e-324);
  EXPECT_EQ(testing_support::keys_of(j["timings"]), (Keys{"collision", "haptic_query"}));
  EXPECT_EQ(testing_support::keys_of(j["timings"]["collision"]), (Keys{"samples", "median_s", "p99_s"}));
  EXPECT_EQ(j["timings"]["collision"]["samples"], 1200);
  EXPECT_EQ(j["timings"]["collision"]["median_s"].get<double>(), 1.25e-6);
  EXPECT_EQ(j["timings"]["haptic_query"]["p99_s"].get<double>(), std::nextafter(4e-7, 1.0));
  EXPECT_TRUE(j["timings_note"].is_string());
  EXPECT_EQ(j["events"], Json::array({"jaw grasp at t = 0.2 s: 12 vertices"}));
  EXPECT_EQ(j["states_visited"], Json::array({"rest", "deforming", "rest"}));
  ASSERT_EQ(j["transitions"].size(), 2u);
  EXPECT_EQ(j["transitions"][0], (Json{{"time", 0.05}, {"from", "rest"}, {"to", "deforming"}, {"cause", "contact"}}));
  EXPECT_EQ(j["transitions"][1]["cause"], "settled");
  EXPECT_EQ(j["warnings"], (Json{{"contact_not_converged", 0}, {"constraints_dropped", 7}}));
  EXPECT_EQ(j["messages"], Json::array({"caf\xc3\xa9 \"quoted\"\n", "bad byte \xef\xbf\xbd"}));
  ASSERT_EQ(j["instruments"].size(), 1u);
  EXPECT_EQ(j["instruments"][0]["name"], "probe");
  EXPECT_EQ(j["instruments"][0]["peak_force"].get<double>(), 1.7976931348623157e308);
  EXPECT_EQ(j["instruments"][0]["final_position"].get<std::vector<double>>(), (std::vector<double>{0.1, -0.2, 1e-300}));
  EXPECT_TRUE(j["equilibrium_residual"].is_null());  // NaN: JSON has none
  EXPECT_EQ(j["final_max_displacement"].get<double>(), 0.0123456789012345678);
  EXPECT_EQ(j["hash"], "0123456789abcdef");
  EXPECT_EQ(j["final_hash"], "fedcba9876543210");
  EXPECT_EQ(text.back(), '\n');
}

// Every double reads back to its bits (nlohmann's shortest round-trip digits), over many magnitudes.
TEST_F(RunRecorderTest, SummaryDoublesRoundTrip) {
  const SurfaceMesh mesh = square();
  SceneRunSummary s;
  std::vector<double> values;
  double x = 0.7071067811865476;
  for (int i = 0; i < 400; ++i) {
    x = std::fmod(x * 3.987654321 + 0.123456789, 1.0);
    values.push_back(std::ldexp(x + 0.5, i * 5 - 1000) * (i % 2 ? -1.0 : 1.0));
  }
  for (double v : values) s.transitions.push_back({v, OrganPhase::kRest, OrganPhase::kRest, ""});
  {
    RunRecorder recorder(dir_ / "out", mesh, two_tools());
    recorder.finish(s);
  }
  const Json j = read_json(dir_ / "out" / "summary.json");
  ASSERT_EQ(j["transitions"].size(), values.size());
  for (std::size_t i = 0; i < values.size(); ++i)
    EXPECT_EQ(j["transitions"][i]["time"].get<double>(), values[i]) << i;
}

TEST_F(RunRecorderTest, SnapshotNamesItsTimeOrSaysWhyNot) {
  const SurfaceMesh mesh = square();
  RunRecorder recorder(dir_ / "out", mesh, two_tools());
  Vertices u;
  frame_at(3, u);
  const std::string warning = recorder.snapshot(0.05, 0.0501, u, {{"probe", Eigen::Vector3d(0.5, 0.5, 0.1)}});
  if (warning.empty()) {
    EXPECT_TRUE(fs::exists(dir_ / "out" / "snapshot_0.050.png"));
  } else {  // gnuplot missing or failing
    EXPECT_EQ(warning.rfind("snapshot at t = 0.050 s skipped: ", 0), 0u) << warning;
  }
}

}  // namespace
}  // namespace organbem
