/// @file Scene section loads: static load cases (a traction and / or a pressure on the triangles of a region).
#include <set>

#include "scene_reader.hpp"

namespace organbem::scene_io {

void read_loads(const Reader& r, const YAML::Node& node, Scene& scene) {
  if (node.IsNull()) return;
  if (!node.IsSequence()) {
    r.fail(node.Mark(), "loads", "expected a list of load cases ({name, traction and/or pressure, region}), got " +
                                     describe(node));
  }
  OrganModelSpec& spec = scene.spec;
  const Eigen::Index f_count = spec.mesh.triangles.rows();
  std::map<std::string, std::size_t> names;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const YAML::Node item = node[i];
    const std::string path = index_path("loads", i);
    const Fields f = r.fields(item, path, {"name", "traction", "pressure", "region"});
    const YAML::Node& name_node = r.require(f, "name", item, path).value;
    SurfaceLoad load;
    load.name = r.string_value(name_node, child_path(path, "name"));
    if (!good_folder_name(load.name)) {
      r.fail(name_node.Mark(), child_path(path, "name"),
             "'" + load.name +
                 "' is not usable as a folder name (use letters, digits, '_', '-', '.'; not starting with '.' or '-')");
    }
    if (names.count(load.name)) {
      r.fail(name_node.Mark(), child_path(path, "name"),
             "duplicate load name '" + load.name + "' (also " + index_path("loads", names[load.name]) + ")");
    }
    names[load.name] = i;
    if (!f.count("traction") && !f.count("pressure")) {
      r.fail(item.Mark(), path, "a load case needs a `traction` and/or a `pressure`");
    }
    Eigen::Vector3d traction = Eigen::Vector3d::Zero();
    double pressure = 0.0;
    if (f.count("traction")) traction = r.vec3(f.at("traction").value, child_path(path, "traction"));
    if (f.count("pressure")) pressure = r.number(f.at("pressure").value, child_path(path, "pressure"));
    const YAML::Node& region_node = r.require(f, "region", item, path).value;
    const std::string region_path = child_path(path, "region");
    const std::vector<char> flags =
        triangles_of(r, read_region(r, region_node, region_path, spec.mesh), region_node, region_path, spec.mesh);
    load.traction = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(f_count, 3);
    load.pressure = Eigen::VectorXd::Zero(f_count);
    std::set<int> outside;
    for (Eigen::Index t = 0; t < f_count; ++t) {
      if (!flags[static_cast<std::size_t>(t)]) continue;
      load.traction.row(t) = traction.transpose();
      load.pressure[t] = pressure;
      for (int k = 0; k < 3; ++k) {
        const int v = spec.mesh.triangles(t, k);
        if (!spec.bc.fixed[static_cast<std::size_t>(v)] && !spec.loadable[static_cast<std::size_t>(v)]) {
          outside.insert(v);
        }
      }
    }
    if (!outside.empty()) {
      scene.warnings.push_back(r.where(region_node.Mark()) + ": " + region_path + ": load '" + load.name +
                               "' touches " + std::to_string(outside.size()) +
                               " free vertices outside organ.loadable (solve_static_by_basis will refuse it)");
    }
    spec.loads.push_back(std::move(load));
  }
}

}  // namespace organbem::scene_io
