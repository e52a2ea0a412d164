/// @file Scene regions: box, sphere, half_space, vertices (a vertex-list file), not, and lists of them (their union).
#include <algorithm>
#include <charconv>
#include <fstream>

#include "organbem/region.hpp"
#include "scene_reader.hpp"

namespace organbem::scene_io {
namespace fs = std::filesystem;
namespace {

constexpr const char* kRegionKeys = "box, sphere, half_space, vertices, not";

std::string mesh_extent(const SurfaceMesh& mesh) {
  const auto& v = mesh.vertices;
  const Eigen::RowVector3d lo = v.colwise().minCoeff();
  const Eigen::RowVector3d hi = v.colwise().maxCoeff();
  return "x [" + format_g(lo.x()) + ", " + format_g(hi.x()) + "], y [" + format_g(lo.y()) + ", " +
         format_g(hi.y()) + "], z [" + format_g(lo.z()) + ", " + format_g(hi.z()) + "]";
}

/// Reads a vertex-list file: one zero-based index per line; blank lines and `#` comments allowed.
std::vector<int> vertex_list(const Reader& r, const YAML::Node& node, const std::string& path,
                             const SurfaceMesh& mesh) {
  const std::string name = r.string_value(node, path);
  const fs::path file = r.resolve(name);
  std::ifstream in(file, std::ios::binary);
  if (!in) r.fail(node.Mark(), path, "cannot read the vertex list '" + file.string() + "'");
  const long long count = mesh.vertices.rows();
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

Region selector(const Reader& r, const YAML::Node& node, const std::string& path, const SurfaceMesh& mesh) {
  if (!node.IsMap()) {
    r.fail(node.Mark(), path,
           std::string("expected a region (a mapping with one of ") + kRegionKeys + ") or a list of regions, got " +
               describe(node));
  }
  const Fields f = r.fields(node, path, {"box", "sphere", "half_space", "vertices", "not"});
  if (f.size() != 1) {
    r.fail(node.Mark(), path,
           std::string("a region needs exactly one of ") + kRegionKeys + " (got " + std::to_string(f.size()) + ")");
  }
  const std::string& kind = f.begin()->first;
  const YAML::Node& value = f.begin()->second.value;
  const std::string sub = child_path(path, kind);
  Region out;
  // box {min, max}, sphere {center, radius}, half_space {point, normal}: the point `a`, then the second value's node.
  const auto point_and = [&](const char* point, const char* second) {
    const Fields g = r.fields(value, sub, {point, second});
    out.a = r.vec3(r.require(g, point, value, sub).value, child_path(sub, point));
    return r.require(g, second, value, sub).value;
  };
  if (kind == "box") {
    out.kind = Region::Kind::kBox;
    const YAML::Node max = point_and("min", "max");
    out.b = r.vec3(max, child_path(sub, "max"));
    if ((out.b.array() < out.a.array()).any()) {
      r.fail(max.Mark(), child_path(sub, "max"), "must not be below box.min in any coordinate");
    }
  } else if (kind == "sphere") {
    out.kind = Region::Kind::kSphere;
    const YAML::Node radius = point_and("center", "radius");
    out.radius = r.number(radius, child_path(sub, "radius"));
    if (!(out.radius > 0.0)) r.fail(radius.Mark(), child_path(sub, "radius"), "must be > 0 m, got " + describe(radius));
  } else if (kind == "half_space") {
    out.kind = Region::Kind::kHalfSpace;
    const YAML::Node normal = point_and("point", "normal");
    out.b = r.vec3(normal, child_path(sub, "normal"));
    if (!(out.b.norm() > 0.0)) r.fail(normal.Mark(), child_path(sub, "normal"), "must not be the zero vector");
  } else if (kind == "vertices") {
    out.kind = Region::Kind::kVertices;
    out.vertex_ids = vertex_list(r, value, sub, mesh);
  } else {  // not
    out.kind = Region::Kind::kNot;
    out.children.push_back(read_region(r, value, sub, mesh));
  }
  return out;
}

/// Errors if the region (each element of a list) selects nothing; `select` gives the flags, `none` the message.
template <class Select>
std::vector<char> checked_selection(const Reader& r, const Region& region, const YAML::Node& node,
                                    const std::string& path, const std::string& none, Select&& select) {
  const auto check = [&](const Region& part, const YAML::Node& at, const std::string& at_path) {
    const std::vector<char> flags = select(part);
    if (std::find(flags.begin(), flags.end(), 1) == flags.end()) r.fail(at.Mark(), at_path, none);
  };
  if (node.IsSequence()) {
    for (std::size_t i = 0; i < region.children.size(); ++i) check(region.children[i], node[i], index_path(path, i));
  } else {
    check(region, node, path);
  }
  return select(region);
}

}  // namespace

Region read_region(const Reader& r, const YAML::Node& node, const std::string& path, const SurfaceMesh& mesh) {
  if (node.IsSequence()) {
    if (node.size() == 0) r.fail(node.Mark(), path, "an empty list of regions selects nothing");
    Region out;
    out.kind = Region::Kind::kUnion;
    for (std::size_t i = 0; i < node.size(); ++i)
      out.children.push_back(selector(r, node[i], index_path(path, i), mesh));
    return out;
  }
  return selector(r, node, path, mesh);
}

std::vector<char> vertices_of(const Reader& r, const Region& region, const YAML::Node& node, const std::string& path,
                              const SurfaceMesh& mesh) {
  return checked_selection(r, region, node, path, "selects no vertex (the mesh spans " + mesh_extent(mesh) + ")",
                           [&](const Region& part) { return select_vertices(part, mesh); });
}

std::vector<char> triangles_of(const Reader& r, const Region& region, const YAML::Node& node, const std::string& path,
                               const SurfaceMesh& mesh) {
  return checked_selection(
      r, region, node, path,
      "selects no triangle (a load acts on the triangles whose centroid lies inside; the mesh spans " +
          mesh_extent(mesh) + ")",
      [&](const Region& part) { return select_triangles(part, mesh); });
}

bool has_vertex_list(const YAML::Node& n) {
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

}  // namespace organbem::scene_io
