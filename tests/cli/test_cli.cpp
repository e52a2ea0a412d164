// The `organbem` command line, run as a process: help, mesh, check-mesh, solve, run, and error exit codes.
#include <gtest/gtest.h>

#include "../json_support.hpp"
#include "../test_support.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {
namespace fs = std::filesystem;

using organbem::testing_support::read_text;
using organbem::testing_support::replaced;

std::string quoted(const fs::path& path) { return "'" + path.string() + "'"; }

using organbem::testing_support::kTinyBoxScene;
const std::string kTinyScene = kTinyBoxScene;

class Cli : public organbem::testing_support::FolderTest {
 protected:

  /// Runs `organbem ARGS` (shell syntax) in `cwd` (default: the test folder); returns the exit code.
  int run(const std::string& args, const std::string& env = "", const fs::path& cwd = {}) {
    const std::string command = "cd " + quoted(cwd.empty() ? dir_ : cwd) + " && " + env + " " +
                                quoted(ORGANBEM_CLI) + " " + args + " >" + quoted(dir_ / "stdout.txt") + " 2>" +
                                quoted(dir_ / "stderr.txt");
    const int status = std::system(command.c_str());
    out_ = read_text(dir_ / "stdout.txt");
    err_ = read_text(dir_ / "stderr.txt");
    if (status == -1 || !WIFEXITED(status)) return -1;  // killed (a crash is a failure)
    return WEXITSTATUS(status);
  }


  std::string out_;
  std::string err_;
};

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

int count_lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n' ? 1 : 0;
  return n;
}

TEST_F(Cli, HelpTexts) {
  EXPECT_EQ(run("--help"), 0);
  EXPECT_TRUE(contains(out_, "solve SCENE")) << out_;
  EXPECT_TRUE(contains(out_, "check-mesh FILE")) << out_;
  for (const char* command : {"solve", "run", "check-mesh", "prepare-mesh", "mesh"}) {
    EXPECT_EQ(run(std::string(command) + " --help"), 0) << command;
    EXPECT_TRUE(contains(out_, std::string("usage: organbem ") + command)) << out_;
  }
  EXPECT_TRUE(contains(out_, "box:")) << out_;  // `mesh --help` lists the generator kinds
  EXPECT_EQ(run("mesh box --help"), 0);
  EXPECT_TRUE(contains(out_, "divisions")) << out_;
}

TEST_F(Cli, WrongCommandLines) {
  EXPECT_EQ(run(""), 2);
  EXPECT_EQ(run("frobnicate"), 2);
  EXPECT_EQ(err_, "organbem: unknown command 'frobnicate' (see organbem --help)\n");
  EXPECT_EQ(run("solve"), 2);
  EXPECT_EQ(err_, "organbem solve: missing SCENE (see organbem solve --help)\n");
  EXPECT_EQ(run("solve a.yaml --fast"), 2);
  EXPECT_EQ(err_, "organbem solve: unknown option '--fast' (see organbem solve --help)\n");
  EXPECT_EQ(run("mesh box --size 0.1,abc --out box.obj"), 2);
  EXPECT_EQ(err_, "organbem mesh: --size: expected a number, got 'abc' (see organbem mesh --help)\n");
  EXPECT_EQ(run("mesh box"), 2);
  EXPECT_EQ(run("check-mesh"), 2);
}

TEST_F(Cli, MeshThenCheckMesh) {
  ASSERT_EQ(run("mesh box --size 0.1,0.1,0.05 --divisions=4,4,2 --out box.obj"), 0) << err_;
  EXPECT_TRUE(contains(out_, "66 vertices, 128 triangles")) << out_;
  ASSERT_TRUE(fs::exists(dir_ / "box.obj"));

  EXPECT_EQ(run("check-mesh box.obj"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "verdict: OK\n")) << out_;
  EXPECT_TRUE(contains(out_, "vertices: 66\n")) << out_;
  EXPECT_TRUE(contains(out_, "triangles: 128\n")) << out_;
  EXPECT_TRUE(contains(out_, "shells: 1\n")) << out_;
  EXPECT_TRUE(contains(out_, "self-intersecting pairs: 0\n")) << out_;
  EXPECT_TRUE(contains(out_, "volume: 0.0005 m^3\n")) << out_;
  EXPECT_EQ(run("check-mesh box.obj --scale 1000"), 0);
  EXPECT_TRUE(contains(out_, "volume: 500000 m^3\n")) << out_;

  EXPECT_EQ(run("mesh no_such_kind --out x.obj"), 1);
  EXPECT_FALSE(err_.empty());
  EXPECT_EQ(run("check-mesh missing.obj"), 1);
  EXPECT_FALSE(err_.empty());
}

