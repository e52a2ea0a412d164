// Preparing a user's mesh for the BEM: weld, drop degenerate/duplicate triangles, split non-manifold vertices,
// orient (repair_orientation), keep the largest shell, decimate with OpenMesh, measure (mesh_prepare.hpp).
// OpenMesh stays in this file: the core (plugin/core) never includes it.
#include "organbem/mesh_prepare.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numeric>
#include <string>
#include <tuple>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <unsupported/Eigen/BVH>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModHausdorffT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include "organbem/detail/range_error.hpp"
#include "organbem/detail/triangle_closest.hpp"
#include "organbem/detail/triangle_quality.hpp"
#include "organbem/error.hpp"
#include "organbem/mesh_check.hpp"

#include "organbem/detail/format.hpp"

namespace organbem {
namespace {

using Vec3 = Eigen::Vector3d;
using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;
const std::string kRefuse = "cannot prepare the mesh: ";

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string num(double v) { return detail::format_g(v, 6); }

/// A working triangle list: corners plus the input triangle each came from; positions plus the input vertex each
/// came from (for messages in the caller's numbering).
struct Work {
  std::vector<Vec3> points;
  std::vector<int> point_origin;
  std::vector<std::array<int, 3>> tris;
  std::vector<int> tri_origin;
};

std::string vertex_text(const Work& w, int v) {
  const Vec3& p = w.points[v];
  return (w.point_origin[v] >= 0 ? std::to_string(w.point_origin[v]) : std::string("(added in a hole)")) + " (" +
         num(p.x()) + ", " + num(p.y()) + ", " + num(p.z()) + ")";
}

// ---- weld --------------------------------------------------------------------------------------------------------

struct CellKey {
  std::int64_t x, y, z;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct CellHash {
  std::size_t operator()(const CellKey& k) const {
    std::uint64_t h = static_cast<std::uint64_t>(k.x) * 0x9E3779B97F4A7C15ull;
    h ^= static_cast<std::uint64_t>(k.y) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= static_cast<std::uint64_t>(k.z) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};

/// Merges each vertex into the first earlier kept vertex within `tol` (no chaining); returns the map old -> kept.
std::vector<int> weld_map(const std::vector<Vec3>& p, const Vec3& lo, double tol, int* merged) {
  const int n = static_cast<int>(p.size());
  std::vector<int> map(n);
  std::iota(map.begin(), map.end(), 0);
  *merged = 0;
  if (!(tol > 0)) return map;
  std::unordered_map<CellKey, std::vector<int>, CellHash> grid;
  grid.reserve(static_cast<std::size_t>(n));
  const double tol2 = tol * tol;
  for (int i = 0; i < n; ++i) {
    const Vec3 q = (p[i] - lo) / tol;
    const CellKey c{static_cast<std::int64_t>(std::floor(q.x())), static_cast<std::int64_t>(std::floor(q.y())),
                    static_cast<std::int64_t>(std::floor(q.z()))};
    int found = -1;
    for (int dz = -1; dz <= 1 && found < 0; ++dz)
      for (int dy = -1; dy <= 1 && found < 0; ++dy)
        for (int dx = -1; dx <= 1 && found < 0; ++dx) {
          auto it = grid.find(CellKey{c.x + dx, c.y + dy, c.z + dz});
          if (it == grid.end()) continue;
          for (int k : it->second)
            if ((p[k] - p[i]).squaredNorm() <= tol2 && (found < 0 || k < found)) found = k;
        }
    if (found >= 0) {
      map[i] = found;
      ++*merged;
    } else {
      grid[c].push_back(i);
    }
  }
  return map;
}

// ---- edges -------------------------------------------------------------------------------------------------------

struct EdgeUse {
  int a, b, tri;  // a < b
  bool forward;   // the triangle traverses a -> b
  bool operator<(const EdgeUse& o) const { return std::tie(a, b, tri) < std::tie(o.a, o.b, o.tri); }
};

std::vector<EdgeUse> edge_uses(const Work& w) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * w.tris.size());
  for (int f = 0; f < static_cast<int>(w.tris.size()); ++f)
    for (int c = 0; c < 3; ++c) {
      const int u = w.tris[f][c], v = w.tris[f][(c + 1) % 3];
      uses.push_back({std::min(u, v), std::max(u, v), f, u < v});
    }
  std::sort(uses.begin(), uses.end());
  return uses;
}

int find_root(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

/// Refuses non-manifold edges (more than two triangles), naming the first and counting all.
void refuse_non_manifold_edges(const Work& w, const std::vector<EdgeUse>& uses) {
  int count = 0;
  std::string first;
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i + 1;
    while (j < uses.size() && uses[j].a == uses[i].a && uses[j].b == uses[i].b) ++j;
    if (j - i > 2) {
      if (count++ == 0) {
        std::string list;
        for (std::size_t k = i; k < j && k < i + 6; ++k) list += (k > i ? ", " : "") + std::to_string(w.tri_origin[uses[k].tri]);
        if (j - i > 6) list += ", ...";
        first = "edge between vertices " + vertex_text(w, uses[i].a) + " and " + vertex_text(w, uses[i].b) +
                " is shared by " + std::to_string(j - i) + " triangles (" + list + ")";
      }
    }
    i = j;
  }
  if (count > 0)
    throw Error(kRefuse + std::to_string(count) + (count == 1 ? " non-manifold edge" : " non-manifold edges") +
                " (more than two triangles at one edge), e.g. " + first +
                "; a non-manifold edge is not repaired: separate the surfaces in the modelling tool");
}

/// Closes every hole (loop of boundary edges, each taken in the direction its triangle traverses it) of at most
/// `max_edges` edges: a triangle for 3 edges, else a fan around the loop's centroid; the triangles traverse the
/// boundary the other way (consistent with an oriented surface). Refuses larger holes and boundaries that touch
/// themselves at a vertex. Returns the number of holes closed; `added` receives the triangles added.
int fill_holes(Work& w, const std::vector<EdgeUse>& uses, int max_edges, int* added) {
  std::unordered_map<int, std::pair<int, int>> next;  // from -> (to, triangle)
  std::vector<std::pair<int, int>> starts;
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i + 1;
    while (j < uses.size() && uses[j].a == uses[i].a && uses[j].b == uses[i].b) ++j;
    if (j - i == 1) {
      const int from = uses[i].forward ? uses[i].a : uses[i].b, to = uses[i].forward ? uses[i].b : uses[i].a;
      if (!next.emplace(from, std::make_pair(to, uses[i].tri)).second)
        throw Error(kRefuse + "the boundary of a hole touches itself at vertex " + vertex_text(w, from) +
                    " (two boundary edges leave it); such a hole is not closed: close it in the modelling tool");
      starts.push_back({from, uses[i].tri});
    }
    i = j;
  }
  *added = 0;
  int holes = 0;
  if (starts.empty()) return 0;
  // Triangles per shell: a hole is closed only in a piece with at least as many triangles as hole edges
  // (not a lone triangle of an unwelded soup, not a strip).
  std::vector<int> parent(w.tris.size());
  std::iota(parent.begin(), parent.end(), 0);
  for (std::size_t i = 0; i + 1 < uses.size(); ++i)
    if (uses[i].a == uses[i + 1].a && uses[i].b == uses[i + 1].b) {
      const int r1 = find_root(parent, uses[i].tri), r2 = find_root(parent, uses[i + 1].tri);
      if (r1 != r2) parent[std::max(r1, r2)] = std::min(r1, r2);
    }
  std::vector<int> shell_size(w.tris.size(), 0);
  for (std::size_t f = 0; f < w.tris.size(); ++f) ++shell_size[find_root(parent, static_cast<int>(f))];
  std::unordered_map<int, char> done;
  for (const auto& [start, start_tri] : starts) {
    if (done.count(start)) continue;
    std::vector<int> loop;
    for (int v = start; !done.count(v);) {
      done[v] = 1;
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end()) break;  // not closed: cannot happen on an edge-manifold surface
      v = it->second.first;
    }
    const int n = static_cast<int>(loop.size());
    if (n > max_edges) {
      const int a = loop[0], b = loop[1 % n];
      throw Error(kRefuse + "the surface has a hole of " + std::to_string(n) + " boundary edges, more than the " +
                  std::to_string(max_edges) + " closed automatically (--max-hole-edges), e.g. edge between vertices " +
                  vertex_text(w, a) + " and " + vertex_text(w, b) + " of triangle " +
                  std::to_string(w.tri_origin[start_tri]) + "; close it in the modelling tool or raise the limit");
    }
    if (n < 3) continue;
    const int piece = shell_size[find_root(parent, start_tri)];
    if (n > piece)
      throw Error(kRefuse + "the surface is open: the hole of " + std::to_string(n) +
                  " boundary edges at the edge between vertices " + vertex_text(w, loop[0]) + " and " +
                  vertex_text(w, loop[1]) + " of triangle " + std::to_string(w.tri_origin[start_tri]) +
                  " bounds a piece of only " + std::to_string(piece) + (piece == 1 ? " triangle" : " triangles") +
                  ", not a surface with a small hole (an unwelded triangle soup? raise --weld-tolerance)");
    ++holes;
    if (n == 3) {
      w.tris.push_back({loop[2], loop[1], loop[0]});
      w.tri_origin.push_back(-1);
      ++*added;
      continue;
    }
    Vec3 c = Vec3::Zero();
    for (int v : loop) c += w.points[v];
    const int vc = static_cast<int>(w.points.size());
    w.points.push_back(c / n);
    w.point_origin.push_back(-1);
    for (int k = 0; k < n; ++k) {
      w.tris.push_back({vc, loop[(k + 1) % n], loop[k]});
      w.tri_origin.push_back(-1);
      ++*added;
    }
  }
  return holes;
}

