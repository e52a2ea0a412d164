/// @file The `organbem` command line: solve, run, check-mesh, prepare-mesh, mesh, report.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "organbem/error.hpp"
#include "organbem/mesh_check.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_io.hpp"
#include "organbem/mesh_prepare.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/result_io.hpp"
#include "organbem/scene.hpp"
#include "organbem/scene_run.hpp"
#include "organbem/surface_png.hpp"
#include "progress_printer.hpp"
#include "report_command.hpp"

namespace fs = std::filesystem;
using organbem::Error;

namespace {

constexpr int kOk = 0;
constexpr int kFailed = 1;
constexpr int kUsage = 2;

/// A wrong command line: printed with a pointer to --help, exit code 2.
struct UsageError {
  std::string command;
  std::string message;
};

const char* const kMainHelp =
    "usage: organbem COMMAND [ARGS]\n"
    "\n"
    "Boundary-element soft-organ deformation.\n"
    "\n"
    "commands:\n"
    "  solve SCENE [--out DIR] [--basis]   solve the static load cases of a scene, write results\n"
    "  run [SCENE] [--out DIR]             run a scene with instruments (default: the demo kidney_palpation.yaml)\n"
    "  check-mesh FILE [--scale S]         validate a surface mesh and print its statistics\n"
    "  prepare-mesh IN --out OUT [--target-vertices N]  repair and decimate a mesh for the BEM\n"
    "  mesh KIND [--PARAM V,...] --out FILE  generate a mesh (organbem mesh --help lists the kinds)\n"
    "  report ...                          report on results (organbem report --help)\n"
    "\n"
    "`organbem COMMAND --help` describes a command. Exit codes: 0 success, 1 error (message on stderr),\n"
    "2 wrong command line.\n";

const char* const kSolveHelp =
    "usage: organbem solve SCENE [--out DIR] [--basis] [--no-png] [--quiet]\n"
    "\n"
    "Loads the scene (YAML), builds the organ model (or loads it from the basis cache when the scene\n"
    "says `cache:`), solves every static load case and writes\n"
    "  DIR/<load>/displacement.csv   vertex,x,y,z,ux,uy,uz,tx,ty,tz (rest position, displacement m, traction Pa)\n"
    "  DIR/<load>/result.vtp         VTK PolyData for ParaView (point data: displacement, traction)\n"
    "  DIR/<load>/result.png         the deformed surface coloured by |u| (gnuplot; skipped with a warning\n"
    "                                if gnuplot is missing)\n"
    "  DIR/summary.json              counts, timings, forces and equilibrium residual per load\n"
    "\n"
    "options:\n"
    "  --out DIR   output folder (default: out/<scene name>)\n"
    "  --basis     solve with the precomputed deformation basis instead of the direct LU solve\n"
    "  --no-png    no pictures\n"
    "  --quiet     no progress bar (a precompute phase over 1 s shows one on stderr, plain lines if not a terminal)\n"
    "  -h, --help  this text\n";

const char* const kRunHelp =
    "usage: organbem run [SCENE] [--out DIR] [--basis] [--quiet]\n"
    "\n"
    "Runs a scene into DIR (default ./out/<scene name>). A scene with `instruments:` is simulated\n"
    "(scripted kinematic instruments; `simulation:` dt, substeps, duration; `output:` every, vtk, snapshots)\n"
    "and writes\n"
    "  DIR/forces.csv          t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement\n"
    "  DIR/frames/*.vtp        VTK frames (displacement, traction, contact), indexed by DIR/frames.pvd\n"
    "  DIR/summary.json        phase timings, states visited, transitions, peak forces, equilibrium residual, hash\n"
    "  DIR/snapshot_T.png      snapshots coloured by displacement (gnuplot)\n"
    "A static scene (no instruments) is solved like `organbem solve`. Without SCENE it runs the demo\n"
    "kidney_palpation.yaml (else kidney_static.yaml), looked up in $ORGANBEM_SCENES, ./scenes, then next\n"
    "to the executable (../scenes, ../../scenes, ../share/organbem/scenes). --quiet: no progress bars\n"
    "(precompute phases over 1 s and the run itself, on stderr).\n";

const char* const kCheckMeshHelp =
    "usage: organbem check-mesh FILE [--scale S] [--allow-self-intersection]\n"
    "\n"
    "Reads a mesh (OBJ, STL, PLY, OFF, glTF; vertices welded) without repairing it, prints the verdict\n"
    "(OK / INVALID), every error and warning, and statistics. Exit code 0 if the mesh is usable, else 1.\n"
    "Triangles that cross each other are an error, as for `solve` and `run`, unless allowed (the scene's\n"
    "`organ.allow_self_intersection: true`, here --allow-self-intersection): then a warning.\n"
    "\n"
    "options:\n"
    "  --scale S                  multiply coordinates by S (e.g. 0.001 for a file in millimetres)\n"
    "  --allow-self-intersection  accept crossing triangles (as organ.allow_self_intersection: true)\n";

const char* const kPrepareMeshHelp =
    "usage: organbem prepare-mesh IN --out OUT [--scale S] [--target-vertices N | --edge-length L]\n"
    "                             [--hausdorff H] [--refine REGION --edge-length-in H2]\n"
    "                             [--remesh-iterations K] [--weld-tolerance R] [--max-hole-edges M]\n"
    "                             [--feature-angle A] [--largest-shell]\n"
    "\n"
    "Reads IN (anything check-mesh reads), repairs what is safe, decimates it and writes OUT (OBJ, STL,\n"
    "PLY or OFF by extension). Repairs, each counted in the printout: vertices closer than R times the\n"
    "bounding-box diagonal are welded; triangles with a repeated corner or zero area, and repeated\n"
    "triangles, are dropped; vertices where several fans of triangles meet are split; holes of at most\n"
    "M boundary edges are closed (a fan around the hole's centroid); every shell is oriented\n"
    "consistently and outward (cavities inward); with --largest-shell only the shell with the largest\n"
    "area is kept. Refused (exit 1, the message names the edge or triangle and its vertices):\n"
    "non-manifold edges, larger holes, non-orientable shells, a result that crosses itself.\n"
    "Decimation (OpenMesh: quadric error, Hausdorff bound, no normal flips over 60 deg, no new\n"
    "slivers) stops at N vertices or where the bound stops it. Then K passes of isotropic remeshing\n"
    "(edge length for about N vertices: split long edges, collapse short ones, flip towards valence 6,\n"
    "tangential smoothing; every moved vertex projected back onto the repaired input; creases over\n"
    "A deg kept), written only if valid and within the Hausdorff bound (else the decimated mesh).\n"
    "Quality printed for the input and the output: vertices, triangles, minimum angle, worst aspect\n"
    "ratio (longest edge / shortest altitude), area and volume with their change; the Hausdorff\n"
    "distance is sampled: the repaired input's vertices to the output surface, and the output's\n"
    "vertices and triangle centroids to the repaired input surface (exact point-triangle distances).\n"
    "\n"
    "options:\n"
    "  --out OUT              the prepared mesh (required)\n"
    "  --scale S              multiply coordinates by S first (0.001 for a file in millimetres)\n"
    "  --target-vertices N    decimate to N >= 4 vertices, remesh to about N (default: neither)\n"
    "  --edge-length L        instead of N: the edge length (m, after --scale) of the remeshing; the\n"
    "                         decimation goes to the vertex count it gives (area / (sqrt(3)/2 L^2))\n"
    "  --hausdorff H          bound (m, after --scale) on the distance of removed vertices to the\n"
    "                         decimated surface (default 1 % of the bounding-box diagonal)\n"
    "  --refine REGION        remesh finer inside REGION (m, after --scale): box:X0,Y0,Z0,X1,Y1,Z1 or\n"
    "                         ball:X,Y,Z,R; with --edge-length-in H2, the edge length there (below L);\n"
    "                         the remeshing grades from H2 inside to L (or the length for N) outside\n"
    "  --remesh-iterations K  isotropic remeshing passes after the decimation (default 5; 0: none)\n"
    "  --feature-angle A      the remeshing keeps vertices on creases sharper than A degrees (default 40;\n"
    "                         larger: better angles, rounder creases)\n"
    "  --weld-tolerance R     weld distance relative to the bounding-box diagonal (default 1e-9; 0: none)\n"
    "  --max-hole-edges M     close holes of at most M boundary edges (default 20; 0: refuse every hole)\n"
    "  --largest-shell        keep only the largest shell (by area)\n";

std::string fmt(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

std::string vec_text(const Eigen::Vector3d& v) {
  return "(" + fmt("%.4g", v.x()) + ", " + fmt("%.4g", v.y()) + ", " + fmt("%.4g", v.z()) + ")";
}

bool is_help(const std::string& arg) { return arg == "--help" || arg == "-h"; }

/// Splits `--name=value` or takes the next argument as the value of `--name`.
std::string option_value(const std::string& command, const std::vector<std::string>& args, std::size_t& i,
                         const std::string& name) {
  const std::string& arg = args[i];
  if (arg.size() > name.size() && arg.compare(0, name.size(), name) == 0 && arg[name.size()] == '=') {
    return arg.substr(name.size() + 1);
  }
  if (i + 1 >= args.size()) throw UsageError{command, name + " needs a value"};
  return args[++i];
}

bool option_is(const std::string& arg, const std::string& name) {
  return arg == name || (arg.size() > name.size() && arg.compare(0, name.size(), name) == 0 && arg[name.size()] == '=');
}

double parse_number(const std::string& command, const std::string& option, const std::string& text) {
  double value = 0.0;
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (begin != end && *begin == '+') ++begin;
  const auto result = std::from_chars(begin, end, value);
  if (begin == end || result.ec != std::errc() || result.ptr != end || !std::isfinite(value)) {
    throw UsageError{command, option + ": expected a number, got '" + text + "'"};
  }
  return value;
}

// --- solve / run -----------------------------------------------------------------------------------------------

struct SolveArgs {
  std::string scene;
  std::string out;
  bool basis = false;
  bool png = true;  // result.png per load
  bool quiet = false;  // no progress bars
};

/// The cost of the precompute before it starts (it is skipped when a valid cache is found).
void print_estimate(const organbem::OrganModelSpec& spec) {
  const organbem::PrecomputeEstimate e = organbem::estimate_organ_model(spec);
  std::cout << "estimate: " << e.unknowns << " unknowns, " << e.columns << " basis columns, "
            << fmt("%.3g", e.bytes / 1e9) << " GB, about " << fmt("%.2g", e.seconds) << " s to precompute (LU at "
            << fmt("%.3g", e.gflops) << " GFLOP/s here; none if cached)\n";
}

int solve_scene(const SolveArgs& a) {
  organbem::Scene scene = organbem::load_scene(a.scene);
  if (!a.quiet) scene.spec.options.progress = organbem::cli::stderr_progress_printer();
  const fs::path out = a.out.empty() ? fs::path("out") / fs::path(a.scene).stem() : fs::path(a.out);
  for (const std::string& w : scene.warnings) std::cerr << "warning: " << w << "\n";

  if (!scene.organs.empty())
    throw Error(a.scene + ": organs: `organbem solve` solves the static load cases of one organ (`organ:`)");
  const organbem::OrganModelSpec& spec = scene.spec;
  std::cout << "scene: " << a.scene << "\n";
  print_estimate(spec);
  std::shared_ptr<const organbem::OrganModel> model;
  std::string cache_note;
  if (!scene.cache_file.empty()) {
    std::string cache_warning;
    model = organbem::load_or_build_organ_model(spec, scene.cache_file, &cache_note, &cache_warning);
    if (!cache_warning.empty()) {
      std::cerr << "warning: " << cache_warning << " (the model is used without it)\n";
      scene.warnings.push_back(cache_warning);
    }
  } else {
    model = organbem::build_organ_model(spec);
  }
  organbem::RunSummary summary = organbem::make_run_summary(*model);
  summary.scene = a.scene;
  summary.mesh_source = scene.mesh_source;
  summary.cache_file = scene.cache_file.empty() ? std::string() : scene.cache_file.string();
  summary.cache_note = cache_note;
  summary.solver = a.basis ? "basis" : "direct";
  summary.warnings = scene.warnings;

  std::cout << "mesh: " << scene.mesh_source << ": " << summary.vertices << " vertices, " << summary.triangles
            << " triangles, " << summary.fixed_vertices << " fixed, " << summary.loadable_vertices << " loadable\n";
  const organbem::ModelTimings& t = model->timings;
  if (t.from_cache) {
    std::cout << "model: loaded from " << scene.cache_file.string() << "\n";
  } else {
    std::cout << "model: assembly " << fmt("%.3f", t.assembly_seconds) << " s, factor " << fmt("%.3f", t.factor_seconds)
              << " s, basis " << fmt("%.3f", t.basis_seconds) << " s (" << summary.basis_columns << " columns)\n";
  }
  if (!cache_note.empty()) std::cout << "cache: " << cache_note << "\n";

  std::vector<organbem::StaticSolution> solutions;
  for (const organbem::SurfaceLoad& load : spec.loads) {
    organbem::StaticSolution s =
        a.basis ? organbem::solve_static_by_basis(*model, load) : organbem::solve_static_direct(*model, load);
    if (s.name.empty()) s.name = load.name;
    const fs::path folder = out / load.name;
    organbem::write_displacement_csv(folder / "displacement.csv", spec.mesh, s);
    organbem::write_vtp(folder / "result.vtp", spec.mesh, s);
    if (a.png) {
      const std::string why = organbem::write_surface_png(
          folder / "result.png", spec.mesh, s.displacement,
          "load " + load.name + ": max |u| = " + fmt("%.4g", 1000.0 * s.displacement.rowwise().norm().maxCoeff()) + " mm");
      if (!why.empty()) std::cerr << "warning: load '" << load.name << "': no result.png: " << why << "\n";
    }
    const double rel = organbem::equilibrium_ratio(s);
    double max_u = 0.0;
    for (Eigen::Index v = 0; v < s.displacement.rows(); ++v) max_u = std::max(max_u, s.displacement.row(v).norm());
    std::cout << "load '" << load.name << "' (" << summary.solver << ", " << fmt("%.4f", s.solve_seconds)
              << " s): applied " << vec_text(s.applied_force) << " N, reaction " << vec_text(s.reaction_force)
              << " N, residual " << (std::isfinite(rel) ? fmt("%.3g", 100.0 * rel) + " %" : "n/a (no applied force)")
              << ", max |u| " << fmt("%.4g", max_u) << " m\n";
    solutions.push_back(std::move(s));
  }
  if (spec.loads.empty()) std::cout << "no load cases in the scene (`loads:`): only the model was built\n";
  organbem::write_summary_json(out / "summary.json", summary, solutions);
  std::cout << "wrote " << out.string() << "\n";
  return kOk;
}

/// "states: rest -> deforming -> ..." and the transitions of one organ's run.
void print_states(const organbem::SceneRunResult& r, const std::string& indent) {
  std::string states;
  for (std::size_t i = 0; i < r.states_visited.size(); ++i) states += (i ? " -> " : "") + r.states_visited[i];
  std::cout << indent << "states: " << states << "\n";
  for (const organbem::PhaseEvent& e : r.events) {
    std::cout << indent << "  t = " << fmt("%.4f", e.time) << " s: " << organbem::organ_phase_name(e.from) << " -> "
              << organbem::organ_phase_name(e.to) << " (" << e.cause << ")\n";
  }
}

int simulate_one(const organbem::Scene& scene, const fs::path& out, bool quiet) {
  for (const organbem::SceneOrgan* o : organbem::scene_organs(scene)) print_estimate(o->spec);
  organbem::RunOptions options;
  options.progress = !quiet;
  const organbem::SceneRunResult r = organbem::run_scene(scene, out, options);
  for (std::size_t i = scene.warnings.size(); i < r.warnings.size(); ++i) std::cerr << "warning: " << r.warnings[i] << "\n";
  if (!r.cache_note.empty()) std::cout << "cache: " << r.cache_note << "\n";
  std::cout << "model: " << fmt("%.3f", r.model_seconds) << " s; simulation: " << r.steps << " steps in "
            << fmt("%.3f", r.run_seconds) << " s, " << r.frames << " frames\n";
  for (const std::string& e : r.event_log) std::cout << "event: " << e << "\n";
  if (r.organs.empty()) print_states(r, "");
  for (const organbem::SceneRunResult& o : r.organs) {
    std::cout << "organ '" << o.name << "':\n";
    print_states(o, "  ");
  }
  for (std::size_t i = 0; i < r.instruments.size(); ++i) {
    std::cout << "peak force '" << r.instruments[i] << "': " << fmt("%.4g", r.peak_force[i]) << " N\n";
  }
  const auto us = [](const organbem::PhaseTiming& t) {
    return fmt("%.1f", 1e6 * t.median) + " / " + fmt("%.1f", 1e6 * t.p99) + " us";
  };
  std::cout << "timings (median / p99 per step): collision " << us(r.collision) << ", constraint solve "
            << us(r.contact_solve) << ", surface update " << us(r.surface_update) << ", restoring " << us(r.restoring);
  if (r.coupling.samples > 0) std::cout << ", coupling " << us(r.coupling);
  std::cout << "\n";
  std::cout << "equilibrium residual (support vs tools, worst frame): " << fmt("%.2g", 100 * r.equilibrium_residual)
            << " %\n";
  std::cout << "final max |u|: " << fmt("%.4g", r.final_max_displacement) << " m\n";
  std::cout << "hash: " << r.hash << "\n";
  std::cout << "wrote " << out.string() << "\n";
  return kOk;
}

int simulate_scene(const organbem::Scene& scene, const SolveArgs& a) {
  for (const std::string& w : scene.warnings) std::cerr << "warning: " << w << "\n";
  if (!scene.spec.loads.empty()) {
    std::cerr << "warning: " << a.scene << ": the static `loads` are not applied by `organbem run` on a scene with "
              << "instruments (use `organbem solve`)\n";
  }
  std::cout << "scene: " << a.scene << "\n";
  for (const organbem::SceneOrgan* o : organbem::scene_organs(scene)) {
    std::cout << (o->name.empty() ? "" : "organ '" + o->name + "': ") << "mesh: " << o->mesh_source << ": "
              << o->spec.mesh.vertices.rows() << " vertices, " << o->spec.mesh.triangles.rows() << " triangles\n";
  }
  const fs::path out = a.out;
  if (scene.variants.empty()) return simulate_one(scene, out, a.quiet);
  for (std::size_t i = 0; i < scene.variants.size(); ++i) {
    const organbem::SceneVariant& v = scene.variants[i];
    std::cout << "variant '" << v.name << "': shear modulus " << fmt("%.6g", v.material.shear_modulus)
              << " Pa, Poisson ratio " << fmt("%.6g", v.material.poisson_ratio) << "\n";
    const int rc = simulate_one(organbem::scene_variant(scene, i), out / v.name, a.quiet);
    if (rc != kOk) return rc;
  }
  return kOk;
}

SolveArgs parse_solve_args(const std::string& command, const std::vector<std::string>& args) {
  SolveArgs a;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (option_is(arg, "--out")) {
      a.out = option_value(command, args, i, "--out");
    } else if (arg == "--basis") {
      a.basis = true;
    } else if (arg == "--no-png" && command == "solve") {
      a.png = false;
    } else if (arg == "--quiet") {
      a.quiet = true;
    } else if (!arg.empty() && arg[0] == '-') {
      throw UsageError{command, "unknown option '" + arg + "'"};
    } else if (a.scene.empty()) {
      a.scene = arg;
    } else {
      throw UsageError{command, "unexpected argument '" + arg + "' (one scene at a time)"};
    }
  }
  return a;
}

int cmd_solve(const std::vector<std::string>& args) {
  for (const auto& arg : args) {
    if (is_help(arg)) {
      std::cout << kSolveHelp;
      return kOk;
    }
  }
  SolveArgs a = parse_solve_args("solve", args);
  if (a.scene.empty()) throw UsageError{"solve", "missing SCENE"};
  return solve_scene(a);
}

fs::path executable_dir(const char* argv0) {
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec || exe.empty()) exe = fs::absolute(argv0, ec);
  return exe.parent_path();
}

