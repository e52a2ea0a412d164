// Scene files: a valid scene fills the spec; every kind of mistake gives an exact FILE:LINE:COLUMN: FIELD: message.
#include <gtest/gtest.h>

#include "../json_support.hpp"
#include "../test_support.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>

#include "organbem/error.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_io.hpp"
#include "organbem/result_io.hpp"
#include "organbem/scene.hpp"

namespace organbem {
namespace {
namespace fs = std::filesystem;
using testing_support::replaced;

// 4 x 4 x 2 box: 66 vertices, 128 triangles, 25 of them on the bottom (z = 0).
const std::string kScene = testing_support::kTinyBoxScene;

/// A fresh folder per test.
class SceneTest : public testing_support::FolderTest {
 protected:


  /// Parses `text` as "scene.yaml" (relative: messages start with it) with relative paths resolved in dir_.
  Scene parse(const std::string& text) const {
    const fs::path file = write("scene.yaml", text);
    return load_scene(file);
  }

  /// The error message of parsing `text`, with the temp folder replaced by "DIR".
  std::string error_of(const std::string& text) const {
    try {
      parse(text);
    } catch (const Error& e) {
      std::string message = e.what();
      const std::string prefix = dir_.string() + "/";
      for (std::size_t at; (at = message.find(prefix)) != std::string::npos;) message.replace(at, prefix.size(), "DIR/");
      return message;
    }
    return "(no error)";
  }
};

int count(const std::vector<char>& flags) {
  int n = 0;
  for (char f : flags) n += f ? 1 : 0;
  return n;
}

TEST_F(SceneTest, ValidSceneFillsTheSpec) {
  const Scene scene = parse(kScene);
  const OrganModelSpec& spec = scene.spec;
  ASSERT_EQ(spec.mesh.vertices.rows(), 66);
  ASSERT_EQ(spec.mesh.triangles.rows(), 128);
  EXPECT_EQ(scene.mesh_source, "generate: box");
  EXPECT_DOUBLE_EQ(spec.material.shear_modulus, 1.0e4);
  EXPECT_DOUBLE_EQ(spec.material.poisson_ratio, 0.45);

  ASSERT_EQ(spec.bc.fixed.size(), 66u);
  EXPECT_EQ(count(spec.bc.fixed), 25);
  for (int v = 0; v < 66; ++v) EXPECT_EQ(spec.bc.fixed[v] != 0, spec.mesh.vertices(v, 2) < 1e-9) << v;
  EXPECT_EQ(spec.bc.displacement.rows(), 0);  // no `displaced`: all prescribed displacements are zero

  ASSERT_EQ(spec.loadable.size(), 66u);  // default `all`: every free vertex
  EXPECT_EQ(count(spec.loadable), 41);
  for (int v = 0; v < 66; ++v) EXPECT_NE(spec.loadable[v], spec.bc.fixed[v]) << v;

  ASSERT_EQ(spec.loads.size(), 2u);
  const SurfaceLoad& patch = spec.loads[0];
  EXPECT_EQ(patch.name, "patch");
  ASSERT_EQ(patch.traction.rows(), 128);
  int loaded = 0;
  for (int f = 0; f < 128; ++f) {
    if (patch.traction.row(f).norm() == 0.0) continue;
    ++loaded;
    EXPECT_EQ(patch.traction(f, 0), 0.0);
    EXPECT_EQ(patch.traction(f, 1), 0.0);
    EXPECT_EQ(patch.traction(f, 2), -1000.0);
  }
  EXPECT_EQ(loaded, 8);
  EXPECT_EQ(patch.pressure.size() == 0 || patch.pressure.norm() == 0.0, true);

  const SurfaceLoad& squeeze = spec.loads[1];
  EXPECT_EQ(squeeze.name, "squeeze");
  ASSERT_EQ(squeeze.pressure.size(), 128);
  int pressed = 0;
  for (int f = 0; f < 128; ++f) {
    if (squeeze.pressure[f] == 0.0) continue;
    ++pressed;
    EXPECT_EQ(squeeze.pressure[f], 500.0);
  }
  EXPECT_EQ(pressed, 28);  // the 16 triangles of the +x face and 12 next to its edges
  EXPECT_TRUE(squeeze.traction.rows() == 0 || squeeze.traction.norm() == 0.0);

  EXPECT_TRUE(scene.cache_file.empty());
  EXPECT_DOUBLE_EQ(spec.options.feature_angle_deg, 40.0);
  EXPECT_EQ(scene.file, dir_ / "scene.yaml");
}

TEST_F(SceneTest, OptionalKeys) {
  const Scene scene = parse(kScene + R"(bem:
  feature_angle: 30
  threads: 2
  quadrature: {near_order: 5, far_order: 3, far_ratio: 5.5, subdivide_ratio: 2, max_depth: 6, singular_order: 10}
cache: true
description: a test scene
)");
  const ModelOptions& o = scene.spec.options;
  EXPECT_DOUBLE_EQ(o.feature_angle_deg, 30.0);
  EXPECT_EQ(o.threads, 2);
  EXPECT_EQ(o.quadrature.near_order, 5);
  EXPECT_EQ(o.quadrature.far_order, 3);
  EXPECT_DOUBLE_EQ(o.quadrature.far_ratio, 5.5);
  EXPECT_DOUBLE_EQ(o.quadrature.subdivide_ratio, 2.0);
  EXPECT_EQ(o.quadrature.max_depth, 6);
  EXPECT_EQ(o.quadrature.singular_order, 10);
  EXPECT_FALSE(o.quadrature.lump_ratio.has_value());  // unset: never lumped
  EXPECT_EQ(scene.cache_file, dir_ / "scene.obemcache");

  EXPECT_EQ(o.solver, BemSolver::dense);  // the default
  EXPECT_DOUBLE_EQ(o.tolerance, 1e-8);
  const ModelOptions c = parse(kScene + "bem: {solver: compressed, tolerance: 1e-6}\n").spec.options;
  EXPECT_EQ(c.solver, BemSolver::compressed);
  EXPECT_DOUBLE_EQ(c.tolerance, 1e-6);
  EXPECT_EQ(parse(kScene + "bem: {solver: auto}\n").spec.options.solver, BemSolver::automatic);
  EXPECT_EQ(parse(kScene + "bem: {solver: dense}\n").spec.options.solver, BemSolver::dense);
  EXPECT_EQ(parse(kScene).spec.options.basis, BasisStorage::dense);  // bem.basis: dense unless asked
  EXPECT_EQ(parse(kScene + "bem: {basis: compressed}\n").spec.options.basis, BasisStorage::compressed);
  EXPECT_EQ(parse(kScene + "bem: {basis: auto}\n").spec.options.basis, BasisStorage::automatic);
  EXPECT_EQ(parse(kScene + "bem: {basis: dense}\n").spec.options.basis, BasisStorage::dense);
  EXPECT_FALSE(parse(kScene).spec.options.basis_tolerance.has_value());  // unset: bem.tolerance
  EXPECT_EQ(parse(kScene + "bem: {basis: compressed, basis_tolerance: 1e-6}\n").spec.options.basis_tolerance, 1e-6);
  EXPECT_EQ(parse(kScene).spec.options.surface_precision, SurfacePrecision::double_precision);  // unless asked
  EXPECT_EQ(parse(kScene + "bem: {surface_precision: single}\n").spec.options.surface_precision,
            SurfacePrecision::single_precision);
  EXPECT_EQ(parse(kScene + "bem: {surface_precision: double}\n").spec.options.surface_precision,
            SurfacePrecision::double_precision);

  EXPECT_EQ(parse(kScene + "cache: false\n").cache_file, fs::path());
  EXPECT_EQ(parse(kScene + "cache: caches/box.bin\n").cache_file, dir_ / "caches/box.bin");
}

TEST_F(SceneTest, NoLoadsIsAllowed) {
  const std::string text = kScene.substr(0, kScene.find("loads:"));
  const Scene scene = parse(text);
  EXPECT_TRUE(scene.spec.loads.empty());
  EXPECT_TRUE(parse(text + "loads:\n").spec.loads.empty());
}

TEST_F(SceneTest, DisplacedLoadableAndNot) {
  const std::string text = replaced(kScene, "  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]\n",
                                    "  fixed: {not: {half_space: {point: [0, 0, 0.0005], normal: [0, 0, 1]}}}\n"
                                    "  displaced:\n"
                                    "    - region: {sphere: {center: [0, 0, 0.05], radius: 0.001}}\n"
                                    "      displacement: [0, 0, 0.001]\n"
                                    "  loadable: {sphere: {center: [0, 0, 0.05], radius: 0.04}}\n");
  // The loads must stay inside the loadable set to avoid a warning: keep just the patch.
  const Scene scene = parse(text.substr(0, text.find("  - name: squeeze")));
  const OrganModelSpec& spec = scene.spec;
  EXPECT_EQ(count(spec.bc.fixed), 26);
  ASSERT_EQ(spec.bc.displacement.rows(), 66);
  int top = -1;
  for (int v = 0; v < 66; ++v) {
    if ((spec.mesh.vertices.row(v) - Eigen::RowVector3d(0, 0, 0.05)).norm() < 1e-9) top = v;
  }
  ASSERT_GE(top, 0);
  EXPECT_TRUE(spec.bc.fixed[top]);
  EXPECT_EQ(spec.bc.displacement(top, 2), 0.001);
  EXPECT_EQ(spec.bc.displacement.norm(), 0.001);
  // Sphere of 4 cm around the top centre: 9 top vertices, minus the displaced centre.
  EXPECT_EQ(count(spec.loadable), 8);
  EXPECT_FALSE(spec.loadable[top]);
  EXPECT_TRUE(scene.warnings.empty());
}

TEST_F(SceneTest, LoadOutsideLoadableWarns) {
  const std::string text =
      replaced(kScene, "loads:\n", "  loadable: {sphere: {center: [0, 0, 0.05], radius: 0.04}}\nloads:\n");
  const Scene scene = parse(text);
  ASSERT_EQ(scene.warnings.size(), 1u);
  EXPECT_NE(scene.warnings[0].find("loads[1].region: load 'squeeze' touches"), std::string::npos)
      << scene.warnings[0];
}

TEST_F(SceneTest, RelativePathsResolveAgainstTheSceneFolder) {
  // A 100 mm cube in millimetres, in a sub-folder, plus a vertex list beside it.
  write("data/cube.obj",
        "v 0 0 0\nv 100 0 0\nv 0 100 0\nv 100 100 0\nv 0 0 100\nv 100 0 100\nv 0 100 100\nv 100 100 100\n"
        "f 1 3 2\nf 2 3 4\nf 5 6 7\nf 6 8 7\nf 1 2 5\nf 2 6 5\nf 3 7 4\nf 4 7 8\nf 1 5 3\nf 3 5 7\nf 2 4 6\n"
        "f 4 8 6\n");
  write("data/top.txt", "# the top face\n4\n5\n\n6  # corner\n7\n");
  const Scene scene = parse(R"(organ:
  mesh: data/cube.obj
  mesh_scale: 0.001
  material: {shear_modulus: 2000, poisson_ratio: 0.3}
  fixed: {box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}
loads:
  - {name: top, traction: [0, 0, -10], region: {vertices: data/top.txt}}
)");
  EXPECT_EQ(scene.mesh_source, (dir_ / "data/cube.obj").string());
  ASSERT_EQ(scene.spec.mesh.vertices.rows(), 8);
  EXPECT_NEAR(scene.spec.mesh.vertices.col(0).maxCoeff(), 0.1, 1e-12);
  EXPECT_EQ(count(scene.spec.bc.fixed), 4);
  ASSERT_EQ(scene.spec.loads.size(), 1u);
  int loaded = 0;
  for (int f = 0; f < 12; ++f) loaded += scene.spec.loads[0].traction(f, 2) == -10.0 ? 1 : 0;
  EXPECT_EQ(loaded, 2);  // the two top triangles have all three corners listed
}

// --- exact error messages ----------------------------------------------------------------------------------------

TEST_F(SceneTest, UnknownKey) {
  EXPECT_EQ(error_of(replaced(kScene, "  material:", "  materials:")),
            "DIR/scene.yaml:3:3: organ.materials: unknown key (expected one of: mesh, mesh_scale, material, fixed, "
            "displaced, loadable, allow_self_intersection, visual)");
  EXPECT_EQ(error_of(replaced(kScene, "traction: [0, 0, -1000]", "tractions: [0, 0, -1000]")),
            "DIR/scene.yaml:7:5: loads[0].tractions: unknown key (expected one of: name, traction, pressure, region)");
  EXPECT_EQ(error_of(replaced(kScene, "{box: {min: [-1", "{cube: {min: [-1")),
            "DIR/scene.yaml:4:12: organ.fixed[0].cube: unknown key (expected one of: box, sphere, half_space, "
            "vertices, not)");
  EXPECT_EQ(error_of(kScene + "solver: lu\n"),
            "DIR/scene.yaml:12:1: solver: unknown key (expected one of: description, organ, organs, loads, bem, "
            "cache, instruments, restoring, simulation, output, variants, haptics)");
}

TEST_F(SceneTest, WrongType) {
  EXPECT_EQ(error_of(replaced(kScene, "shear_modulus: 1.0e4", "shear_modulus: soft")),
            "DIR/scene.yaml:3:29: organ.material.shear_modulus: expected a number, got 'soft'");
  EXPECT_EQ(error_of(replaced(kScene, "shear_modulus: 1.0e4", "shear_modulus: \"1.0e4\"")),
            "DIR/scene.yaml:3:29: organ.material.shear_modulus: expected a number, got the string \"1.0e4\"");
  EXPECT_EQ(error_of(replaced(kScene, "traction: [0, 0, -1000]", "traction: [0, -1000]")),
            "DIR/scene.yaml:7:15: loads[0].traction: expected a list of 3 numbers, got a list of 2");
  EXPECT_EQ(error_of(replaced(kScene, "traction: [0, 0, -1000]", "traction: [0, 0, x]")),
            "DIR/scene.yaml:7:22: loads[0].traction[2]: expected a number, got 'x'");
  EXPECT_EQ(error_of(replaced(kScene, "  - name: patch\n", "  - name: [patch]\n")),
            "DIR/scene.yaml:6:11: loads[0].name: expected a text, got a list");
  EXPECT_EQ(error_of(kScene.substr(0, kScene.find("loads:")) + "loads: {name: patch}\n"),
            "DIR/scene.yaml:5:8: loads: expected a list of load cases ({name, traction and/or pressure, region}), "
            "got a mapping");
  EXPECT_EQ(error_of(replaced(kScene, "  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]", "  fixed: 3")),
            "DIR/scene.yaml:4:10: organ.fixed: expected a region (a mapping with one of box, sphere, half_space, "
            "vertices, not) or a list of regions, got '3'");
  EXPECT_EQ(error_of(kScene + "bem: {threads: 1.5}\n"),
            "DIR/scene.yaml:12:16: bem.threads: expected an integer, got '1.5'");
  EXPECT_EQ(error_of("- organ\n"),
            "DIR/scene.yaml:1:1: expected a mapping with the keys organ, loads, bem, cache, got a list");
}

TEST_F(SceneTest, MissingFields) {
  EXPECT_EQ(error_of(replaced(kScene, "  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}\n", "")),
            "DIR/scene.yaml:2:3: organ.material: required field is missing");
  EXPECT_EQ(error_of(replaced(kScene, ", poisson_ratio: 0.45", "")),
            "DIR/scene.yaml:3:13: organ.material.poisson_ratio: required field is missing");
  EXPECT_EQ(error_of(replaced(kScene, "    region: {box: {min: [-0.026, -0.026, 0.049], max: [0.026, 0.026, 0.051]}}\n",
                              "")),
            "DIR/scene.yaml:6:5: loads[0].region: required field is missing");
  EXPECT_EQ(error_of(replaced(kScene, "    traction: [0, 0, -1000]\n", "")),
            "DIR/scene.yaml:6:5: loads[0]: a load case needs a `traction` and/or a `pressure`");
  EXPECT_EQ(error_of("loads: []\n"), "DIR/scene.yaml:1:1: organ: required field is missing");
  EXPECT_EQ(error_of(""), "DIR/scene.yaml:1:1: the scene is empty: it needs at least an `organ`");
}

TEST_F(SceneTest, OutOfRangeNumbers) {
  EXPECT_EQ(error_of(replaced(kScene, "poisson_ratio: 0.45", "poisson_ratio: 0.6")),
            "DIR/scene.yaml:3:51: organ.material.poisson_ratio: must be in (-1, 0.5], got '0.6'");
  EXPECT_EQ(error_of(replaced(kScene, "poisson_ratio: 0.45", "poisson_ratio: -1")),
            "DIR/scene.yaml:3:51: organ.material.poisson_ratio: must be in (-1, 0.5], got '-1'");
  EXPECT_EQ(error_of(replaced(kScene, "shear_modulus: 1.0e4", "shear_modulus: 0")),
            "DIR/scene.yaml:3:29: organ.material.shear_modulus: must be > 0 Pa, got '0'");
  EXPECT_EQ(error_of(replaced(kScene, "shear_modulus: 1.0e4", "shear_modulus: .nan")),
            "DIR/scene.yaml:3:29: organ.material.shear_modulus: must be a finite number, got '.nan'");
  EXPECT_EQ(error_of(replaced(kScene, "max: [1, 1, 0.0005]", "max: [1, 1, -2]")),
            "DIR/scene.yaml:4:42: organ.fixed[0].box.max: must not be below box.min in any coordinate");
  EXPECT_EQ(error_of(kScene + "bem: {feature_angle: 0}\n"),
            "DIR/scene.yaml:12:22: bem.feature_angle: must be in (0, 180] degrees, got '0'");
  EXPECT_EQ(error_of(kScene + "bem: {tolerance: 0.1}\n"),
            "DIR/scene.yaml:12:18: bem.tolerance: must be in [1e-12, 0.01] (relative accuracy of the compressed "
            "solver), got '0.1'");
  EXPECT_EQ(error_of(kScene + "bem: {tolerance: 0}\n"),
            "DIR/scene.yaml:12:18: bem.tolerance: must be in [1e-12, 0.01] (relative accuracy of the compressed "
            "solver), got '0'");
  EXPECT_EQ(error_of(kScene + "bem: {tolerance: fine}\n"),
            "DIR/scene.yaml:12:18: bem.tolerance: expected a number, got 'fine'");
  EXPECT_EQ(error_of(kScene + "bem: {solver: lu}\n"),
            "DIR/scene.yaml:12:15: bem.solver: expected dense, compressed or auto, got 'lu'");
  EXPECT_EQ(error_of(kScene + "bem: {solver: [dense]}\n"),
            "DIR/scene.yaml:12:15: bem.solver: expected dense, compressed or auto, got a list");
  EXPECT_EQ(error_of(kScene + "bem: {basis: hmatrix}\n"),
            "DIR/scene.yaml:12:14: bem.basis: expected dense, compressed or auto, got 'hmatrix'");
  EXPECT_EQ(error_of(kScene + "bem: {surface_precision: half}\n"),
            "DIR/scene.yaml:12:26: bem.surface_precision: expected double or single, got 'half'");
  EXPECT_EQ(error_of(kScene + "bem: {surface_precision: 32}\n"),
            "DIR/scene.yaml:12:26: bem.surface_precision: expected double or single, got '32'");
  EXPECT_EQ(error_of(kScene + "bem: {basis_tolerance: 0.5}\n"),
            "DIR/scene.yaml:12:24: bem.basis_tolerance: must be in [1e-12, 0.01] (relative accuracy of the compressed "
            "basis; unset: bem.tolerance), got '0.5'");
  EXPECT_EQ(error_of(kScene + "bem: {basis_tolerance: 0}\n"),  // set means set: 0 is not "bem.tolerance"
            "DIR/scene.yaml:12:24: bem.basis_tolerance: must be in [1e-12, 0.01] (relative accuracy of the compressed "
            "basis; unset: bem.tolerance), got '0'");
}

TEST_F(SceneTest, VertexListErrors) {
  write("ids.txt", "0\n1\n2 3\n");
  const std::string text = replaced(kScene, "  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]",
                                    "  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}, {vertices: ids.txt}]");
  EXPECT_EQ(error_of(text), "DIR/ids.txt:3: organ.fixed[1].vertices: expected one zero-based vertex index, got '2 3'");
  write("ids.txt", "0\n\n66\n");
  EXPECT_EQ(error_of(text),
            "DIR/ids.txt:3: organ.fixed[1].vertices: vertex index 66 is out of range (the mesh has 66 vertices: 0..65)");
  write("ids.txt", "-1\n");
  EXPECT_EQ(error_of(text),
            "DIR/ids.txt:1: organ.fixed[1].vertices: vertex index -1 is out of range (the mesh has 66 vertices: 0..65)");
  fs::remove(dir_ / "ids.txt");
  EXPECT_EQ(error_of(text), "DIR/scene.yaml:4:71: organ.fixed[1].vertices: cannot read the vertex list 'DIR/ids.txt'");
  write("ids.txt", "# nothing\n");
  EXPECT_EQ(error_of(text), "DIR/scene.yaml:4:60: organ.fixed[1]: selects no vertex (the mesh spans x [-0.05, 0.05], "
                            "y [-0.05, 0.05], z [0, 0.05])");
}

TEST_F(SceneTest, RegionsSelectingNothing) {
  EXPECT_EQ(error_of(replaced(kScene, "max: [1, 1, 0.0005]", "max: [1, 1, -0.5]")),
            "DIR/scene.yaml:4:11: organ.fixed[0]: selects no vertex (the mesh spans x [-0.05, 0.05], y [-0.05, 0.05], "
            "z [0, 0.05])");
  EXPECT_EQ(error_of(replaced(kScene, "point: [0.04, 0, 0]", "point: [0.06, 0, 0]")),
            "DIR/scene.yaml:11:14: loads[1].region[0]: selects no triangle (a load acts on the triangles whose "
            "centroid lies inside; the mesh spans x [-0.05, 0.05], y [-0.05, 0.05], z [0, 0.05])");
  // A box around one vertex holds no centroid.
  EXPECT_EQ(error_of(replaced(kScene, "{box: {min: [-0.026, -0.026, 0.049], max: [0.026, 0.026, 0.051]}}",
                              "{sphere: {center: [0, 0, 0.05], radius: 0.001}}")),
            "DIR/scene.yaml:8:13: loads[0].region: selects no triangle (a load acts on the triangles whose centroid "
            "lies inside; the mesh spans x [-0.05, 0.05], y [-0.05, 0.05], z [0, 0.05])");
}

TEST_F(SceneTest, NothingFixed) {
  EXPECT_EQ(error_of(replaced(kScene, "  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]\n", "")),
            "DIR/scene.yaml:1:1: organ: no vertex has a prescribed displacement (the body can move freely): add a "
            "`fixed` region");
}

TEST_F(SceneTest, UnsupportedSections) {
  // `instruments` and `simulation` are supported now: an instrument needs its shape (and script).
  EXPECT_EQ(error_of(kScene + "instruments:\n  - {name: probe}\n"),
            "DIR/scene.yaml:13:5: instruments[0].shape: required field is missing");
  EXPECT_EQ(error_of("simulation: {dt: fast}\n" + kScene),
            "DIR/scene.yaml:1:18: simulation.dt: expected a number, got 'fast'");
  EXPECT_EQ(error_of("script: []\n" + kScene),
            "DIR/scene.yaml:1:1: script: unknown key (expected one of: description, organ, organs, loads, bem, "
            "cache, instruments, restoring, simulation, output, variants, haptics)");
}

TEST_F(SceneTest, DuplicatesAndNames) {
  EXPECT_EQ(error_of(replaced(kScene, "  material:", "  mesh: {generate: box}\n  material:")),
            "DIR/scene.yaml:3:3: organ.mesh: duplicate key (first given at line 2)");
  EXPECT_EQ(error_of(replaced(kScene, "- name: squeeze", "- name: patch")),
            "DIR/scene.yaml:9:11: loads[1].name: duplicate load name 'patch' (also loads[0])");
  EXPECT_EQ(error_of(replaced(kScene, "- name: squeeze", "- name: a/b")),
            "DIR/scene.yaml:9:11: loads[1].name: 'a/b' is not usable as a folder name (use letters, digits, '_', "
            "'-', '.'; not starting with '.' or '-')");
}

TEST_F(SceneTest, MeshErrorsArePrefixedWithTheField) {
  const std::string message = error_of(replaced(kScene, "{generate: box,", "{generate: no_such_kind,"));
  EXPECT_EQ(message.rfind("DIR/scene.yaml:2:9: organ.mesh: ", 0), 0u) << message;
  const std::string missing = error_of(replaced(kScene, "{generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}",
                                                "missing.stl"));
  EXPECT_EQ(missing.rfind("DIR/scene.yaml:2:9: organ.mesh: ", 0), 0u) << missing;
  EXPECT_NE(missing.find("missing.stl"), std::string::npos) << missing;
  EXPECT_EQ(error_of(replaced(kScene, "  material:", "  mesh_scale: 0.001\n  material:")),
            "DIR/scene.yaml:3:15: organ.mesh_scale: only applies to a mesh file (generator lengths are in metres)");
}

// Issue 11, class 8: a mesh file whose triangles cross each other is refused (naming the file, the count and one
// pair with its vertices) unless organ.allow_self_intersection: true, which solves it with a warning.
TEST_F(SceneTest, SelfIntersectingMeshIsAnErrorUnlessAllowed) {
  write("crossed.obj", testing_support::kCrossedBoxesObj);
  const std::string scene = testing_support::kCrossedBoxesScene;
  EXPECT_EQ(error_of(scene),
            "DIR/scene.yaml:2:9: organ.mesh: DIR/crossed.obj: the surface intersects itself: 20 pairs of triangles "
            "cross, e.g. triangle 4 (vertices 0 (-0.03, -0.01, 0), 1 (0.03, -0.01, 0), 5 (0.03, -0.01, 0.02)) crosses "
            "triangle 12 (vertices 8 (-0.01, -0.03, 0.005), 10 (-0.01, 0.03, 0.005), 11 (0.01, 0.03, 0.005)); repair "
            "the mesh (organbem check-mesh lists the pairs) or set organ.allow_self_intersection: true to solve it "
            "anyway");
  EXPECT_EQ(error_of(replaced(scene, "  material:", "  allow_self_intersection: false\n  material:")),
            error_of(scene));  // false is the default

  const Scene allowed = parse(replaced(scene, "  material:", "  allow_self_intersection: true\n  material:"));
  EXPECT_EQ(allowed.spec.mesh.vertices.rows(), 16);
  EXPECT_EQ(allowed.spec.mesh.triangles.rows(), 24);
  ASSERT_EQ(allowed.warnings.size(), 1u);
  EXPECT_EQ(allowed.warnings[0], "20 pairs of triangles intersect each other (4/12, 4/13, 4/21, 4/22, 4/23, 5/14, "
                                 "5/15, 5/20, 5/21, 5/23, ...)");

  EXPECT_EQ(error_of(replaced(scene, "  material:", "  allow_self_intersection: sometimes\n  material:")),
            "DIR/scene.yaml:3:28: organ.allow_self_intersection: expected true or false, got 'sometimes'");
  EXPECT_EQ(error_of(replaced(kScene, "  material:", "  allow_self_intersection: true\n  material:")),
            "DIR/scene.yaml:3:28: organ.allow_self_intersection: only applies to a mesh file (generated meshes do "
            "not intersect themselves)");
}

TEST_F(SceneTest, YamlSyntaxErrorHasALocation) {
  const std::string message = error_of("organ: {mesh: [1, 2\n");
  EXPECT_EQ(message.rfind("DIR/scene.yaml:", 0), 0u) << message;
  EXPECT_NE(message.find("invalid YAML: "), std::string::npos) << message;
}

TEST_F(SceneTest, MissingFile) {
  try {
    load_scene(dir_ / "nope.yaml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), (dir_ / "nope.yaml").string() + ": cannot open the scene file");
  }
}

TEST(SceneFiles, ShippedScenesParse) {
  for (const char* name : {"box_patch.yaml", "kidney_static.yaml"}) {
    const fs::path file = fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / name;
    SCOPED_TRACE(file.string());
    const Scene scene = load_scene(file);
    EXPECT_FALSE(scene.spec.loads.empty());
    int fixed = 0;
    for (char f : scene.spec.bc.fixed) fixed += f ? 1 : 0;
    EXPECT_GT(fixed, 0);
    EXPECT_TRUE(scene.warnings.empty()) << scene.warnings.front();
  }
}


// --- result writers (result_io.hpp) ------------------------------------------------------------------------------

using testing_support::read_text;

/// Two triangles sharing an edge, with awkward numbers.
SurfaceMesh two_triangles() {
  SurfaceMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 0.1, 0, 0, 0, 1.0 / 3.0, 0, 0.1, 0.1, 1e-300;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 1, 3, 2;
  return m;
}

StaticSolution some_solution() {
  StaticSolution s;
  s.name = "case";
  s.displacement.resize(4, 3);
  s.traction.resize(4, 3);
  for (int i = 0; i < 12; ++i) {
    s.displacement(i / 3, i % 3) = std::sin(1.0 + i) * 1e-3;
    s.traction(i / 3, i % 3) = std::cos(2.0 + i) * 1e3;
  }
  s.applied_force << 0, 0, -2.5;
  s.reaction_force << 1e-4, 0, 2.4999;
  s.solve_seconds = 0.125;
  return s;
}

/// Whitespace-separated tokens between the opening tag containing `name_attr` and the next </DataArray>.
std::vector<std::string> data_array(const std::string& xml, const std::string& name_attr) {
  const std::size_t at = xml.find(name_attr);
  EXPECT_NE(at, std::string::npos) << name_attr;
  if (at == std::string::npos) return {};
  const std::size_t begin = xml.find('>', at) + 1;
  const std::size_t end = xml.find("</DataArray>", begin);
  std::istringstream in(xml.substr(begin, end - begin));
  std::vector<std::string> tokens;
  for (std::string t; in >> t;) tokens.push_back(t);
  return tokens;
}

double to_double(const std::string& text) {
  double v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  EXPECT_TRUE(r.ec == std::errc() && r.ptr == text.data() + text.size()) << text;
  return v;
}

TEST_F(SceneTest, CsvRoundTripsEveryDouble) {
  const SurfaceMesh mesh = two_triangles();
  const StaticSolution s = some_solution();
  const fs::path file = dir_ / "sub" / "displacement.csv";
  write_displacement_csv(file, mesh, s);
  std::istringstream in(read_text(file));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "vertex,x,y,z,ux,uy,uz,tx,ty,tz");
  int rows = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream cells_in(line);
    for (std::string c; std::getline(cells_in, c, ',');) cells.push_back(c);
    ASSERT_EQ(cells.size(), 10u) << line;
    EXPECT_EQ(cells[0], std::to_string(rows));
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(to_double(cells[1 + k]), mesh.vertices(rows, k));
      EXPECT_EQ(to_double(cells[4 + k]), s.displacement(rows, k));
      EXPECT_EQ(to_double(cells[7 + k]), s.traction(rows, k));
    }
    ++rows;
  }
  EXPECT_EQ(rows, 4);
}

