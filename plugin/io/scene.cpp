/// @file Scene files (YAML) parsed into an OrganModelSpec, with "FILE:LINE:COLUMN: FIELD: what" errors.
#include "organbem/scene.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <optional>
#include <thread>

#include <unistd.h>

#include "organbem/error.hpp"
#include "organbem/material.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/detail/hash.hpp"
#include "organbem/mesh_io.hpp"
#include "organbem/mesh_prepare.hpp"
#include "organbem/quadrature.hpp"
#include "organbem/region.hpp"

namespace organbem {
namespace fs = std::filesystem;
namespace {

constexpr const char* kRegionKeys = "box, sphere, half_space, vertices, not";

/// A key of a mapping and its value.
struct Entry {
  YAML::Node key;
  YAML::Node value;
};

/// The checked keys of one mapping, by name.
using Fields = std::map<std::string, Entry>;

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i) out += ", ";
    out += names[i];
  }
  return out;
}

std::string child_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

std::string index_path(const std::string& parent, std::size_t index) {
  return parent + "[" + std::to_string(index) + "]";
}

/// How a node looks, for "expected X, got Y" messages.
std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  if (node.Tag() == "!") return "the string \"" + node.Scalar() + "\"";
  return "'" + node.Scalar() + "'";
}

std::string format_g(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g", value);
  return buffer;
}