// `organbem report --quick`: the contact-rate section's incremental solve keeps the active set of the from-scratch
// reference on every compared step (ContactSolver equals solve_contact, issue 9), at each contact size.
TEST_F(Cli, ReportHasTheContactRateSectionAndItsIncrementalSolveMatchesTheReference) {
  ASSERT_EQ(run("report --quick --out rep"), 0) << err_;
  const std::string md = read_text(dir_ / "rep" / "report.md");
  ASSERT_TRUE(contains(md, "## Contact step against contact vertices")) << md;
  for (const char* k : {"| 20 | ", "| 100 | ", "| 250 | "}) {
    const size_t at = md.find(std::string("\n") + k, md.find("## Contact step"));
    ASSERT_NE(at, std::string::npos) << k << "\n" << md;
    const std::string row = md.substr(at + 1, md.find('\n', at + 1) - at - 1);
    EXPECT_TRUE(row.ends_with("| 0 |")) << row;  // reference active-set mismatches
  }
  EXPECT_TRUE(fs::exists(dir_ / "rep" / "contact_vs_k.dat"));
}

// `organbem report --scaling` (issue 14): each build in its own process, which reports its own peak; the table has
// both solvers at 1962 vertices, each peak at least its system matrix: dense 8 n^2 bytes of A (5886 unknowns:
// 264 MiB), compressed its eps = 1e-8 H-matrix (236 MB, organbem_bench_hmatrix's hmatrix_MB at 1962 vertices).
TEST_F(Cli, ReportScalingBuildsEachSolverInItsOwnProcess) {
  for (const std::string bad : {"100", "+5000", "60000", "2e4"}) {
    EXPECT_EQ(run("report --scaling " + bad + " --out rep"), 2);
    EXPECT_EQ(err_, "organbem report: --scaling: expected a vertex count from 1962 to 50412 (the largest size it "
                    "builds), got '" + bad + "'\n");
  }
  EXPECT_EQ(run("report --out rep --scaling"), 2);
  EXPECT_EQ(err_, "organbem report: --scaling: expected a vertex count from 1962 to 50412 (the largest size it "
                  "builds), got ''\n");
  EXPECT_EQ(run("report --build-child dense 6abc"), 2);
  EXPECT_EQ(err_, "organbem report --build-child: frequency must be a whole number from 2 to 100, got '6abc'\n");
  EXPECT_EQ(run("report --only-scaling --out rep"), 2);
  EXPECT_TRUE(contains(err_, "organbem report: --only-scaling needs --scaling MAX_VERTICES\n")) << err_;
  EXPECT_EQ(run("report --build-child sparse 6"), 2);
  EXPECT_EQ(err_, "organbem report --build-child: unknown solver 'sparse'\n");
  ASSERT_EQ(run("report --scaling 1962 --only-scaling --out rep"), 0) << err_;
  const std::string md = read_text(dir_ / "rep" / "report.md");
  ASSERT_TRUE(contains(md, "## Precompute against size: dense and compressed BEM")) << md;
  for (const std::string solver : {"dense", "compressed"}) {
    const size_t at = md.find("\n| 1962 | " + solver + " | ");
    ASSERT_NE(at, std::string::npos) << solver << "\n" << md;
    std::istringstream row(md.substr(at + 1, md.find('\n', at + 1) - at - 1));
    std::string cell;
    std::vector<std::string> cells;
    while (std::getline(row, cell, '|')) cells.push_back(cell);
    ASSERT_EQ(cells.size(), 8u) << md;  // "", vertices, solver, build, assembly, factor, columns, peak
    const double build = std::stod(cells[3]), peak = std::stod(cells[7]);
    EXPECT_GT(build, 0.0);
    EXPECT_GT(peak, solver == "dense" ? 8.0 * 5886 * 5886 / (1024.0 * 1024.0) : 200.0) << md;
  }
  EXPECT_TRUE(fs::exists(dir_ / "rep" / "scaling.dat"));
  EXPECT_FALSE(fs::exists(dir_ / "rep" / "scaling_child.out"));
}

TEST_F(Cli, CheckMeshRejectsAnOpenMesh) {
  // A tetrahedron with one face missing.
  write("open.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n");
  EXPECT_EQ(run("check-mesh open.obj"), 1);
  EXPECT_TRUE(contains(out_, "verdict: INVALID\n")) << out_;
  EXPECT_TRUE(contains(out_, "error: ")) << out_;
}

