/// @file Scene sections organ (mesh, material, fixed, displaced, loadable, visual) and variants (other materials).
#include <algorithm>

#include "organbem/material.hpp"
#include "organbem/mesh_io.hpp"
#include "scene_reader.hpp"

namespace organbem::scene_io {
namespace {

/// `AT.displaced`: one {region, displacement} or a list of them; their vertices become fixed.
void read_displaced(const Reader& r, const YAML::Node& node, const std::string& at, OrganModelSpec& spec) {
  const std::string displaced = child_path(at, "displaced");
  if (!node.IsSequence() && !node.IsMap()) {
    r.fail(node.Mark(), displaced, "expected a list of {region: ..., displacement: [x, y, z]}, got " + describe(node));
  }
  const Eigen::Index v_count = spec.mesh.vertices.rows();
  spec.bc.displacement = Vertices::Zero(v_count, 3);
  const std::size_t count = node.IsSequence() ? node.size() : 1;
  for (std::size_t i = 0; i < count; ++i) {
    const YAML::Node item = node.IsSequence() ? node[i] : node;
    const std::string path = node.IsSequence() ? index_path(displaced, i) : displaced;
    const Fields f = r.fields(item, path, {"region", "displacement"});
    const YAML::Node& region_node = r.require(f, "region", item, path).value;
    const Region region = read_region(r, region_node, child_path(path, "region"), spec.mesh);
    const Eigen::Vector3d u = r.vec3(r.require(f, "displacement", item, path).value, child_path(path, "displacement"));
    const std::vector<char> flags = vertices_of(r, region, region_node, child_path(path, "region"), spec.mesh);
    for (Eigen::Index v = 0; v < v_count; ++v) {
      if (!flags[static_cast<std::size_t>(v)]) continue;
      spec.bc.fixed[static_cast<std::size_t>(v)] = 1;
      spec.bc.displacement.row(v) = u.transpose();
    }
  }
}

}  // namespace

Material read_material(const Reader& r, const YAML::Node& node, const std::string& path, const Material& base,
                       bool require_all) {
  const Fields f = r.fields(node, path, {"shear_modulus", "poisson_ratio"});
  Material m = base;
  for (const auto& [key, value] : {std::pair{"shear_modulus", &m.shear_modulus}, {"poisson_ratio", &m.poisson_ratio}})
    if (require_all || f.count(key)) *value = r.number(r.require(f, key, node, path).value, child_path(path, key));
  if (f.empty()) r.fail(node.Mark(), path, "give shear_modulus and / or poisson_ratio");
  r.validated(node, path, "", [&] { validate_material(m); });  // the ranges (validate_material's rules)
  return m;
}

void read_organ(const Reader& r, const YAML::Node& key, const YAML::Node& node, const std::string& at, bool listed,
                SceneOrgan& organ, std::vector<std::string>& warnings) {
  std::vector<std::string> keys = {"mesh",     "mesh_scale", "material", "fixed", "displaced",
                                   "loadable", "allow_self_intersection", "visual"};
  if (listed) keys.insert(keys.begin(), "name"), keys.push_back("restoring");
  const Fields f = r.fields(node, at, keys);
  const auto path = [&](const char* field) { return child_path(at, field); };
  const Entry& mesh = r.require(f, "mesh", node, at);
  OrganMesh read = read_mesh(r, mesh.value, f.count("mesh_scale") ? &f.at("mesh_scale").value : nullptr,
                             f.count("allow_self_intersection") ? &f.at("allow_self_intersection").value : nullptr, at,
                             organ, warnings);
  organ.spec.material =
      read_material(r, r.require(f, "material", node, at).value, path("material"), Material{}, true);
  // The remeshed organ is drawn as it was given, unless `visual` names a surface to draw.
  if (read.remeshed_input && !f.count("visual")) organ.visual = std::move(*read.remeshed_input);
  if (f.count("visual")) {  // a rendered surface only: it may cross itself, it need not be closed
    const YAML::Node& v = f.at("visual").value;
    if (!v.IsScalar() || v.IsNull()) r.fail(v.Mark(), path("visual"), "expected a mesh file, got " + describe(v));
    try {
      organ.visual = load_mesh(r.resolve(v.Scalar()), read.scale, &warnings, true);
    } catch (const Error& e) {
      r.fail(v.Mark(), path("visual"), e.what());
    }
  }

  OrganModelSpec& spec = organ.spec;
  const std::size_t v_count = static_cast<std::size_t>(spec.mesh.vertices.rows());
  spec.bc.fixed.assign(v_count, 0);
  if (f.count("fixed")) {
    const YAML::Node& value = f.at("fixed").value;
    const std::vector<char> flags =
        vertices_of(r, read_region(r, value, path("fixed"), spec.mesh), value, path("fixed"), spec.mesh);
    for (std::size_t v = 0; v < v_count; ++v) spec.bc.fixed[v] = flags[v];
  }
  if (f.count("displaced")) read_displaced(r, f.at("displaced").value, at, spec);
  const long long fixed_count = std::count(spec.bc.fixed.begin(), spec.bc.fixed.end(), 1);
  if (fixed_count == 0) {
    r.fail(key.Mark(), at, "no vertex has a prescribed displacement (the body can move freely): add a `fixed` region");
  }
  if (fixed_count == static_cast<long long>(v_count)) {
    const Entry& where_fixed = f.count("fixed") ? f.at("fixed") : f.at("displaced");
    r.fail(where_fixed.value.Mark(), child_path(at, where_fixed.key.Scalar()),
           "every vertex of the mesh has a prescribed displacement: leave some free");
  }

  spec.loadable.assign(v_count, 0);
  if (f.count("loadable") && !(f.at("loadable").value.IsScalar() && f.at("loadable").value.Scalar() == "all")) {
    const YAML::Node& value = f.at("loadable").value;
    if (value.IsScalar() || value.IsNull()) {
      r.fail(value.Mark(), path("loadable"), "expected `all` or a region, got " + describe(value));
    }
    const std::vector<char> flags =
        vertices_of(r, read_region(r, value, path("loadable"), spec.mesh), value, path("loadable"), spec.mesh);
    bool any = false;
    for (std::size_t v = 0; v < v_count; ++v) {
      spec.loadable[v] = flags[v] && !spec.bc.fixed[v] ? 1 : 0;
      any = any || spec.loadable[v];
    }
    if (!any) r.fail(value.Mark(), path("loadable"), "selects only fixed vertices: a load needs free vertices");
  } else {
    for (std::size_t v = 0; v < v_count; ++v) spec.loadable[v] = spec.bc.fixed[v] ? 0 : 1;
  }
  if (f.count("restoring")) read_restoring(r, f.at("restoring").value, path("restoring"), organ.restoring);
}

void read_organs(const Reader& r, const YAML::Node& node, Scene& scene) {
  std::map<std::string, std::size_t> names;
  r.each_item(node, "organs", "organs ({name, mesh, material, fixed, ...})", [&](const YAML::Node& item,
                                                                                const std::string& at, std::size_t i) {
    SceneOrgan organ;
    if (item.IsMap()) {  // the name first: the organ's cache file is named by it (its other keys: read_organ)
      Fields named;
      for (auto it = item.begin(); it != item.end(); ++it) {
        if (it->first.IsScalar() && it->first.Scalar() == "name")
          named.try_emplace("name", Entry{it->first, it->second});
      }
      organ.name = unique_name(r, named, item, at, "organs", "organ", i, names);
      if (organ.name == "summary.json") {  // the output folder DIR/NAME beside DIR/summary.json
        r.fail(named.at("name").value.Mark(), child_path(at, "name"),
               "'summary.json' is the run's summary file beside the organs' folders: name the organ otherwise");
      }
    }
    // The scene's cache, one file per organ: SCENE.NAME.obemcache (a remeshed organ's mesh is cached beside it).
    if (!scene.cache_file.empty()) organ.cache_file = named_cache(scene.cache_file, organ.name);
    read_organ(r, item, item, at, true, organ, scene.warnings);
    scene.organs.push_back(std::move(organ));
  });
}

void read_variants(const Reader& r, const YAML::Node& node, Scene& scene) {
  std::map<std::string, std::size_t> names;
  r.each_item(node, "variants", "{name, material}", [&](const YAML::Node& item, const std::string& path, std::size_t i) {
    const Fields f = r.fields(item, path, {"name", "material"});
    SceneVariant v;
    v.name = unique_name(r, f, item, path, "variants", "variant", i, names);
    v.material = read_material(r, r.require(f, "material", item, path).value, child_path(path, "material"),
                               scene.spec.material, false);
    scene.variants.push_back(v);
  });
}

}  // namespace organbem::scene_io