/// Splits each vertex whose triangles form several fans (edge-connected around it) into one vertex per fan.
int split_non_manifold_vertices(Work& w, std::vector<std::string>* repairs) {
  const int nv = static_cast<int>(w.points.size());
  std::vector<int> offset(nv + 1, 0);
  for (const auto& t : w.tris)
    for (int v : t) ++offset[v + 1];
  for (int v = 0; v < nv; ++v) offset[v + 1] += offset[v];
  std::vector<int> inc(offset.back());
  std::vector<int> fill(offset.begin(), offset.end() - 1);
  for (int f = 0; f < static_cast<int>(w.tris.size()); ++f)
    for (int v : w.tris[f]) inc[fill[v]++] = f;
  int split = 0;
  std::string first;
  for (int v = 0; v < nv; ++v) {
    const int b = offset[v], d = offset[v + 1] - b;
    if (d < 2) continue;
    std::vector<std::pair<int, int>> spokes;  // (other vertex, local triangle)
    for (int k = 0; k < d; ++k)
      for (int u : w.tris[inc[b + k]])
        if (u != v) spokes.push_back({u, k});
    std::sort(spokes.begin(), spokes.end());
    std::vector<int> parent(d);
    std::iota(parent.begin(), parent.end(), 0);
    for (std::size_t i = 1; i < spokes.size(); ++i)
      if (spokes[i].first == spokes[i - 1].first) {
        const int r1 = find_root(parent, spokes[i].second), r2 = find_root(parent, spokes[i - 1].second);
        if (r1 != r2) parent[std::max(r1, r2)] = std::min(r1, r2);
      }
    std::vector<int> copy_of_root(d, -1);
    copy_of_root[find_root(parent, 0)] = v;
    bool was_split = false;
    for (int k = 0; k < d; ++k) {
      const int r = find_root(parent, k);
      if (copy_of_root[r] < 0) {
        copy_of_root[r] = static_cast<int>(w.points.size());
        w.points.push_back(w.points[v]);
        w.point_origin.push_back(w.point_origin[v]);
        was_split = true;
      }
      if (copy_of_root[r] != v)
        for (int& c : w.tris[inc[b + k]])
          if (c == v) c = copy_of_root[r];
    }
    if (was_split && split++ == 0) first = vertex_text(w, v);
  }
  if (split > 0 && repairs)
    repairs->push_back("split " + std::to_string(split) + (split == 1 ? " non-manifold vertex" : " non-manifold vertices") +
                       " (several fans of triangles meeting at one point) into one vertex per fan, e.g. vertex " + first);
  return split;
}