TEST_F(SceneTest, VtpParsesBackStructurally) {
  const SurfaceMesh mesh = two_triangles();
  const StaticSolution s = some_solution();
  const fs::path file = dir_ / "result.vtp";
  write_vtp(file, mesh, s);
  const std::string xml = read_text(file);
  EXPECT_EQ(xml.rfind("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\"", 0), 0u);
  EXPECT_NE(xml.find("<Piece NumberOfPoints=\"4\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" "
                     "NumberOfPolys=\"2\">"),
            std::string::npos);
  const auto points = data_array(xml, "Name=\"Points\"");
  const auto displacement = data_array(xml, "Name=\"displacement\"");
  const auto traction = data_array(xml, "Name=\"traction\"");
  const auto connectivity = data_array(xml, "Name=\"connectivity\"");
  const auto offsets = data_array(xml, "Name=\"offsets\"");
  ASSERT_EQ(points.size(), 12u);
  ASSERT_EQ(displacement.size(), 12u);
  ASSERT_EQ(traction.size(), 12u);
  EXPECT_EQ(connectivity, (std::vector<std::string>{"0", "1", "2", "1", "3", "2"}));
  EXPECT_EQ(offsets, (std::vector<std::string>{"3", "6"}));
  for (int i = 0; i < 12; ++i) {
    EXPECT_EQ(to_double(points[i]), mesh.vertices(i / 3, i % 3));
    EXPECT_EQ(to_double(displacement[i]), s.displacement(i / 3, i % 3));
    EXPECT_EQ(to_double(traction[i]), s.traction(i / 3, i % 3));
  }
  // Balanced tags.
  for (const char* tag : {"VTKFile", "PolyData", "Piece", "PointData", "Points", "Polys"}) {
    EXPECT_NE(xml.find(std::string("<") + tag), std::string::npos) << tag;
    EXPECT_NE(xml.find(std::string("</") + tag + ">"), std::string::npos) << tag;
  }
}

