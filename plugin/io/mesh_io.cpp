// Mesh file IO: reading through assimp (OBJ, STL, PLY, OFF, glTF), welding, file vertex order; writing OBJ/STL/PLY/OFF.
#include "organbem/mesh_io.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <assimp/Importer.hpp>
#include <assimp/config.h>
#include <assimp/mesh.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "organbem/error.hpp"
#include "organbem/mesh_check.hpp"

namespace organbem {
namespace {

using Key = std::array<float, 3>;

std::string lower_ext(const std::filesystem::path& file) {
  std::string e = file.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

std::string read_all(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// ---- the file's own vertex list (OBJ, OFF, PLY) -------------------------------------------------

/// Vertex positions of an OBJ file in file order ("v x y z" lines).
std::vector<Eigen::Vector3d> obj_vertices(const std::string& text) {
  std::vector<Eigen::Vector3d> v;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    size_t p = pos;
    while (p < end && (text[p] == ' ' || text[p] == '\t')) ++p;
    if (p + 1 < end && text[p] == 'v' && (text[p + 1] == ' ' || text[p + 1] == '\t')) {
      const char* c = text.c_str() + p + 1;
      Eigen::Vector3d q;
      for (int k = 0; k < 3; ++k) {
        char* next = nullptr;
        q[k] = std::strtod(c, &next);
        c = next;
      }
      v.push_back(q);
    }
    pos = end + 1;
  }
  return v;
}

/// Whitespace-separated tokens of an OFF file with '#' comments removed.
std::vector<std::string> off_tokens(const std::string& text, size_t max_tokens) {
  std::vector<std::string> t;
  std::istringstream in(text);
  std::string line;
  while (t.size() < max_tokens && std::getline(in, line)) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string tok;
    while (ls >> tok) t.push_back(tok);
  }
  return t;
}

std::optional<std::vector<Eigen::Vector3d>> off_vertices(const std::string& text) {
  // Vertex count is unknown before the header: read the header first.
  std::vector<std::string> t = off_tokens(text, 4);
  if (t.empty() || (t[0] != "OFF" && t[0] != "COFF" && t[0] != "NOFF" && t[0] != "CNOFF")) return std::nullopt;
  if (t.size() < 2) return std::nullopt;
  const long nv = std::strtol(t[1].c_str(), nullptr, 10);
  if (nv < 0) return std::nullopt;
  // Each vertex line starts with 3 coordinates; colours/normals may follow, so read line by line.
  std::istringstream in(text);
  std::string line;
  int header_numbers = 0;  // counts nv nf ne
  bool seen_magic = false;
  std::vector<Eigen::Vector3d> v;
  while (static_cast<long>(v.size()) < nv && std::getline(in, line)) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string tok;
    if (!seen_magic) {
      if (!(ls >> tok)) continue;
      seen_magic = true;
    }
    if (header_numbers < 3) {
      while (header_numbers < 3 && ls >> tok) ++header_numbers;
      continue;
    }
    Eigen::Vector3d q;
    if (ls >> q[0] >> q[1] >> q[2]) v.push_back(q);
  }
  if (static_cast<long>(v.size()) != nv) return std::nullopt;
  return v;
}

int ply_type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double ply_read_binary(const char* p, const std::string& t, bool big_endian) {
  const int n = ply_type_size(t);
  unsigned char b[8];
  std::memcpy(b, p, n);
  if (big_endian) std::reverse(b, b + n);
  if (t == "char" || t == "int8") return static_cast<double>(static_cast<signed char>(b[0]));
  if (t == "uchar" || t == "uint8") return b[0];
  if (t == "short" || t == "int16") { std::int16_t v; std::memcpy(&v, b, 2); return v; }
  if (t == "ushort" || t == "uint16") { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
  if (t == "int" || t == "int32") { std::int32_t v; std::memcpy(&v, b, 4); return v; }
  if (t == "uint" || t == "uint32") { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
  if (t == "float" || t == "float32") { float v; std::memcpy(&v, b, 4); return v; }
  double v;
  std::memcpy(&v, b, 8);
  return v;
}

struct PlyProperty {
  std::string name, type, count_type;  // count_type non-empty for lists
};
struct PlyElement {
  std::string name;
  long count = 0;
  std::vector<PlyProperty> props;
};

/// Vertex positions of a PLY file (ASCII or binary) in file order; nullopt if the file cannot be parsed here.
std::optional<std::vector<Eigen::Vector3d>> ply_vertices(const std::string& data) {
  const size_t end_header = data.find("end_header");
  if (data.compare(0, 3, "ply") != 0 || end_header == std::string::npos) return std::nullopt;
  size_t body = data.find('\n', end_header);
  if (body == std::string::npos) return std::nullopt;
  ++body;
  std::istringstream hs(data.substr(0, end_header));
  std::string line, format;
  std::vector<PlyElement> elems;
  while (std::getline(hs, line)) {
    std::istringstream ls(line);
    std::string w;
    ls >> w;
    if (w == "format") {
      ls >> format;
    } else if (w == "element") {
      PlyElement e;
      ls >> e.name >> e.count;
      elems.push_back(e);
    } else if (w == "property" && !elems.empty()) {
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        ls >> p.count_type >> p.type >> p.name;
      } else {
        p.type = t;
        ls >> p.name;
      }
      elems.back().props.push_back(p);
    }
  }
  std::vector<Eigen::Vector3d> v;
  if (format == "ascii") {
    std::istringstream in(data.substr(body));
    for (const PlyElement& e : elems) {
      if (e.name != "vertex") {
        for (long i = 0; i < e.count; ++i)
          if (!std::getline(in, line)) return std::nullopt;
        continue;
      }
      int ix = -1, iy = -1, iz = -1;
      for (size_t k = 0; k < e.props.size(); ++k) {
        if (!e.props[k].count_type.empty()) return std::nullopt;
        if (e.props[k].name == "x") ix = static_cast<int>(k);
        if (e.props[k].name == "y") iy = static_cast<int>(k);
        if (e.props[k].name == "z") iz = static_cast<int>(k);
      }
      if (ix < 0 || iy < 0 || iz < 0) return std::nullopt;
      for (long i = 0; i < e.count; ++i) {
        std::vector<double> vals(e.props.size());
        for (double& x : vals)
          if (!(in >> x)) return std::nullopt;
        v.emplace_back(vals[ix], vals[iy], vals[iz]);
      }
      return v;
    }
    return std::nullopt;
  }
  const bool big = format == "binary_big_endian";
  if (!big && format != "binary_little_endian") return std::nullopt;
  size_t pos = body;
  for (const PlyElement& e : elems) {
    for (const PlyProperty& p : e.props)
      if (ply_type_size(p.type) == 0 || (!p.count_type.empty() && ply_type_size(p.count_type) == 0)) return std::nullopt;
    const bool is_vertex = e.name == "vertex";
    for (long i = 0; i < e.count; ++i) {
      Eigen::Vector3d q = Eigen::Vector3d::Zero();
      for (const PlyProperty& p : e.props) {
        if (!p.count_type.empty()) {
          const int cs = ply_type_size(p.count_type);
          if (pos + cs > data.size()) return std::nullopt;
          const double n = ply_read_binary(data.data() + pos, p.count_type, big);
          pos += cs + static_cast<size_t>(n) * ply_type_size(p.type);
          continue;
        }
        const int s = ply_type_size(p.type);
        if (pos + s > data.size()) return std::nullopt;
        if (is_vertex && (p.name == "x" || p.name == "y" || p.name == "z"))
          q[p.name[0] - 'x'] = ply_read_binary(data.data() + pos, p.type, big);
        pos += s;
      }
      if (is_vertex) v.push_back(q);
    }
    if (is_vertex) return v;
  }
  return std::nullopt;
}

/// Maps welded vertices (float keys) to the first file vertex with the same position; -1 where none matches.
std::vector<int> match_file_vertices(const std::vector<Key>& welded, const std::vector<Eigen::Vector3d>& file) {
  std::map<Key, int> first;
  for (size_t i = 0; i < file.size(); ++i)
    first.try_emplace(Key{static_cast<float>(file[i][0]), static_cast<float>(file[i][1]), static_cast<float>(file[i][2])},
                      static_cast<int>(i));
  std::vector<int> m(welded.size(), -1);
  std::vector<size_t> unmatched;
  for (size_t i = 0; i < welded.size(); ++i) {
    auto it = first.find(welded[i]);
    if (it != first.end())
      m[i] = it->second;
    else
      unmatched.push_back(i);
  }
  if (unmatched.empty() || file.empty()) return m;
  // Text-to-float conversion may differ in the last bit: nearest file vertex within a small tolerance.
  Eigen::AlignedBox3d box;
  for (const auto& p : file) box.extend(p);
  const double tol = 1e-5 * std::max(box.diagonal().norm(), 1e-30);
  std::vector<std::pair<double, int>> by_x(file.size());
  for (size_t i = 0; i < file.size(); ++i) by_x[i] = {file[i][0], static_cast<int>(i)};
  std::sort(by_x.begin(), by_x.end());
  for (size_t i : unmatched) {
    const Eigen::Vector3d q(welded[i][0], welded[i][1], welded[i][2]);
    auto lo = std::lower_bound(by_x.begin(), by_x.end(), std::make_pair(q[0] - tol, -1));
    double best = tol;
    for (auto it = lo; it != by_x.end() && it->first <= q[0] + tol; ++it) {
      const double d = (file[it->second] - q).norm();
      if (d < best || (d == best && m[i] >= 0 && it->second < m[i])) best = d, m[i] = it->second;
    }
  }
  return m;
}

struct ReadInfo {
  long file_vertices = -1;  // vertices listed in the file (OBJ/OFF/PLY), -1 if not read
  long dropped = 0;         // unused or duplicate file vertices left out
};

SurfaceMesh read_impl(const std::filesystem::path& file, double scale, ReadInfo* info) {
  const std::string name = file.string();
  if (!(scale > 0) || !std::isfinite(scale))
    throw Error(name + ": scale must be a positive finite number (got " + std::to_string(scale) + ")");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) throw Error(name + ": file not found");

  Assimp::Importer importer;
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS, aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS |
                                                          aiComponent_COLORS | aiComponent_TEXCOORDS |
                                                          aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
                                                          aiComponent_TEXTURES | aiComponent_LIGHTS |
                                                          aiComponent_CAMERAS | aiComponent_MATERIALS);
  importer.SetPropertyBool(AI_CONFIG_PP_FD_REMOVE, true);
  importer.SetPropertyBool(AI_CONFIG_PP_FD_CHECKAREA, false);  // keep small (e.g. metre-unit) triangles
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const unsigned flags = aiProcess_RemoveComponent | aiProcess_DropNormals | aiProcess_JoinIdenticalVertices |
                         aiProcess_Triangulate | aiProcess_FindDegenerates | aiProcess_SortByPType |
                         aiProcess_PreTransformVertices | aiProcess_ValidateDataStructure;
  const aiScene* scene = importer.ReadFile(name, flags);
  if (!scene) throw Error(name + ": cannot read mesh: " + importer.GetErrorString());