/// The demo scene: in each folder ($ORGANBEM_SCENES, ./scenes, next to the executable) kidney_palpation.yaml, else
/// kidney_static.yaml (the static demo of earlier versions).
std::optional<fs::path> find_demo_scene(const fs::path& exe_dir, std::vector<fs::path>* tried) {
  std::vector<fs::path> folders;
  if (const char* env = std::getenv("ORGANBEM_SCENES"); env != nullptr && *env) folders.push_back(fs::path(env));
  folders.push_back(fs::path("scenes"));
  folders.push_back(exe_dir / ".." / "scenes");
  folders.push_back(exe_dir / ".." / ".." / "scenes");
  folders.push_back(exe_dir / ".." / "share" / "organbem" / "scenes");
  for (const fs::path& folder : folders) {
    for (const char* name : {"kidney_palpation.yaml", "kidney_static.yaml"}) {
      const fs::path c = folder / name;
      std::error_code ec;
      if (fs::is_regular_file(c, ec)) return c.lexically_normal();
      tried->push_back(c.lexically_normal());
    }
  }
  return std::nullopt;
}

int cmd_run(const std::vector<std::string>& args, const char* argv0) {
  for (const auto& arg : args) {
    if (is_help(arg)) {
      std::cout << kRunHelp;
      return kOk;
    }
  }
  SolveArgs a = parse_solve_args("run", args);
  if (a.scene.empty()) {
    std::vector<fs::path> tried;
    const auto found = find_demo_scene(executable_dir(argv0), &tried);
    if (!found) {
      std::string list;
      for (const auto& p : tried) list += "\n  " + p.string();
      throw Error("organbem run: cannot find the demo scene kidney_palpation.yaml; looked at:" + list +
                  "\nset ORGANBEM_SCENES to the scenes folder or give a scene: organbem run SCENE");
    }
    a.scene = found->string();
  }
  if (a.out.empty()) a.out = (fs::path("out") / fs::path(a.scene).stem()).string();
  organbem::Scene scene = organbem::load_scene(a.scene);
  if (scene.instruments.empty()) return solve_scene(a);
  if (!a.quiet) {
    scene.spec.options.progress = organbem::cli::stderr_progress_printer();
    for (organbem::SceneOrgan& o : scene.organs) o.spec.options.progress = scene.spec.options.progress;
  }
  return simulate_scene(scene, a);
}