TEST_F(SceneTest, WritersCheckSizes) {
  StaticSolution s = some_solution();
  s.displacement.resize(3, 3);
  EXPECT_THROW(write_displacement_csv(dir_ / "a.csv", two_triangles(), s), Error);
  EXPECT_THROW(write_vtp(dir_ / "a.vtp", two_triangles(), s), Error);
  write("file", "not a folder");
  EXPECT_THROW(write_displacement_csv(dir_ / "file" / "x.csv", two_triangles(), some_solution()), Error);
}

TEST_F(SceneTest, JsonNumber) {
  EXPECT_EQ(json_number(0.1), "0.1");
  EXPECT_EQ(json_number(-2.5e-300), "-2.5e-300");
  EXPECT_EQ(json_number(std::numeric_limits<double>::quiet_NaN()), "null");
  EXPECT_EQ(json_number(std::numeric_limits<double>::infinity()), "null");
}

// summary.json of `solve`, read back by a JSON parser: keys in their order, nesting, values (doubles to the bit),
// null for the relative residual of a load without an applied force, the scene name's quotes escaped.
TEST_F(SceneTest, SummaryJson) {
  RunSummary summary;
  summary.scene = "scenes/\"odd\".yaml";
  summary.mesh_source = "generate: box";
  summary.vertices = 4;
  summary.triangles = 2;
  summary.timings.assembly_seconds = 1.5;
  summary.solver = "direct";
  summary.cache_note = "built: no cache file yet";
  summary.warnings = {"repaired \"x\""};
  StaticSolution none = some_solution();
  none.name = "prescribed_only";
  none.applied_force.setZero();
  const fs::path file = dir_ / "summary.json";
  write_summary_json(file, summary, {some_solution(), none});
  const std::string json = read_text(file);
  EXPECT_NE(json.find("\"scene\": \"scenes/\\\"odd\\\".yaml\""), std::string::npos) << json;
  const nlohmann::ordered_json j = testing_support::read_json(file);
  using Keys = std::vector<std::string>;
  EXPECT_EQ(testing_support::keys_of(j), (Keys{"scene", "mesh", "model", "cache", "solver", "warnings", "loads"}));
  EXPECT_EQ(j["scene"], summary.scene);
  EXPECT_EQ(testing_support::keys_of(j["mesh"]),
            (Keys{"source", "vertices", "triangles", "fixed_vertices", "loadable_vertices"}));
  EXPECT_EQ(j["mesh"]["source"], "generate: box");
  EXPECT_EQ(j["mesh"]["vertices"], 4);
  EXPECT_EQ(j["mesh"]["triangles"], 2);
  EXPECT_EQ(testing_support::keys_of(j["model"]),
            (Keys{"assembly_seconds", "factor_seconds", "basis_seconds", "basis_columns", "from_cache"}));
  EXPECT_EQ(j["model"]["assembly_seconds"], 1.5);
  EXPECT_EQ(j["model"]["from_cache"], false);
  EXPECT_TRUE(j["cache"]["file"].is_null());  // caching off
  EXPECT_EQ(j["cache"]["note"], "built: no cache file yet");
  EXPECT_EQ(j["solver"], "direct");
  EXPECT_EQ(j["warnings"], nlohmann::ordered_json::array({"repaired \"x\""}));
  ASSERT_EQ(j["loads"].size(), 2u);
  const auto& load = j["loads"][0];
  EXPECT_EQ(testing_support::keys_of(load),
            (Keys{"name", "solve_seconds", "applied_force", "reaction_force", "residual", "relative_residual",
                  "residual_ratio", "max_displacement", "hash"}));
  const StaticSolution s = some_solution();
  EXPECT_EQ(load["name"], "case");
  EXPECT_EQ(load["solve_seconds"], 0.125);
  EXPECT_EQ(load["applied_force"], nlohmann::ordered_json::array({0.0, 0.0, -2.5}));
  EXPECT_EQ(load["reaction_force"].get<std::vector<double>>(), (std::vector<double>{1e-4, 0.0, 2.4999}));
  const Eigen::Vector3d residual = s.residual();
  EXPECT_EQ(load["residual"].get<std::vector<double>>(), (std::vector<double>{residual.x(), residual.y(), residual.z()}));
  EXPECT_EQ(load["relative_residual"].get<double>(), relative_residual(s));  // bit for bit
  EXPECT_EQ(load["max_displacement"].get<double>(), max_displacement(s.displacement));
  EXPECT_EQ(load["hash"], solution_hash(s));
  EXPECT_TRUE(j["loads"][1]["relative_residual"].is_null()) << json;  // no applied force: NaN is written as null
  EXPECT_TRUE(std::isnan(relative_residual(none)));
}