// Issue 11, class 8: crossing triangles are an error for check-mesh, solve and run unless allowed.
TEST_F(Cli, SelfIntersectingMeshIsAnErrorUnlessAllowed) {
  write("crossed.obj", organbem::testing_support::kCrossedBoxesObj);
  const std::string example =
      "triangle 4 (vertices 0 (-0.03, -0.01, 0), 1 (0.03, -0.01, 0), 5 (0.03, -0.01, 0.02)) crosses triangle 12 "
      "(vertices 8 (-0.01, -0.03, 0.005), 10 (-0.01, 0.03, 0.005), 11 (0.01, 0.03, 0.005))";
  const std::string pairs =
      "20 pairs of triangles intersect each other (4/12, 4/13, 4/21, 4/22, 4/23, 5/14, 5/15, 5/20, 5/21, 5/23, ...)";
  EXPECT_EQ(run("check-mesh crossed.obj"), 1) << out_ << err_;
  EXPECT_TRUE(contains(out_, "verdict: INVALID\n")) << out_;
  EXPECT_TRUE(contains(out_, "\nerror: " + pairs + ", e.g. " + example +
                                 "; solve and run refuse a self-intersecting mesh unless the scene sets "
                                 "organ.allow_self_intersection: true (here: --allow-self-intersection)\n"))
      << out_;
  EXPECT_TRUE(contains(out_, "self-intersecting pairs: 20\n")) << out_;
  EXPECT_EQ(run("check-mesh crossed.obj --allow-self-intersection"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "verdict: OK\n")) << out_;
  EXPECT_TRUE(contains(out_, "\nwarning: " + pairs + " (allowed by --allow-self-intersection)\n")) << out_;
  EXPECT_FALSE(contains(out_, "error: ")) << out_;

  const std::string refused = "scene.yaml:2:9: organ.mesh: crossed.obj: the surface intersects itself: 20 pairs of "
                              "triangles cross, e.g. " + example +
                              "; repair the mesh (organbem check-mesh lists the pairs) or set "
                              "organ.allow_self_intersection: true to solve it anyway\n";
  write("scene.yaml", organbem::testing_support::kCrossedBoxesScene);
  EXPECT_EQ(run("solve scene.yaml --out results"), 1) << out_ << err_;
  EXPECT_EQ(err_, refused);
  EXPECT_FALSE(fs::exists(dir_ / "results"));
  EXPECT_EQ(run("run scene.yaml --out results"), 1) << out_ << err_;
  EXPECT_EQ(err_, refused);

  write("scene.yaml", replaced(organbem::testing_support::kCrossedBoxesScene, "  material:",
                               "  allow_self_intersection: true\n  material:"));
  ASSERT_EQ(run("solve scene.yaml --out results"), 0) << out_ << err_;
  EXPECT_EQ(err_, "warning: " + pairs + "\n");
  EXPECT_TRUE(contains(read_text(dir_ / "results" / "summary.json"), pairs)) << read_text(dir_ / "results" / "summary.json");
}

TEST_F(Cli, SolveWritesResults) {
  write("scene.yaml", kTinyScene);
  ASSERT_EQ(run("solve scene.yaml --out results"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "66 vertices, 128 triangles")) << out_;
  EXPECT_TRUE(contains(out_, "load 'patch'")) << out_;
  EXPECT_TRUE(contains(out_, "residual")) << out_;
  for (const char* load : {"patch", "squeeze"}) {
    const fs::path csv = dir_ / "results" / load / "displacement.csv";
    ASSERT_TRUE(fs::exists(csv)) << csv;
    const std::string text = read_text(csv);
    EXPECT_EQ(text.substr(0, text.find('\n')), "vertex,x,y,z,ux,uy,uz,tx,ty,tz");
    EXPECT_EQ(count_lines(text), 67);
    const std::string vtp = read_text(dir_ / "results" / load / "result.vtp");
    EXPECT_TRUE(contains(vtp, "NumberOfPoints=\"66\"")) << load;
    EXPECT_TRUE(contains(vtp, "NumberOfPolys=\"128\"")) << load;
  }
  const std::string summary = read_text(dir_ / "results" / "summary.json");
  EXPECT_TRUE(contains(summary, "\"residual\"")) << summary;
  EXPECT_TRUE(contains(summary, "\"applied_force\"")) << summary;
  EXPECT_TRUE(contains(summary, "\"solver\": \"direct\"")) << summary;
  EXPECT_TRUE(contains(summary, "\"vertices\": 66")) << summary;

  ASSERT_EQ(run("solve scene.yaml --out basis --basis"), 0) << out_ << err_;
  EXPECT_TRUE(contains(read_text(dir_ / "basis" / "summary.json"), "\"solver\": \"basis\""));
  EXPECT_EQ(count_lines(read_text(dir_ / "basis" / "patch" / "displacement.csv")), 67);
}

