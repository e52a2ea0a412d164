// Triangulation of PLY/OFF polygons exactly as assimp 5.2 did it when those files went through assimp
// (aiProcess_Triangulate, then aiProcess_FindDegenerates with AI_CONFIG_PP_FD_REMOVE, then aiProcess_SortByPType
// dropping points and lines), so meshes keep their triangles and corner order. Ported from assimp 5.2.5
// code/PostProcessing/TriangulateProcess.cpp and FindDegenerates.cpp (BSD-3-Clause) with assimp's own float vector
// types, so the arithmetic is the same.
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <assimp/defs.h>
#include <assimp/vector2.h>
#include <assimp/vector2.inl>
#include <assimp/vector3.h>
#include <assimp/vector3.inl>

#include "mesh_readers.hpp"

namespace organbem::mesh_detail {
namespace {

double area_2d(const aiVector2D& v1, const aiVector2D& v2, const aiVector2D& v3) {
  return 0.5 * (v1.x * ((double)v3.y - v2.y) + v2.x * ((double)v1.y - v3.y) + v3.x * ((double)v2.y - v1.y));
}

bool on_left_side_of_line_2d(const aiVector2D& p0, const aiVector2D& p1, const aiVector2D& p2) {
  return area_2d(p0, p2, p1) > 0;
}

bool point_in_triangle_2d(const aiVector2D& p0, const aiVector2D& p1, const aiVector2D& p2, const aiVector2D& pp) {
  const aiVector2D v0 = p1 - p0, v1 = p2 - p0, v2 = pp - p0;
  double dot00 = v0 * v0, dot11 = v1 * v1;
  const double dot01 = v0 * v1, dot02 = v0 * v2, dot12 = v1 * v2;
  const double denom = dot00 * dot11 - dot01 * dot01;
  if (denom == 0.0) return false;
  const double inv_denom = 1.0 / denom;
  dot11 = (dot11 * dot02 - dot01 * dot12) * inv_denom;
  dot00 = (dot00 * dot12 - dot01 * dot02) * inv_denom;
  return (dot11 > 0) && (dot00 > 0) && (dot11 + dot00 < 1);
}

/// Newell normal of a closed polygon (assimp's NewellNormal<3,3,3>).
aiVector3D newell_normal(const std::vector<aiVector3D>& v) {
  const int num = static_cast<int>(v.size());
  float sum_xy = 0, sum_yz = 0, sum_zx = 0;
  for (int i = 0; i < num; ++i) {
    const aiVector3D& low = v[i];
    const aiVector3D& ptr = v[(i + 1) % num];
    const aiVector3D& high = v[(i + 2) % num];
    sum_xy += ptr.x * (high.y - low.y);
    sum_yz += ptr.y * (high.z - low.z);
    sum_zx += ptr.z * (high.x - low.x);
  }
  return aiVector3D(sum_yz, sum_zx, sum_xy);
}

/// assimp's NGONEncoder: a triangle that starts at the same vertex as the previous polygon is rotated.
struct NgonEncoder {
  unsigned last = ~0u;
  void triangle(std::array<int, 3>& t) {
    if (static_cast<unsigned>(t[0]) == last) {
      std::swap(t[0], t[2]);
      std::swap(t[1], t[2]);
    }
    last = static_cast<unsigned>(t[0]);
  }
  void quad(std::array<int, 3>& t1, std::array<int, 3>& t2) {
    if (static_cast<unsigned>(t1[0]) == last) {
      std::swap(t1[0], t1[2]);
      std::swap(t1[1], t1[2]);
      std::swap(t2[1], t2[2]);
      std::swap(t2[0], t2[2]);
    }
    last = static_cast<unsigned>(t1[0]);
  }
};

/// Ear cutting of one polygon with more than 4 corners (local corner indices 0..n-1).
void ear_cut(const std::vector<aiVector3D>& corners, std::vector<std::array<int, 3>>& out) {
  const int max = static_cast<int>(corners.size());
  int num = max, ear = 0, tmp, prev = num - 1, next = 0;
  const aiVector3D n = newell_normal(corners);
  const float ax = (n.x > 0 ? n.x : -n.x), ay = (n.y > 0 ? n.y : -n.y), az = (n.z > 0 ? n.z : -n.z);
  unsigned ac = 0, bc = 1;
  float inv = n.z;
  if (ax > ay) {
    if (ax > az) {
      ac = 1;
      bc = 2;
      inv = n.x;
    }
  } else if (ay > az) {
    ac = 2;
    bc = 0;
    inv = n.y;
  }
  if (inv < 0.f) std::swap(ac, bc);
  std::vector<aiVector2D> temp(max);
  std::vector<char> done(max, 0);
  for (tmp = 0; tmp < max; ++tmp) temp[tmp] = aiVector2D(corners[tmp][ac], corners[tmp][bc]);

  while (num > 3) {
    int num_found = 0;
    for (ear = next;; prev = ear, ear = next) {
      for (next = ear + 1; done[(next >= max ? next = 0 : next)]; ++next) {
      }
      if (next < ear) {
        if (++num_found == 2) break;
      }
      const aiVector2D *pnt1 = &temp[ear], *pnt0 = &temp[prev], *pnt2 = &temp[next];
      if (on_left_side_of_line_2d(*pnt0, *pnt2, *pnt1)) continue;
      for (tmp = 0; tmp < max; ++tmp) {
        const aiVector2D& vtmp = temp[tmp];
        if (vtmp != *pnt1 && vtmp != *pnt2 && vtmp != *pnt0 && point_in_triangle_2d(*pnt0, *pnt1, *pnt2, vtmp)) break;
      }
      if (tmp != max) continue;
      break;
    }
    if (num_found == 2) {
      // No ear (not a simple polygon): assimp keeps the triangles cut so far and gives up on the rest.
      num = 0;
      break;
    }
    out.push_back({prev, ear, next});
    done[ear] = 1;
    --num;
  }
  if (num > 0) {
    std::array<int, 3> t{};
    for (tmp = 0; done[tmp]; ++tmp) {
    }
    t[0] = tmp;
    for (++tmp; done[tmp]; ++tmp) {
    }
    t[1] = tmp;
    for (++tmp; done[tmp]; ++tmp) {
    }
    t[2] = tmp;
    out.push_back(t);
  }
}

}  // namespace

Triangulation triangulate_like_assimp(const PolygonMesh& mesh) {
  std::vector<aiVector3D> verts(mesh.vertices.size());
  for (std::size_t i = 0; i < verts.size(); ++i)
    verts[i] = aiVector3D(static_cast<float>(mesh.vertices[i][0]), static_cast<float>(mesh.vertices[i][1]),
                          static_cast<float>(mesh.vertices[i][2]));
  const std::size_t nf = mesh.faces();
  // assimp triangulates (and NGON-encodes every triangle of) a mesh only if it has a polygon.
  bool polygons = false;
  for (std::size_t f = 0; f < nf && !polygons; ++f) polygons = mesh.face_start[f + 1] - mesh.face_start[f] > 3;

  Triangulation out;
  NgonEncoder ngon;
  std::vector<std::array<int, 3>> local;
  std::vector<aiVector3D> corners;
  const auto keep = [&](const std::array<int, 3>& t) {
    // FindDegenerates with removal: a triangle with two corners at the same position goes.
    const aiVector3D &a = verts[t[0]], &b = verts[t[1]], &c = verts[t[2]];
    if (a == b || a == c || b == c) return;
    out.triangles.push_back(t);
  };
  for (std::size_t f = 0; f < nf; ++f) {
    const std::uint32_t* idx = mesh.indices.data() + mesh.face_start[f];
    const int n = static_cast<int>(mesh.face_start[f + 1] - mesh.face_start[f]);
    if (n < 3) {
      ++out.short_faces;
      continue;
    }
    if (n == 3) {
      std::array<int, 3> t{static_cast<int>(idx[0]), static_cast<int>(idx[1]), static_cast<int>(idx[2])};
      if (polygons) ngon.triangle(t);
      keep(t);
      continue;
    }
    if (n == 4) {
      // A quad has at most one concave corner: fan from it.
      unsigned start = 0;
      for (unsigned i = 0; i < 4; ++i) {
        const aiVector3D& v0 = verts[idx[(i + 3) % 4]];
        const aiVector3D& v1 = verts[idx[(i + 2) % 4]];
        const aiVector3D& v2 = verts[idx[(i + 1) % 4]];
        const aiVector3D& v = verts[idx[i]];
        aiVector3D left = (v0 - v), diag = (v1 - v), right = (v2 - v);
        left.Normalize();
        diag.Normalize();
        right.Normalize();
        const float angle = std::acos(left * diag) + std::acos(right * diag);
        if (angle > AI_MATH_PI_F) {
          start = i;
          break;
        }
      }
      const int q[4] = {static_cast<int>(idx[0]), static_cast<int>(idx[1]), static_cast<int>(idx[2]),
                        static_cast<int>(idx[3])};
      std::array<int, 3> t1{q[start], q[(start + 1) % 4], q[(start + 2) % 4]};
      std::array<int, 3> t2{q[start], q[(start + 2) % 4], q[(start + 3) % 4]};
      ngon.quad(t1, t2);
      keep(t1);
      keep(t2);
      continue;
    }
    corners.assign(n, aiVector3D());
    for (int k = 0; k < n; ++k) corners[k] = verts[idx[k]];
    local.clear();
    ear_cut(corners, local);
    for (const std::array<int, 3>& l : local) {
      std::array<int, 3> t{static_cast<int>(idx[l[0]]), static_cast<int>(idx[l[1]]), static_cast<int>(idx[l[2]])};
      ngon.triangle(t);
      keep(t);
    }
  }
  return out;
}

}  // namespace organbem::mesh_detail