// --- check-mesh ------------------------------------------------------------------------------------------------

int cmd_check_mesh(const std::vector<std::string>& args) {
  std::string file;
  double scale = 1.0;
  bool allow_self_intersection = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (is_help(arg)) {
      std::cout << kCheckMeshHelp;
      return kOk;
    }
    if (arg == "--allow-self-intersection") {
      allow_self_intersection = true;
    } else if (option_is(arg, "--scale")) {
      scale = parse_number("check-mesh", "--scale", option_value("check-mesh", args, i, "--scale"));
      if (!(scale > 0.0)) throw UsageError{"check-mesh", "--scale must be > 0"};
    } else if (!arg.empty() && arg[0] == '-') {
      throw UsageError{"check-mesh", "unknown option '" + arg + "'"};
    } else if (file.empty()) {
      file = arg;
    } else {
      throw UsageError{"check-mesh", "unexpected argument '" + arg + "'"};
    }
  }
  if (file.empty()) throw UsageError{"check-mesh", "missing FILE"};
  const organbem::SurfaceMesh mesh = organbem::read_mesh_raw(file, scale);
  const organbem::MeshCheck c = organbem::check_mesh(mesh);
  // check_mesh tolerates crossing triangles; solve and run refuse them unless the scene allows them.
  const bool refused = c.self_intersecting_pairs > 0 && !allow_self_intersection;
  const bool usable = c.ok() && !refused;
  const auto yes = [](bool b) { return b ? "yes" : "no"; };
  std::cout << "mesh: " << file << "\n";
  std::cout << "verdict: " << (usable ? "OK" : "INVALID") << "\n";
  for (const std::string& e : c.errors) std::cout << "error: " << e << "\n";
  for (const std::string& w : c.warnings) {
    // check_mesh's self-intersection warning ("5 pairs of triangles intersect each other (811/1951, ...)").
    const bool crossing = w.find(" of triangles intersect each other (") != std::string::npos;
    if (refused && crossing) {
      std::cout << "error: " << w << ", e.g. " << organbem::self_intersection_example(mesh, c)
                << "; solve and run refuse a self-intersecting mesh unless the scene sets "
                   "organ.allow_self_intersection: true (here: --allow-self-intersection)\n";
    } else {
      std::cout << "warning: " << w << (crossing ? " (allowed by --allow-self-intersection)" : "") << "\n";
    }
  }
  std::cout << "vertices: " << c.vertices << "\n"
            << "triangles: " << c.triangles << "\n"
            << "shells: " << c.shells << "\n"
            << "closed: " << yes(c.closed) << "\n"
            << "edge manifold: " << yes(c.edge_manifold) << "\n"
            << "consistently oriented: " << yes(c.consistently_oriented) << "\n"
            << "outward: " << yes(c.outward) << "\n"
            << "area: " << fmt("%.6g", c.area) << " m^2\n"
            << "volume: " << fmt("%.6g", c.volume) << " m^3\n"
            << "worst aspect ratio: " << fmt("%.4g", c.worst_aspect_ratio) << "\n"
            << "smallest angle: " << fmt("%.4g", c.smallest_angle_deg) << " deg\n"
            << "self-intersecting pairs: " << c.self_intersecting_pairs << "\n";
  return usable ? kOk : kFailed;
}