// The precompute progress (issue 12 §4) goes to stderr: plain lines when it is not a terminal, one per phase shown
// and its end; none with --quiet. ORGANBEM_PROGRESS_AFTER=0 shows the tiny scene's phases (each well under the 1 s
// a phase must last by default).
TEST_F(Cli, PrecomputeProgressIsPlainLinesOffATerminalAndNothingWhenQuiet) {
  write("scene.yaml", kTinyScene);
  ASSERT_EQ(run("solve scene.yaml --out shown --no-png", "ORGANBEM_PROGRESS_AFTER=0"), 0) << out_ << err_;
  for (const char* phase : {"assembly", "factorisation", "basis"}) {
    EXPECT_TRUE(contains(err_, std::string("precompute: ") + phase + " done: ")) << err_;
    EXPECT_TRUE(contains(err_, std::string("precompute: ") + phase + " ")) << err_;
  }
  EXPECT_TRUE(contains(err_, "precompute: assembly done: 86 rows in ")) << err_;  // collocation points
  EXPECT_FALSE(contains(err_, "\r")) << err_;
  EXPECT_FALSE(contains(out_, "precompute:")) << out_;
  ASSERT_EQ(run("solve scene.yaml --out quiet --no-png --quiet", "ORGANBEM_PROGRESS_AFTER=0"), 0) << out_ << err_;
  EXPECT_EQ(err_, "");
  EXPECT_TRUE(contains(out_, "load 'patch'")) << out_;
  ASSERT_EQ(run("solve scene.yaml --out default --no-png"), 0) << out_ << err_;
  EXPECT_EQ(err_, "");  // every phase is shorter than 1 s
  // `run` the same way.
  write("probe.yaml", organbem::testing_support::kTinyProbeScene);
  ASSERT_EQ(run("run probe.yaml --out run_shown", "ORGANBEM_PROGRESS_AFTER=0"), 0) << out_ << err_;
  EXPECT_TRUE(contains(err_, "precompute: basis done: ")) << err_;
  ASSERT_EQ(run("run probe.yaml --out run_quiet --quiet", "ORGANBEM_PROGRESS_AFTER=0"), 0) << out_ << err_;
  EXPECT_EQ(err_, "");
}

TEST_F(Cli, SolveUsesTheCache) {
  write("scene.yaml", std::string(kTinyScene) + "cache: true\n");
  ASSERT_EQ(run("solve scene.yaml --out first"), 0) << out_ << err_;
  EXPECT_TRUE(fs::exists(dir_ / "scene.obemcache"));
  ASSERT_EQ(run("solve scene.yaml --out second"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "model: loaded from")) << out_;
  EXPECT_TRUE(contains(read_text(dir_ / "second" / "summary.json"), "\"from_cache\": true"));
}

TEST_F(Cli, BadSceneFailsWithALocation) {
  std::string text = kTinyScene;
  text = replaced(text, "shear_modulus: 1.0e4", "shear_modulus: soft");
  write("bad.yaml", text);
  EXPECT_EQ(run("solve bad.yaml --out results"), 1);
  EXPECT_EQ(err_, "bad.yaml:3:29: organ.material.shear_modulus: expected a number, got 'soft'\n");
  EXPECT_FALSE(fs::exists(dir_ / "results"));
  EXPECT_EQ(run("solve missing.yaml"), 1);
  EXPECT_EQ(err_, "missing.yaml: cannot open the scene file\n");
}

TEST_F(Cli, RunFindsTheDemoSceneThroughTheEnvironment) {
  const fs::path scenes = dir_ / "myscenes";
  write("myscenes/kidney_static.yaml", kTinyScene);
  const fs::path work = dir_ / "work";
  fs::create_directories(work);
  ASSERT_EQ(run("run", "ORGANBEM_SCENES=" + quoted(scenes), work), 0) << out_ << err_;
  EXPECT_TRUE(fs::exists(work / "out" / "kidney_static" / "summary.json"));
  EXPECT_TRUE(fs::exists(work / "out" / "kidney_static" / "patch" / "result.vtp"));
}

// --- issue 11: under-constrained and overflowing scenes, an unusable cache ---------------------------------------

/// Names of the entries under `dir` (recursively) that look like a cache temporary.
std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().filename().string().find(".tmp") != std::string::npos) found.push_back(e.path().string());
  return found;
}

