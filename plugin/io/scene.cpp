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
  if (!out.cache_file.empty()) {
    fs::path c = out.cache_file;
    out.cache_file = c.parent_path() / (c.stem().string() + "." + v.name + c.extension().string());
  }
  return out;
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
  const Fields top = r.fields(root, "", {"description", "organ", "loads", "bem", "cache", "instruments", "restoring",
                                         "simulation", "output", "variants", "haptics"});
  if (top.count("description")) r.string_value(top.at("description").value, "description");
  const Entry& organ = r.require(top, "organ", root, "");
  if (top.count("cache")) read_cache(r, top.at("cache").value, scene);  // first: a remeshed organ is cached beside it
  read_organ(r, organ, scene);
  if (top.count("loads")) read_loads(r, top.at("loads").value, scene);
  if (top.count("bem")) read_bem(r, top.at("bem").value, scene);
  if (top.count("instruments")) read_instruments(r, top.at("instruments").value, scene);
  if (top.count("restoring")) read_restoring(r, top.at("restoring").value, scene);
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