// --- prepare-mesh ----------------------------------------------------------------------------------------------

int parse_count(const std::string& command, const std::string& option, const std::string& text, int min) {
  int value = 0;
  const char* begin = text.data();
  const char* end = begin + text.size();
  const auto result = std::from_chars(begin, end, value);
  if (begin == end || result.ec != std::errc() || result.ptr != end)
    throw UsageError{command, option + ": expected a whole number, got '" + text + "'"};
  if (value < min) throw UsageError{command, option + " must be at least " + std::to_string(min) + " (got " + text + ")"};
  return value;
}

std::string percent_change(double before, double after) {
  if (!(std::abs(before) > 0)) return "n/a";
  return fmt("%+.3g", 100.0 * (after - before) / std::abs(before)) + " %";
}

int cmd_prepare_mesh(const std::vector<std::string>& args) {
  const std::string c = "prepare-mesh";
  std::string in, out;
  double scale = 1.0;
  organbem::PrepareOptions o;
  std::optional<double> refine_length;  // --edge-length-in
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (is_help(arg)) {
      std::cout << kPrepareMeshHelp;
      return kOk;
    }
  }
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "--largest-shell") {
      o.largest_shell = true;
    } else if (option_is(arg, "--out")) {
      out = option_value(c, args, i, "--out");
    } else if (option_is(arg, "--scale")) {
      scale = parse_number(c, "--scale", option_value(c, args, i, "--scale"));
      if (!(scale > 0.0)) throw UsageError{c, "--scale must be > 0"};
    } else if (option_is(arg, "--target-vertices")) {
      o.target_vertices = parse_count(c, "--target-vertices", option_value(c, args, i, "--target-vertices"), 4);
    } else if (option_is(arg, "--edge-length")) {
      o.edge_length = parse_number(c, "--edge-length", option_value(c, args, i, "--edge-length"));
      if (!(*o.edge_length > 0.0)) throw UsageError{c, "--edge-length must be > 0"};
    } else if (option_is(arg, "--hausdorff")) {
      o.hausdorff = parse_number(c, "--hausdorff", option_value(c, args, i, "--hausdorff"));
      if (!(*o.hausdorff > 0.0)) throw UsageError{c, "--hausdorff must be > 0"};
    } else if (option_is(arg, "--refine")) {
      const std::string spec = option_value(c, args, i, "--refine");
      const auto colon = spec.find(':');
      const std::string kind = spec.substr(0, colon);
      std::vector<double> v;
      if (colon != std::string::npos) {
        std::stringstream list(spec.substr(colon + 1));
        for (std::string item; std::getline(list, item, ',');) v.push_back(parse_number(c, "--refine", item));
      }
      organbem::PrepareRefinement f = o.refine.value_or(organbem::PrepareRefinement{});
      if (kind == "box" && v.size() == 6) {
        f.min = Eigen::Vector3d(v[0], v[1], v[2]);
        f.max = Eigen::Vector3d(v[3], v[4], v[5]);
        f.radius.reset();
      } else if (kind == "ball" && v.size() == 4) {
        f.center = Eigen::Vector3d(v[0], v[1], v[2]);
        f.radius = v[3];
      } else {
        throw UsageError{c, "--refine expects box:X0,Y0,Z0,X1,Y1,Z1 or ball:X,Y,Z,R, got '" + spec + "'"};
      }
      o.refine = f;
    } else if (option_is(arg, "--edge-length-in")) {
      refine_length = parse_number(c, "--edge-length-in", option_value(c, args, i, "--edge-length-in"));
      if (!(*refine_length > 0.0)) throw UsageError{c, "--edge-length-in must be > 0"};
    } else if (option_is(arg, "--feature-angle")) {
      o.feature_angle_deg = parse_number(c, "--feature-angle", option_value(c, args, i, "--feature-angle"));
      if (!(o.feature_angle_deg > 0 && o.feature_angle_deg <= 180))
        throw UsageError{c, "--feature-angle must be in (0, 180] degrees"};
    } else if (option_is(arg, "--max-hole-edges")) {
      o.max_hole_edges = parse_count(c, "--max-hole-edges", option_value(c, args, i, "--max-hole-edges"), 0);
    } else if (option_is(arg, "--remesh-iterations")) {
      o.remesh_iterations = parse_count(c, "--remesh-iterations", option_value(c, args, i, "--remesh-iterations"), 0);
      if (o.remesh_iterations > 100) throw UsageError{c, "--remesh-iterations must be at most 100"};
    } else if (option_is(arg, "--weld-tolerance")) {
      o.weld_tolerance = parse_number(c, "--weld-tolerance", option_value(c, args, i, "--weld-tolerance"));
      if (!(o.weld_tolerance >= 0.0 && o.weld_tolerance <= 0.01))
        throw UsageError{c, "--weld-tolerance must be between 0 and 0.01"};
    } else if (!arg.empty() && arg[0] == '-') {
      throw UsageError{c, "unknown option '" + arg + "'"};
    } else if (in.empty()) {
      in = arg;
    } else {
      throw UsageError{c, "unexpected argument '" + arg + "' (one input mesh)"};
    }
  }
  if (in.empty()) throw UsageError{c, "missing IN"};
  if (out.empty()) throw UsageError{c, "missing --out OUT"};
  if (o.refine.has_value() != refine_length.has_value())
    throw UsageError{c, "give --refine REGION and --edge-length-in H2 together"};
  if (o.refine) o.refine->edge_length = *refine_length;
  if (o.target_vertices && o.edge_length) throw UsageError{c, "give --target-vertices or --edge-length, not both"};
  const organbem::SurfaceMesh mesh = organbem::read_mesh_raw(in, scale);
  organbem::PreparedMesh p;
  try {
    p = organbem::prepare_mesh(mesh, o);
  } catch (const Error& e) {
    throw Error(in + ": " + e.what());
  }
  organbem::save_mesh(p.mesh, out);
  const organbem::PrepareReport& r = p.report;
  std::cout << "mesh: " << in << (scale != 1.0 ? " (scale " + fmt("%g", scale) + ")" : std::string()) << "\n"
            << "read: " << r.input.vertices << " vertices, " << r.input.triangles
            << " triangles (corners at the same position merged on reading)\n"
            << "weld: merged " << r.welded_vertices << " vertices within " << fmt("%.3g", r.weld_distance) << " m ("
            << fmt("%g", o.weld_tolerance) << " of the bounding-box diagonal " << fmt("%.4g", r.diagonal) << " m)\n"
            << "dropped: " << r.degenerate_triangles << " degenerate triangles (repeated corner or zero area), "
            << r.duplicate_triangles << " duplicate triangles, " << r.unused_vertices << " unused vertices\n"
            << "split: " << r.split_vertices << " non-manifold vertices\n"
            << "holes: closed " << r.filled_holes << " (" << r.hole_triangles << " triangles added)\n"
            << "orientation: flipped " << r.flipped_triangles << " triangles\n";
  for (const std::string& line : r.repairs) std::cout << "repair: " << line << "\n";
  std::cout << "shells: " << r.shells;
  if (r.dropped_shells > 0)
    std::cout << ", kept the largest, dropped " << r.dropped_shells << " (" << r.dropped_shell_triangles << " triangles)";
  std::cout << "\n";
  if (r.target_vertices) {
    std::cout << "decimate: " << r.repaired.vertices << " -> " << r.decimated_vertices << " vertices (target "
              << *r.target_vertices << ", Hausdorff bound " << fmt("%.3g", r.hausdorff_bound.value_or(0.0)) << " m)";
    if (!r.target_reached) std::cout << "; stopped above the target: the bounds allow no further collapse (raise --hausdorff)";
    std::cout << "\n";
    if (r.edge_length)
      std::cout << "remesh: " << o.remesh_iterations << " isotropic passes to edge length " << fmt("%.4g", *r.edge_length)
                << (o.refine ? " (" + fmt("%.4g", o.refine->edge_length) + " inside the refined region)" : std::string())
                << " m: " << (r.remeshed ? std::to_string(r.output.vertices) + " vertices"
                                         : !r.remesh_valid ? std::string("not kept: the remeshed surface is not valid (check-mesh); the "
                                                                         "decimated mesh is written")
                                         : "not kept: its Hausdorff distance " + fmt("%.4g", r.remesh_hausdorff) +
                                               " m exceeds the bound (sharp creases?); the decimated mesh is written")
                << "\n";
  } else {
    std::cout << "decimate: none (no --target-vertices or --edge-length)\n";
  }
  const auto row = [](const char* name, const std::string& a, const std::string& b) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "  %-20s %14s %14s\n", name, a.c_str(), b.c_str());
    return std::string(buf);
  };
  std::cout << "quality:\n" << row("", "input", "output")
            << row("vertices", std::to_string(r.input.vertices), std::to_string(r.output.vertices))
            << row("triangles", std::to_string(r.input.triangles), std::to_string(r.output.triangles))
            << row("min angle (deg)", fmt("%.4g", r.input.min_angle_deg), fmt("%.4g", r.output.min_angle_deg))
            << row("worst aspect ratio", fmt("%.4g", r.input.worst_aspect_ratio), fmt("%.4g", r.output.worst_aspect_ratio))
            << row("area (m^2)", fmt("%.6g", r.input.area), fmt("%.6g", r.output.area))
            << row("volume (m^3)", fmt("%.6g", r.input.volume), fmt("%.6g", r.output.volume));
  std::cout << "area change: " << percent_change(r.repaired.area, r.output.area)
            << ", volume change: " << percent_change(r.repaired.volume, r.output.volume) << " (output against the repaired input)\n"
            << "hausdorff (sampled): " << fmt("%.4g", r.hausdorff) << " m (repaired input vertices to the output surface "
            << fmt("%.4g", r.hausdorff_repaired_to_output) << " m; output vertices and triangle centroids to the input surface "
            << fmt("%.4g", r.hausdorff_output_to_repaired) << " m)\n"
            << "time: repair " << fmt("%.3f", r.repair_seconds) << " s, decimate " << fmt("%.3f", r.decimate_seconds) << " s, remesh " << fmt("%.3f", r.remesh_seconds)
            << " s, measure " << fmt("%.3f", r.measure_seconds) << " s\n"
            << "wrote " << out << "\n";
  return kOk;
}