  // Weld across sub-meshes by exact position, in first-occurrence order.
  std::map<Key, int> index;
  std::vector<Key> keys;
  std::vector<std::array<int, 3>> tris;
  for (unsigned mi = 0; mi < scene->mNumMeshes; ++mi) {
    const aiMesh* m = scene->mMeshes[mi];
    std::vector<int> local(m->mNumVertices, -1);
    for (unsigned fi = 0; fi < m->mNumFaces; ++fi) {
      const aiFace& f = m->mFaces[fi];
      if (f.mNumIndices != 3) continue;
      std::array<int, 3> t{};
      for (int c = 0; c < 3; ++c) {
        const unsigned vi = f.mIndices[c];
        if (local[vi] < 0) {
          const aiVector3D& p = m->mVertices[vi];
          if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
            throw Error(name + ": vertex with a non-finite coordinate in triangle " + std::to_string(tris.size()));
          const Key k{p.x, p.y, p.z};
          auto [it, fresh] = index.try_emplace(k, static_cast<int>(keys.size()));
          if (fresh) keys.push_back(k);
          local[vi] = it->second;
        }
        t[c] = local[vi];
      }
      tris.push_back(t);
    }
  }
  if (tris.empty()) throw Error(name + ": no triangles found");

  // OBJ, OFF, PLY: the file's own vertex order (and full double precision).
  std::optional<std::vector<Eigen::Vector3d>> file_v;
  const std::string ext = lower_ext(file);
  if (ext == ".obj" || ext == ".off" || ext == ".ply") {
    const std::string data = read_all(file);
    if (ext == ".obj")
      file_v = obj_vertices(data);
    else if (ext == ".off")
      file_v = off_vertices(data);
    else
      file_v = ply_vertices(data);
  }
  SurfaceMesh mesh;
  std::vector<int> to_file;
  if (file_v) to_file = match_file_vertices(keys, *file_v);
  const bool use_file = file_v && std::find(to_file.begin(), to_file.end(), -1) == to_file.end();
  if (use_file) {
    std::vector<int> order = to_file;
    std::sort(order.begin(), order.end());
    order.erase(std::unique(order.begin(), order.end()), order.end());
    std::map<int, int> new_index;
    for (size_t i = 0; i < order.size(); ++i) new_index[order[i]] = static_cast<int>(i);
    mesh.vertices.resize(static_cast<Eigen::Index>(order.size()), 3);
    for (size_t i = 0; i < order.size(); ++i)
      mesh.vertices.row(static_cast<Eigen::Index>(i)) = scale * (*file_v)[order[i]].transpose();
    mesh.triangles.resize(static_cast<Eigen::Index>(tris.size()), 3);
    for (size_t f = 0; f < tris.size(); ++f)
      for (int c = 0; c < 3; ++c) mesh.triangles(static_cast<Eigen::Index>(f), c) = new_index[to_file[tris[f][c]]];
    if (info) {
      info->file_vertices = static_cast<long>(file_v->size());
      info->dropped = static_cast<long>(file_v->size() - order.size());
    }
  } else {
    mesh.vertices.resize(static_cast<Eigen::Index>(keys.size()), 3);
    for (size_t i = 0; i < keys.size(); ++i)
      for (int k = 0; k < 3; ++k) mesh.vertices(static_cast<Eigen::Index>(i), k) = scale * static_cast<double>(keys[i][k]);
    mesh.triangles.resize(static_cast<Eigen::Index>(tris.size()), 3);
    for (size_t f = 0; f < tris.size(); ++f)
      for (int c = 0; c < 3; ++c) mesh.triangles(static_cast<Eigen::Index>(f), c) = tris[f][c];
  }
  return mesh;
}

}  // namespace