// --- instruments, restoring, simulation, output ------------------------------------------------------------------

const std::string kInstrumentScene = R"(organ:
  mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]
instruments:
  - name: probe
    shape: {sphere: {radius: 0.005}}
    motion: kinematic
    contact: frictionless
    script:
      - {t: 0.0, position: [0, 0, 0.062]}
      - {t: 0.5, position: [0, 0, 0.057], orientation: [1, 0, 0, 0]}
      - {t: 1.0, position: [0, 0, 0.065]}
restoring: {frequency_hz: 8, damping_ratio: 1}
simulation: {dt: 0.001, substeps: 1, duration: 2.0, gravity: [0, 0, -9.81]}
output: {every: 10, vtk: true, snapshots: [0.5, 1.5]}
)";

TEST_F(SceneTest, InstrumentsSimulationAndOutput) {
  const Scene s = parse(kInstrumentScene);
  ASSERT_EQ(s.instruments.size(), 1u);
  const InstrumentSpec& probe = s.instruments[0];
  EXPECT_EQ(probe.name, "probe");
  EXPECT_EQ(probe.shape.kind(), ToolShapeKind::kSphere);
  EXPECT_DOUBLE_EQ(probe.shape.radius(), 0.005);
  EXPECT_EQ(probe.motion, InstrumentMotion::kKinematic);
  EXPECT_EQ(probe.contact, InstrumentContact::kFrictionless);
  ASSERT_EQ(probe.script.keys().size(), 3u);
  EXPECT_NEAR(probe.script.position(0.25).z(), 0.0595, 1e-15);
  EXPECT_DOUBLE_EQ(probe.script.end_time(), 1.0);
  ASSERT_TRUE(s.restoring.has_value());
  EXPECT_NEAR(restoring_frequency_hz(*s.restoring), 8.0, 1e-12);
  EXPECT_NEAR(restoring_damping_ratio(*s.restoring), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.simulation.dt, 0.001);
  EXPECT_EQ(s.simulation.substeps, 1);
  EXPECT_DOUBLE_EQ(s.simulation.duration, 2.0);
  EXPECT_DOUBLE_EQ(s.simulation.gravity.z(), -9.81);
  EXPECT_EQ(s.output.every, 10);
  EXPECT_TRUE(s.output.vtk);
  EXPECT_EQ(s.output.snapshots, (std::vector<double>{0.5, 1.5}));
  EXPECT_TRUE(s.spec.loads.empty());
}

