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
                           const std::string& at, SceneOrgan& organ, std::vector<std::string>& warnings) {
  const Vertices& v = organ.spec.mesh.vertices;
  if (v.rows() == 0) return;
  const double extent = (v.colwise().maxCoeff() - v.colwise().minCoeff()).maxCoeff();
  if (extent > 1.0 || extent < 1e-3) {
    warnings.push_back(r.where(node.Mark()) + ": " + child_path(at, "mesh") + ": the organ is " + format_g(extent) +
                             " m across (after " + scale_key + " " + format_g(scale) + "), implausible for an organ; " +
                             (extent > 1.0 ? std::string("a file in millimetres needs ") + scale_key + ": 0.001"
                                           : std::string("a file in metres needs no ") + scale_key));
  }
}

/// The organ mesh read from `file` (checked, orientation repaired) with the size warning; `scale_key` names the
/// scale option in that warning.
void load_file_mesh(const Reader& r, const YAML::Node& node, const fs::path& file, double scale,
                    bool allow_self_intersection, const char* scale_key, const std::string& at, SceneOrgan& organ,
                    std::vector<std::string>& warnings) {
  organ.mesh_source = file.string();
  try {
    organ.spec.mesh = load_mesh(file, scale, &warnings, allow_self_intersection);
  } catch (const Error& e) {
    r.fail(node.Mark(), child_path(at, "mesh"), e.what());
  }
  warn_implausible_size(r, node, scale, scale_key, at, organ, warnings);
}

/// `organ.mesh: {file: F, scale: S, remesh: {target_vertices: N | edge_length: H, ...}}`: the file as it is, or
/// prepared for the BEM on load (prepare_mesh: repairs, decimation, isotropic remeshing), the result cached beside
/// the model cache (`cache:`) under a key of the file's bytes, the scale and the options; the input becomes the
/// visual mesh unless `organ.visual` names one.
OrganMesh read_mesh_file(const Reader& r, const YAML::Node& node, const YAML::Node* mesh_scale_node,
                         bool allow_self_intersection, const std::string& at, SceneOrgan& organ,
                         std::vector<std::string>& warnings) {
  const std::string mesh_path = child_path(at, "mesh"), remesh_path = child_path(mesh_path, "remesh");
  const Fields f = r.fields(node, mesh_path, {"file", "scale", "remesh"});
  const fs::path file = r.resolve(r.string_value(f.at("file").value, child_path(mesh_path, "file")));
  OrganMesh out;
  if (f.count("scale")) {
    if (mesh_scale_node != nullptr)
      r.fail(mesh_scale_node->Mark(), child_path(at, "mesh_scale"),
             "give the scale once: " + child_path(mesh_path, "scale") + " is set too");
    out.scale = r.number(f.at("scale").value, child_path(mesh_path, "scale"));
    r.validated_value(f.at("scale").value, child_path(mesh_path, "scale"), [&] { validate_mesh_scale(out.scale, ""); });
  } else if (mesh_scale_node != nullptr) {
    out.scale = r.number(*mesh_scale_node, child_path(at, "mesh_scale"));
  }
  const double scale = out.scale;
  if (!f.count("remesh")) {
    load_file_mesh(r, node, file, scale, allow_self_intersection, "scale", at, organ, warnings);
    return out;
  }
  const YAML::Node& rn = f.at("remesh").value;
  const Fields rf = r.fields(rn, remesh_path,
                             {"target_vertices", "edge_length", "largest_shell", "max_hole_edges", "hausdorff"});
  PrepareOptions o;
  const auto count = [&](const char* key, int& value) {
    if (rf.count(key)) value = r.integer(rf.at(key).value, child_path(remesh_path, key));
  };
  if (rf.count("target_vertices"))
    o.target_vertices = r.integer(rf.at("target_vertices").value, child_path(remesh_path, "target_vertices"));
  if (rf.count("edge_length"))
    o.edge_length = r.positive(rf.at("edge_length").value, child_path(remesh_path, "edge_length"), " m");
  const auto one_of = [&] {
    r.fail(rn.Mark(), remesh_path, "give target_vertices or edge_length (one of them)");
  };
  if (rf.count("target_vertices") == rf.count("edge_length")) one_of();
  if (rf.count("largest_shell"))
    o.largest_shell = r.boolean(rf.at("largest_shell").value, child_path(remesh_path, "largest_shell"));
  count("max_hole_edges", o.max_hole_edges);
  if (rf.count("hausdorff"))
    o.hausdorff = r.positive(rf.at("hausdorff").value, child_path(remesh_path, "hausdorff"), " m");
  r.validated(rn, remesh_path, "", [&] { validate_prepare_options(o); });  // prepare_mesh's ranges

  SurfaceMesh input;
  try {
    input = read_mesh_raw(file, scale);
  } catch (const Error& e) {
    r.fail(node.Mark(), child_path(mesh_path, "file"), e.what());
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
  const bool cached = !organ.cache_file.empty();
  const fs::path prepared =
      cached ? organ.cache_file.parent_path() / (organ.cache_file.stem().string() + ".mesh-" + key.hex() + ".off")
             : fs::temp_directory_path() / ("organbem-mesh-" + key.hex() + "-" + std::to_string(::getpid()) + ".off");
  std::string what;
  if (cached && fs::exists(prepared)) {
    what = "read the prepared mesh from the cache " + prepared.string();
  } else {
    PreparedMesh p;
    try {
      p = prepare_mesh(input, o);
    } catch (const Error& e) {
      r.fail(rn.Mark(), remesh_path, file.string() + ": " + e.what());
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
      r.fail(rn.Mark(), remesh_path, std::string("cannot write the prepared mesh: ") + e.what());
    }
  }
  // Always the mesh as read back from its file (17 digits): a cached and a fresh run are the same run.
  load_file_mesh(r, node, prepared, 1.0, allow_self_intersection, "scale", at, organ, warnings);
  if (!cached) fs::remove(prepared);
  organ.mesh_source = file.string() + " (remeshed)";
  warnings.push_back(r.where(rn.Mark()) + ": " + remesh_path + ": " + what);
  out.remeshed_input = std::move(input);
  return out;
}

/// `organ.mesh: {generate: KIND, PARAM: NUMBER or [NUMBERS], ...}`.
void read_generated_mesh(const Reader& r, const YAML::Node& node, const std::string& mesh_path, SceneOrgan& organ) {
  MeshRecipe recipe;
  bool has_kind = false;
  std::map<std::string, int> seen;
  for (auto it = node.begin(); it != node.end(); ++it) {
    const YAML::Node key = it->first;
    const YAML::Node value = it->second;
    if (!key.IsScalar()) r.fail(key.Mark(), mesh_path, "a key must be a plain name, got " + describe(key));
    const std::string name = key.Scalar();
    const std::string path = child_path(mesh_path, name);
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
    r.fail(node.Mark(), child_path(mesh_path, "generate"),
           "required field is missing (write `mesh: {generate: KIND, ...}` or `mesh: FILE`)");
  }
  organ.mesh_source = "generate: " + recipe.kind;
  try {
    organ.spec.mesh = generate_mesh(recipe);
  } catch (const Error& e) {
    r.fail(node.Mark(), mesh_path, e.what());
  }
}

}  // namespace