// --- mesh ------------------------------------------------------------------------------------------------------

int mesh_help() {
  std::cout << "usage: organbem mesh KIND [--PARAM V1,V2,...]... --out FILE\n"
               "\n"
               "Generates a closed surface mesh and writes it (OBJ, STL, PLY or OFF by the extension of FILE).\n"
               "Lengths are in metres. `organbem mesh KIND --help` describes one kind.\n"
               "\n"
               "kinds:\n";
  for (const std::string& kind : organbem::mesh_generator_kinds()) {
    std::cout << "  " << kind << ": " << organbem::mesh_generator_help(kind) << "\n";
  }
  return kOk;
}

int cmd_mesh(const std::vector<std::string>& args) {
  organbem::MeshRecipe recipe;
  std::string out;
  bool help = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (is_help(arg)) {
      help = true;
    } else if (option_is(arg, "--out")) {
      out = option_value("mesh", args, i, "--out");
    } else if (arg.size() > 2 && arg.compare(0, 2, "--") == 0) {
      std::string name = arg.substr(2);
      const std::size_t eq = name.find('=');
      if (eq != std::string::npos) name = name.substr(0, eq);
      const std::string option = "--" + name;
      const std::string text = option_value("mesh", args, i, option);
      std::vector<double> values;
      std::size_t start = 0;
      while (true) {
        const std::size_t comma = text.find(',', start);
        values.push_back(parse_number("mesh", option, text.substr(start, comma - start)));
        if (comma == std::string::npos) break;
        start = comma + 1;
      }
      if (recipe.params.count(name)) throw UsageError{"mesh", option + " given twice"};
      recipe.params[name] = values;
    } else if (!arg.empty() && arg[0] == '-') {
      throw UsageError{"mesh", "unknown option '" + arg + "'"};
    } else if (recipe.kind.empty()) {
      recipe.kind = arg;
    } else {
      throw UsageError{"mesh", "unexpected argument '" + arg + "' (one KIND)"};
    }
  }
  if (help) {
    if (recipe.kind.empty()) return mesh_help();
    std::cout << recipe.kind << ": " << organbem::mesh_generator_help(recipe.kind) << "\n";
    return kOk;
  }
  if (recipe.kind.empty()) throw UsageError{"mesh", "missing KIND (organbem mesh --help lists them)"};
  if (out.empty()) throw UsageError{"mesh", "missing --out FILE"};
  const organbem::SurfaceMesh mesh = organbem::generate_mesh(recipe);
  organbem::save_mesh(mesh, out);
  std::cout << "wrote " << out << ": " << recipe.kind << ", " << mesh.vertices.rows() << " vertices, "
            << mesh.triangles.rows() << " triangles\n";
  return kOk;
}