TEST_F(Cli, HostileScenesFailBeforeWritingResults) {
  const struct {
    const char* from;
    const char* to;
    const char* error;
  } cases[] = {
      {"max: [1, 1, 0.0005]", "max: [-0.049, -0.049, 0.0005]",
       "organ.fixed: shell 1 of 1 (66 vertices from vertex 0) is held only at the point (-0.05, -0.05, 0) (1 fixed "
       "vertex): the three rotations about it are free; fix at least three non-collinear vertices of it\n"},
      {"max: [1, 1, 0.0005]", "max: [1, -0.049, 0.0005]",
       "organ.fixed: shell 1 of 1 (66 vertices from vertex 0) is held at 5 collinear fixed vertices: the rotation "
       "about the axis through (0, -0.05, 0) along (1, 0, 0) is free; fix a vertex off that line\n"},
      {"pressure: 500", "pressure: 1.7e308",
       "loads.squeeze: a traction of 1.7e+308 Pa on an organ of area 0.04 m^2 gives forces above 1e300 N (out of "
       "the range of doubles)\n"},
      {"shear_modulus: 1.0e4", "shear_modulus: 1.0e-305",
       "organ.material.shear_modulus: must be between 1e-300 and 1e300 Pa, so that tractions divided by it stay "
       "finite (got 1e-305)\n"},
  };
  for (const auto& c : cases) {
    write("scene.yaml", replaced(kTinyScene, c.from, c.to));
    EXPECT_EQ(run("solve scene.yaml --out results"), 1) << c.to;
    EXPECT_EQ(err_, c.error);
    EXPECT_FALSE(fs::exists(dir_ / "results")) << c.to;
  }
}

TEST_F(Cli, ACacheThatCannotBeWrittenIsAWarning) {
  write("scene.yaml", std::string(kTinyScene) + "cache: cachedir\n");
  fs::create_directories(dir_ / "cachedir");
  ASSERT_EQ(run("solve scene.yaml --out results"), 0) << out_ << err_;
  const std::string reason =
      "cachedir: cannot write the model cache: cannot move the temporary file into place (Is a directory)";
  EXPECT_EQ(err_, "warning: " + reason + " (the model is used without it)\n");
  EXPECT_TRUE(contains(out_, "cache: built (the cache path is a directory), cache not written: " + reason + "\n"))
      << out_;
  EXPECT_TRUE(fs::exists(dir_ / "results" / "patch" / "displacement.csv"));
  EXPECT_TRUE(contains(read_text(dir_ / "results" / "summary.json"), reason));
  EXPECT_EQ(temporaries(dir_), std::vector<std::string>{});
  EXPECT_TRUE(fs::is_empty(dir_ / "cachedir"));
}

TEST_F(Cli, TwoSolvesSharingACacheBothSucceed) {
  // A smoke test across processes (the thread test in test_model_cache.cpp is the one that overlaps every time).
  write("scene.yaml", std::string(kTinyScene) + "cache: true\n");
  for (int round = 0; round < 3; ++round) {
    fs::remove(dir_ / "scene.obemcache");
    // Both start before either has written the cache: both build it and write it at nearly the same moment.
    const std::string cli = quoted(ORGANBEM_CLI);
    const std::string script = "cd " + quoted(dir_) + " && (" + cli + " solve scene.yaml --out a >a.out 2>a.err & " +
                               "p1=$!; " + cli + " solve scene.yaml --out b >b.out 2>b.err & p2=$!; " +
                               "wait $p1; r1=$?; wait $p2; r2=$?; exit $((r1 * 16 + r2)))";
    const int status = std::system(script.c_str());
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0) << read_text(dir_ / "a.err") << read_text(dir_ / "b.err");
    EXPECT_EQ(read_text(dir_ / "a.err") + read_text(dir_ / "b.err"), "");
    EXPECT_EQ(temporaries(dir_), std::vector<std::string>{});
  }
  ASSERT_EQ(run("solve scene.yaml --out c"), 0) << err_;
  EXPECT_TRUE(contains(out_, "model: loaded from")) << out_;
}

// --- scripted instrument scenes ----------------------------------------------------------------------------------

// The tiny box with a 10 mm probe pressing 3 mm into its top and leaving; the organ restores to rest.
const char* const kProbeScene = organbem::testing_support::kTinyProbeScene;