TEST_F(SceneTest, MaterialVariantsReplaceOnlyTheMaterial) {
  const Scene s = parse(kScene + "cache: true\nvariants:\n  - {name: soft, material: {shear_modulus: 2.0e3}}\n"
                                 "  - {name: stiff, material: {shear_modulus: 8.0e3, poisson_ratio: 0.3}}\n");
  ASSERT_EQ(s.variants.size(), 2u);
  const Scene soft = scene_variant(s, 0), stiff = scene_variant(s, 1);
  EXPECT_EQ(soft.variant, "soft");
  EXPECT_DOUBLE_EQ(soft.spec.material.shear_modulus, 2.0e3);
  EXPECT_DOUBLE_EQ(soft.spec.material.poisson_ratio, s.spec.material.poisson_ratio);  // kept from organ.material
  EXPECT_DOUBLE_EQ(stiff.spec.material.poisson_ratio, 0.3);
  EXPECT_TRUE(soft.variants.empty());
  EXPECT_EQ(soft.cache_file.filename().string(), "scene.soft.obemcache");  // one cache per variant
  EXPECT_EQ(stiff.cache_file.filename().string(), "scene.stiff.obemcache");
  EXPECT_EQ(soft.spec.mesh.vertices, s.spec.mesh.vertices);
  EXPECT_THROW(scene_variant(s, 2), Error);
}

TEST_F(SceneTest, InstrumentVariants) {
  const Scene s = parse(R"(organ:
  mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]
instruments:
  - name: pincer
    shape: {capsule: {radius: 0.003, length: 0.02}}
    motion: {dynamic: {mass: 0.05}}
    contact: grasp
    jaws: {box: {min: [-0.004, -0.004, -0.02], max: [0.004, 0.004, 0.0]}}
    script:
      - {t: 0.0, position: [0, 0, 0.062]}
      - {t: 0.5, event: grasp}
      - {t: 1.0, force: [0, 0, 0.2]}
      - {t: 1.5, event: release}
  - name: jaw
    shape: {box: {size: [0.01, 0.02, 0.005]}}
    script: [{t: 0, position: [0, 0, 0.1]}]
  - name: blade
    shape: {cylinder: {radius: 0.002, length: 0.01}}
    script: [{t: 0, position: [0, 0, 0.1]}]
  - name: hull
    shape: {hull: {points: [[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]}}
    script: [{t: 0, position: [0, 0, 0.1]}]
restoring: {stiffness: 400, damping: 10}
output: {snapshots: [2.5]}
)");
  ASSERT_EQ(s.instruments.size(), 4u);
  EXPECT_EQ(s.instruments[0].shape.kind(), ToolShapeKind::kCapsule);
  EXPECT_EQ(s.instruments[0].motion, InstrumentMotion::kDynamic);
  EXPECT_DOUBLE_EQ(s.instruments[0].mass, 0.05);
  EXPECT_EQ(s.instruments[0].contact, InstrumentContact::kGrasp);
  ASSERT_TRUE(s.instruments[0].jaws.has_value());
  EXPECT_TRUE(region_contains(*s.instruments[0].jaws, Eigen::Vector3d(0, 0, -0.01)));
  EXPECT_FALSE(region_contains(*s.instruments[0].jaws, Eigen::Vector3d(0, 0, 0.001)));
  EXPECT_DOUBLE_EQ(s.instruments[0].script.force(0.75).z(), 0.2);  // the first force key's value holds before it
  EXPECT_DOUBLE_EQ(s.instruments[1].script.force(0.75).norm(), 0.0);  // no force key: none
  EXPECT_FALSE(s.instruments[1].jaws.has_value());
  EXPECT_EQ(s.instruments[0].motion_location, (dir_ / "scene.yaml").string() + ":8:13");
  ASSERT_EQ(s.instruments[0].script.events_between(1.0, 2.0).size(), 1u);
  EXPECT_EQ(s.instruments[0].script.events_between(1.0, 2.0)[0].kind, ScriptEventKind::kRelease);
  EXPECT_EQ(s.instruments[1].shape.kind(), ToolShapeKind::kBox);
  EXPECT_EQ(s.instruments[1].motion, InstrumentMotion::kKinematic);  // default
  EXPECT_EQ(s.instruments[1].contact, InstrumentContact::kFrictionless);  // default
  EXPECT_EQ(s.instruments[2].shape.kind(), ToolShapeKind::kCylinder);
  EXPECT_EQ(s.instruments[3].shape.kind(), ToolShapeKind::kConvexHull);
  ASSERT_TRUE(s.restoring.has_value());
  EXPECT_DOUBLE_EQ(s.restoring->stiffness, 400.0);
  EXPECT_DOUBLE_EQ(s.restoring->damping, 10.0);
  EXPECT_DOUBLE_EQ(s.simulation.duration, 2.5);  // default: last key + 1 s
  EXPECT_DOUBLE_EQ(s.simulation.dt, 0.001);
  EXPECT_EQ(s.output.every, 10);
  // A static scene has no instruments and the default restoring.
  const Scene st = parse(kScene);
  EXPECT_TRUE(st.instruments.empty());
  EXPECT_FALSE(st.restoring.has_value());
}

// A range the library checks (validate_restoring, validate_organ_state_options, ToolShape, InstrumentScript,
// validate_model_options, validate_quadrature) is worded by it once and reported at the key's line and column.
TEST_F(SceneTest, LibraryRangesAreReportedAtTheKey) {
  const std::string& k = kInstrumentScene;
  const std::string restoring = "restoring: {frequency_hz: 8, damping_ratio: 1}";
  const std::string sphere = "{sphere: {radius: 0.005}}";
  const std::pair<std::string, std::string> cases[] = {
      {replaced(k, restoring, "restoring: {frequency_hz: -8, damping_ratio: 1}"),
       "14:27: restoring.frequency_hz: must be finite and > 0 (Hz), got '-8'"},
      {replaced(k, restoring, "restoring: {frequency_hz: 8, damping_ratio: -1}"),
       "14:45: restoring.damping_ratio: must be finite and >= 0, got '-1'"},
      {replaced(k, restoring, "restoring: {stiffness: 400, damping: -1}"),
       "14:38: restoring.damping: must be finite and >= 0 (1/s), got '-1'"},
      // A frequency whose stiffness overflows: the rule broken is the derived stiffness's, said at `restoring`.
      {replaced(k, restoring, "restoring: {frequency_hz: 1e200}"),
       "14:12: restoring.stiffness: must be finite and > 0 (1/s^2), got inf"},
      {replaced(k, "gravity: [0, 0, -9.81]}", "gravity: [0, 0, -9.81], surface_interval: -1}"),
       "15:95: simulation.surface_interval: must be finite and >= 0 s (0 = the whole surface every step), got '-1'"},
      {replaced(k, sphere, "{capsule: {radius: 0.005, length: -1}}"),
       "7:46: instruments[0].shape.capsule.length: must be >= 0 m, got '-1'"},
      {replaced(k, sphere, "{box: {size: [0.01, 0, 0.01]}}"),
       "7:32: instruments[0].shape.box.size[1]: must be > 0 m, got '0'"},
      {replaced(k, sphere, "{hull: {points: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}}"),
       "7:28: instruments[0].shape.hull.points: a hull needs at least 4 points (got 3)"},
      {replaced(k, "orientation: [1, 0, 0, 0]", "orientation: [0, 0, 0, 0]"),
       "12:56: instruments[0].script[1].orientation: must be a non-zero quaternion"},
      {kScene + "bem: {threads: 0}\n", "12:16: bem.threads: must be >= 1 (leave it unset for all cores), got '0'"},
      {kScene + "bem: {quadrature: {near_order: 0}}\n", "12:32: bem.quadrature.near_order: must be in 1..20, got '0'"},
      {kScene + "bem: {quadrature: {far_ratio: 0}}\n",
       "12:31: bem.quadrature.far_ratio: must be a positive number, got '0'"},
      {kScene + "bem: {quadrature: {lump_ratio: 0}}\n",
       "12:32: bem.quadrature.lump_ratio: must be a positive number (leave it unset never to lump), got '0'"},
  };
  for (const auto& [text, expected] : cases) EXPECT_EQ(error_of(text), "DIR/scene.yaml:" + expected);
}

// Contact between vertices (issue 10 §2): off unless asked for; for frictionless and grasp instruments only.
TEST_F(SceneTest, BetweenVerticesKey) {
  const std::string& k = kInstrumentScene;
  EXPECT_FALSE(parse(k).instruments[0].between_vertices);
  EXPECT_TRUE(parse(replaced(k, "contact: frictionless", "contact: frictionless\n    between_vertices: true"))
                  .instruments[0]
                  .between_vertices);
  EXPECT_EQ(error_of(replaced(k, "contact: frictionless", "contact: stick\n    between_vertices: true")),
            "DIR/scene.yaml:10:23: instruments[0].between_vertices: contact between vertices is for frictionless and "
            "grasp instruments (this one's contact is stick)");
}