int dispatch(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << kMainHelp;
    return kUsage;
  }
  const std::string command = argv[1];
  const std::vector<std::string> args(argv + 2, argv + argc);
  if (is_help(command) || command == "help") {
    std::cout << kMainHelp;
    return kOk;
  }
  if (command == "solve") return cmd_solve(args);
  if (command == "run") return cmd_run(args, argv[0]);
  if (command == "check-mesh") return cmd_check_mesh(args);
  if (command == "prepare-mesh") return cmd_prepare_mesh(args);
  if (command == "mesh") return cmd_mesh(args);
  if (command == "report") return organbem::cli::report_command(args);
  throw UsageError{"", "unknown command '" + command + "'"};
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return dispatch(argc, argv);
  } catch (const UsageError& e) {
    const std::string who = e.command.empty() ? "organbem" : "organbem " + e.command;
    std::cerr << who << ": " << e.message << " (see " << who << " --help)\n";
    return kUsage;
  } catch (const organbem::Error& e) {
    std::cerr << e.what() << "\n";
    return kFailed;
  } catch (const std::bad_alloc&) {
    std::cerr << "organbem: out of memory\n";
    return kFailed;
  } catch (const std::exception& e) {
    std::cerr << "organbem: " << e.what() << "\n";
    return kFailed;
  }
}