SurfaceMesh to_surface(const Work& w) {
  SurfaceMesh m;
  m.vertices.resize(static_cast<Eigen::Index>(w.points.size()), 3);
  for (std::size_t i = 0; i < w.points.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = w.points[i].transpose();
  m.triangles.resize(static_cast<Eigen::Index>(w.tris.size()), 3);
  for (std::size_t f = 0; f < w.tris.size(); ++f)
    for (int c = 0; c < 3; ++c) m.triangles(static_cast<Eigen::Index>(f), c) = w.tris[f][c];
  return m;
}

/// Leaves out the vertices no triangle uses; returns how many.
int compact(Work& w) {
  std::vector<int> index(w.points.size(), -1);
  Work out;
  for (auto& t : w.tris)
    for (int& c : t) {
      if (index[c] < 0) {
        index[c] = static_cast<int>(out.points.size());
        out.points.push_back(w.points[c]);
        out.point_origin.push_back(w.point_origin[c]);
      }
      c = index[c];
    }
  const int dropped = static_cast<int>(w.points.size() - out.points.size());
  w.points = std::move(out.points);
  w.point_origin = std::move(out.point_origin);
  return dropped;
}

// ---- distances ---------------------------------------------------------------------------------------------------

using Tree = Eigen::KdBVH<double, 3, int>;

/// Branch-and-bound query of Eigen's BVH: the squared distance to the nearest triangle, and that nearest point.
struct NearestTriangle {
  using Scalar = double;
  const SurfaceMesh& mesh;
  Vec3 p;
  double best = std::numeric_limits<double>::infinity();
  Vec3 nearest = Vec3::Zero();
  double minimumOnVolume(const Eigen::AlignedBox3d& box) const { return box.squaredExteriorDistance(p); }
  double minimumOnObject(int f) {
    const Vec3 q = detail::closest_point(p, mesh.vertices.row(mesh.triangles(f, 0)).transpose(),
                                       mesh.vertices.row(mesh.triangles(f, 1)).transpose(),
                                       mesh.vertices.row(mesh.triangles(f, 2)).transpose());
    const double d = (q - p).squaredNorm();
    if (d < best) best = d, nearest = q;
    return d;
  }
};

/// A surface with its triangle tree, for distances and closest points.
class SurfaceTree {
 public:
  explicit SurfaceTree(const SurfaceMesh& mesh) : mesh_(mesh) {
    const int nf = static_cast<int>(mesh.triangles.rows());
    std::vector<int> ids(nf);
    std::iota(ids.begin(), ids.end(), 0);
    std::vector<Eigen::AlignedBox3d> boxes(nf);
    for (int f = 0; f < nf; ++f)
      for (int c = 0; c < 3; ++c) boxes[f].extend(Vec3(mesh.vertices.row(mesh.triangles(f, c)).transpose()));
    tree_.init(ids.begin(), ids.end(), boxes.begin(), boxes.end());
  }
  /// Squared distance of p to the surface and the nearest point.
  double nearest(const Vec3& p, Vec3* q) const {
    NearestTriangle n{mesh_, p};
    const double d = Eigen::BVMinimize(tree_, n);
    if (q) *q = n.nearest;
    return d;
  }

 private:
  const SurfaceMesh& mesh_;
  Tree tree_;
};

// ---- decimation (OpenMesh) ---------------------------------------------------------------------------------------

struct OmTraits : public OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<OmTraits>;

OmMesh to_openmesh(const SurfaceMesh& mesh) {
  OmMesh om;
  om.request_vertex_status();
  om.request_edge_status();
  om.request_face_status();
  om.request_face_normals();
  om.request_vertex_normals();
  std::vector<OmMesh::VertexHandle> vh(static_cast<std::size_t>(mesh.vertices.rows()));
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i)
    vh[i] = om.add_vertex(OmMesh::Point(mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2)));
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const auto fh = om.add_face(vh[mesh.triangles(f, 0)], vh[mesh.triangles(f, 1)], vh[mesh.triangles(f, 2)]);
    if (!fh.is_valid())
      throw Error(kRefuse + "the halfedge mesh refused triangle " + std::to_string(f) +
                  " of the repaired surface (complex vertex or edge)");
  }
  om.update_face_normals();
  return om;
}

SurfaceMesh from_openmesh(OmMesh& om) {
  om.garbage_collection();
  SurfaceMesh out;
  out.vertices.resize(static_cast<Eigen::Index>(om.n_vertices()), 3);
  for (const auto v : om.vertices()) {
    const auto& p = om.point(v);
    out.vertices.row(v.idx()) << p[0], p[1], p[2];
  }
  out.triangles.resize(static_cast<Eigen::Index>(om.n_faces()), 3);
  for (const auto f : om.faces()) {
    int c = 0;
    for (const auto v : om.fv_range(f)) out.triangles(f.idx(), c++) = v.idx();
  }
  return out;
}