TEST_F(SceneTest, InstrumentErrors) {
  const std::string& k = kInstrumentScene;
  EXPECT_EQ(error_of(replaced(k, "radius: 0.005", "radius: -1")),
            "DIR/scene.yaml:7:30: instruments[0].shape.sphere.radius: must be > 0 m, got '-1'");
  EXPECT_EQ(error_of(replaced(k, "sphere: {radius", "cone: {radius")),
            "DIR/scene.yaml:7:13: instruments[0].shape.cone: unknown shape (expected one of: sphere, capsule, "
            "cylinder, box, hull)");
  EXPECT_EQ(error_of(replaced(k, "{t: 0.5,", "{t: 0.0,")),
            "DIR/scene.yaml:12:13: instruments[0].script[1].t: times must be strictly increasing "
            "(instruments[0].script[0].t is 0), got '0.0'");
  EXPECT_EQ(error_of(replaced(k, "motion: kinematic", "motion: flying")),
            "DIR/scene.yaml:8:13: instruments[0].motion: expected `kinematic` or `{dynamic: {mass: KG}}`, got "
            "'flying'");
  EXPECT_EQ(error_of(replaced(k, "motion: kinematic", "motion: {dynamic: {mass: -1}}")),
            "DIR/scene.yaml:8:30: instruments[0].motion.dynamic.mass: must be > 0 kg, got '-1'");
  EXPECT_EQ(error_of(replaced(k, "contact: frictionless", "contact: sticky")),
            "DIR/scene.yaml:9:14: instruments[0].contact: expected frictionless, stick, grasp or {coulomb: {mu: MU}}, "
            "got 'sticky'");
  EXPECT_EQ(error_of(replaced(k, "contact: frictionless", "contact: {coulomb: {mu: -0.1}}")),
            "DIR/scene.yaml:9:29: instruments[0].contact.coulomb.mu: must be finite and >= 0, got '-0.1'");
  EXPECT_EQ(error_of(replaced(k, "contact: frictionless", "contact: {coulomb: {}}")),
            "DIR/scene.yaml:9:24: instruments[0].contact.coulomb.mu: required field is missing");
  EXPECT_EQ(error_of(replaced(k, "contact: frictionless", "contact: frictionless\n    jaws: {sphere: {center: [0, 0, 0], "
                                                          "radius: 0.01}}")),
            "DIR/scene.yaml:10:11: instruments[0].jaws: jaws are for grasp instruments (this one's contact is "
            "frictionless)");
  EXPECT_EQ(error_of(replaced(k, "contact: frictionless", "contact: grasp\n    jaws: {vertices: ids.txt}")),
            "DIR/scene.yaml:10:11: instruments[0].jaws: the jaws are a region in the tool frame: box, sphere, "
            "half_space or not (no vertex list)");
  EXPECT_EQ(error_of(replaced(k, "{t: 1.0, position: [0, 0, 0.065]}", "{t: 1.0, event: grasp}")),
            "DIR/scene.yaml:13:25: instruments[0].script[2].event: grasp events need `contact: grasp` (this "
            "instrument's is frictionless)");
  EXPECT_EQ(error_of(replaced(k, "{t: 1.0, position: [0, 0, 0.065]}", "{t: 1.0, force: [0, 0, 1]}")),
            "DIR/scene.yaml:13:25: instruments[0].script[2].force: forces drive dynamic instruments; a kinematic one "
            "follows its poses (use motion: {dynamic: {mass: KG}})");
  EXPECT_EQ(error_of(replaced(k, "motion: kinematic", "motion: {dynamic: {mass: 0.1}}")),
            "DIR/scene.yaml:12:28: instruments[0].script[1].position: a dynamic instrument moves under gravity, the "
            "organ and its `force` keys: only the first key may give a pose (its start)");
  EXPECT_EQ(error_of(k + "variants: [{name: soft, material: {shear_modulus: 1.0e3}}, {name: soft, material: "
                         "{poisson_ratio: 0.3}}]\n"),
            "DIR/scene.yaml:17:67: variants[1].name: duplicate variant name 'soft' (also variants[0])");
  EXPECT_EQ(error_of(k + "variants: [{name: stiff, material: {shear_modulus: -4}}]\n"),
            "DIR/scene.yaml:17:52: variants[0].material.shear_modulus: must be > 0 Pa, got '-4'");
  EXPECT_EQ(error_of(replaced(k,
                              "    script:\n      - {t: 0.0, position: [0, 0, 0.062]}\n"
                              "      - {t: 0.5, position: [0, 0, 0.057], orientation: [1, 0, 0, 0]}\n"
                              "      - {t: 1.0, position: [0, 0, 0.065]}\n",
                              "")),
            "DIR/scene.yaml:6:5: instruments[0].script: required field is missing");
  EXPECT_EQ(error_of(replaced(k, "orientation: [1, 0, 0, 0]", "orientation: [1, 0, 0]")),
            "DIR/scene.yaml:12:56: instruments[0].script[1].orientation: expected a quaternion [w, x, y, z], got a "
            "list of 3");
  EXPECT_EQ(error_of(replaced(k, "position: [0, 0, 0.062]", "pos: [0, 0, 0.062]")),
            "DIR/scene.yaml:11:18: instruments[0].script[0].pos: unknown key (expected one of: t, position, "
            "orientation, event, force)");
  EXPECT_EQ(error_of(replaced(k, "{t: 0.0, position: [0, 0, 0.062]}", "{t: 0.0, event: squeeze}")),
            "DIR/scene.yaml:11:25: instruments[0].script[0].event: unknown event 'squeeze' (expected grasp or "
            "release)");
  EXPECT_EQ(error_of(replaced(k, "dt: 0.001", "dt: fast")),
            "DIR/scene.yaml:15:18: simulation.dt: expected a number, got 'fast'");
  EXPECT_EQ(error_of(replaced(k, "substeps: 1", "substeps: 0")),
            "DIR/scene.yaml:15:35: simulation.substeps: must be >= 1, got '0'");
  EXPECT_EQ(error_of(replaced(k, "every: 10", "every: 2.5")),
            "DIR/scene.yaml:16:17: output.every: expected an integer, got '2.5'");
  EXPECT_EQ(error_of(replaced(k, "vtk: true", "vtk: maybe")),
            "DIR/scene.yaml:16:26: output.vtk: expected true or false, got 'maybe'");
  EXPECT_EQ(error_of(replaced(k, "1.5]", "3.5]")),
            "DIR/scene.yaml:16:49: output.snapshots[1]: is after the end of the simulation (duration 2 s)");
  EXPECT_EQ(error_of(replaced(k, "frequency_hz: 8, damping_ratio: 1", "frequency_hz: 8, stiffness: 1")),
            "DIR/scene.yaml:14:12: restoring: give either {frequency_hz, damping_ratio} or {stiffness, damping}, not "
            "both");
  EXPECT_EQ(error_of(replaced(k, "  - name: probe", "  - name: probe\n    colour: red")),
            "DIR/scene.yaml:7:5: instruments[0].colour: unknown key (expected one of: name, shape, motion, contact, "
            "jaws, between_vertices, script)");
  EXPECT_EQ(error_of(replaced(k, "gravity: [0, 0, -9.81]", "gravity: [0, 0]")),
            "DIR/scene.yaml:15:62: simulation.gravity: expected a list of 3 numbers, got a list of 2");
  EXPECT_EQ(error_of(replaced(k, "shape: {sphere: {radius: 0.005}}",
                              "shape: {hull: {points: [[0,0,0],[1,0,0],[0,1,0],[1,1,0]]}}")),
            "DIR/scene.yaml:7:28: instruments[0].shape.hull.points: points are coplanar (a hull needs volume)");
  EXPECT_EQ(error_of(replaced(k, "restoring:", "  - name: probe\n    shape: {sphere: {radius: 0.001}}\n"
                                                 "    script: [{t: 0, position: [0, 0, 0]}]\nrestoring:")),
            "DIR/scene.yaml:14:11: instruments[1].name: duplicate instrument name 'probe' (also instruments[0])");
  EXPECT_EQ(error_of(replaced(replaced(replaced(k, "position: [0, 0, 0.062]", "orientation: [1, 0, 0, 0]"),
                                       "position: [0, 0, 0.057], ", ""),
                              "position: [0, 0, 0.065]", "event: release")),
            "DIR/scene.yaml:11:7: instruments[0].script: no key gives a position");
  EXPECT_EQ(error_of(kScene + "instruments: []\n"),
            "DIR/scene.yaml:12:14: instruments: expected a non-empty list of instruments ({name, shape, motion, "
            "contact, script}), got an empty list");
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// Issue 11, class 4: every count derived from user numbers is bounded before use. The probe scene's simulation line
// is "simulation: {dt: 0.002, substeps: 1, duration: 0.3, ...}" (tests/test_support.hpp).
TEST_F(SceneTest, StepCountsAndThreadsAreBounded) {
  const std::string probe = testing_support::kTinyProbeScene;
  const std::string sim = "simulation: {dt: 0.002, substeps: 1, duration: 0.3, gravity: [0, 0, -9.81]}";
  // dt so small that duration / dt overflows any count (once: one step run, the full duration claimed).
  EXPECT_EQ(error_of(replaced(probe, sim, "simulation: {dt: 1.0e-300, duration: 0.3}")),
            "DIR/scene.yaml:15:38: simulation.duration: more than 1e8 steps of simulation.dt (duration 0.3 s, "
            "dt 1e-300 s)");
  // Substeps count too (1e9 substeps ran forever).
  EXPECT_EQ(error_of(replaced(probe, sim, "simulation: {dt: 0.002, substeps: 1000000000, duration: 0.3}")),
            "DIR/scene.yaml:15:35: simulation.substeps: more than 1e8 substeps in all (duration 0.3 s / dt 0.002 s x "
            "1000000000)");
  // An implicit duration (the scripts' end + 1 s) is bounded like an explicit one: a key at t = 1e9 s.
  EXPECT_EQ(error_of(replaced(replaced(probe, sim, "simulation: {dt: 0.002}"), "{t: 0.1, position",
                              "{t: 1.0e9, position")),
            "DIR/scene.yaml:15:18: simulation.dt: more than 1e8 steps of simulation.dt (duration the scripts' end + "
            "1 s = 1e+09 s, dt 0.002 s)");
  // A step longer than the run is an error, not one silent step.
  EXPECT_EQ(error_of(replaced(probe, sim, "simulation: {dt: 2.0, duration: 0.3}")),
            "DIR/scene.yaml:15:18: simulation.dt: is longer than the simulation (duration 0.3 s): the run would be "
            "one step of 2 s");
  // More assembly threads than the hardware: capped, with a warning naming the line.
  const Scene s = parse(probe + "bem: {threads: 100000}\n");
  const int hardware = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  EXPECT_EQ(s.spec.options.threads, hardware);
  ASSERT_FALSE(s.warnings.empty());
  EXPECT_EQ(replaced(s.warnings.back(), dir_.string() + "/", "DIR/"), "DIR/scene.yaml:17:16: bem.threads: 100000 capped at the " + std::to_string(hardware) +
                                   " hardware threads")
      << s.warnings.back();
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// Issue 11, classes 5 and 8: gravity is bounded (1e300 gave NaN poses); a mesh file whose size is implausible for an
// organ (a millimetre file read as metres) gets a warning that names the fix.
TEST_F(SceneTest, GravityBoundAndImplausibleOrganSize) {
  const std::string probe = testing_support::kTinyProbeScene;
  EXPECT_EQ(error_of(replaced(probe, "gravity: [0, 0, -9.81]", "gravity: [0, 0, -1.0e300]")),
            "DIR/scene.yaml:15:62: simulation.gravity: must be at most 1e4 m/s^2 in magnitude (1000 g), got 1e+300 "
            "m/s^2");
  // A 100 x 100 x 50 box written in millimetres.
  write("box_mm.obj", [] {
    std::string obj;
    for (int i = 0; i < 8; ++i)
      obj += "v " + std::to_string(i & 1 ? 50 : -50) + " " + std::to_string(i & 2 ? 50 : -50) + " " +
             std::to_string(i & 4 ? 50 : 0) + "\n";
    for (const char* f : {"1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"}) obj += std::string("f ") + f + "\n";
    return obj;
  }());
  const std::string mm = replaced(probe, "mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}",
                                  "mesh: box_mm.obj");
  const Scene s = parse(replaced(replaced(mm, "max: [1, 1, 0.0005]", "max: [1000, 1000, 0.5]"), "min: [-1, -1, -1]",
                                 "min: [-1000, -1000, -1]"));
  bool warned = false;
  for (const std::string& w : s.warnings)
    warned |= w.find("organ.mesh: the organ is 100 m across (after mesh_scale 1), implausible for an organ; a file in "
                     "millimetres needs mesh_scale: 0.001") != std::string::npos;
  EXPECT_TRUE(warned) << (s.warnings.empty() ? "(no warnings)" : s.warnings.front());
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// organ.mesh: {file, scale, remesh}: a fine icosphere in millimetres prepared on load to a BEM mesh of about the
// target size (prepare_mesh), the input kept as the visual mesh, the result cached beside the model cache under a key
// of the file and the options: a second load reads it back bit for bit, other options make another entry.
TEST_F(SceneTest, RemeshOnLoadPreparesCachesAndKeepsTheInputAsVisual) {
  SurfaceMesh fine = generate_mesh({"icosphere", {{"radius", {40.0}}, {"subdivisions", {4}}}});  // 2562 V, mm
  save_mesh(fine, dir_ / "fine.obj");
  const std::string scene_text = R"(organ:
  mesh: {file: fine.obj, scale: 0.001, remesh: {target_vertices: 400}}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, -0.03]}}]