TEST_F(Cli, RunSimulatesAnInstrumentScene) {
  write("scene.yaml", kProbeScene);
  ASSERT_EQ(run("run scene.yaml --out results"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "states: rest -> deforming -> restoring -> rest\n")) << out_;
  EXPECT_TRUE(contains(out_, "peak force 'probe': ")) << out_;
  EXPECT_TRUE(contains(out_, "timings (median / p99 per step): collision ")) << out_;
  EXPECT_TRUE(contains(out_, "hash: ")) << out_;
  EXPECT_EQ(err_, "");  // no progress bar when stderr is not a terminal
  const std::string csv = read_text(dir_ / "results" / "forces.csv");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement");
  EXPECT_EQ(count_lines(csv), 17);
  EXPECT_TRUE(fs::exists(dir_ / "results" / "frames.pvd"));
  EXPECT_TRUE(fs::exists(dir_ / "results" / "frames" / "frame_00150.vtp"));
  EXPECT_TRUE(contains(read_text(dir_ / "results" / "summary.json"), "\"hash\": \""));
  // Same hash on a second run.
  const std::string hash = out_.substr(out_.find("hash: "), 23);
  ASSERT_EQ(run("run scene.yaml --out again"), 0) << err_;
  EXPECT_TRUE(contains(out_, hash)) << out_;
  // `solve` on the same scene solves its (absent) static loads only.
  ASSERT_EQ(run("solve scene.yaml --out static"), 0) << err_;
  EXPECT_TRUE(contains(out_, "no load cases")) << out_;
}

TEST_F(Cli, RunRejectsBadScenesWithTheirLocation) {
  std::string text = kProbeScene;
  text = replaced(text, "motion: kinematic", "motion: {dynamic: {mass: 0.05}}");
  write("scene.yaml", text);  // a dynamic instrument only takes its start pose from the script
  EXPECT_EQ(run("run scene.yaml --out results"), 1);
  EXPECT_TRUE(contains(err_, "scene.yaml:12:")) << err_;
  EXPECT_TRUE(contains(err_, "only the first key may give a pose (its start)\n")) << err_;
  text = kProbeScene;
  text = replaced(text, "dt: 0.002", "dt: -1");
  write("bad.yaml", text);
  EXPECT_EQ(run("run bad.yaml --out results"), 1);
  EXPECT_EQ(err_, "bad.yaml:15:18: simulation.dt: must be > 0 s, got '-1'\n");
}

