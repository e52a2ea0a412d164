/// @file Scene files (YAML): the top-level keys, each read by its section (scene_<section>.cpp) through the reader of
/// scene_reader.hpp, with "FILE:LINE:COLUMN: FIELD: what" errors.
#include "organbem/scene.hpp"

#include <fstream>
#include <sstream>

#include "scene_reader.hpp"

namespace organbem {
namespace fs = std::filesystem;

Scene scene_variant(const Scene& scene, std::size_t i) {
  if (i >= scene.variants.size()) {
    throw Error(scene.file.string() + ": variants: no variant " + std::to_string(i) + " (the scene has " +
                std::to_string(scene.variants.size()) + ")");
  }
  Scene out = scene;
  const SceneVariant& v = scene.variants[i];
  out.spec.material = v.material;
  out.variant = v.name;
  out.variants.clear();
  if (!out.cache_file.empty()) out.cache_file = scene_io::named_cache(out.cache_file, v.name);
  return out;
}

std::vector<const SceneOrgan*> scene_organs(const Scene& scene) {
  std::vector<const SceneOrgan*> out;
  if (scene.organs.empty()) out.push_back(&scene);
  for (const SceneOrgan& o : scene.organs) out.push_back(&o);
  return out;
}

OutputMesh output_mesh(const OutputSpec& output, const SceneOrgan& organ) {
  if (output.mesh) return *output.mesh;
  return organ.visual ? OutputMesh::kBoth : OutputMesh::kPhysics;
}

Scene parse_scene(const std::string& text, const fs::path& file) {
  using namespace scene_io;
  const Reader r(file);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    r.fail(e.mark, "", "invalid YAML: " + e.msg);
  }
  Scene scene;
  scene.file = file;
  if (!root.IsDefined() || root.IsNull()) r.fail(YAML::Mark(), "", "the scene is empty: it needs at least an `organ`");
  if (!root.IsMap()) {
    r.fail(root.Mark(), "", "expected a mapping with the keys organ, loads, bem, cache, got " + describe(root));
  }
  const Fields top = r.fields(root, "", {"description", "organ", "organs", "loads", "bem", "cache", "instruments",
                                         "restoring", "simulation", "output", "variants", "haptics"});
  if (top.count("description")) r.string_value(top.at("description").value, "description");
  const bool listed = top.count("organs") > 0;
  if (listed && top.count("organ")) {
    r.fail(top.at("organs").key.Mark(), "organs",
           "give `organ` (one organ) or `organs` (a list of named organs), not both (organ is given at line " +
               std::to_string(top.at("organ").key.Mark().line + 1) + ")");
  }
  if (!listed) r.require(top, "organ", root, "");
  // Sections that belong to one organ's mesh: with `organs:` they would not say which.
  for (const auto& [key, what] : {std::pair{"loads", "static load cases"}, {"variants", "material variants"}}) {
    if (listed && top.count(key)) {
      r.fail(top.at(key).key.Mark(), key,
             std::string(what) + " need the one-organ `organ:` form (this scene has `organs:`)");
    }
  }
  if (top.count("cache")) read_cache(r, top.at("cache").value, scene);  // first: a remeshed organ is cached beside it
  if (listed) {
    read_organs(r, top.at("organs").value, scene);
    scene.cache_file.clear();  // each organ has its own
  } else {
    const Entry& organ = top.at("organ");
    read_organ(r, organ.key, organ.value, "organ", false, scene, scene.warnings);
  }
  if (top.count("loads")) read_loads(r, top.at("loads").value, scene);
  if (top.count("bem")) read_bem(r, top.at("bem").value, scene);
  if (top.count("instruments")) read_instruments(r, top.at("instruments").value, scene);
  if (top.count("restoring")) read_restoring(r, top.at("restoring").value, "restoring", scene.restoring);
  for (SceneOrgan& o : scene.organs) {  // the scene's numerics, and its `restoring:` unless the organ gives its own
    o.spec.options = scene.spec.options;
    if (!o.restoring) o.restoring = scene.restoring;
  }
  if (top.count("simulation")) read_simulation(r, top.at("simulation").value, scene);
  if (top.count("output")) read_output(r, top.at("output").value, scene);
  if (top.count("variants")) read_variants(r, top.at("variants").value, scene);
  finish_simulation(r, top, scene);
  if (top.count("haptics")) read_haptics(r, top.at("haptics").value, scene);
  return scene;
}

Scene load_scene(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file.string() + ": cannot open the scene file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error(file.string() + ": cannot read the scene file");
  return parse_scene(text.str(), file);
}

}  // namespace organbem