/// Decimates `om` (closed, manifold, oriented) to `target` vertices or as far as the vetoes allow.
void decimate(OmMesh& om, int target, double hausdorff, const PrepareOptions& o) {
  using Decimater = OpenMesh::Decimater::DecimaterT<OmMesh>;
  Decimater dec(om);
  OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle quadric;
  OpenMesh::Decimater::ModHausdorffT<OmMesh>::Handle hausdorff_mod;
  OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle flipping;
  OpenMesh::Decimater::ModAspectRatioT<OmMesh>::Handle aspect;
  // Binary modules are asked in the order added, stopping at the first veto: the cheap guards before the
  // Hausdorff bound (which measures every removed vertex under the new one-ring).
  dec.add(quadric);
  dec.module(quadric).unset_max_err();  // the priority
  dec.add(flipping);
  dec.module(flipping).set_max_normal_deviation(o.max_normal_deviation_deg);
  dec.add(aspect);
  dec.module(aspect).set_aspect_ratio(static_cast<float>(o.max_aspect_ratio));
  if (hausdorff > 0) {
    dec.add(hausdorff_mod);
    dec.module(hausdorff_mod).set_tolerance(hausdorff);
  }
  if (!dec.initialize()) throw Error(kRefuse + "the decimater did not initialise");
  dec.decimate_to(static_cast<std::size_t>(target));
  om.garbage_collection();
}

Vec3 vec(const OmMesh::Point& p) { return Vec3(p[0], p[1], p[2]); }
OmMesh::Point point(const Vec3& p) { return OmMesh::Point(p.x(), p.y(), p.z()); }

Vec3 face_normal(const Vec3& a, const Vec3& b, const Vec3& c) { return (b - a).cross(c - a); }

/// Smallest angle (radians) of triangle (a, b, c); 0 if degenerate.
double min_angle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 p[3] = {a, b, c};
  double m = kPi;
  for (int k = 0; k < 3; ++k) {
    const Vec3 e1 = p[(k + 1) % 3] - p[k], e2 = p[(k + 2) % 3] - p[k];
    m = std::min(m, std::atan2(e1.cross(e2).norm(), e1.dot(e2)));
  }
  return m;
}

/// True if moving v to `to` (the corners in `skip` being removed) keeps every other triangle of v within ~60
/// degrees of its normal and not degenerate.
bool move_keeps_normals(const OmMesh& om, OmMesh::VertexHandle v, const Vec3& to, OmMesh::FaceHandle skip0,
                        OmMesh::FaceHandle skip1) {
  for (const auto f : om.vf_range(v)) {
    if (f == skip0 || f == skip1) continue;
    Vec3 p[3], q[3];
    int c = 0;
    for (const auto u : om.fv_range(f)) {
      p[c] = vec(om.point(u));
      q[c] = u == v ? to : p[c];
      ++c;
    }
    const Vec3 n0 = face_normal(p[0], p[1], p[2]), n1 = face_normal(q[0], q[1], q[2]);
    if (!(n1.norm() > 1e-12 * (q[1] - q[0]).squaredNorm()) || n0.dot(n1) < 0.5 * n0.norm() * n1.norm()) return false;
  }
  return true;
}

/// True if the normals of the triangles at e differ by more than the feature angle (cos_feature: its cosine).
bool is_feature_edge(const OmMesh& om, OmMesh::EdgeHandle e, double cos_feature) {
  const auto f0 = om.face_handle(om.halfedge_handle(e, 0)), f1 = om.face_handle(om.halfedge_handle(e, 1));
  if (!f0.is_valid() || !f1.is_valid()) return true;
  const auto n0 = om.calc_face_normal(f0), n1 = om.calc_face_normal(f1);
  return (n0 | n1) < cos_feature;
}

/// Marks (vertex status `feature`) the vertices on feature edges of the decimated mesh: they are never moved or
/// removed by the remeshing; the midpoint of a split feature edge is one too.
void mark_feature_vertices(OmMesh& om, double cos_feature) {
  for (const auto e : om.edges()) {
    if (!is_feature_edge(om, e, cos_feature)) continue;
    const auto h = om.halfedge_handle(e, 0);
    om.status(om.from_vertex_handle(h)).set_feature(true);
    om.status(om.to_vertex_handle(h)).set_feature(true);
  }
}

