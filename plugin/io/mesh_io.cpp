// Mesh file IO: reading (PLY and OFF with OrganBEM's own readers, OBJ, STL and glTF through assimp), welding, file
// vertex order; writing OBJ/STL/PLY/OFF. Hostile files: see mesh_readers.hpp and mesh_file.cpp.
#include "organbem/mesh_io.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <assimp/Importer.hpp>
#include <assimp/config.h>
#include <assimp/mesh.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "organbem/detail/range_error.hpp"
#include "organbem/mesh_check.hpp"
#include "mesh_readers.hpp"

namespace organbem {
namespace {

using Key = std::array<float, 3>;

std::string lower_ext(const std::filesystem::path& file) {
  std::string e = file.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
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
  long short_faces = 0;     // PLY/OFF faces with fewer than 3 corners, left out
};

/// Welds triangle corners by exact float position, in first-occurrence order.
struct Welder {
  explicit Welder(const std::string& file_name) : name(file_name) {}
  int vertex(float x, float y, float z) {
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
      throw Error(name + ": vertex with a non-finite coordinate in triangle " + std::to_string(tris.size()));
    const Key k{x, y, z};
    auto [it, fresh] = index.try_emplace(k, static_cast<int>(keys.size()));
    if (fresh) keys.push_back(k);
    return it->second;
  }
  const std::string& name;
  std::map<Key, int> index;
  std::vector<Key> keys;
  std::vector<std::array<int, 3>> tris;
};

/// PLY and OFF: OrganBEM's own readers (mesh_readers.hpp says why), triangulated as assimp did.
std::vector<Eigen::Vector3d> read_own(const std::string& name, const std::string& ext, const std::string& data,
                                      Welder& weld, ReadInfo* info) {
  mesh_detail::PolygonMesh poly = ext == ".ply" ? mesh_detail::read_ply(name, data) : mesh_detail::read_off(name, data);
  const mesh_detail::Triangulation tri = mesh_detail::triangulate_like_assimp(poly);
  if (info) info->short_faces = tri.short_faces;
  std::vector<int> local(poly.vertices.size(), -1);
  for (const std::array<int, 3>& f : tri.triangles) {
    std::array<int, 3> t{};
    for (int c = 0; c < 3; ++c) {
      const int vi = f[c];
      if (local[vi] < 0) {
        const Eigen::Vector3d& p = poly.vertices[vi];
        local[vi] = weld.vertex(static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2]));
      }
      t[c] = local[vi];
    }
    weld.tris.push_back(t);
  }
  return std::move(poly.vertices);
}

/// OBJ, STL, glTF (and whatever else assimp reads): assimp, fed the checked bytes through a guarded IO system.
void read_with_assimp(const std::filesystem::path& file, const std::string& ext, const std::string& data,
                      Welder& weld) {
  const std::string& name = weld.name;
  const std::uint64_t budget = mesh_detail::check_before_assimp(file, ext, data);
  Assimp::Importer importer;
  importer.SetIOHandler(mesh_detail::new_guarded_io_system(name, data));  // the importer owns it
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

  // Every vertex and triangle takes at least a byte of the file (or of a glTF's buffers).
  std::uint64_t nv = 0, nf = 0;
  for (unsigned mi = 0; mi < scene->mNumMeshes; ++mi) {
    nv += scene->mMeshes[mi]->mNumVertices;
    nf += scene->mMeshes[mi]->mNumFaces;
  }
  if (nv > budget || nf > budget)
    throw Error(name + ": cannot read mesh: the importer returned " + std::to_string(nv) + " vertices and " +
                std::to_string(nf) + " faces, more than " + std::to_string(budget) + " bytes can hold");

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
          local[vi] = weld.vertex(p.x, p.y, p.z);
        }
        t[c] = local[vi];
      }
      weld.tris.push_back(t);
    }
  }
}

SurfaceMesh read_impl(const std::filesystem::path& file, double scale, ReadInfo* info) {
  const std::string name = file.string();
  validate_mesh_scale(scale, name);
  // Regular files only (missing, directory, FIFO, device: each its own message); read once, at most its size.
  const std::string data = mesh_detail::read_mesh_file(file);
  const std::string ext = lower_ext(file);

  // Weld across sub-meshes by exact position, in first-occurrence order.
  Welder weld(name);
  // OBJ, OFF, PLY: the file's own vertex order (and full double precision).
  std::optional<std::vector<Eigen::Vector3d>> file_v;
  if (ext == ".ply" || ext == ".off") {
    file_v = read_own(name, ext, data, weld, info);
  } else {
    read_with_assimp(file, ext, data, weld);
    if (ext == ".obj") file_v = obj_vertices(data);
  }
  const std::vector<Key>& keys = weld.keys;
  const std::vector<std::array<int, 3>>& tris = weld.tris;
  if (tris.empty()) throw Error(name + ": no triangles found");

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

void validate_mesh_scale(double scale, const std::string& name) {
  // The scene parser reports the same rule at organ.mesh_scale's (organ.mesh.scale's) line and column.
  const char* rule = "must be a positive finite number";
  if (!(scale > 0) || !std::isfinite(scale))
    throw RangeError("scale", rule, name + ": scale " + rule + " (got " + std::to_string(scale) + ")");
}

SurfaceMesh read_mesh_raw(const std::filesystem::path& file, double scale) { return read_impl(file, scale, nullptr); }

SurfaceMesh load_mesh(const std::filesystem::path& file, double scale, std::vector<std::string>* warnings,
                      bool allow_self_intersection) {
  ReadInfo info;
  const SurfaceMesh raw = read_impl(file, scale, &info);
  std::vector<std::string> notes;
  if (info.short_faces > 0)
    notes.push_back("left out " + std::to_string(info.short_faces) + (info.short_faces == 1 ? " face" : " faces") +
                    " with fewer than 3 vertices");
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
  if (check.self_intersecting_pairs > 0 && !allow_self_intersection) {
    const int n = check.self_intersecting_pairs;
    throw Error(file.string() + ": the surface intersects itself: " + std::to_string(n) +
                (n == 1 ? " pair of triangles crosses" : " pairs of triangles cross") + ", e.g. " +
                self_intersection_example(mesh, check) +
                "; repair the mesh (organbem check-mesh lists the pairs) or set organ.allow_self_intersection: true "
                "to solve it anyway");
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