SurfaceMesh read_mesh_raw(const std::filesystem::path& file, double scale) { return read_impl(file, scale, nullptr); }

SurfaceMesh load_mesh(const std::filesystem::path& file, double scale, std::vector<std::string>* warnings) {
  ReadInfo info;
  const SurfaceMesh raw = read_impl(file, scale, &info);
  std::vector<std::string> notes;
  if (info.dropped > 0)
    notes.push_back("left out " + std::to_string(info.dropped) + " of the file's " + std::to_string(info.file_vertices) +
                    " vertices (unused by any triangle or duplicate positions); the others keep the file's order");
  SurfaceMesh mesh = repair_orientation(raw, &notes);
  const MeshCheck check = check_mesh(mesh);
  if (!check.ok()) {
    std::string msg = file.string() + ": not a valid closed surface: ";
    for (size_t i = 0; i < check.errors.size(); ++i) msg += (i ? "; " : "") + check.errors[i];
    throw Error(msg);
  }
  notes.insert(notes.end(), check.warnings.begin(), check.warnings.end());
  if (warnings) warnings->insert(warnings->end(), notes.begin(), notes.end());
  return mesh;
}

void save_mesh(const SurfaceMesh& mesh, const std::filesystem::path& file) {
  const std::string name = file.string();
  const std::string ext = lower_ext(file);
  if (ext != ".obj" && ext != ".stl" && ext != ".ply" && ext != ".off")
    throw Error(name + ": cannot write mesh: unsupported extension '" + file.extension().string() +
                "' (expected .obj, .stl, .ply or .off)");
  const Eigen::Index nv = mesh.vertices.rows(), nf = mesh.triangles.rows();
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int c = 0; c < 3; ++c)
      if (mesh.triangles(f, c) < 0 || mesh.triangles(f, c) >= nv)
        throw Error(name + ": cannot write mesh: triangle " + std::to_string(f) + " has vertex index " +
                    std::to_string(mesh.triangles(f, c)) + " out of range (mesh has " + std::to_string(nv) +
                    " vertices)");
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(name + ": cannot open file for writing");
  if (ext == ".stl") {
    char header[80] = {};
    std::snprintf(header, sizeof header, "binary STL written by OrganBEM");
    out.write(header, 80);
    const std::uint32_t n = static_cast<std::uint32_t>(nf);
    out.write(reinterpret_cast<const char*>(&n), 4);
    for (Eigen::Index f = 0; f < nf; ++f) {
      const Eigen::Vector3d p0 = mesh.vertices.row(mesh.triangles(f, 0)), p1 = mesh.vertices.row(mesh.triangles(f, 1)),
                            p2 = mesh.vertices.row(mesh.triangles(f, 2));
      Eigen::Vector3d nrm = (p1 - p0).cross(p2 - p0);
      if (nrm.norm() > 0) nrm.normalize();
      float buf[12];
      for (int k = 0; k < 3; ++k) {
        buf[k] = static_cast<float>(nrm[k]);
        buf[3 + k] = static_cast<float>(p0[k]);
        buf[6 + k] = static_cast<float>(p1[k]);
        buf[9 + k] = static_cast<float>(p2[k]);
      }
      out.write(reinterpret_cast<const char*>(buf), sizeof buf);
      const std::uint16_t attr = 0;
      out.write(reinterpret_cast<const char*>(&attr), 2);
    }
  } else {
    out.precision(17);
    if (ext == ".obj") {
      out << "# OrganBEM surface mesh: " << nv << " vertices, " << nf << " triangles\n";
    } else if (ext == ".ply") {
      out << "ply\nformat ascii 1.0\ncomment OrganBEM surface mesh\nelement vertex " << nv
          << "\nproperty double x\nproperty double y\nproperty double z\nelement face " << nf
          << "\nproperty list uchar int vertex_indices\nend_header\n";
    } else {
      out << "OFF\n" << nv << " " << nf << " 0\n";
    }
    const char* vp = ext == ".obj" ? "v " : "";
    for (Eigen::Index i = 0; i < nv; ++i)
      out << vp << mesh.vertices(i, 0) << " " << mesh.vertices(i, 1) << " " << mesh.vertices(i, 2) << "\n";
    for (Eigen::Index f = 0; f < nf; ++f) {
      if (ext == ".obj")
        out << "f " << mesh.triangles(f, 0) + 1 << " " << mesh.triangles(f, 1) + 1 << " " << mesh.triangles(f, 2) + 1 << "\n";
      else
        out << "3 " << mesh.triangles(f, 0) << " " << mesh.triangles(f, 1) << " " << mesh.triangles(f, 2) << "\n";
    }
  }
  out.flush();
  if (!out) throw Error(name + ": error while writing");
}

}  // namespace organbem