loads:
  - name: top
    pressure: 500
    region: {box: {min: [-0.05, -0.05, 0.03], max: [0.05, 0.05, 0.05]}}
cache: true
)";
  const Scene a = parse(scene_text);
  const int nv = static_cast<int>(a.spec.mesh.vertices.rows());
  EXPECT_NEAR(nv, 400, 40) << "decimated to about the target";
  EXPECT_NEAR(a.spec.mesh.vertices.col(0).maxCoeff(), 0.040, 0.040 * 0.02) << "scaled to metres";
  ASSERT_TRUE(a.visual.has_value());
  EXPECT_EQ(a.visual->vertices.rows(), fine.vertices.rows()) << "the input is the visual mesh";
  EXPECT_DOUBLE_EQ(a.visual->vertices.col(0).maxCoeff(), 0.001 * fine.vertices.col(0).maxCoeff());
  const auto said = [](const Scene& s, const std::string& what) {
    for (const std::string& w : s.warnings)
      if (w.find(what) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(said(a, "organ.mesh.remesh: prepared fine.obj (2562 vertices, 5120 triangles) for the BEM"));
  EXPECT_TRUE(said(a, "; cached in "));
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir_)) entries += e.path().string().find(".mesh-") != std::string::npos;
  EXPECT_EQ(entries, 1);
  const Scene b = parse(scene_text);  // from the cache, the same mesh to the bit
  EXPECT_TRUE(said(b, "organ.mesh.remesh: read the prepared mesh from the cache "));
  EXPECT_EQ(b.spec.mesh.vertices, a.spec.mesh.vertices);
  EXPECT_EQ(b.spec.mesh.triangles, a.spec.mesh.triangles);
  parse(replaced(scene_text, "target_vertices: 400", "target_vertices: 300"));  // another key, another entry
  entries = 0;
  for (const auto& e : fs::directory_iterator(dir_)) entries += e.path().string().find(".mesh-") != std::string::npos;
  EXPECT_EQ(entries, 2);
  // Without a cache: prepared each time, the same mesh (it is always read back from its 17-digit file).
  const Scene c = parse(replaced(scene_text, "cache: true\n", ""));
  EXPECT_EQ(c.spec.mesh.vertices, a.spec.mesh.vertices);
}

TEST_F(SceneTest, RemeshOnLoadErrors) {
  SurfaceMesh fine = generate_mesh({"icosphere", {{"radius", {0.04}}, {"subdivisions", {2}}}});
  save_mesh(fine, dir_ / "s.obj");
  const std::string base = replaced(kScene, "  mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}",
                                    "  mesh: {file: s.obj, remesh: {target_vertices: 100}}");
  EXPECT_EQ(error_of(replaced(base, "remesh: {target_vertices: 100}", "remesh: {}")),
            "DIR/scene.yaml:2:31: organ.mesh.remesh: give target_vertices or edge_length (one of them)");
  EXPECT_EQ(error_of(replaced(base, "target_vertices: 100", "target_vertices: 100, edge_length: 0.01")),
            "DIR/scene.yaml:2:31: organ.mesh.remesh: give target_vertices or edge_length (one of them)");
  EXPECT_EQ(error_of(replaced(base, "target_vertices: 100", "target_vertices: 0")),  // 0 is not "none"
            "DIR/scene.yaml:2:49: organ.mesh.remesh.target_vertices: must be at least 4, got '0'");
  EXPECT_EQ(error_of(replaced(base, "target_vertices: 100", "target_vertices: 3")),
            "DIR/scene.yaml:2:49: organ.mesh.remesh.target_vertices: must be at least 4, got '3'");
  EXPECT_EQ(error_of(replaced(base, "target_vertices: 100", "target_vertices: 100, max_hole_edges: -1")),
            "DIR/scene.yaml:2:70: organ.mesh.remesh.max_hole_edges: must be >= 0, got '-1'");
  EXPECT_EQ(error_of(replaced(base, "target_vertices: 100", "target_verts: 100")),
            "DIR/scene.yaml:2:32: organ.mesh.remesh.target_verts: unknown key (expected one of: target_vertices, "
            "edge_length, largest_shell, max_hole_edges, hausdorff)");
  EXPECT_EQ(error_of(replaced(base, "file: s.obj", "file: s.obj, scale: -1")),
            "DIR/scene.yaml:2:30: organ.mesh.scale: must be a positive finite number, got '-1'");
  EXPECT_EQ(error_of(replaced(base, "  material:", "  mesh_scale: -1\n  material:")),
            "DIR/scene.yaml:3:15: organ.mesh_scale: must be a positive finite number, got '-1'");
  EXPECT_EQ(error_of(replaced(replaced(base, "file: s.obj", "file: s.obj, scale: 1"), "  material:",
                              "  mesh_scale: 1\n  material:")),
            "DIR/scene.yaml:3:15: organ.mesh_scale: give the scale once: organ.mesh.scale is set too");
  const std::string missing = error_of(replaced(base, "file: s.obj", "file: nothere.obj"));
  EXPECT_EQ(missing.rfind("DIR/scene.yaml:2:9: organ.mesh.file: ", 0), 0u) << missing;
}

// `organs:`: a list of named organs, each read by the `organ:` parser (paths organs[i]....), with the scene's numerics
// and restoring unless it gives its own, and a cache file per organ.
const std::string kTwoOrgans = R"(organs:
  - name: block
    mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}
    material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
    fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]
  - name: mass
    mesh: {generate: icosphere, radius: 0.02, center: [0.1, 0, 0.02], subdivisions: 1}
    material: {shear_modulus: 3.0e4, poisson_ratio: 0.4}
    fixed: {half_space: {point: [0, 0, 0.005], normal: [0, 0, -1]}}
    restoring: {frequency_hz: 5}