/// Isotropic remeshing (Botsch and Kobbelt 2004): per iteration split edges over 4/3 L, collapse edges under
/// 4/5 L (not creating edges over 4/3 L or turning triangles), flip edges towards valence 6, tangential smoothing;
/// every moved vertex is projected back onto the reference surface. Vertices on creases (mark_feature_vertices)
/// stay.
void remesh(OmMesh& om, double length, int iterations, double feature_angle_deg, const SurfaceTree& reference,
            const std::optional<PrepareRefinement>& refine) {
  const double cos_feature = std::cos(feature_angle_deg * kPi / 180.0);
  // The target edge length at a point: the refinement's inside its region, else `length`; an edge takes the smaller
  // of its ends' (Botsch and Kobbelt's split above 4/3 and collapse below 4/5 of it).
  const auto target = [&](const Vec3& p) { return refine && refine->contains(p) ? refine->edge_length : length; };
  const auto edge_target2 = [&](const Vec3& a, const Vec3& b) {
    const double t = std::min(target(a), target(b));
    return t * t;
  };
  const double hi = 16.0 / 9.0, lo = 16.0 / 25.0;  // (4/3)^2 and (4/5)^2
  const auto project = [&reference](const Vec3& p) {
    Vec3 q;
    reference.nearest(p, &q);
    return q;
  };
  mark_feature_vertices(om, cos_feature);
  const auto feature = [&om](OmMesh::VertexHandle v) { return om.status(v).feature(); };
  for (int it = 0; it < iterations; ++it) {
    // Split long edges at their midpoints (projected), until none is left (a few rounds refine a coarse input).
    for (int round = 0; round < 12; ++round) {
    const std::size_t ne = om.n_edges();
    bool any = false;
    for (std::size_t i = 0; i < ne; ++i) {
      const OmMesh::EdgeHandle e(static_cast<int>(i));
      const auto h = om.halfedge_handle(e, 0);
      const Vec3 a = vec(om.point(om.from_vertex_handle(h))), b = vec(om.point(om.to_vertex_handle(h)));
      if ((b - a).squaredNorm() <= hi * edge_target2(a, b)) continue;
      const bool crease = feature(om.from_vertex_handle(h)) && feature(om.to_vertex_handle(h)) && is_feature_edge(om, e, cos_feature);
      const auto v = om.split(e, point(crease ? Vec3(0.5 * (a + b)) : project(0.5 * (a + b))));
      if (crease) om.status(v).set_feature(true);
      any = true;
    }
    if (!any) break;
    }
    // Collapse short edges into their midpoints.
    for (std::size_t i = 0; i < om.n_edges(); ++i) {
      const OmMesh::EdgeHandle e(static_cast<int>(i));
      if (om.status(e).deleted()) continue;
      const auto h = om.halfedge_handle(e, 0);
      const auto v0 = om.from_vertex_handle(h), v1 = om.to_vertex_handle(h);
      const Vec3 a = vec(om.point(v0)), b = vec(om.point(v1));
      if (feature(v0) || feature(v1)) continue;
      if ((b - a).squaredNorm() >= lo * edge_target2(a, b) || !om.is_collapse_ok(h)) continue;
      const Vec3 m = project(0.5 * (a + b));
      bool ok = true;
      for (const auto v : {v0, v1})
        for (const auto w : om.vv_range(v)) {
          const Vec3 pw = vec(om.point(w));
          if (w != v0 && w != v1 && (pw - m).squaredNorm() > hi * edge_target2(pw, m)) ok = false;
        }
      const auto f0 = om.face_handle(h), f1 = om.face_handle(om.opposite_halfedge_handle(h));
      if (!ok || !move_keeps_normals(om, v0, m, f0, f1) || !move_keeps_normals(om, v1, m, f0, f1)) continue;
      om.collapse(h);
      om.set_point(v1, point(m));
    }
    om.garbage_collection();
    // Flip edges whose flip brings the four valences closer to 6 (not across creases, not folding).
    for (const auto e : om.edges()) {
      if (!om.is_flip_ok(e)) continue;
      const auto h0 = om.halfedge_handle(e, 0), h1 = om.halfedge_handle(e, 1);
      const auto va = om.to_vertex_handle(h1), vb = om.to_vertex_handle(h0);
      const auto vc = om.to_vertex_handle(om.next_halfedge_handle(h0)), vd = om.to_vertex_handle(om.next_halfedge_handle(h1));
      const int a = static_cast<int>(om.valence(va)), b = static_cast<int>(om.valence(vb));
      const int c = static_cast<int>(om.valence(vc)), d = static_cast<int>(om.valence(vd));
      const int before = std::abs(a - 6) + std::abs(b - 6) + std::abs(c - 6) + std::abs(d - 6);
      const int after = std::abs(a - 7) + std::abs(b - 7) + std::abs(c - 5) + std::abs(d - 5);
      if (after >= before || a <= 3 || b <= 3 || (feature(va) && feature(vb))) continue;
      const Vec3 pa = vec(om.point(va)), pb = vec(om.point(vb)), pc = vec(om.point(vc)), pd = vec(om.point(vd));
      const Vec3 n1 = face_normal(pa, pb, pc).normalized(), n2 = face_normal(pb, pa, pd).normalized();
      if (n1.dot(n2) < 0.8) continue;  // a crease
      const Vec3 m1 = face_normal(pa, pd, pc), m2 = face_normal(pb, pc, pd);
      const Vec3 n = (n1 + n2).normalized();
      if (m1.dot(n) < 0.5 * m1.norm() || m2.dot(n) < 0.5 * m2.norm()) continue;  // the quad is not convex enough
      // Not into slivers (three corners on a crease line, or a much smaller angle than before).
      const double old_angle = std::min(min_angle(pa, pb, pc), min_angle(pb, pa, pd));
      if (std::min(min_angle(pa, pd, pc), min_angle(pb, pc, pd)) < 0.5 * old_angle) continue;
      om.flip(e);
    }
    // Tangential smoothing towards the centroid of the neighbours, then back onto the surface.
    om.update_face_normals();
    om.update_vertex_normals();
    std::vector<char> fixed(om.n_vertices(), 0);
    for (const auto v : om.vertices()) fixed[v.idx()] = feature(v);
    std::vector<Vec3> moved(om.n_vertices());
    for (const auto v : om.vertices()) {
      if (fixed[v.idx()]) {
        moved[v.idx()] = vec(om.point(v));
        continue;
      }
      Vec3 q = Vec3::Zero();
      int k = 0;
      for (const auto w : om.vv_range(v)) q += vec(om.point(w)), ++k;
      const Vec3 p = vec(om.point(v)), n = vec(om.normal(v));
      const Vec3 u = q / std::max(k, 1) - p;
      moved[v.idx()] = p + 0.5 * (u - n.dot(u) * n);
    }
#pragma omp parallel for schedule(dynamic, 64)
    for (int i = 0; i < static_cast<int>(moved.size()); ++i)
      if (!fixed[i]) moved[i] = project(moved[i]);
    for (const auto v : om.vertices()) {
      // Keep a move only if it turns no triangle of the ring (else the vertex stays).
      if (!fixed[v.idx()] && move_keeps_normals(om, v, moved[v.idx()], OmMesh::FaceHandle(), OmMesh::FaceHandle()))
        om.set_point(v, point(moved[v.idx()]));
    }
  }
  om.update_face_normals();
}

}  // namespace