TEST_F(Cli, RunWritesOneFolderPerVariant) {
  write("scene.yaml", kProbeScene + std::string("variants: [{name: soft, material: {shear_modulus: 5.0e3}}, "
                                                "{name: stiff, material: {shear_modulus: 2.0e4}}]\n"));
  ASSERT_EQ(run("run scene.yaml --out results"), 0) << out_ << err_;
  EXPECT_TRUE(fs::exists(dir_ / "results" / "soft" / "forces.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "results" / "stiff" / "forces.csv"));
  EXPECT_TRUE(contains(out_, "variant 'soft': shear modulus 5000 Pa")) << out_;
  // Same motion, four times the modulus: four times the peak force (linear elasticity, same active set).
  const auto peak = [&](const std::string& name) {
    double p = 0;
    for (const auto& row : organbem::testing_support::csv_rows(organbem::testing_support::read_text(dir_ / "results" / name / "forces.csv")))
      if (row.size() > 4 && row[0] != "t") p = std::max(p, std::abs(std::stod(row[4])));
    return p;
  };
  EXPECT_NEAR(peak("stiff") / peak("soft"), 4.0, 1e-6);
}

// `organs:` (here the probe scene's box, and a small sphere the probe never reaches): a folder per organ, one
// summary.json, the states per organ; `solve` refuses it (static loads are for one organ).
TEST_F(Cli, RunWritesOneFolderPerOrgan) {
  const std::string organs = replaced(
      replaced(replaced(kProbeScene, "organ:\n  mesh:", "organs:\n  - name: box\n    mesh:"), "  material:",
               "    material:"),
      "  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]\n",
      "    fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]\n"
      "  - name: ball\n    mesh: {generate: icosphere, radius: 0.01, center: [0.2, 0, 0.01], subdivisions: 1}\n"
      "    material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}\n"
      "    fixed: {half_space: {point: [0, 0, 0.002], normal: [0, 0, -1]}}\n");
  const std::string haptics = "haptics: {instrument: probe, rate_hz: 1000}\n";  // each organ's force: its haptics.csv
  write("scene.yaml", organs + haptics);
  ASSERT_EQ(run("run scene.yaml --out results"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "organ 'box': mesh: generate: box: 66 vertices, 128 triangles\n")) << out_;
  EXPECT_TRUE(contains(out_, "organ 'ball': mesh: generate: icosphere: 42 vertices, 80 triangles\n")) << out_;
  EXPECT_TRUE(contains(out_, "organ 'box':\n  states: rest -> deforming -> restoring -> rest\n")) << out_;
  EXPECT_TRUE(contains(out_, "organ 'ball':\n  states: rest\n")) << out_;
  for (const char* organ : {"box", "ball"}) {
    EXPECT_TRUE(fs::exists(dir_ / "results" / organ / "forces.csv")) << organ;
    EXPECT_TRUE(fs::exists(dir_ / "results" / organ / "frames.pvd")) << organ;
    EXPECT_TRUE(fs::exists(dir_ / "results" / organ / "haptics.csv")) << organ;
  }
  EXPECT_FALSE(fs::exists(dir_ / "results" / "forces.csv"));
  EXPECT_TRUE(contains(read_text(dir_ / "results" / "summary.json"), "\"organs\": [")) << out_;
  // The box's traces are the one-organ scene's; the ball, never touched, gives nothing.
  ASSERT_EQ(run("run " + quoted(write("one.yaml", kProbeScene + haptics)) + " --out one"), 0) << err_;
  for (const char* file : {"forces.csv", "haptics.csv", "samples.csv"})
    EXPECT_EQ(read_text(dir_ / "results" / "box" / file), read_text(dir_ / "one" / file)) << file;
  for (const auto& row : organbem::testing_support::csv_rows(read_text(dir_ / "results" / "ball" / "haptics.csv")))
    if (row[0] != "t") EXPECT_EQ(row[1] + row[2] + row[3], "000") << row[0];
  EXPECT_EQ(run("solve scene.yaml --out static"), 1);
  EXPECT_EQ(err_, "scene.yaml: organs: `organbem solve` solves the static load cases of one organ (`organ:`)\n");
}

TEST_F(Cli, RunDefaultsToThePalpationDemo) {
  write("myscenes/kidney_palpation.yaml", kProbeScene);
  write("myscenes/kidney_static.yaml", kTinyScene);
  const fs::path work = dir_ / "work";
  fs::create_directories(work);
  ASSERT_EQ(run("run", "ORGANBEM_SCENES=" + quoted(dir_ / "myscenes"), work), 0) << out_ << err_;
  EXPECT_TRUE(fs::exists(work / "out" / "kidney_palpation" / "forces.csv"));
  EXPECT_TRUE(contains(out_, "states: rest -> deforming -> restoring -> rest\n")) << out_;
}

TEST_F(Cli, ShippedPalpationDemoVisitsTheThreeStates) {
  const fs::path work = dir_ / "work";
  fs::create_directories(work);
  ASSERT_EQ(run("run", "ORGANBEM_SCENES=" + quoted(fs::path(ORGANBEM_SOURCE_DIR) / "scenes"), work), 0)
      << out_ << err_;
  EXPECT_TRUE(contains(out_, "scene: " + (fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "kidney_palpation.yaml")
                                             .lexically_normal()
                                             .string()))
      << out_;
  EXPECT_TRUE(contains(out_, "states: rest -> deforming -> restoring -> rest\n")) << out_;
  const fs::path out = work / "out" / "kidney_palpation";
  EXPECT_TRUE(fs::exists(out / "forces.csv"));
  EXPECT_TRUE(fs::exists(out / "frames.pvd"));
  EXPECT_EQ(organbem::testing_support::read_json(out / "summary.json")["states_visited"],
            nlohmann::ordered_json::array({"rest", "deforming", "restoring", "rest"}));
}

// Issue 12 section 1: prepare-mesh. An STL is a triangle soup: its corners are welded on reading.
TEST_F(Cli, PrepareMeshWeldsAnStlSoupAndDecimatesIt) {
  ASSERT_EQ(run("mesh icosphere --radius 0.05 --frequency 16 --out ico.stl"), 0) << err_;  // 2562 V, 5120 F
  ASSERT_EQ(run("prepare-mesh ico.stl --out small.obj --target-vertices 500"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "read: 2562 vertices, 5120 triangles")) << out_;
  EXPECT_TRUE(contains(out_, "\nshells: 1\n")) << out_;
  EXPECT_TRUE(contains(out_, "\ndecimate: 2562 -> 500 vertices (target 500, Hausdorff bound 0.00173 m)\n")) << out_;
  EXPECT_TRUE(contains(out_, "\nremesh: 5 isotropic passes to edge length ")) << out_;
  EXPECT_TRUE(contains(out_, "\n  min angle (deg) ")) << out_;
  EXPECT_TRUE(contains(out_, "\nhausdorff (sampled): ")) << out_;
  EXPECT_TRUE(contains(out_, "\nwrote small.obj\n")) << out_;
  EXPECT_EQ(err_, "");
  EXPECT_EQ(run("check-mesh small.obj"), 0) << out_;
  EXPECT_EQ(run("prepare-mesh ico.stl --out exact.ply --target-vertices 500 --remesh-iterations 0"), 0) << err_;
  EXPECT_FALSE(contains(out_, "\nremesh: ")) << out_;
  EXPECT_EQ(run("check-mesh exact.ply"), 0) << out_;
  EXPECT_TRUE(contains(out_, "\nvertices: 500\n")) << out_;
  EXPECT_EQ(run("prepare-mesh ico.stl --out same.off --scale 1000"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "decimate: none (no --target-vertices or --edge-length)\n")) << out_;
  // Graded: 3 mm edges in a ball at the top pole, 6 mm elsewhere.
  EXPECT_EQ(run("prepare-mesh ico.stl --out graded.obj --edge-length 0.006 --refine ball:0,0,0.05,0.02 "
                "--edge-length-in 0.003"), 0) << out_ << err_;
  EXPECT_TRUE(contains(out_, "\nremesh: 5 isotropic passes to edge length 0.006 (0.003 inside the refined region) m: "))
      << out_;
  EXPECT_EQ(run("check-mesh graded.obj"), 0) << out_;
  EXPECT_EQ(run("prepare-mesh ico.stl --out g.obj --edge-length 0.006 --refine ball:0,0,0.05"), 2);
  EXPECT_EQ(err_, "organbem prepare-mesh: --refine expects box:X0,Y0,Z0,X1,Y1,Z1 or ball:X,Y,Z,R, got "
                  "'ball:0,0,0.05' (see organbem prepare-mesh --help)\n");
  EXPECT_EQ(run("prepare-mesh ico.stl --out g.obj --edge-length 0.006 --refine box:0,0,0,1,1,1"), 2);
  EXPECT_EQ(err_, "organbem prepare-mesh: give --refine REGION and --edge-length-in H2 together (see organbem "
                  "prepare-mesh --help)\n");
}

TEST_F(Cli, PrepareMeshCommandLineAndRefusals) {
  EXPECT_EQ(run("prepare-mesh --help"), 0);
  EXPECT_TRUE(contains(out_, "usage: organbem prepare-mesh IN --out OUT")) << out_;
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --target-vertices abc"), 2);
  EXPECT_EQ(err_, "organbem prepare-mesh: --target-vertices: expected a whole number, got 'abc' (see organbem "
                  "prepare-mesh --help)\n");
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --target-vertices 3"), 2);
  EXPECT_EQ(err_, "organbem prepare-mesh: --target-vertices must be at least 4 (got 3) (see organbem prepare-mesh "
                  "--help)\n");
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --target-vertices"), 2);
  EXPECT_EQ(run("prepare-mesh a.obj"), 2);
  EXPECT_EQ(err_, "organbem prepare-mesh: missing --out OUT (see organbem prepare-mesh --help)\n");
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --hausdorff -1"), 2);
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --fast"), 2);
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --remesh-iterations -1"), 2);
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --edge-length 0"), 2);
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --feature-angle 0"), 2);
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --max-hole-edges x"), 2);
  EXPECT_EQ(run("prepare-mesh a.obj --out b.obj --edge-length 0.01 --target-vertices 100"), 2);
  EXPECT_EQ(err_, "organbem prepare-mesh: give --target-vertices or --edge-length, not both (see organbem prepare-mesh "
                  "--help)\n");
  EXPECT_EQ(run("prepare-mesh missing.obj --out b.obj"), 1);
  EXPECT_EQ(err_, "missing.obj: file not found\n");
  // Two tetrahedra sharing the edge 1-4: refused, nothing written.
  write("nm.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv -1 0 0\nv 0 -1 0\n"
                  "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\nf 1 6 5\nf 1 5 4\nf 1 4 6\nf 5 6 4\n");
  EXPECT_EQ(run("prepare-mesh nm.obj --out b.obj"), 1);
  EXPECT_EQ(err_, "nm.obj: cannot prepare the mesh: 1 non-manifold edge (more than two triangles at one edge), e.g. "
                  "edge between vertices 0 (0, 0, 0) and 3 (0, 0, 1) is shared by 4 triangles (1, 2, 5, 6); a "
                  "non-manifold edge is not repaired: separate the surfaces in the modelling tool\n");
  EXPECT_FALSE(fs::exists(dir_ / "b.obj"));
  // A tetrahedron with one face missing: closed (the hole has 3 edges); refused with --max-hole-edges 0.
  write("open.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n");
  EXPECT_EQ(run("prepare-mesh open.obj --out closed.obj"), 0) << err_;
  EXPECT_TRUE(contains(out_, "\nholes: closed 1 (1 triangles added)\n")) << out_;
  EXPECT_EQ(run("check-mesh closed.obj"), 0) << out_;
  EXPECT_EQ(run("prepare-mesh open.obj --out closed.obj --max-hole-edges 0"), 1);
  EXPECT_EQ(err_.rfind("open.obj: cannot prepare the mesh: the surface has a hole of 3 boundary edges, more than the 0 "
                       "closed automatically (--max-hole-edges), e.g. edge between vertices ", 0), 0u) << err_;
}

}  // namespace