restoring: {frequency_hz: 8}
bem: {threads: 1}
cache: true
)";

TEST_F(SceneTest, OrgansListReadsEachOrganLikeOrgan) {
  const Scene s = parse(kTwoOrgans);
  ASSERT_EQ(s.organs.size(), 2u);
  const SceneOrgan& block = s.organs[0];
  const SceneOrgan& mass = s.organs[1];
  EXPECT_EQ(block.name, "block");
  EXPECT_EQ(mass.name, "mass");
  // The block is exactly the tiny box scene's organ.
  const Scene one = parse(kScene);
  EXPECT_EQ(block.spec.mesh.vertices, one.spec.mesh.vertices);
  EXPECT_EQ(block.spec.bc.fixed, one.spec.bc.fixed);
  EXPECT_EQ(block.spec.loadable, one.spec.loadable);
  EXPECT_EQ(block.mesh_source, "generate: box");
  EXPECT_DOUBLE_EQ(mass.spec.material.shear_modulus, 3.0e4);
  EXPECT_DOUBLE_EQ(mass.spec.material.poisson_ratio, 0.4);
  EXPECT_GT(count(mass.spec.bc.fixed), 0);
  EXPECT_GT(count(mass.spec.loadable), 0);
  for (const SceneOrgan* o : {&block, &mass}) EXPECT_EQ(o->spec.options.threads, 1) << o->name;  // the scene's bem
  ASSERT_TRUE(block.restoring && mass.restoring);
  EXPECT_NEAR(restoring_frequency_hz(*block.restoring), 8.0, 1e-12);  // the scene's restoring
  EXPECT_NEAR(restoring_frequency_hz(*mass.restoring), 5.0, 1e-12);   // its own
  EXPECT_EQ(block.cache_file, dir_ / "scene.block.obemcache");        // one cache per organ
  EXPECT_EQ(mass.cache_file, dir_ / "scene.mass.obemcache");
  EXPECT_TRUE(s.cache_file.empty());
  const std::vector<const SceneOrgan*> list = scene_organs(s);
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0], &block);
  EXPECT_EQ(list[1], &mass);
  // The one-organ form: the scene is its organ.
  ASSERT_EQ(scene_organs(one).size(), 1u);
  EXPECT_EQ(scene_organs(one)[0], static_cast<const SceneOrgan*>(&one));
  EXPECT_TRUE(one.organs.empty());
  EXPECT_EQ(one.name, "");
}

TEST_F(SceneTest, OrgansErrors) {
  const std::string organ = "organ:\n  mesh: {generate: box}\n  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}\n"
                            "  fixed: {box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}\n";
  EXPECT_EQ(error_of(organ + kTwoOrgans),
            "DIR/scene.yaml:5:1: organs: give `organ` (one organ) or `organs` (a list of named organs), not both "
            "(organ is given at line 1)");
  EXPECT_EQ(error_of("organs: []\n"),
            "DIR/scene.yaml:1:9: organs: expected a non-empty list of organs ({name, mesh, material, fixed, ...}), got "
            "an empty list");
  EXPECT_EQ(error_of("organs: {name: a}\n"),
            "DIR/scene.yaml:1:9: organs: expected a non-empty list of organs ({name, mesh, material, fixed, ...}), got "
            "a mapping");
  EXPECT_EQ(error_of("organs: [3]\n"),
            "DIR/scene.yaml:1:10: organs[0]: expected a mapping with the keys name, mesh, mesh_scale, material, fixed, "
            "displaced, loadable, allow_self_intersection, visual, restoring, got '3'");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "  - name: block\n", "  -\n")),
            "DIR/scene.yaml:3:5: organs[0].name: required field is missing");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "name: mass", "name: ../mass")),
            "DIR/scene.yaml:6:11: organs[1].name: '../mass' is not a usable name (use letters, digits, '_', '-', '.'; "
            "not starting with '.' or '-')");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "name: mass", "name: summary.json")),
            "DIR/scene.yaml:6:11: organs[1].name: 'summary.json' is the run's summary file beside the organs' "
            "folders: name the organ otherwise");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "name: mass", "name: block")),
            "DIR/scene.yaml:6:11: organs[1].name: duplicate organ name 'block' (also organs[0])");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "shear_modulus: 3.0e4", "shear_modulus: soft")),
            "DIR/scene.yaml:8:31: organs[1].material.shear_modulus: expected a number, got 'soft'");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "    restoring: {frequency_hz: 5}\n", "    loads: []\n")),
            "DIR/scene.yaml:10:5: organs[1].loads: unknown key (expected one of: name, mesh, mesh_scale, material, "
            "fixed, displaced, loadable, allow_self_intersection, visual, restoring)");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "frequency_hz: 5", "frequency_hz: -5")),
            "DIR/scene.yaml:10:31: organs[1].restoring.frequency_hz: must be finite and > 0 (Hz), got '-5'");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "normal: [0, 0, -1]",
                              "normal: [0, 0, 1]}}\n    fixed: {box: {min: [9, 9, 9], max: [9, 9, 9]")),
            "DIR/scene.yaml:10:5: organs[1].fixed: duplicate key (first given at line 9)");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "{half_space: {point: [0, 0, 0.005], normal: [0, 0, -1]}}",
                              "{box: {min: [9, 9, 9], max: [9, 9, 9]}}")),
            "DIR/scene.yaml:9:12: organs[1].fixed: selects no vertex (the mesh spans x [0.08, 0.12], y [-0.02, 0.02], "
            "z [0, 0.04])");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "    fixed: {half_space: {point: [0, 0, 0.005], normal: [0, 0, -1]}}\n", "")),
            "DIR/scene.yaml:6:5: organs[1]: no vertex has a prescribed displacement (the body can move freely): add a "
            "`fixed` region");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, "    restoring: {frequency_hz: 5}\n", "    mesh_scale: 0.001\n")),
            "DIR/scene.yaml:10:17: organs[1].mesh_scale: only applies to a mesh file (generator lengths are in "
            "metres)");
  const std::string sphere = "mesh: {generate: icosphere, radius: 0.02, center: [0.1, 0, 0.02], subdivisions: 1}";
  EXPECT_EQ(error_of(replaced(kTwoOrgans, sphere, "mesh: {file: mass.stl, remesh: {largest_shell: true}}")),
            "DIR/scene.yaml:7:36: organs[1].mesh.remesh: give target_vertices or edge_length (one of them)");
  EXPECT_EQ(error_of(replaced(kTwoOrgans, sphere, "mesh: {file: mass.stl, scale: 0}")),
            "DIR/scene.yaml:7:35: organs[1].mesh.scale: must be a positive finite number, got '0'");
  EXPECT_EQ(error_of(kTwoOrgans + "loads: []\n"),
            "DIR/scene.yaml:14:1: loads: static load cases need the one-organ `organ:` form (this scene has "
            "`organs:`)");
  EXPECT_EQ(error_of(kTwoOrgans + "variants: [{name: soft, material: {shear_modulus: 1}}]\n"),
            "DIR/scene.yaml:14:1: variants: material variants need the one-organ `organ:` form (this scene has "
            "`organs:`)");
}

// `output.mesh`: physics, visual or both; by default both for an organ with a visual mesh (what the VTK frames
// always wrote), else physics. visual and both need every organ to have a visual mesh.
TEST_F(SceneTest, OutputMeshKey) {
  save_mesh(generate_mesh({"icosphere", {{"radius", {0.02}}, {"center", {0.1, 0, 0.02}}, {"subdivisions", {2}}}}),
            dir_ / "mass_visual.obj");
  const std::string with_visual =
      replaced(kTwoOrgans, "    restoring: {frequency_hz: 5}\n", "    visual: mass_visual.obj\n");
  const Scene s = parse(with_visual);
  ASSERT_TRUE(s.organs[1].visual.has_value());
  EXPECT_EQ(s.organs[1].visual->vertices.rows(), 162);
  EXPECT_FALSE(s.output.mesh.has_value());
  EXPECT_EQ(output_mesh(s.output, s.organs[0]), OutputMesh::kPhysics);  // no visual mesh
  EXPECT_EQ(output_mesh(s.output, s.organs[1]), OutputMesh::kBoth);
  const Scene p = parse(with_visual + "output: {mesh: physics}\n");
  EXPECT_EQ(output_mesh(p.output, p.organs[1]), OutputMesh::kPhysics);
  const Scene one = parse(replaced(kScene, "  material:", "  visual: mass_visual.obj\n  material:") +
                          "output: {mesh: visual}\n");
  EXPECT_EQ(output_mesh(one.output, one), OutputMesh::kVisual);
  EXPECT_EQ(error_of(with_visual + "output: {mesh: rendered}\n"),
            "DIR/scene.yaml:14:16: output.mesh: expected physics, visual or both, got 'rendered'");
  EXPECT_EQ(error_of(with_visual + "output: {mesh: [visual]}\n"),
            "DIR/scene.yaml:14:16: output.mesh: expected physics, visual or both, got a list");
  EXPECT_EQ(error_of(with_visual + "output: {mesh: both}\n"),
            "DIR/scene.yaml:14:16: output.mesh: 'both' needs a visual mesh, and organ 'block' has none (give it "
            "`visual: FILE` or `mesh: {file, remesh}`, or write physics)");
  EXPECT_EQ(error_of(kScene + "output: {mesh: visual}\n"),
            "DIR/scene.yaml:12:16: output.mesh: 'visual' needs a visual mesh, and the organ has none (give it "
            "`visual: FILE` or `mesh: {file, remesh}`, or write physics)");
  EXPECT_EQ(error_of(replaced(with_visual, "visual: mass_visual.obj", "visual: [a.obj]")),
            "DIR/scene.yaml:10:13: organs[1].visual: expected a mesh file, got a list");
}

}  // namespace
}  // namespace organbem