/// Parses a YAML plain scalar as a double (locale independent, whole text); accepts .inf / .nan spellings.
bool parse_double(const std::string& text, double& value) {
  static const std::set<std::string> kNan = {".nan", ".NaN", ".NAN"};
  static const std::set<std::string> kInf = {".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF"};
  static const std::set<std::string> kNegInf = {"-.inf", "-.Inf", "-.INF"};
  if (kNan.count(text)) {
    value = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (kInf.count(text)) {
    value = std::numeric_limits<double>::infinity();
    return true;
  }
  if (kNegInf.count(text)) {
    value = -std::numeric_limits<double>::infinity();
    return true;
  }
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (begin != end && *begin == '+') ++begin;
  if (begin == end) return false;
  const auto result = std::from_chars(begin, end, value, std::chars_format::general);
  return result.ec == std::errc() && result.ptr == end;
}

class Parser {
 public:
  Parser(const fs::path& file) : file_(file), dir_(file.parent_path()) {}

  Scene parse(const std::string& text) {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      fail(e.mark, "", "invalid YAML: " + e.msg);
    }
    scene_.file = file_;
    if (!root.IsDefined() || root.IsNull()) {
      fail(YAML::Mark(), "", "the scene is empty: it needs at least an `organ`");
    }
    if (!root.IsMap()) {
      fail(root.Mark(), "", "expected a mapping with the keys organ, loads, bem, cache, got " + describe(root));
    }
    const Fields top = fields(root, "", {"description", "organ", "loads", "bem", "cache", "instruments", "restoring",
                                         "simulation", "output", "variants", "haptics"});
    if (top.count("description")) string_value(top.at("description").value, "description");
    const Entry& organ = require(top, "organ", root, "");
    if (top.count("cache")) parse_cache(top.at("cache").value);  // first: a remeshed organ is cached beside it
    parse_organ(organ);
    if (top.count("loads")) parse_loads(top.at("loads").value);
    if (top.count("bem")) parse_bem(top.at("bem").value);
    if (top.count("instruments")) parse_instruments(top.at("instruments").value);
    if (top.count("restoring")) parse_restoring(top.at("restoring").value);
    if (top.count("simulation")) parse_simulation(top.at("simulation").value);
    if (top.count("output")) parse_output(top.at("output").value);
    if (top.count("variants")) parse_variants(top.at("variants").value);
    finish_simulation(top);
    if (top.count("haptics")) parse_haptics(top.at("haptics").value);
    return std::move(scene_);
  }

 private:
  // --- errors ---------------------------------------------------------------------------------------------------
  std::string where(const YAML::Mark& mark) const {
    if (mark.is_null() || mark.line < 0) return file_.string();
    return file_.string() + ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
  }

  [[noreturn]] void fail(const YAML::Mark& mark, const std::string& path, const std::string& what) const {
    throw Error(where(mark) + ": " + (path.empty() ? "" : path + ": ") + what);
  }

  // --- generic value readers ------------------------------------------------------------------------------------
  /// Checks a mapping: only `allowed` keys (reserved ones get "not supported yet"), no duplicates.
  Fields fields(const YAML::Node& node, const std::string& path, const std::vector<std::string>& allowed,
                const std::vector<std::string>& reserved = {}) const {
    if (!node.IsMap()) {
      fail(node.Mark(), path, "expected a mapping with the keys " + join(allowed) + ", got " + describe(node));
    }
    Fields out;
    for (auto it = node.begin(); it != node.end(); ++it) {
      const YAML::Node key = it->first;
      if (!key.IsScalar()) fail(key.Mark(), path, "a key must be a plain name, got " + describe(key));
      const std::string name = key.Scalar();
      const std::string full = child_path(path, name);
      if (std::find(reserved.begin(), reserved.end(), name) != reserved.end()) {
        fail(key.Mark(), full, "'" + name + "' is not supported yet by this version");
      }
      if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
        fail(key.Mark(), full, "unknown key (expected one of: " + join(allowed) + ")");
      }
      const auto found = out.find(name);
      if (found != out.end()) {
        fail(key.Mark(), full,
             "duplicate key (first given at line " + std::to_string(found->second.key.Mark().line + 1) + ")");
      }
      out.emplace(name, Entry{key, it->second});
    }
    return out;
  }

  const Entry& require(const Fields& f, const std::string& name, const YAML::Node& parent,
                       const std::string& path) const {
    const auto it = f.find(name);
    if (it == f.end()) fail(parent.Mark(), child_path(path, name), "required field is missing");
    return it->second;
  }

  double number(const YAML::Node& node, const std::string& path) const {
    double value = 0.0;
    if (!node.IsScalar() || node.Tag() == "!" || !parse_double(node.Scalar(), value)) {
      fail(node.Mark(), path, "expected a number, got " + describe(node));
    }
    if (!std::isfinite(value)) fail(node.Mark(), path, "must be a finite number, got " + describe(node));
    return value;
  }

  int integer(const YAML::Node& node, const std::string& path) const {
    double value = 0.0;
    if (!node.IsScalar() || node.Tag() == "!" || !parse_double(node.Scalar(), value) || !std::isfinite(value) ||
        value != std::floor(value) || std::fabs(value) > 1.0e9) {
      fail(node.Mark(), path, "expected an integer, got " + describe(node));
    }
    return static_cast<int>(value);
  }

  std::string string_value(const YAML::Node& node, const std::string& path) const {
    if (!node.IsScalar() || node.Scalar().empty()) fail(node.Mark(), path, "expected a text, got " + describe(node));
    return node.Scalar();
  }

  Eigen::Vector3d vec3(const YAML::Node& node, const std::string& path) const {
    if (!node.IsSequence() || node.size() != 3) {
      fail(node.Mark(), path,
           "expected a list of 3 numbers, got " +
               (node.IsSequence() ? "a list of " + std::to_string(node.size()) : describe(node)));
    }
    Eigen::Vector3d v;
    for (std::size_t i = 0; i < 3; ++i) v[static_cast<Eigen::Index>(i)] = number(node[i], index_path(path, i));
    return v;
  }

  fs::path resolve(const std::string& relative) const { return (dir_ / fs::path(relative)).lexically_normal(); }

  std::string mesh_extent() const {
    const auto& v = scene_.spec.mesh.vertices;
    const Eigen::RowVector3d lo = v.colwise().minCoeff();
    const Eigen::RowVector3d hi = v.colwise().maxCoeff();
    return "x [" + format_g(lo.x()) + ", " + format_g(hi.x()) + "], y [" + format_g(lo.y()) + ", " +
           format_g(hi.y()) + "], z [" + format_g(lo.z()) + ", " + format_g(hi.z()) + "]";
  }

  // --- regions --------------------------------------------------------------------------------------------------
  /// A region: one selector mapping, or a list of them (their union).
  Region region(const YAML::Node& node, const std::string& path) const {
    if (node.IsSequence()) {
      if (node.size() == 0) fail(node.Mark(), path, "an empty list of regions selects nothing");
      Region out;
      out.kind = Region::Kind::kUnion;
      for (std::size_t i = 0; i < node.size(); ++i) out.children.push_back(selector(node[i], index_path(path, i)));
      return out;
    }
    return selector(node, path);
  }

  Region selector(const YAML::Node& node, const std::string& path) const {
    if (!node.IsMap()) {
      fail(node.Mark(), path,
           std::string("expected a region (a mapping with one of ") + kRegionKeys + ") or a list of regions, got " +
               describe(node));
    }
    const Fields f = fields(node, path, {"box", "sphere", "half_space", "vertices", "not"});
    if (f.size() != 1) {
      fail(node.Mark(), path,
           std::string("a region needs exactly one of ") + kRegionKeys + " (got " + std::to_string(f.size()) + ")");
    }
    const std::string& kind = f.begin()->first;
    const YAML::Node& value = f.begin()->second.value;
    const std::string sub = child_path(path, kind);
    Region out;
    if (kind == "box") {
      const Fields g = fields(value, sub, {"min", "max"});
      out.kind = Region::Kind::kBox;
      out.a = vec3(require(g, "min", value, sub).value, child_path(sub, "min"));
      const YAML::Node& max = require(g, "max", value, sub).value;
      out.b = vec3(max, child_path(sub, "max"));
      if ((out.b.array() < out.a.array()).any()) {
        fail(max.Mark(), child_path(sub, "max"), "must not be below box.min in any coordinate");
      }
    } else if (kind == "sphere") {
      const Fields g = fields(value, sub, {"center", "radius"});
      out.kind = Region::Kind::kSphere;
      out.a = vec3(require(g, "center", value, sub).value, child_path(sub, "center"));
      const YAML::Node& radius = require(g, "radius", value, sub).value;
      out.radius = number(radius, child_path(sub, "radius"));
      if (!(out.radius > 0.0)) fail(radius.Mark(), child_path(sub, "radius"), "must be > 0 m, got " + describe(radius));
    } else if (kind == "half_space") {
      const Fields g = fields(value, sub, {"point", "normal"});
      out.kind = Region::Kind::kHalfSpace;
      out.a = vec3(require(g, "point", value, sub).value, child_path(sub, "point"));
      const YAML::Node& normal = require(g, "normal", value, sub).value;
      out.b = vec3(normal, child_path(sub, "normal"));
      if (!(out.b.norm() > 0.0)) fail(normal.Mark(), child_path(sub, "normal"), "must not be the zero vector");
    } else if (kind == "vertices") {
      out.kind = Region::Kind::kVertices;
      out.vertex_ids = vertex_list(value, sub);
    } else {  // not
      out.kind = Region::Kind::kNot;
      out.children.push_back(region(value, sub));
    }
    return out;
  }

  /// Reads a vertex-list file: one zero-based index per line; blank lines and `#` comments allowed.
  std::vector<int> vertex_list(const YAML::Node& node, const std::string& path) const {
    const std::string name = string_value(node, path);
    const fs::path file = resolve(name);
    std::ifstream in(file, std::ios::binary);
    if (!in) fail(node.Mark(), path, "cannot read the vertex list '" + file.string() + "'");
    const long long count = scene_.spec.mesh.vertices.rows();
    std::vector<int> ids;
    std::string line;
    int line_number = 0;
    while (std::getline(in, line)) {
      ++line_number;
      const std::size_t hash = line.find('#');
      std::string text = hash == std::string::npos ? line : line.substr(0, hash);
      const std::size_t first = text.find_first_not_of(" \t\r");
      if (first == std::string::npos) continue;
      const std::size_t last = text.find_last_not_of(" \t\r");
      text = text.substr(first, last - first + 1);
      const std::string at = file.string() + ":" + std::to_string(line_number) + ": " + path + ": ";
      long long id = 0;
      const auto result = std::from_chars(text.data(), text.data() + text.size(), id);
      if (result.ec != std::errc() || result.ptr != text.data() + text.size()) {
        throw Error(at + "expected one zero-based vertex index, got '" + text + "'");
      }
      if (id < 0 || id >= count) {
        throw Error(at + "vertex index " + text + " is out of range (the mesh has " + std::to_string(count) +
                    " vertices: 0.." + std::to_string(count - 1) + ")");
      }
      ids.push_back(static_cast<int>(id));
    }
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    return ids;
  }

  /// Errors if the region (each element of a list) selects no vertex; returns the #V flags.
  std::vector<char> vertices_of(const Region& r, const YAML::Node& node, const std::string& path) const {
    const auto check = [&](const Region& part, const YAML::Node& at, const std::string& at_path) {
      const std::vector<char> flags = select_vertices(part, scene_.spec.mesh);
      if (std::find(flags.begin(), flags.end(), 1) == flags.end()) {
        fail(at.Mark(), at_path, "selects no vertex (the mesh spans " + mesh_extent() + ")");
      }
    };
    if (node.IsSequence()) {
      for (std::size_t i = 0; i < r.children.size(); ++i) check(r.children[i], node[i], index_path(path, i));
    } else {
      check(r, node, path);
    }
    return select_vertices(r, scene_.spec.mesh);
  }

  /// Errors if the region (each element of a list) selects no triangle; returns the #F flags.
  std::vector<char> triangles_of(const Region& r, const YAML::Node& node, const std::string& path) const {
    const auto check = [&](const Region& part, const YAML::Node& at, const std::string& at_path) {
      const std::vector<char> flags = select_triangles(part, scene_.spec.mesh);
      if (std::find(flags.begin(), flags.end(), 1) == flags.end()) {
        fail(at.Mark(), at_path,
             "selects no triangle (a load acts on the triangles whose centroid lies inside; the mesh spans " +
                 mesh_extent() + ")");
      }
    };
    if (node.IsSequence()) {
      for (std::size_t i = 0; i < r.children.size(); ++i) check(r.children[i], node[i], index_path(path, i));
    } else {
      check(r, node, path);
    }
    return select_triangles(r, scene_.spec.mesh);
  }

  // --- organ ----------------------------------------------------------------------------------------------------
  void parse_organ(const Entry& organ) {
    const YAML::Node& node = organ.value;
    const Fields f = fields(node, "organ", {"mesh", "mesh_scale", "material", "fixed", "displaced", "loadable",
                                            "allow_self_intersection", "visual"});
    const Entry& mesh = require(f, "mesh", node, "organ");
    parse_mesh(mesh.value, f.count("mesh_scale") ? &f.at("mesh_scale").value : nullptr,
               f.count("allow_self_intersection") ? &f.at("allow_self_intersection").value : nullptr);
    parse_material(require(f, "material", node, "organ").value);
    if (remeshed_input_ && !f.count("visual")) scene_.visual = std::move(*remeshed_input_);  // render what was given
    remeshed_input_.reset();
    if (f.count("visual")) {  // a rendered surface only: it may cross itself, it need not be closed
      const YAML::Node& v = f.at("visual").value;
      if (!v.IsScalar() || v.IsNull()) fail(v.Mark(), "organ.visual", "expected a mesh file, got " + describe(v));
      try {
        scene_.visual = load_mesh(resolve(v.Scalar()), mesh_scale_, &scene_.warnings, true);
      } catch (const Error& e) {
        fail(v.Mark(), "organ.visual", e.what());
      }
    }

    OrganModelSpec& spec = scene_.spec;
    const std::size_t v_count = static_cast<std::size_t>(spec.mesh.vertices.rows());
    spec.bc.fixed.assign(v_count, 0);
    if (f.count("fixed")) {
      const YAML::Node& value = f.at("fixed").value;
      const std::vector<char> flags = vertices_of(region(value, "organ.fixed"), value, "organ.fixed");
      for (std::size_t v = 0; v < v_count; ++v) spec.bc.fixed[v] = flags[v];
    }
    if (f.count("displaced")) parse_displaced(f.at("displaced").value);
    const long long fixed_count = std::count(spec.bc.fixed.begin(), spec.bc.fixed.end(), 1);
    if (fixed_count == 0) {
      fail(organ.key.Mark(), "organ",
           "no vertex has a prescribed displacement (the body can move freely): add a `fixed` region");
    }
    if (fixed_count == static_cast<long long>(v_count)) {
      const Entry& where_fixed = f.count("fixed") ? f.at("fixed") : f.at("displaced");
      fail(where_fixed.value.Mark(), "organ." + where_fixed.key.Scalar(),
           "every vertex of the mesh has a prescribed displacement: leave some free");
    }

    spec.loadable.assign(v_count, 0);
    if (f.count("loadable") && !(f.at("loadable").value.IsScalar() && f.at("loadable").value.Scalar() == "all")) {
      const YAML::Node& value = f.at("loadable").value;
      if (value.IsScalar() || value.IsNull()) {
        fail(value.Mark(), "organ.loadable", "expected `all` or a region, got " + describe(value));
      }
      const std::vector<char> flags = vertices_of(region(value, "organ.loadable"), value, "organ.loadable");
      bool any = false;
      for (std::size_t v = 0; v < v_count; ++v) {
        spec.loadable[v] = flags[v] && !spec.bc.fixed[v] ? 1 : 0;
        any = any || spec.loadable[v];
      }
      if (!any) fail(value.Mark(), "organ.loadable", "selects only fixed vertices: a load needs free vertices");
    } else {
      for (std::size_t v = 0; v < v_count; ++v) spec.loadable[v] = spec.bc.fixed[v] ? 0 : 1;
    }
  }

  /// The organ mesh read from `file` (checked, orientation repaired) with the size warning; `scale_key` names the
  /// scale option in that warning.
  void load_file_mesh(const YAML::Node& node, const fs::path& file, double scale, bool allow_self_intersection,
                      const char* scale_key) {
    scene_.mesh_source = file.string();
    try {
      scene_.spec.mesh = load_mesh(file, scale, &scene_.warnings, allow_self_intersection);
    } catch (const Error& e) {
      fail(node.Mark(), "organ.mesh", e.what());
    }
    warn_implausible_size(node, scale, scale_key);
  }

  // A millimetre file read as metres is a 20 m organ: say so when the size is implausible for surgery.
  void warn_implausible_size(const YAML::Node& node, double scale, const char* scale_key) {
    const Vertices& v = scene_.spec.mesh.vertices;
    if (v.rows() == 0) return;
    const double extent = (v.colwise().maxCoeff() - v.colwise().minCoeff()).maxCoeff();
    if (extent > 1.0 || extent < 1e-3) {
      scene_.warnings.push_back(where(node.Mark()) + ": organ.mesh: the organ is " + format_g(extent) + " m across (after " +
                                scale_key + " " + format_g(scale) + "), implausible for an organ; " +
                                (extent > 1.0 ? std::string("a file in millimetres needs ") + scale_key + ": 0.001"
                                              : std::string("a file in metres needs no ") + scale_key));
    }
  }

  /// `organ.mesh: {file: F, scale: S, remesh: {target_vertices: N | edge_length: H, ...}}`: the file as it is, or
  /// prepared for the BEM on load (prepare_mesh: repairs, decimation, isotropic remeshing), the result cached beside
  /// the model cache (`cache:`) under a key of the file's bytes, the scale and the options; the input becomes the
  /// visual mesh unless `organ.visual` names one.
  void parse_mesh_file(const YAML::Node& node, const YAML::Node* mesh_scale_node, bool allow_self_intersection) {
    const Fields f = fields(node, "organ.mesh", {"file", "scale", "remesh"});
    const fs::path file = resolve(string_value(f.at("file").value, "organ.mesh.file"));
    double scale = 1.0;
    if (f.count("scale")) {
      if (mesh_scale_node != nullptr)
        fail(mesh_scale_node->Mark(), "organ.mesh_scale", "give the scale once: organ.mesh.scale is set too");
      scale = positive(f.at("scale").value, "organ.mesh.scale", "");
    } else if (mesh_scale_node != nullptr) {
      scale = number(*mesh_scale_node, "organ.mesh_scale");
    }
    mesh_scale_ = scale;
    if (!f.count("remesh")) {
      load_file_mesh(node, file, scale, allow_self_intersection, "scale");
      return;
    }
    const YAML::Node& rn = f.at("remesh").value;
    const Fields r = fields(rn, "organ.mesh.remesh",
                            {"target_vertices", "edge_length", "largest_shell", "max_hole_edges", "hausdorff"});
    PrepareOptions o;
    // An integer option of remesh, at least `min` (`rule` words the bound in the message).
    const auto count = [&](const char* key, int min, const std::string& rule, int& out) {
      if (!r.count(key)) return;
      const YAML::Node& v = r.at(key).value;
      const std::string path = std::string("organ.mesh.remesh.") + key;
      out = integer(v, path);
      if (out < min) fail(v.Mark(), path, rule + ", got " + describe(v));
    };
    count("target_vertices", 4, "must be at least 4", o.target_vertices);
    if (r.count("edge_length")) o.edge_length = positive(r.at("edge_length").value, "organ.mesh.remesh.edge_length", " m");
    if ((o.target_vertices > 0) == (o.edge_length > 0))
      fail(rn.Mark(), "organ.mesh.remesh", "give target_vertices or edge_length (one of them)");
    if (r.count("largest_shell")) o.largest_shell = boolean(r.at("largest_shell").value, "organ.mesh.remesh.largest_shell");
    count("max_hole_edges", 0, "must be >= 0", o.max_hole_edges);
    if (r.count("hausdorff")) o.hausdorff = positive(r.at("hausdorff").value, "organ.mesh.remesh.hausdorff", " m");

    SurfaceMesh input;
    try {
      input = read_mesh_raw(file, scale);
    } catch (const Error& e) {
      fail(node.Mark(), "organ.mesh.file", e.what());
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
    key.pod(o.weld_tolerance), key.pod(o.max_hole_edges), key.pod(o.largest_shell), key.pod(o.target_vertices);
    key.pod(o.edge_length), key.pod(o.hausdorff), key.pod(o.max_normal_deviation_deg), key.pod(o.max_aspect_ratio);
    key.pod(o.feature_angle_deg), key.pod(o.remesh_iterations);
    const bool cached = !scene_.cache_file.empty();
    const fs::path prepared =
        cached ? scene_.cache_file.parent_path() / (scene_.cache_file.stem().string() + ".mesh-" + key.hex() + ".off")
               : fs::temp_directory_path() / ("organbem-mesh-" + key.hex() + "-" + std::to_string(::getpid()) + ".off");
    std::string what;
    if (cached && fs::exists(prepared)) {
      what = "read the prepared mesh from the cache " + prepared.string();
    } else {
      PreparedMesh p;
      try {
        p = prepare_mesh(input, o);
      } catch (const Error& e) {
        fail(rn.Mark(), "organ.mesh.remesh", file.string() + ": " + e.what());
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
        fail(rn.Mark(), "organ.mesh.remesh", std::string("cannot write the prepared mesh: ") + e.what());
      }
    }
    // Always the mesh as read back from its file (17 digits): a cached and a fresh run are the same run.
    load_file_mesh(node, prepared, 1.0, allow_self_intersection, "scale");
    if (!cached) fs::remove(prepared);
    scene_.mesh_source = file.string() + " (remeshed)";
    scene_.warnings.push_back(where(rn.Mark()) + ": organ.mesh.remesh: " + what);
    remeshed_input_ = std::move(input);
  }

  /// `organ.mesh` with its options `mesh_scale` and `allow_self_intersection` (null when absent).
  void parse_mesh(const YAML::Node& node, const YAML::Node* scale_node, const YAML::Node* allow_node) {
    double scale = 1.0;
    if (scale_node != nullptr) {
      scale = number(*scale_node, "organ.mesh_scale");
      if (!(scale > 0.0)) fail(scale_node->Mark(), "organ.mesh_scale", "must be > 0, got " + describe(*scale_node));
    }
    const bool allow_self_intersection =
        allow_node != nullptr && boolean(*allow_node, "organ.allow_self_intersection");
    mesh_scale_ = scale;
    if (node.IsScalar() && !node.IsNull()) {
      load_file_mesh(node, resolve(node.Scalar()), scale, allow_self_intersection, "mesh_scale");
    } else if (node.IsMap() && node["file"]) {
      parse_mesh_file(node, scale_node, allow_self_intersection);
    } else if (node.IsMap()) {
      if (scale_node != nullptr) {
        fail(scale_node->Mark(), "organ.mesh_scale",
             "only applies to a mesh file (generator lengths are in metres)");
      }
      if (allow_node != nullptr) {
        fail(allow_node->Mark(), "organ.allow_self_intersection",
             "only applies to a mesh file (generated meshes do not intersect themselves)");
      }
      MeshRecipe recipe;
      bool has_kind = false;
      std::map<std::string, int> seen;
      for (auto it = node.begin(); it != node.end(); ++it) {
        const YAML::Node key = it->first;
        const YAML::Node value = it->second;
        if (!key.IsScalar()) fail(key.Mark(), "organ.mesh", "a key must be a plain name, got " + describe(key));
        const std::string name = key.Scalar();
        const std::string path = child_path("organ.mesh", name);
        if (seen.count(name)) {
          fail(key.Mark(), path, "duplicate key (first given at line " + std::to_string(seen[name]) + ")");
        }
        seen[name] = key.Mark().line + 1;
        if (name == "generate") {
          recipe.kind = string_value(value, path);
          has_kind = true;
        } else if (value.IsSequence()) {
          std::vector<double> values;
          for (std::size_t i = 0; i < value.size(); ++i) values.push_back(number(value[i], index_path(path, i)));
          recipe.params[name] = values;
        } else if (value.IsScalar()) {
          recipe.params[name] = {number(value, path)};
        } else {
          fail(value.Mark(), path, "expected a number or a list of numbers, got " + describe(value));
        }
      }
      if (!has_kind) {
        fail(node.Mark(), "organ.mesh.generate",
             "required field is missing (write `mesh: {generate: KIND, ...}` or `mesh: FILE`)");
      }
      scene_.mesh_source = "generate: " + recipe.kind;
      try {
        scene_.spec.mesh = generate_mesh(recipe);
      } catch (const Error& e) {
        fail(node.Mark(), "organ.mesh", e.what());
      }
    } else {
      fail(node.Mark(), "organ.mesh",
           "expected a mesh file path or `{generate: KIND, ...}`, got " + describe(node));
    }
    if (scene_.spec.mesh.vertices.rows() == 0 || scene_.spec.mesh.triangles.rows() == 0) {
      fail(node.Mark(), "organ.mesh", "the mesh is empty");
    }
  }

  /// A shear modulus (Pa, > 0) at `path`.
  double shear_modulus(const YAML::Node& n, const std::string& path) const {
    const double g = number(n, path);
    if (!(g > 0.0)) fail(n.Mark(), path, "must be > 0 Pa, got " + describe(n));
    return g;
  }

  /// A Poisson ratio (in (-1, 0.5]) at `path`.
  double poisson_ratio(const YAML::Node& n, const std::string& path) const {
    const double nu = number(n, path);
    if (!(nu > -1.0 && nu <= 0.5)) fail(n.Mark(), path, "must be in (-1, 0.5], got " + describe(n));
    return nu;
  }

  /// The `name` of item i of list `list` (e.g. "instruments"): usable as a folder name and not used before in the
  /// list (`names` collects them).
  std::string unique_name(const Fields& f, const YAML::Node& item, const std::string& path, const char* list,
                          const char* kind, std::size_t i, std::map<std::string, std::size_t>& names) const {
    const YAML::Node& name_node = require(f, "name", item, path).value;
    const std::string name = string_value(name_node, child_path(path, "name"));
    if (!good_folder_name(name)) {
      fail(name_node.Mark(), child_path(path, "name"),
           "'" + name + "' is not a usable name (use letters, digits, '_', '-', '.'; not starting with '.' or '-')");
    }
    const auto [it, inserted] = names.try_emplace(name, i);
    if (!inserted) {
      fail(name_node.Mark(), child_path(path, "name"),
           std::string("duplicate ") + kind + " name '" + name + "' (also " + index_path(list, it->second) + ")");
    }
    return name;
  }

  void parse_material(const YAML::Node& node) {
    const Fields f = fields(node, "organ.material", {"shear_modulus", "poisson_ratio"});
    Material& m = scene_.spec.material;
    m.shear_modulus = shear_modulus(require(f, "shear_modulus", node, "organ.material").value,
                                    "organ.material.shear_modulus");
    m.poisson_ratio = poisson_ratio(require(f, "poisson_ratio", node, "organ.material").value,
                                    "organ.material.poisson_ratio");
    try {
      validate_material(m);
    } catch (const Error& e) {
      fail(node.Mark(), "organ.material", e.what());
    }
  }

  void parse_displaced(const YAML::Node& node) {
    if (!node.IsSequence() && !node.IsMap()) {
      fail(node.Mark(), "organ.displaced",
           "expected a list of {region: ..., displacement: [x, y, z]}, got " + describe(node));
    }
    OrganModelSpec& spec = scene_.spec;
    const Eigen::Index v_count = spec.mesh.vertices.rows();
    spec.bc.displacement = Vertices::Zero(v_count, 3);
    const std::size_t count = node.IsSequence() ? node.size() : 1;
    for (std::size_t i = 0; i < count; ++i) {
      const YAML::Node item = node.IsSequence() ? node[i] : node;
      const std::string path = node.IsSequence() ? index_path("organ.displaced", i) : "organ.displaced";
      const Fields f = fields(item, path, {"region", "displacement"});
      const YAML::Node& region_node = require(f, "region", item, path).value;
      const Region r = region(region_node, child_path(path, "region"));
      const Eigen::Vector3d u = vec3(require(f, "displacement", item, path).value, child_path(path, "displacement"));
      const std::vector<char> flags = vertices_of(r, region_node, child_path(path, "region"));
      for (Eigen::Index v = 0; v < v_count; ++v) {
        if (!flags[static_cast<std::size_t>(v)]) continue;
        spec.bc.fixed[static_cast<std::size_t>(v)] = 1;
        spec.bc.displacement.row(v) = u.transpose();
      }
    }
  }

  // --- loads ----------------------------------------------------------------------------------------------------
  static bool good_folder_name(const std::string& name) {
    if (name.empty() || name.size() > 100 || name == "." || name == "..") return false;
    if (name.front() == '-' || name.front() == '.') return false;
    return std::all_of(name.begin(), name.end(), [](char c) {
      return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
             c == '.';
    });
  }

  void parse_loads(const YAML::Node& node) {
    if (node.IsNull()) return;
    if (!node.IsSequence()) {
      fail(node.Mark(), "loads", "expected a list of load cases ({name, traction and/or pressure, region}), got " +
                                     describe(node));
    }
    OrganModelSpec& spec = scene_.spec;
    const Eigen::Index f_count = spec.mesh.triangles.rows();
    std::map<std::string, std::size_t> names;
    for (std::size_t i = 0; i < node.size(); ++i) {
      const YAML::Node item = node[i];
      const std::string path = index_path("loads", i);
      const Fields f = fields(item, path, {"name", "traction", "pressure", "region"});
      const YAML::Node& name_node = require(f, "name", item, path).value;
      SurfaceLoad load;
      load.name = string_value(name_node, child_path(path, "name"));
      if (!good_folder_name(load.name)) {
        fail(name_node.Mark(), child_path(path, "name"),
             "'" + load.name +
                 "' is not usable as a folder name (use letters, digits, '_', '-', '.'; not starting with '.' or '-')");
      }
      if (names.count(load.name)) {
        fail(name_node.Mark(), child_path(path, "name"),
             "duplicate load name '" + load.name + "' (also " + index_path("loads", names[load.name]) + ")");
      }
      names[load.name] = i;
      if (!f.count("traction") && !f.count("pressure")) {
        fail(item.Mark(), path, "a load case needs a `traction` and/or a `pressure`");
      }
      Eigen::Vector3d traction = Eigen::Vector3d::Zero();
      double pressure = 0.0;
      if (f.count("traction")) traction = vec3(f.at("traction").value, child_path(path, "traction"));
      if (f.count("pressure")) pressure = number(f.at("pressure").value, child_path(path, "pressure"));
      const YAML::Node& region_node = require(f, "region", item, path).value;
      const std::string region_path = child_path(path, "region");
      const std::vector<char> flags = triangles_of(region(region_node, region_path), region_node, region_path);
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
        scene_.warnings.push_back(where(region_node.Mark()) + ": " + region_path + ": load '" + load.name +
                                  "' touches " + std::to_string(outside.size()) +
                                  " free vertices outside organ.loadable (solve_static_by_basis will refuse it)");
      }
      spec.loads.push_back(std::move(load));
    }
  }

  // --- numerics, cache ------------------------------------------------------------------------------------------
  void parse_bem(const YAML::Node& node) {
    ModelOptions& options = scene_.spec.options;
    const Fields f = fields(node, "bem", {"feature_angle", "threads", "quadrature", "solver", "tolerance"});
    if (f.count("solver")) {
      const YAML::Node& value = f.at("solver").value;
      static const std::pair<const char*, BemSolver> kSolvers[] = {
          {"dense", BemSolver::dense}, {"compressed", BemSolver::compressed}, {"auto", BemSolver::automatic}};
      const std::string name = value.IsScalar() ? value.Scalar() : std::string();
      const auto* it = std::find_if(std::begin(kSolvers), std::end(kSolvers), [&](const auto& s) { return name == s.first; });
      if (it == std::end(kSolvers)) fail(value.Mark(), "bem.solver", "expected dense, compressed or auto, got " + describe(value));
      options.solver = it->second;
    }
    if (f.count("tolerance")) {
      const YAML::Node& value = f.at("tolerance").value;
      options.tolerance = number(value, "bem.tolerance");
      if (!(options.tolerance >= 1e-12 && options.tolerance <= 1e-2)) {
        fail(value.Mark(), "bem.tolerance", "must be in [1e-12, 0.01] (relative accuracy of the compressed solver), got " +
                                                describe(value));
      }
    }
    if (f.count("feature_angle")) {
      const YAML::Node& value = f.at("feature_angle").value;
      options.feature_angle_deg = number(value, "bem.feature_angle");
      if (!(options.feature_angle_deg > 0.0 && options.feature_angle_deg <= 180.0)) {
        fail(value.Mark(), "bem.feature_angle", "must be in (0, 180] degrees, got " + describe(value));
      }
    }
    if (f.count("threads")) {
      const YAML::Node& value = f.at("threads").value;
      options.threads = integer(value, "bem.threads");
      if (options.threads < 0) fail(value.Mark(), "bem.threads", "must be >= 0 (0 = all cores), got " + describe(value));
      // More threads than the hardware has only costs (100000 overflowed libgomp's stacks): capped, with a word.
      const int hardware = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      if (options.threads > hardware) {
        scene_.warnings.push_back(where(value.Mark()) + ": bem.threads: " + std::to_string(options.threads) +
                                  " capped at the " + std::to_string(hardware) + " hardware threads");
        options.threads = hardware;
      }
    }
    if (f.count("quadrature")) {
      const YAML::Node& q = f.at("quadrature").value;
      const Fields g = fields(q, "bem.quadrature",
                              {"near_order", "far_order", "far_ratio", "subdivide_ratio", "max_depth", "singular_order",
                               "lump_ratio"});
      QuadratureOptions& o = options.quadrature;
      const auto get_int = [&](const char* name, int& out) {
        if (g.count(name)) out = integer(g.at(name).value, child_path("bem.quadrature", name));
      };
      const auto get_double = [&](const char* name, double& out) {
        if (g.count(name)) out = number(g.at(name).value, child_path("bem.quadrature", name));
      };
      get_int("near_order", o.near_order);
      get_int("far_order", o.far_order);
      get_double("far_ratio", o.far_ratio);
      get_double("subdivide_ratio", o.subdivide_ratio);
      get_int("max_depth", o.max_depth);
      get_int("singular_order", o.singular_order);
      get_double("lump_ratio", o.lump_ratio);
      try {
        validate_quadrature(o);
      } catch (const Error& e) {
        fail(q.Mark(), "bem.quadrature", e.what());
      }
    }
  }

  void parse_cache(const YAML::Node& node) {
    if (!node.IsScalar() || node.Scalar().empty()) {
      fail(node.Mark(), "cache", "expected true, false or a file path, got " + describe(node));
    }
    bool flag = false;
    if (node.Tag() != "!" && YAML::convert<bool>::decode(node, flag)) {
      if (flag) {
        fs::path stem = file_.stem();
        scene_.cache_file = (dir_ / (stem.string() + ".obemcache")).lexically_normal();
      }
      return;
    }
    scene_.cache_file = resolve(node.Scalar());
  }


  // --- instruments, restoring, simulation, output -----------------------------------------------------------------
  double positive(const YAML::Node& node, const std::string& path, const char* unit) const {
    const double value = number(node, path);
    if (!(value > 0.0)) fail(node.Mark(), path, std::string("must be > 0") + unit + ", got " + describe(node));
    return value;
  }

  bool boolean(const YAML::Node& node, const std::string& path) const {
    bool flag = false;
    if (!node.IsScalar() || node.Tag() == "!" || !YAML::convert<bool>::decode(node, flag)) {
      fail(node.Mark(), path, "expected true or false, got " + describe(node));
    }
    return flag;
  }

  ToolShape parse_shape(const YAML::Node& node, const std::string& path) const {
    constexpr const char* kShapes = "sphere, capsule, cylinder, box, hull";
    if (!node.IsMap()) {
      fail(node.Mark(), path, std::string("expected a shape (a mapping with one of ") + kShapes + "), got " +
                                  describe(node));
    }
    if (node.size() != 1) {
      fail(node.Mark(), path, std::string("a shape needs exactly one of ") + kShapes + " (got " +
                                  std::to_string(node.size()) + ")");
    }
    const YAML::Node key = node.begin()->first;
    const YAML::Node value = node.begin()->second;
    if (!key.IsScalar()) fail(key.Mark(), path, "a key must be a plain name, got " + describe(key));
    const std::string kind = key.Scalar();
    const std::string sub = child_path(path, kind);
    try {
      if (kind == "sphere") {
        const Fields f = fields(value, sub, {"radius"});
        return ToolShape::sphere(positive(require(f, "radius", value, sub).value, child_path(sub, "radius"), " m"),
                                 path);
      }
      if (kind == "capsule" || kind == "cylinder") {
        const Fields f = fields(value, sub, {"radius", "length"});
        const double r = positive(require(f, "radius", value, sub).value, child_path(sub, "radius"), " m");
        const YAML::Node& len = require(f, "length", value, sub).value;
        const double l = number(len, child_path(sub, "length"));
        if (kind == "capsule") {
          if (!(l >= 0.0)) fail(len.Mark(), child_path(sub, "length"), "must be >= 0 m, got " + describe(len));
          return ToolShape::capsule(r, l, path);
        }
        if (!(l > 0.0)) fail(len.Mark(), child_path(sub, "length"), "must be > 0 m, got " + describe(len));
        return ToolShape::cylinder(r, l, path);
      }
      if (kind == "box") {
        const Fields f = fields(value, sub, {"size"});
        const YAML::Node& size = require(f, "size", value, sub).value;
        const Eigen::Vector3d v = vec3(size, child_path(sub, "size"));
        if (!(v.minCoeff() > 0.0)) fail(size.Mark(), child_path(sub, "size"), "every extent must be > 0 m");
        return ToolShape::box(v, path);
      }
      if (kind == "hull") {
        const Fields f = fields(value, sub, {"points"});
        const YAML::Node& pts = require(f, "points", value, sub).value;
        const std::string pp = child_path(sub, "points");
        if (!pts.IsSequence() || pts.size() < 4) {
          fail(pts.Mark(), pp, "expected a list of at least 4 points [x, y, z], got " +
                                   (pts.IsSequence() ? "a list of " + std::to_string(pts.size()) : describe(pts)));
        }
        std::vector<Eigen::Vector3d> points;
        for (std::size_t i = 0; i < pts.size(); ++i) points.push_back(vec3(pts[i], index_path(pp, i)));
        try {
          return ToolShape::convex_hull(points, path);
        } catch (const Error& e) {
          const std::string what = e.what();
          if (what.rfind(pp + ": ", 0) == 0) fail(pts.Mark(), "", what);
          fail(pts.Mark(), pp, what);
        }
      }
    } catch (const Error& e) {
      const std::string what = e.what();
      if (what.find(file_.string() + ":") == 0) throw;
      fail(value.Mark(), "", what);
    }
    fail(key.Mark(), sub, std::string("unknown shape (expected one of: ") + kShapes + ")");
  }

  InstrumentScript parse_script(const YAML::Node& node, const std::string& path) const {
    if (!node.IsSequence() || node.size() == 0) {
      fail(node.Mark(), path, "expected a non-empty list of keys {t, position, orientation, event}, got " +
                                  (node.IsSequence() ? std::string("an empty list") : describe(node)));
    }
    std::vector<ScriptKey> keys;
    bool any_position = false;
    for (std::size_t i = 0; i < node.size(); ++i) {
      const YAML::Node item = node[i];
      const std::string ip = index_path(path, i);
      const Fields f = fields(item, ip, {"t", "position", "orientation", "event", "force"});
      ScriptKey key;
      const YAML::Node& t = require(f, "t", item, ip).value;
      key.t = number(t, child_path(ip, "t"));
      if (key.t < 0.0) fail(t.Mark(), child_path(ip, "t"), "must be >= 0 s, got " + describe(t));
      if (!keys.empty() && !(key.t > keys.back().t)) {
        fail(t.Mark(), child_path(ip, "t"),
             "times must be increasing (" + index_path(path, i - 1) + ".t is " + format_g(keys.back().t) + ")");
      }
      if (f.count("position")) {
        key.position = vec3(f.at("position").value, child_path(ip, "position"));
        any_position = true;
      }
      if (f.count("force")) key.force = vec3(f.at("force").value, child_path(ip, "force"));
      if (f.count("orientation")) {
        const YAML::Node& q = f.at("orientation").value;
        const std::string qp = child_path(ip, "orientation");
        if (!q.IsSequence() || q.size() != 4) {
          fail(q.Mark(), qp, "expected a quaternion [w, x, y, z], got " +
                                 (q.IsSequence() ? "a list of " + std::to_string(q.size()) : describe(q)));
        }
        double c[4];
        for (std::size_t j = 0; j < 4; ++j) c[j] = number(q[j], index_path(qp, j));
        const Eigen::Quaterniond quat(c[0], c[1], c[2], c[3]);
        if (!(quat.coeffs().norm() > 0.0)) fail(q.Mark(), qp, "must not be the zero quaternion");
        key.orientation = quat;
      }
      if (f.count("event")) {
        const YAML::Node& e = f.at("event").value;
        const std::string name = string_value(e, child_path(ip, "event"));
        if (name == "grasp") {
          key.event = ScriptEventKind::kGrasp;
        } else if (name == "release") {
          key.event = ScriptEventKind::kRelease;
        } else {
          fail(e.Mark(), child_path(ip, "event"), "unknown event '" + name + "' (expected grasp or release)");
        }
      }
      if (!key.position && !key.orientation && !key.event && !key.force) {
        fail(item.Mark(), ip, "a key needs a position, an orientation, an event or a force");
      }
      keys.push_back(key);
    }
    if (!any_position) fail(node.Mark(), path, "no key gives a position (the first key needs one)");
    try {
      return InstrumentScript(std::move(keys), path);
    } catch (const Error& e) {
      fail(node.Mark(), "", e.what());
    }
  }

  void parse_instruments(const YAML::Node& node) {
    if (!node.IsSequence() || node.size() == 0) {
      fail(node.Mark(), "instruments",
           "expected a non-empty list of instruments ({name, shape, motion, contact, script}), got " +
               (node.IsSequence() ? std::string("an empty list") : describe(node)));
    }
    std::map<std::string, std::size_t> names;
    for (std::size_t i = 0; i < node.size(); ++i) {
      const YAML::Node item = node[i];
      const std::string path = index_path("instruments", i);
      const Fields f = fields(item, path, {"name", "shape", "motion", "contact", "jaws", "between_vertices", "script"});
      InstrumentSpec inst;
      inst.location = where(item.Mark());
      inst.name = unique_name(f, item, path, "instruments", "instrument", i, names);
      inst.shape = parse_shape(require(f, "shape", item, path).value, child_path(path, "shape"));
      if (f.count("motion")) {
        const YAML::Node& m = f.at("motion").value;
        const std::string mp = child_path(path, "motion");
        inst.motion_location = where(m.Mark());
        if (m.IsScalar() && m.Scalar() == "kinematic") {
          inst.motion = InstrumentMotion::kKinematic;
        } else if (m.IsMap()) {
          const Fields g = fields(m, mp, {"dynamic"});
          const YAML::Node& d = require(g, "dynamic", m, mp).value;
          const Fields h = fields(d, child_path(mp, "dynamic"), {"mass", "linear_factor", "angular_factor"});
          inst.motion = InstrumentMotion::kDynamic;
          inst.mass = positive(require(h, "mass", d, child_path(mp, "dynamic")).value,
                               child_path(mp, "dynamic.mass"), " kg");
          for (const char* key : {"linear_factor", "angular_factor"}) {
            if (!h.count(key)) continue;
            const YAML::Node& n = h.at(key).value;
            const std::string kp = child_path(mp, std::string("dynamic.") + key);
            const Eigen::Vector3d v = vec3(n, kp);
            if ((v.array() < 0.0).any() || (v.array() > 1.0).any()) {
              fail(n.Mark(), kp, "each entry must be in [0, 1] (0 locks the axis, 1 frees it)");
            }
            (std::string(key) == "linear_factor" ? inst.linear_factor : inst.angular_factor) = v;
          }
        } else {
          fail(m.Mark(), mp, "expected `kinematic` or `{dynamic: {mass: KG}}`, got " + describe(m));
        }
      } else {
        inst.motion_location = where(item.Mark());
      }
      if (f.count("contact")) {
        const YAML::Node& c = f.at("contact").value;
        const std::string cp = child_path(path, "contact");
        const std::string kind = c.IsScalar() ? c.Scalar() : std::string();
        if (kind == "frictionless") {
          inst.contact = InstrumentContact::kFrictionless;
        } else if (kind == "stick") {
          inst.contact = InstrumentContact::kStick;
        } else if (kind == "grasp") {
          inst.contact = InstrumentContact::kGrasp;
        } else if (c.IsMap() && c.size() == 1 && c["coulomb"]) {
          const std::string fp = cp + ".coulomb";
          const Fields cf = fields(c["coulomb"], fp, {"mu"});
          const YAML::Node& m = require(cf, "mu", c["coulomb"], fp).value;
          inst.contact = InstrumentContact::kCoulomb;
          inst.mu = number(m, fp + ".mu");
          if (!(inst.mu >= 0.0) || !std::isfinite(inst.mu))
            fail(m.Mark(), fp + ".mu", "must be finite and >= 0, got " + describe(m));
        } else {
          fail(c.Mark(), cp, "expected frictionless, stick, grasp or {coulomb: {mu: MU}}, got " + describe(c));
        }
      }
      if (f.count("between_vertices")) {
        const YAML::Node& b = f.at("between_vertices").value;
        const std::string bp = child_path(path, "between_vertices");
        inst.between_vertices = boolean(b, bp);
        if (inst.between_vertices && inst.contact != InstrumentContact::kFrictionless &&
            inst.contact != InstrumentContact::kGrasp)
          fail(b.Mark(), bp, "contact between vertices is for frictionless and grasp instruments (this one's contact is " +
                                 std::string(instrument_contact_name(inst.contact)) + ")");
      }
      if (f.count("jaws")) {
        const YAML::Node& j = f.at("jaws").value;
        const std::string jp = child_path(path, "jaws");
        if (inst.contact != InstrumentContact::kGrasp) {
          fail(j.Mark(), jp, "jaws are for grasp instruments (this one's contact is " +
                                 std::string(instrument_contact_name(inst.contact)) + ")");
        }
        if (has_vertex_list(j)) {
          fail(j.Mark(), jp, "the jaws are a region in the tool frame: box, sphere, half_space or not (no vertex list)");
        }
        inst.jaws = region(j, jp);
      }
      const YAML::Node& script = require(f, "script", item, path).value;
      inst.script = parse_script(script, child_path(path, "script"));
      check_script_use(inst, script, child_path(path, "script"));
      scene_.instruments.push_back(std::move(inst));
    }
  }

  static bool has_vertex_list(const YAML::Node& n) {
    if (n.IsSequence()) {
      for (std::size_t i = 0; i < n.size(); ++i)
        if (has_vertex_list(n[i])) return true;
    } else if (n.IsMap()) {
      for (const auto& kv : n) {
        if (kv.first.IsScalar() && kv.first.Scalar() == "vertices") return true;
        if (has_vertex_list(kv.second)) return true;
      }
    }
    return false;
  }

  /// What a script may hold depends on the instrument: forces drive dynamic ones, poses move kinematic ones, and
  /// grasp / release events need a grasp instrument.
  void check_script_use(const InstrumentSpec& inst, const YAML::Node& node, const std::string& path) const {
    const auto& keys = inst.script.keys();
    for (std::size_t i = 0; i < keys.size(); ++i) {
      const YAML::Node item = node[i];
      const std::string ip = index_path(path, i);
      if (keys[i].event && inst.contact != InstrumentContact::kGrasp) {
        fail(item["event"].Mark(), child_path(ip, "event"),
             std::string(script_event_name(*keys[i].event)) + " events need `contact: grasp` (this instrument's is " +
                 instrument_contact_name(inst.contact) + ")");
      }
      if (inst.motion == InstrumentMotion::kKinematic && keys[i].force) {
        fail(item["force"].Mark(), child_path(ip, "force"),
             "forces drive dynamic instruments; a kinematic one follows its poses (use motion: {dynamic: {mass: KG}})");
      }
      if (inst.motion == InstrumentMotion::kDynamic && i > 0 && (keys[i].position || keys[i].orientation)) {
        const char* what = keys[i].position ? "position" : "orientation";
        fail(item[what].Mark(), child_path(ip, what),
             "a dynamic instrument moves under gravity, the organ and its `force` keys: only the first key may give "
             "a pose (its start)");
      }
    }
  }

  void parse_variants(const YAML::Node& node) {
    if (!node.IsSequence() || node.size() == 0) {
      fail(node.Mark(), "variants", "expected a non-empty list of {name, material}, got " +
                                        (node.IsSequence() ? std::string("an empty list") : describe(node)));
    }
    const Material base = scene_.spec.material;
    std::map<std::string, std::size_t> names;
    for (std::size_t i = 0; i < node.size(); ++i) {
      const YAML::Node item = node[i];
      const std::string path = index_path("variants", i);
      const Fields f = fields(item, path, {"name", "material"});
      SceneVariant v;
      v.name = unique_name(f, item, path, "variants", "variant", i, names);
      const YAML::Node& m = require(f, "material", item, path).value;
      const std::string mp = child_path(path, "material");
      const Fields g = fields(m, mp, {"shear_modulus", "poisson_ratio"});
      v.material = base;
      if (g.count("shear_modulus"))
        v.material.shear_modulus = shear_modulus(g.at("shear_modulus").value, child_path(mp, "shear_modulus"));
      if (g.count("poisson_ratio"))
        v.material.poisson_ratio = poisson_ratio(g.at("poisson_ratio").value, child_path(mp, "poisson_ratio"));
      if (g.empty()) fail(m.Mark(), mp, "give shear_modulus and / or poisson_ratio");
      scene_.variants.push_back(v);
    }
  }

  void parse_restoring(const YAML::Node& node) {
    const Fields f = fields(node, "restoring", {"frequency_hz", "damping_ratio", "stiffness", "damping"});
    const bool by_frequency = f.count("frequency_hz") || f.count("damping_ratio");
    const bool by_constants = f.count("stiffness") || f.count("damping");
    if (by_frequency && by_constants) {
      fail(node.Mark(), "restoring", "give either {frequency_hz, damping_ratio} or {stiffness, damping}, not both");
    }
    if (!by_frequency && !by_constants) {
      fail(node.Mark(), "restoring", "expected {frequency_hz, damping_ratio} or {stiffness, damping}");
    }
    if (by_frequency) {
      const double freq = positive(require(f, "frequency_hz", node, "restoring").value, "restoring.frequency_hz", " Hz");
      double zeta = 1.0;
      if (f.count("damping_ratio")) {
        const YAML::Node& z = f.at("damping_ratio").value;
        zeta = number(z, "restoring.damping_ratio");
        if (zeta < 0.0) fail(z.Mark(), "restoring.damping_ratio", "must be >= 0, got " + describe(z));
      }
      scene_.restoring = restoring_from_frequency(freq, zeta);
    } else {
      RestoringOptions o;
      o.stiffness = positive(require(f, "stiffness", node, "restoring").value, "restoring.stiffness", " 1/s^2");
      const YAML::Node& c = require(f, "damping", node, "restoring").value;
      o.damping = number(c, "restoring.damping");
      if (o.damping < 0.0) fail(c.Mark(), "restoring.damping", "must be >= 0 1/s, got " + describe(c));
      scene_.restoring = o;
    }
  }

  void parse_simulation(const YAML::Node& node) {
    const Fields f = fields(node, "simulation", {"dt", "substeps", "duration", "gravity", "surface_interval"});
    SimulationSpec& sim = scene_.simulation;
    if (f.count("dt")) sim.dt = positive(f.at("dt").value, "simulation.dt", " s");
    if (f.count("substeps")) {
      const YAML::Node& n = f.at("substeps").value;
      sim.substeps = integer(n, "simulation.substeps");
      if (sim.substeps < 1) fail(n.Mark(), "simulation.substeps", "must be >= 1, got " + describe(n));
    }
    if (f.count("duration")) sim.duration = positive(f.at("duration").value, "simulation.duration", " s");
    if (f.count("surface_interval")) {
      const YAML::Node& n = f.at("surface_interval").value;
      sim.surface_interval = number(n, "simulation.surface_interval");
      if (!(sim.surface_interval >= 0.0) || !std::isfinite(sim.surface_interval))
        fail(n.Mark(), "simulation.surface_interval", "must be finite and >= 0 s (0 = every step), got " + describe(n));
    }
    if (f.count("gravity")) {
      sim.gravity = vec3(f.at("gravity").value, "simulation.gravity");
      // Bounded so that m g h^2 and the dynamic tools' positions stay finite (1e300 gave NaN poses).
      if (!(sim.gravity.stableNorm() <= 1.0e4))
        fail(f.at("gravity").value.Mark(), "simulation.gravity",
             "must be at most 1e4 m/s^2 in magnitude (1000 g), got " + format_g(sim.gravity.stableNorm()) + " m/s^2");
    }
  }

  void parse_haptics(const YAML::Node& node) {
    const Fields f = fields(node, "haptics", {"instrument", "rate_hz"});
    HapticsSpec h;
    const YAML::Node& name = require(f, "instrument", node, "haptics").value;
    const std::string n = string_value(name, "haptics.instrument");
    for (std::size_t i = 0; i < scene_.instruments.size(); ++i)
      if (scene_.instruments[i].name == n) h.instrument = static_cast<int>(i);
    if (h.instrument < 0) fail(name.Mark(), "haptics.instrument", "no instrument is named '" + n + "'");
    if (f.count("rate_hz")) {
      const YAML::Node& r = f.at("rate_hz").value;
      h.rate_hz = positive(r, "haptics.rate_hz", " Hz");
      if (!(h.rate_hz * scene_.simulation.duration <= 1.0e8))
        fail(r.Mark(), "haptics.rate_hz", "more than 1e8 queries in the run (duration " +
                                              format_g(scene_.simulation.duration) + " s)");
    }
    scene_.haptics = h;
  }

  void parse_output(const YAML::Node& node) {
    const Fields f = fields(node, "output", {"every", "vtk", "snapshots"});
    OutputSpec& out = scene_.output;
    if (f.count("every")) {
      const YAML::Node& n = f.at("every").value;
      out.every = integer(n, "output.every");
      if (out.every < 1) fail(n.Mark(), "output.every", "must be >= 1 step, got " + describe(n));
    }
    if (f.count("vtk")) out.vtk = boolean(f.at("vtk").value, "output.vtk");
    if (f.count("snapshots")) {
      const YAML::Node& s = f.at("snapshots").value;
      if (!s.IsSequence()) fail(s.Mark(), "output.snapshots", "expected a list of times (s), got " + describe(s));
      for (std::size_t i = 0; i < s.size(); ++i) {
        const std::string sp = index_path("output.snapshots", i);
        const double t = number(s[i], sp);
        if (t < 0.0) fail(s[i].Mark(), sp, "must be >= 0 s, got " + describe(s[i]));
        if (!out.snapshots.empty() && !(t > out.snapshots.back())) {
          fail(s[i].Mark(), sp, "times must be increasing");
        }
        out.snapshots.push_back(t);
      }
    }
  }

  /// Default duration and snapshot range checks (needs instruments, simulation and output together).
  void finish_simulation(const Fields& top) {
    SimulationSpec& sim = scene_.simulation;
    const bool implicit = sim.duration <= 0.0;
    if (implicit) {
      double end = 0.0;
      for (const InstrumentSpec& i : scene_.instruments) end = std::max(end, i.script.end_time());
      sim.duration = end + 1.0;
    }
    // Every count derived from these numbers is bounded before a run uses it: steps and substeps (1e8 at most),
    // and a step no longer than the run.
    const YAML::Node sim_node = top.count("simulation") ? top.at("simulation").value : YAML::Node();
    auto mark_of = [&](const char* key) {
      if (sim_node && sim_node.IsMap() && sim_node[key]) return sim_node[key].Mark();
      return sim_node ? sim_node.Mark() : YAML::Mark();
    };
    const std::string length = implicit ? "the scripts' end + 1 s = " + format_g(sim.duration) + " s"
                                        : format_g(sim.duration) + " s";
    const double steps = sim.duration / sim.dt;
    if (!(steps <= 1.0e8)) {
      fail(mark_of(implicit ? "dt" : "duration"), implicit ? "simulation.dt" : "simulation.duration",
           "more than 1e8 steps of simulation.dt (duration " + length + ", dt " + format_g(sim.dt) + " s)");
    }
    if (!(steps * sim.substeps <= 1.0e8)) {
      fail(mark_of("substeps"), "simulation.substeps",
           "more than 1e8 substeps in all (duration " + length + " / dt " + format_g(sim.dt) + " s x " +
               std::to_string(sim.substeps) + ")");
    }
    if (sim.dt > sim.duration * (1.0 + 1e-12)) {
      fail(mark_of("dt"), "simulation.dt",
           "is longer than the simulation (duration " + length + "): the run would be one step of " +
               format_g(sim.dt) + " s");
    }
    if (top.count("output") && !scene_.output.snapshots.empty()) {
      const YAML::Node& s = top.at("output").value["snapshots"];
      for (std::size_t i = 0; i < scene_.output.snapshots.size(); ++i) {
        if (scene_.output.snapshots[i] > sim.duration + 1e-12) {
          fail(s[i].Mark(), index_path("output.snapshots", i),
               "is after the end of the simulation (duration " + format_g(sim.duration) + " s)");
        }
      }
    }
  }

  fs::path file_;
  fs::path dir_;
  Scene scene_;
  std::optional<SurfaceMesh> remeshed_input_;  // organ.mesh.remesh: the input, the default visual mesh
  double mesh_scale_ = 1.0;                     // the organ mesh file's scale (mesh_scale or organ.mesh.scale)
};

}  // namespace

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

Scene parse_scene(const std::string& text, const fs::path& file) { return Parser(file).parse(text); }

Scene load_scene(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file.string() + ": cannot open the scene file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error(file.string() + ": cannot read the scene file");
  return parse_scene(text.str(), file);
}

}  // namespace organbem