OrganMesh read_mesh(const Reader& r, const YAML::Node& node, const YAML::Node* scale_node,
                    const YAML::Node* allow_node, const std::string& at, SceneOrgan& organ,
                    std::vector<std::string>& warnings) {
  const std::string mesh_path = child_path(at, "mesh"), scale_path = child_path(at, "mesh_scale");
  const std::string allow_path = child_path(at, "allow_self_intersection");
  OrganMesh out;
  if (scale_node != nullptr) {
    out.scale = r.number(*scale_node, scale_path);
    r.validated_value(*scale_node, scale_path, [&] { validate_mesh_scale(out.scale, ""); });
  }
  const bool allow_self_intersection = allow_node != nullptr && r.boolean(*allow_node, allow_path);
  if (node.IsScalar() && !node.IsNull()) {
    load_file_mesh(r, node, r.resolve(node.Scalar()), out.scale, allow_self_intersection, "mesh_scale", at, organ,
                   warnings);
  } else if (node.IsMap() && node["file"]) {
    out = read_mesh_file(r, node, scale_node, allow_self_intersection, at, organ, warnings);
  } else if (node.IsMap()) {
    if (scale_node != nullptr) {
      r.fail(scale_node->Mark(), scale_path, "only applies to a mesh file (generator lengths are in metres)");
    }
    if (allow_node != nullptr) {
      r.fail(allow_node->Mark(), allow_path,
             "only applies to a mesh file (generated meshes do not intersect themselves)");
    }
    read_generated_mesh(r, node, mesh_path, organ);
  } else {
    r.fail(node.Mark(), mesh_path, "expected a mesh file path or `{generate: KIND, ...}`, got " + describe(node));
  }
  if (organ.spec.mesh.vertices.rows() == 0 || organ.spec.mesh.triangles.rows() == 0) {
    r.fail(node.Mark(), mesh_path, "the mesh is empty");
  }
  return out;
}

}  // namespace organbem::scene_io