MeshQuality mesh_quality(const SurfaceMesh& mesh) {
  MeshQuality q;
  q.vertices = static_cast<int>(mesh.vertices.rows());
  q.triangles = static_cast<int>(mesh.triangles.rows());
  if (q.triangles == 0) return q;
  q.min_angle_deg = 180.0;
  const Vec3 ref = mesh.vertices.rows() > 0 ? Vec3(mesh.vertices.row(0).transpose()) : Vec3::Zero();
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    Vec3 p[3];
    for (int c = 0; c < 3; ++c) p[c] = mesh.vertices.row(mesh.triangles(f, c)).transpose();
    const detail::TriangleShape shape = detail::triangle_shape(p[0], p[1], p[2]);
    q.area += 0.5 * shape.twice_area;
    q.volume += (p[0] - ref).dot((p[1] - ref).cross(p[2] - ref)) / 6.0;
    q.min_angle_deg = std::min(q.min_angle_deg, shape.min_angle_deg);
    q.worst_aspect_ratio = std::max(q.worst_aspect_ratio, shape.aspect);
  }
  return q;
}

double sampled_distance(const SurfaceMesh& from, const SurfaceMesh& to, bool centroids) {
  const int nv = static_cast<int>(from.vertices.rows());
  const int nc = centroids ? static_cast<int>(from.triangles.rows()) : 0;
  if (nv + nc == 0 || to.triangles.rows() == 0) return 0.0;
  const SurfaceTree tree(to);
  double worst2 = 0.0;
#pragma omp parallel for schedule(dynamic, 256) reduction(max : worst2)
  for (int i = 0; i < nv + nc; ++i) {
    Vec3 p;
    if (i < nv) {
      p = from.vertices.row(i).transpose();
    } else {
      const int f = i - nv;
      p = (from.vertices.row(from.triangles(f, 0)) + from.vertices.row(from.triangles(f, 1)) +
           from.vertices.row(from.triangles(f, 2))).transpose() / 3.0;
    }
    worst2 = std::max(worst2, tree.nearest(p, nullptr));
  }
  return std::sqrt(worst2);
}

void validate_prepare_options(const PrepareOptions& o) {
  // "cannot prepare the mesh: the WHAT RULE (got VALUE)"; the scene parser reports the rule at the option's line.
  const auto refuse = [](const char* member, const char* what, const char* rule, const std::string& value) {
    throw RangeError(member, rule, kRefuse + what + " " + rule + (value.empty() ? "" : " (got " + value + ")"));
  };
  if (!(o.weld_tolerance >= 0 && o.weld_tolerance <= 0.01))
    refuse("weld_tolerance", "the weld tolerance", "must be between 0 and 0.01 of the diagonal", num(o.weld_tolerance));
  if (o.target_vertices && *o.target_vertices < 4)
    refuse("target_vertices", "the target vertex count", "must be at least 4", std::to_string(*o.target_vertices));
  if (o.hausdorff && !(std::isfinite(*o.hausdorff) && *o.hausdorff > 0))
    refuse("hausdorff", "the Hausdorff bound", "must be > 0", num(*o.hausdorff));
  if (o.edge_length && !(std::isfinite(*o.edge_length) && *o.edge_length > 0))
    refuse("edge_length", "the edge length", "must be > 0", num(*o.edge_length));
  if (o.edge_length && o.target_vertices)
    throw Error(kRefuse + "give a target vertex count or an edge length, not both");
  if (o.max_hole_edges < 0)
    refuse("max_hole_edges", "the hole size limit", "must be >= 0", std::to_string(o.max_hole_edges));
  if (!(o.feature_angle_deg > 0 && o.feature_angle_deg <= 180))
    refuse("feature_angle_deg", "the feature angle", "must be in (0, 180] degrees", num(o.feature_angle_deg));
  if (o.refine) {
    const PrepareRefinement& f = *o.refine;
    if (!(std::isfinite(f.edge_length) && f.edge_length > 0))
      refuse("refine", "the edge length inside the refined region", "must be > 0", num(f.edge_length));
    if (f.radius && !(std::isfinite(*f.radius) && *f.radius > 0))
      refuse("refine", "the refined ball's radius", "must be > 0", num(*f.radius));
    if (!f.radius && !(f.min.allFinite() && f.max.allFinite() && (f.min.array() < f.max.array()).all()))
      refuse("refine", "the refined box", "must have its max corner above its min corner in every coordinate", "");
    if (!o.target_vertices && !o.edge_length)
      throw Error(kRefuse + "a refined region needs a remeshing target (a target vertex count or an edge length)");
    if (o.edge_length && !(f.edge_length < *o.edge_length))
      throw Error(kRefuse + "the edge length inside the refined region (" + num(f.edge_length) +
                  " m) must be below the edge length (" + num(*o.edge_length) + " m)");
  }
  if (o.remesh_iterations < 0 || o.remesh_iterations > 100)
    refuse("remesh_iterations", "the remeshing passes", "must be between 0 and 100", std::to_string(o.remesh_iterations));
}

