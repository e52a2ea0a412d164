/// @file Scene section organ.mesh: a mesh file (scaled, optionally prepared for the BEM and cached) or a generator.
#include <fstream>
#include <map>

#include <unistd.h>

#include "organbem/detail/hash.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_io.hpp"
#include "organbem/mesh_prepare.hpp"
#include "scene_reader.hpp"

namespace organbem::scene_io {
namespace fs = std::filesystem;
namespace {

// A millimetre file read as metres is a 20 m organ: say so when the size is implausible for surgery.
void warn_implausible_size(const Reader& r, const YAML::Node& node, double scale, const char* scale_key,
                           Scene& scene) {
  const Vertices& v = scene.spec.mesh.vertices;
  if (v.rows() == 0) return;
  const double extent = (v.colwise().maxCoeff() - v.colwise().minCoeff()).maxCoeff();
  if (extent > 1.0 || extent < 1e-3) {
    scene.warnings.push_back(r.where(node.Mark()) + ": organ.mesh: the organ is " + format_g(extent) +
                             " m across (after " + scale_key + " " + format_g(scale) + "), implausible for an organ; " +
                             (extent > 1.0 ? std::string("a file in millimetres needs ") + scale_key + ": 0.001"
                                           : std::string("a file in metres needs no ") + scale_key));
  }
}

/// The organ mesh read from `file` (checked, orientation repaired) with the size warning; `scale_key` names the
/// scale option in that warning.
void load_file_mesh(const Reader& r, const YAML::Node& node, const fs::path& file, double scale,
                    bool allow_self_intersection, const char* scale_key, Scene& scene) {
  scene.mesh_source = file.string();
  try {
    scene.spec.mesh = load_mesh(file, scale, &scene.warnings, allow_self_intersection);
  } catch (const Error& e) {
    r.fail(node.Mark(), "organ.mesh", e.what());
  }
  warn_implausible_size(r, node, scale, scale_key, scene);
}

/// `organ.mesh: {file: F, scale: S, remesh: {target_vertices: N | edge_length: H, ...}}`: the file as it is, or
/// prepared for the BEM on load (prepare_mesh: repairs, decimation, isotropic remeshing), the result cached beside
/// the model cache (`cache:`) under a key of the file's bytes, the scale and the options; the input becomes the
/// visual mesh unless `organ.visual` names one.
OrganMesh read_mesh_file(const Reader& r, const YAML::Node& node, const YAML::Node* mesh_scale_node,
                         bool allow_self_intersection, Scene& scene) {
  const Fields f = r.fields(node, "organ.mesh", {"file", "scale", "remesh"});
  const fs::path file = r.resolve(r.string_value(f.at("file").value, "organ.mesh.file"));
  OrganMesh out;
  if (f.count("scale")) {
    if (mesh_scale_node != nullptr)
      r.fail(mesh_scale_node->Mark(), "organ.mesh_scale", "give the scale once: organ.mesh.scale is set too");
    out.scale = r.number(f.at("scale").value, "organ.mesh.scale");
    r.validated_value(f.at("scale").value, "organ.mesh.scale", [&] { validate_mesh_scale(out.scale, ""); });
  } else if (mesh_scale_node != nullptr) {
    out.scale = r.number(*mesh_scale_node, "organ.mesh_scale");
  }
  const double scale = out.scale;
  if (!f.count("remesh")) {
    load_file_mesh(r, node, file, scale, allow_self_intersection, "scale", scene);
    return out;
  }
  const YAML::Node& rn = f.at("remesh").value;
  const Fields rf = r.fields(rn, "organ.mesh.remesh",
                             {"target_vertices", "edge_length", "largest_shell", "max_hole_edges", "hausdorff"});
  PrepareOptions o;
  const auto count = [&](const char* key, int& value) {
    if (rf.count(key)) value = r.integer(rf.at(key).value, std::string("organ.mesh.remesh.") + key);
  };
  if (rf.count("target_vertices"))
    o.target_vertices = r.integer(rf.at("target_vertices").value, "organ.mesh.remesh.target_vertices");
  if (rf.count("edge_length"))
    o.edge_length = r.positive(rf.at("edge_length").value, "organ.mesh.remesh.edge_length", " m");
  const auto one_of = [&] {
    r.fail(rn.Mark(), "organ.mesh.remesh", "give target_vertices or edge_length (one of them)");
  };
  if (rf.count("target_vertices") == rf.count("edge_length")) one_of();
  if (rf.count("largest_shell"))
    o.largest_shell = r.boolean(rf.at("largest_shell").value, "organ.mesh.remesh.largest_shell");
  count("max_hole_edges", o.max_hole_edges);
  if (rf.count("hausdorff")) o.hausdorff = r.positive(rf.at("hausdorff").value, "organ.mesh.remesh.hausdorff", " m");
  r.validated(rn, "organ.mesh.remesh", "", [&] { validate_prepare_options(o); });  // prepare_mesh's ranges

  SurfaceMesh input;
  try {
    input = read_mesh_raw(file, scale);
  } catch (const Error& e) {
    r.fail(node.Mark(), "organ.mesh.file", e.what());
  }
  // The key: the file's bytes, the scale and every option prepare_mesh reads.
  Fnv1a key;
  {
    std::ifstream in(file, std::ios::binary);
    std::vector<char> buf(1 << 16);
    while (in.read(buf.data(), static_cast<std::streamsize>(buf.size())) || in.gcount() > 0)
      key.bytes(buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  key.pod(scale);
  // An unset target, edge length or bound hashes as the 0 that meant "none" before they were optional: same keys.
  key.pod(o.weld_tolerance), key.pod(o.max_hole_edges), key.pod(o.largest_shell), key.pod(o.target_vertices.value_or(0));
  key.pod(o.edge_length.value_or(0.0)), key.pod(o.hausdorff.value_or(0.0)), key.pod(o.max_normal_deviation_deg);
  key.pod(o.max_aspect_ratio);
  key.pod(o.feature_angle_deg), key.pod(o.remesh_iterations);
  const bool cached = !scene.cache_file.empty();
  const fs::path prepared =
      cached ? scene.cache_file.parent_path() / (scene.cache_file.stem().string() + ".mesh-" + key.hex() + ".off")
             : fs::temp_directory_path() / ("organbem-mesh-" + key.hex() + "-" + std::to_string(::getpid()) + ".off");
  std::string what;
  if (cached && fs::exists(prepared)) {
    what = "read the prepared mesh from the cache " + prepared.string();
  } else {
    PreparedMesh p;
    try {
      p = prepare_mesh(input, o);
    } catch (const Error& e) {
      r.fail(rn.Mark(), "organ.mesh.remesh", file.string() + ": " + e.what());
    }
    const PrepareReport& pr = p.report;
    what = "prepared " + file.filename().string() + " (" + std::to_string(pr.input.vertices) + " vertices, " +
           std::to_string(pr.input.triangles) + " triangles) for the BEM: welded " +
           std::to_string(pr.welded_vertices) + " vertices, dropped " +
           std::to_string(pr.degenerate_triangles + pr.duplicate_triangles) + " triangles, closed " +
           std::to_string(pr.filled_holes) + " holes, flipped " + std::to_string(pr.flipped_triangles) +
           " triangles, decimated" + (pr.remeshed ? " and remeshed" : "") + " to " +
           std::to_string(pr.output.vertices) + " vertices (min angle " + format_g(pr.output.min_angle_deg) +
           " deg, Hausdorff " + format_g(pr.hausdorff) + " m)";
    try {
      save_mesh(p.mesh, prepared);
      if (cached) what += "; cached in " + prepared.string();
    } catch (const Error& e) {
      r.fail(rn.Mark(), "organ.mesh.remesh", std::string("cannot write the prepared mesh: ") + e.what());
    }
  }
  // Always the mesh as read back from its file (17 digits): a cached and a fresh run are the same run.
  load_file_mesh(r, node, prepared, 1.0, allow_self_intersection, "scale", scene);
  if (!cached) fs::remove(prepared);
  scene.mesh_source = file.string() + " (remeshed)";
  scene.warnings.push_back(r.where(rn.Mark()) + ": organ.mesh.remesh: " + what);
  out.remeshed_input = std::move(input);
  return out;
}

/// `organ.mesh: {generate: KIND, PARAM: NUMBER or [NUMBERS], ...}`.
void read_generated_mesh(const Reader& r, const YAML::Node& node, Scene& scene) {
  MeshRecipe recipe;
  bool has_kind = false;
  std::map<std::string, int> seen;
  for (auto it = node.begin(); it != node.end(); ++it) {
    const YAML::Node key = it->first;
    const YAML::Node value = it->second;
    if (!key.IsScalar()) r.fail(key.Mark(), "organ.mesh", "a key must be a plain name, got " + describe(key));
    const std::string name = key.Scalar();
    const std::string path = child_path("organ.mesh", name);
    if (seen.count(name)) {
      r.fail(key.Mark(), path, "duplicate key (first given at line " + std::to_string(seen[name]) + ")");
    }
    seen[name] = key.Mark().line + 1;
    if (name == "generate") {
      recipe.kind = r.string_value(value, path);
      has_kind = true;
    } else if (value.IsSequence()) {
      std::vector<double> values;
      for (std::size_t i = 0; i < value.size(); ++i) values.push_back(r.number(value[i], index_path(path, i)));
      recipe.params[name] = values;
    } else if (value.IsScalar()) {
      recipe.params[name] = {r.number(value, path)};
    } else {
      r.fail(value.Mark(), path, "expected a number or a list of numbers, got " + describe(value));
    }
  }
  if (!has_kind) {
    r.fail(node.Mark(), "organ.mesh.generate",
           "required field is missing (write `mesh: {generate: KIND, ...}` or `mesh: FILE`)");
  }
  scene.mesh_source = "generate: " + recipe.kind;
  try {
    scene.spec.mesh = generate_mesh(recipe);
  } catch (const Error& e) {
    r.fail(node.Mark(), "organ.mesh", e.what());
  }
}

}  // namespace

OrganMesh read_mesh(const Reader& r, const YAML::Node& node, const YAML::Node* scale_node,
                    const YAML::Node* allow_node, Scene& scene) {
  OrganMesh out;
  if (scale_node != nullptr) {
    out.scale = r.number(*scale_node, "organ.mesh_scale");
    r.validated_value(*scale_node, "organ.mesh_scale", [&] { validate_mesh_scale(out.scale, ""); });
  }
  const bool allow_self_intersection = allow_node != nullptr && r.boolean(*allow_node, "organ.allow_self_intersection");
  if (node.IsScalar() && !node.IsNull()) {
    load_file_mesh(r, node, r.resolve(node.Scalar()), out.scale, allow_self_intersection, "mesh_scale", scene);
  } else if (node.IsMap() && node["file"]) {
    out = read_mesh_file(r, node, scale_node, allow_self_intersection, scene);
  } else if (node.IsMap()) {
    if (scale_node != nullptr) {
      r.fail(scale_node->Mark(), "organ.mesh_scale", "only applies to a mesh file (generator lengths are in metres)");
    }
    if (allow_node != nullptr) {
      r.fail(allow_node->Mark(), "organ.allow_self_intersection",
             "only applies to a mesh file (generated meshes do not intersect themselves)");
    }
    read_generated_mesh(r, node, scene);
  } else {
    r.fail(node.Mark(), "organ.mesh", "expected a mesh file path or `{generate: KIND, ...}`, got " + describe(node));
  }
  if (scene.spec.mesh.vertices.rows() == 0 || scene.spec.mesh.triangles.rows() == 0) {
    r.fail(node.Mark(), "organ.mesh", "the mesh is empty");
  }
  return out;
}

}  // namespace organbem::scene_io
