// Scene files: a valid scene fills the spec; every kind of mistake gives an exact FILE:LINE:COLUMN: FIELD: message.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "organbem/error.hpp"
#include "organbem/scene.hpp"

namespace organbem {
namespace {
namespace fs = std::filesystem;

// 4 x 4 x 2 box: 66 vertices, 128 triangles, 25 of them on the bottom (z = 0).
const std::string kScene = R"(organ:
  mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [4, 4, 2]}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]
loads:
  - name: patch
    traction: [0, 0, -1000]
    region: {box: {min: [-0.026, -0.026, 0.049], max: [0.026, 0.026, 0.051]}}
  - name: squeeze
    pressure: 500
    region: [{half_space: {point: [0.04, 0, 0], normal: [1, 0, 0]}}]
)";

/// A fresh folder per test.
class SceneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("organbem_scene_" + std::string(info->name()) + "_" + std::to_string(static_cast<long>(::getpid())));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path path = dir_ / name;
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }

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

  static std::string replaced(std::string text, const std::string& from, const std::string& to) {
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    return text;
  }

  fs::path dir_;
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
  EXPECT_EQ(scene.cache_file, dir_ / "scene.obemcache");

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
            "displaced, loadable)");
  EXPECT_EQ(error_of(replaced(kScene, "traction: [0, 0, -1000]", "tractions: [0, 0, -1000]")),
            "DIR/scene.yaml:7:5: loads[0].tractions: unknown key (expected one of: name, traction, pressure, region)");
  EXPECT_EQ(error_of(replaced(kScene, "{box: {min: [-1", "{cube: {min: [-1")),
            "DIR/scene.yaml:4:12: organ.fixed[0].cube: unknown key (expected one of: box, sphere, half_space, "
            "vertices, not)");
  EXPECT_EQ(error_of(kScene + "solver: lu\n"),
            "DIR/scene.yaml:12:1: solver: unknown key (expected one of: description, organ, loads, bem, cache)");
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
  EXPECT_EQ(error_of(kScene + "instruments:\n  - {name: probe}\n"),
            "DIR/scene.yaml:12:1: instruments: 'instruments' is not supported yet by this version");
  EXPECT_EQ(error_of("simulation: {dt: 0.01}\n" + kScene),
            "DIR/scene.yaml:1:1: simulation: 'simulation' is not supported yet by this version");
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

}  // namespace
}  // namespace organbem