PreparedMesh prepare_mesh(const SurfaceMesh& input, const PrepareOptions& o) {
  const auto t0 = Clock::now();
  PreparedMesh result;
  PrepareReport& r = result.report;
  validate_prepare_options(o);
  r.input = mesh_quality(input);
  const int nv = static_cast<int>(input.vertices.rows()), nf = static_cast<int>(input.triangles.rows());
  if (nf == 0) throw Error(kRefuse + "the mesh has no triangles");

  Work w;
  w.points.resize(nv);
  w.point_origin.resize(nv);
  Eigen::AlignedBox3d box;
  for (int i = 0; i < nv; ++i) {
    w.points[i] = input.vertices.row(i).transpose();
    w.point_origin[i] = i;
  }
  for (int f = 0; f < nf; ++f)
    for (int c = 0; c < 3; ++c) {
      const int i = input.triangles(f, c);
      if (i < 0 || i >= nv)
        throw Error(kRefuse + "triangle " + std::to_string(f) + " has vertex index " + std::to_string(i) +
                    " out of range (the mesh has " + std::to_string(nv) + " vertices)");
      if (!w.points[i].allFinite())
        throw Error(kRefuse + "vertex " + std::to_string(i) + " of triangle " + std::to_string(f) +
                    " has a non-finite coordinate");
      box.extend(w.points[i]);
    }
  r.diagonal = box.diagonal().norm();
  r.weld_distance = o.weld_tolerance * r.diagonal;

  // 1. Weld, 2. drop degenerate and duplicate triangles.
  const std::vector<int> map = weld_map(w.points, box.min(), r.weld_distance, &r.welded_vertices);
  std::vector<std::array<int, 4>> keys;  // sorted corners + triangle, for duplicates
  for (int f = 0; f < nf; ++f) {
    std::array<int, 3> t{map[input.triangles(f, 0)], map[input.triangles(f, 1)], map[input.triangles(f, 2)]};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++r.degenerate_triangles;
      continue;
    }
    const Vec3 &p0 = w.points[t[0]], &p1 = w.points[t[1]], &p2 = w.points[t[2]];
    const double twice_area = (p1 - p0).cross(p2 - p0).norm();
    const double lmax2 = std::max({(p1 - p0).squaredNorm(), (p2 - p1).squaredNorm(), (p0 - p2).squaredNorm()});
    if (!(twice_area > 1e-12 * lmax2)) {  // check_mesh's zero-area criterion
      ++r.degenerate_triangles;
      continue;
    }
    std::array<int, 3> s = t;
    std::sort(s.begin(), s.end());
    keys.push_back({s[0], s[1], s[2], static_cast<int>(w.tris.size())});
    w.tris.push_back(t);
    w.tri_origin.push_back(f);
  }
  std::sort(keys.begin(), keys.end());
  std::vector<char> keep(w.tris.size(), 1);
  for (std::size_t i = 1; i < keys.size(); ++i)
    if (keys[i][0] == keys[i - 1][0] && keys[i][1] == keys[i - 1][1] && keys[i][2] == keys[i - 1][2]) {
      keep[keys[i][3]] = 0;
      ++r.duplicate_triangles;
    }
  if (r.duplicate_triangles > 0) {
    Work k;
    for (std::size_t f = 0; f < w.tris.size(); ++f)
      if (keep[f]) k.tris.push_back(w.tris[f]), k.tri_origin.push_back(w.tri_origin[f]);
    w.tris = std::move(k.tris);
    w.tri_origin = std::move(k.tri_origin);
  }
  if (w.tris.empty()) throw Error(kRefuse + "no triangle is left after dropping the degenerate ones");
  r.unused_vertices = compact(w) - r.welded_vertices;

  // 3. Refuse non-manifold edges, split non-manifold vertices, refuse holes.
  refuse_non_manifold_edges(w, edge_uses(w));
  r.split_vertices = split_non_manifold_vertices(w, &r.repairs);

  // 4. Orientation consistent per shell (repair_orientation), small holes closed, then outward (again
  // repair_orientation: the global flips need closed shells), then verified.
  const std::size_t original_triangles = w.tris.size();
  const std::vector<std::array<int, 3>> before = w.tris;
  const auto orient = [&w, &r]() {
    const SurfaceMesh oriented = repair_orientation(to_surface(w), &r.repairs);
    for (std::size_t f = 0; f < w.tris.size(); ++f)
      for (int c = 0; c < 3; ++c) w.tris[f][c] = oriented.triangles(static_cast<Eigen::Index>(f), c);
  };
  orient();
  std::vector<EdgeUse> uses = edge_uses(w);
  r.filled_holes = fill_holes(w, uses, o.max_hole_edges, &r.hole_triangles);
  if (r.filled_holes > 0) {
    orient();
    r.repairs.push_back("closed " + std::to_string(r.filled_holes) + (r.filled_holes == 1 ? " hole" : " holes") +
                        " with " + std::to_string(r.hole_triangles) + " triangles");
  }
  for (std::size_t f = 0; f < original_triangles; ++f) {
    std::array<int, 3> a = before[f], b = w.tris[f];
    std::rotate(a.begin(), std::min_element(a.begin(), a.end()), a.end());
    std::rotate(b.begin(), std::min_element(b.begin(), b.end()), b.end());
    if (a != b) ++r.flipped_triangles;
  }
  uses = edge_uses(w);
  for (std::size_t i = 0; i < uses.size(); i += 2) {
    if (i + 1 >= uses.size() || uses[i + 1].a != uses[i].a || uses[i + 1].b != uses[i].b ||
        (i + 2 < uses.size() && uses[i + 2].a == uses[i].a && uses[i + 2].b == uses[i].b))
      throw Error(kRefuse + "the surface is still open or non-manifold after closing holes, at the edge between "
                  "vertices " + vertex_text(w, uses[i].a) + " and " + vertex_text(w, uses[i].b));
    if (uses[i].forward == uses[i + 1].forward)
      throw Error(kRefuse + "a shell is not orientable (like a Moebius strip): triangles " +
                  std::to_string(w.tri_origin[uses[i].tri]) + " and " + std::to_string(w.tri_origin[uses[i + 1].tri]) +
                  " traverse the edge between vertices " + vertex_text(w, uses[i].a) + " and " +
                  vertex_text(w, uses[i].b) + " in the same direction after re-orienting");
  }

  // 5. Shells; the largest by area on request.
  const int ntri = static_cast<int>(w.tris.size());
  std::vector<int> parent(ntri);
  std::iota(parent.begin(), parent.end(), 0);
  for (std::size_t i = 0; i + 1 < uses.size(); i += 2) {
    const int r1 = find_root(parent, uses[i].tri), r2 = find_root(parent, uses[i + 1].tri);
    if (r1 != r2) parent[std::max(r1, r2)] = std::min(r1, r2);
  }
  std::vector<double> root_area(ntri, 0.0);
  for (int f = 0; f < ntri; ++f) {
    const Vec3 &p0 = w.points[w.tris[f][0]], &p1 = w.points[w.tris[f][1]], &p2 = w.points[w.tris[f][2]];
    root_area[find_root(parent, f)] += 0.5 * (p1 - p0).cross(p2 - p0).norm();
  }
  int best = -1;
  for (int f = 0; f < ntri; ++f)
    if (parent[f] == f) {
      ++r.shells;
      if (best < 0 || root_area[f] > root_area[best]) best = f;
    }
  if (o.largest_shell && r.shells > 1) {
    Work k;
    for (int f = 0; f < ntri; ++f) {
      if (find_root(parent, f) == best) {
        k.tris.push_back(w.tris[f]);
        k.tri_origin.push_back(w.tri_origin[f]);
      } else {
        ++r.dropped_shell_triangles;
      }
    }
    r.dropped_shells = r.shells - 1;
    w.tris = std::move(k.tris);
    w.tri_origin = std::move(k.tri_origin);
    compact(w);
  }
  const SurfaceMesh repaired = to_surface(w);
  r.repair_seconds = seconds_since(t0);

  // 6. Decimation to the target (given, or from the edge length), then isotropic remeshing.
  const auto t1 = Clock::now();
  const double equilateral = std::sqrt(3.0) / 2.0;  // area = 2 V (sqrt(3) / 4) L^2: about two triangles per vertex
  std::optional<int> target = o.target_vertices;
  if (o.edge_length) {
    const double n = mesh_quality(repaired).area / (equilateral * *o.edge_length * *o.edge_length);
    if (!(n >= 4 && n <= 1e8))
      throw Error(kRefuse + "the edge length " + num(*o.edge_length) + " m gives " + num(n) +
                  " vertices for the surface's area; expected 4 to 1e8");
    target = static_cast<int>(std::lround(n));
  }
  r.target_vertices = target;
  if (target) r.hausdorff_bound = o.hausdorff.value_or(0.01 * r.diagonal);
  const bool decimating = target && *target < repaired.vertices.rows();
  const bool remeshing = target && o.remesh_iterations > 0;
  if (decimating || remeshing) {
    OmMesh om = to_openmesh(repaired);
    if (decimating) decimate(om, *target, *r.hausdorff_bound, o);
    r.decimated_vertices = static_cast<int>(om.n_vertices());
    r.target_reached = r.decimated_vertices <= *target;
    r.decimate_seconds = seconds_since(t1);
    if (remeshing) {
      const auto t3 = Clock::now();
      r.edge_length = o.edge_length ? *o.edge_length
                                    : std::sqrt(mesh_quality(from_openmesh(om)).area / (equilateral * *target));
      const SurfaceTree reference(repaired);
      OmMesh decimated = om;
      remesh(om, *r.edge_length, o.remesh_iterations, o.feature_angle_deg, reference, o.refine);
      // Kept only if valid and within the Hausdorff bound (remeshing rounds creases sharper than the feature angle).
      const SurfaceMesh remeshed = from_openmesh(om);
      const MeshCheck remesh_check = check_mesh(remeshed);
      r.remesh_valid = remesh_check.ok() && remesh_check.self_intersecting_pairs == 0;
      r.remesh_hausdorff = std::max(sampled_distance(repaired, remeshed, false), sampled_distance(remeshed, repaired, true));
      r.remeshed = r.remesh_valid && r.remesh_hausdorff <= *r.hausdorff_bound;
      if (!r.remeshed) om = std::move(decimated);
      r.remesh_seconds = seconds_since(t3);
    }
    result.mesh = from_openmesh(om);
  } else {
    result.mesh = repaired;
    r.decimated_vertices = static_cast<int>(repaired.vertices.rows());
    r.decimate_seconds = seconds_since(t1);
  }

  // 7. Verdict and quality of the result.
  const auto t2 = Clock::now();
  const MeshCheck check = check_mesh(result.mesh);
  if (!check.ok()) {
    std::string msg = kRefuse + "the result is not a valid closed surface: ";
    for (std::size_t i = 0; i < check.errors.size(); ++i) msg += (i ? "; " : "") + check.errors[i];
    throw Error(msg);
  }
  if (check.self_intersecting_pairs > 0) {
    const bool decimated = result.mesh.vertices.rows() != repaired.vertices.rows() || result.mesh.vertices != repaired.vertices;
    // Not decimated: the pair in the input's numbering where both triangles are the input's.
    std::string example = "(output numbering) " + self_intersection_example(result.mesh, check);
    const auto [f, g] = check.self_intersections.front();
    if (!decimated && w.tri_origin[f] >= 0 && w.tri_origin[g] >= 0) {
      MeshCheck mapped;
      mapped.self_intersections = {{w.tri_origin[f], w.tri_origin[g]}};
      example = self_intersection_example(input, mapped);
    }
    throw Error(kRefuse + "the " + (decimated ? "decimated" : "repaired") + " surface intersects itself: " +
                std::to_string(check.self_intersecting_pairs) + " pairs of triangles cross, e.g. " + example +
                (decimated ? "; a smaller --hausdorff, a larger --target-vertices or --remesh-iterations 0 may avoid it"
                           : "; repair the crossing in the modelling tool (organbem check-mesh lists the pairs)"));
  }
  r.repaired = mesh_quality(repaired);
  r.output = mesh_quality(result.mesh);
  if (result.mesh.vertices.rows() != repaired.vertices.rows() || result.mesh.triangles.rows() != repaired.triangles.rows() ||
      result.mesh.vertices != repaired.vertices) {
    r.hausdorff_repaired_to_output = sampled_distance(repaired, result.mesh, false);
    r.hausdorff_output_to_repaired = sampled_distance(result.mesh, repaired, true);
  }
  r.hausdorff = std::max(r.hausdorff_repaired_to_output, r.hausdorff_output_to_repaired);
  r.measure_seconds = seconds_since(t2);
  return result;
}

}  // namespace organbem
