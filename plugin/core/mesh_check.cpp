// Validation, statistics and safe orientation repair of closed triangle surfaces (Eigen + std only).
#include "organbem/mesh_check.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "organbem/detail/format.hpp"
#include "organbem/detail/triangle_quality.hpp"

namespace organbem {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxMessagesPerKind = 5;

std::string fmt(double v) { return detail::format_g(v, 6); }

/// Collects messages of one kind, keeping the first few and counting the rest.
class MessageList {
 public:
  explicit MessageList(std::string what_more) : what_more_(std::move(what_more)) {}
  void add(std::string msg) {
    ++count_;
    if (count_ <= kMaxMessagesPerKind) messages_.push_back(std::move(msg));
  }
  void flush(std::vector<std::string>& out) const {
    out.insert(out.end(), messages_.begin(), messages_.end());
    if (count_ > kMaxMessagesPerKind)
      out.push_back("... and " + std::to_string(count_ - kMaxMessagesPerKind) + " more " + what_more_);
  }
  int count() const { return count_; }

 private:
  std::string what_more_;
  std::vector<std::string> messages_;
  int count_ = 0;
};

/// One use of an undirected edge by a triangle.
struct EdgeUse {
  int a, b;   // a < b
  int tri;
  bool forward;  // triangle traverses a -> b
};

/// Topology of the usable (valid, non-degenerate) triangles of a mesh.
struct Topology {
  std::vector<char> valid;          // #F: indices in range, distinct, finite, non-zero area
  std::vector<EdgeUse> uses;        // sorted by (a, b, tri)
  std::vector<int> shell_of;        // #F: shell index or -1 for invalid triangles
  int shells = 0;
  std::vector<int> shell_first_tri;
};

int find_root(std::vector<int>& parent, int x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

Vec3 vtx(const SurfaceMesh& m, int i) { return m.vertices.row(i).transpose(); }

/// Classifies each triangle as usable or not; writes the reasons into the message lists if given.
std::vector<char> classify_triangles(const SurfaceMesh& mesh, MessageList* range, MessageList* nonfinite,
                                     MessageList* repeated, MessageList* zero_area) {
  const int nv = static_cast<int>(mesh.vertices.rows());
  const int nf = static_cast<int>(mesh.triangles.rows());
  std::vector<char> valid(nf, 1);
  for (int f = 0; f < nf; ++f) {
    const int i0 = mesh.triangles(f, 0), i1 = mesh.triangles(f, 1), i2 = mesh.triangles(f, 2);
    bool bad_index = false;
    for (int c = 0; c < 3; ++c) {
      const int i = mesh.triangles(f, c);
      if (i < 0 || i >= nv) {
        if (range)
          range->add("triangle " + std::to_string(f) + " has vertex index " + std::to_string(i) +
                     " out of range (mesh has " + std::to_string(nv) + " vertices)");
        bad_index = true;
        break;
      }
    }
    if (bad_index) {
      valid[f] = 0;
      continue;
    }
    bool finite = true;
    for (int c = 0; c < 3 && finite; ++c) {
      const int i = mesh.triangles(f, c);
      if (!mesh.vertices.row(i).allFinite()) {
        if (nonfinite)
          nonfinite->add("triangle " + std::to_string(f) + " has a non-finite coordinate (vertex " + std::to_string(i) +
                         ")");
        finite = false;
      }
    }
    if (!finite) {
      valid[f] = 0;
      continue;
    }
    if (i0 == i1 || i1 == i2 || i0 == i2) {
      if (repeated)
        repeated->add("triangle " + std::to_string(f) + " is degenerate (repeated vertex index " +
                      std::to_string(i0 == i1 || i0 == i2 ? i0 : i1) + ")");
      valid[f] = 0;
      continue;
    }
    const Vec3 p0 = vtx(mesh, i0), p1 = vtx(mesh, i1), p2 = vtx(mesh, i2);
    const double twice_area = (p1 - p0).cross(p2 - p0).norm();
    const double lmax2 = std::max({(p1 - p0).squaredNorm(), (p2 - p1).squaredNorm(), (p0 - p2).squaredNorm()});
    if (!(twice_area > 1e-12 * lmax2) || lmax2 == 0.0) {
      if (zero_area) zero_area->add("triangle " + std::to_string(f) + " is degenerate (zero area)");
      valid[f] = 0;
    }
  }
  return valid;
}

Topology build_topology(const SurfaceMesh& mesh, std::vector<char> valid) {
  Topology t;
  t.valid = std::move(valid);
  const int nf = static_cast<int>(mesh.triangles.rows());
  t.uses.reserve(3 * static_cast<size_t>(nf));
  for (int f = 0; f < nf; ++f) {
    if (!t.valid[f]) continue;
    for (int c = 0; c < 3; ++c) {
      const int u = mesh.triangles(f, c), v = mesh.triangles(f, (c + 1) % 3);
      t.uses.push_back({std::min(u, v), std::max(u, v), f, u < v});
    }
  }
  std::sort(t.uses.begin(), t.uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return std::tie(x.a, x.b, x.tri, x.forward) < std::tie(y.a, y.b, y.tri, y.forward);
  });
  // Shells: triangles connected through shared edges.
  std::vector<int> parent(nf);
  std::iota(parent.begin(), parent.end(), 0);
  for (size_t i = 0; i < t.uses.size();) {
    size_t j = i + 1;
    while (j < t.uses.size() && t.uses[j].a == t.uses[i].a && t.uses[j].b == t.uses[i].b) ++j;
    for (size_t k = i + 1; k < j; ++k) {
      const int r1 = find_root(parent, t.uses[i].tri), r2 = find_root(parent, t.uses[k].tri);
      if (r1 != r2) parent[std::max(r1, r2)] = std::min(r1, r2);
    }
    i = j;
  }
  t.shell_of.assign(nf, -1);
  std::vector<int> root_shell(nf, -1);
  for (int f = 0; f < nf; ++f) {
    if (!t.valid[f]) continue;
    const int r = find_root(parent, f);
    if (root_shell[r] < 0) {
      root_shell[r] = t.shells++;
      t.shell_first_tri.push_back(f);
    }
    t.shell_of[f] = root_shell[r];
  }
  return t;
}

/// Signed solid angle of triangle (a, b, c) seen from p (Van Oosterom & Strackee).
double solid_angle(const Vec3& p, const Vec3& a0, const Vec3& b0, const Vec3& c0) {
  const Vec3 a = a0 - p, b = b0 - p, c = c0 - p;
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = a.dot(b.cross(c));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return 2.0 * std::atan2(num, den);
}

/// Per-shell geometric facts used by check and repair.
struct ShellInfo {
  int triangles = 0;
  bool closed = true;
  bool manifold = true;
  bool oriented = true;
  double volume = 0.0;
  Eigen::AlignedBox3d box;
  int depth = 0;  // number of closed shells that contain this one
};

std::vector<ShellInfo> shell_infos(const SurfaceMesh& mesh, const Topology& t) {
  std::vector<ShellInfo> info(t.shells);
  const int nf = static_cast<int>(mesh.triangles.rows());
  for (size_t i = 0; i < t.uses.size();) {
    size_t j = i + 1;
    while (j < t.uses.size() && t.uses[j].a == t.uses[i].a && t.uses[j].b == t.uses[i].b) ++j;
    ShellInfo& s = info[t.shell_of[t.uses[i].tri]];
    const size_t n = j - i;
    if (n == 1) s.closed = false;
    if (n > 2) s.manifold = false, s.closed = false;
    if (n == 2 && t.uses[i].forward == t.uses[i + 1].forward) s.oriented = false;
    i = j;
  }
  std::vector<Vec3> ref(t.shells);
  for (int s = 0; s < t.shells; ++s) ref[s] = vtx(mesh, mesh.triangles(t.shell_first_tri[s], 0));
  for (int f = 0; f < nf; ++f) {
    const int s = t.shell_of[f];
    if (s < 0) continue;
    const Vec3 p0 = vtx(mesh, mesh.triangles(f, 0)), p1 = vtx(mesh, mesh.triangles(f, 1)),
               p2 = vtx(mesh, mesh.triangles(f, 2));
    info[s].triangles++;
    info[s].volume += (p0 - ref[s]).dot((p1 - ref[s]).cross(p2 - ref[s])) / 6.0;
    info[s].box.extend(p0);
    info[s].box.extend(p1);
    info[s].box.extend(p2);
  }
  // Nesting: a closed shell A is inside closed shell B if a point of A has winding number +-1 w.r.t. B.
  std::vector<std::vector<int>> tris_of(t.shells);
  for (int f = 0; f < nf; ++f)
    if (t.shell_of[f] >= 0) tris_of[t.shell_of[f]].push_back(f);
  for (int a = 0; a < t.shells; ++a) {
    if (!info[a].closed) continue;
    const int f0 = t.shell_first_tri[a];
    const Vec3 p = (vtx(mesh, mesh.triangles(f0, 0)) + vtx(mesh, mesh.triangles(f0, 1)) +
                    vtx(mesh, mesh.triangles(f0, 2))) / 3.0;
    for (int b = 0; b < t.shells; ++b) {
      if (a == b || !info[b].closed || !info[b].box.contains(info[a].box)) continue;
      double omega = 0.0;
      for (int f : tris_of[b])
        omega += solid_angle(p, vtx(mesh, mesh.triangles(f, 0)), vtx(mesh, mesh.triangles(f, 1)),
                             vtx(mesh, mesh.triangles(f, 2)));
      if (std::abs(omega) > 2.0 * kPi) info[a].depth++;
    }
  }
  return info;
}

// ---- self-intersection -------------------------------------------------------------------------

/// True if the interiors of two triangles without common vertices cross (non-coplanar case).
bool triangles_cross(const std::array<Vec3, 3>& t1, const std::array<Vec3, 3>& t2, double eps) {
  const Vec3 n1 = (t1[1] - t1[0]).cross(t1[2] - t1[0]).normalized();
  const Vec3 n2 = (t2[1] - t2[0]).cross(t2[2] - t2[0]).normalized();
  std::array<double, 3> d1{}, d2{};
  for (int i = 0; i < 3; ++i) {
    d1[i] = n2.dot(t1[i] - t2[0]);
    d2[i] = n1.dot(t2[i] - t1[0]);
    if (std::abs(d1[i]) < eps) d1[i] = 0.0;
    if (std::abs(d2[i]) < eps) d2[i] = 0.0;
  }
  auto one_side = [](const std::array<double, 3>& d) {
    return (d[0] > 0 && d[1] > 0 && d[2] > 0) || (d[0] < 0 && d[1] < 0 && d[2] < 0);
  };
  if (one_side(d1) || one_side(d2)) return false;
  if (d1[0] == 0 && d1[1] == 0 && d1[2] == 0) return false;  // coplanar: not reported
  const Vec3 dir = n1.cross(n2);
  if (dir.norm() < 1e-12) return false;
  auto interval = [&dir](const std::array<Vec3, 3>& tri, const std::array<double, 3>& d, double& lo, double& hi) {
    lo = std::numeric_limits<double>::infinity();
    hi = -lo;
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3;
      if (d[i] == 0.0) {
        const double p = dir.dot(tri[i]);
        lo = std::min(lo, p), hi = std::max(hi, p);
      }
      if ((d[i] < 0 && d[j] > 0) || (d[i] > 0 && d[j] < 0)) {
        const Vec3 x = tri[i] + (tri[j] - tri[i]) * (d[i] / (d[i] - d[j]));
        const double p = dir.dot(x);
        lo = std::min(lo, p), hi = std::max(hi, p);
      }
    }
  };
  double lo1, hi1, lo2, hi2;
  interval(t1, d1, lo1, hi1);
  interval(t2, d2, lo2, hi2);
  return std::min(hi1, hi2) - std::max(lo1, lo2) > eps;
}

/// Pairs (i < j) of usable triangles without a common vertex whose interiors cross; uniform grid broad phase.
std::vector<std::pair<int, int>> find_self_intersections(const SurfaceMesh& mesh, const std::vector<char>& valid) {
  std::vector<std::pair<int, int>> pairs;
  const int nf = static_cast<int>(mesh.triangles.rows());
  std::vector<int> tris;
  Eigen::AlignedBox3d all;
  double mean_extent = 0.0;
  std::vector<Eigen::AlignedBox3d> boxes(nf);
  for (int f = 0; f < nf; ++f) {
    if (!valid[f]) continue;
    tris.push_back(f);
    for (int c = 0; c < 3; ++c) boxes[f].extend(vtx(mesh, mesh.triangles(f, c)));
    all.extend(boxes[f]);
    mean_extent += boxes[f].sizes().maxCoeff();
  }
  if (tris.size() < 2) return pairs;
  mean_extent /= static_cast<double>(tris.size());
  const double diag = all.diagonal().norm();
  const double eps = 1e-10 * diag;
  // Cell size ~ mean triangle extent, but no more than ~ 128^3 cells overall.
  double cell = std::max(mean_extent, diag / 128.0);
  if (!(cell > 0)) return pairs;
  const Eigen::Vector3d origin = all.min();
  Eigen::Array3i dims;
  for (int k = 0; k < 3; ++k) dims[k] = std::max(1, static_cast<int>(std::floor(all.sizes()[k] / cell)) + 1);
  auto cell_of = [&](const Vec3& p) {
    Eigen::Array3i c;
    for (int k = 0; k < 3; ++k) c[k] = std::clamp(static_cast<int>(std::floor((p[k] - origin[k]) / cell)), 0, dims[k] - 1);
    return c;
  };
  // (cell id, triangle) entries sorted by cell.
  std::vector<std::pair<std::int64_t, int>> entries;
  std::vector<Eigen::Array3i> lo(nf), hi(nf);
  for (int f : tris) {
    lo[f] = cell_of(boxes[f].min());
    hi[f] = cell_of(boxes[f].max());
    for (int z = lo[f][2]; z <= hi[f][2]; ++z)
      for (int y = lo[f][1]; y <= hi[f][1]; ++y)
        for (int x = lo[f][0]; x <= hi[f][0]; ++x)
          entries.push_back({(static_cast<std::int64_t>(z) * dims[1] + y) * dims[0] + x, f});
  }
  std::sort(entries.begin(), entries.end());
  for (size_t i = 0; i < entries.size();) {
    size_t j = i;
    while (j < entries.size() && entries[j].first == entries[i].first) ++j;
    const std::int64_t id = entries[i].first;
    const int cx = static_cast<int>(id % dims[0]);
    const int cy = static_cast<int>((id / dims[0]) % dims[1]);
    const int cz = static_cast<int>(id / (static_cast<std::int64_t>(dims[0]) * dims[1]));
    for (size_t a = i; a < j; ++a) {
      const int f = entries[a].second;
      for (size_t b = a + 1; b < j; ++b) {
        const int g = entries[b].second;
        // Test each pair once: in the lowest cell both triangles share.
        if (std::max(lo[f][0], lo[g][0]) != cx || std::max(lo[f][1], lo[g][1]) != cy ||
            std::max(lo[f][2], lo[g][2]) != cz)
          continue;
        if (!boxes[f].intersects(boxes[g])) continue;
        bool share = false;
        for (int u = 0; u < 3 && !share; ++u)
          for (int v = 0; v < 3; ++v)
            if (mesh.triangles(f, u) == mesh.triangles(g, v)) share = true;
        if (share) continue;
        const std::array<Vec3, 3> t1{vtx(mesh, mesh.triangles(f, 0)), vtx(mesh, mesh.triangles(f, 1)),
                                     vtx(mesh, mesh.triangles(f, 2))};
        const std::array<Vec3, 3> t2{vtx(mesh, mesh.triangles(g, 0)), vtx(mesh, mesh.triangles(g, 1)),
                                     vtx(mesh, mesh.triangles(g, 2))};
        if (triangles_cross(t1, t2, eps)) pairs.push_back({std::min(f, g), std::max(f, g)});
      }
    }
    i = j;
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace

MeshCheck check_mesh(const SurfaceMesh& mesh) {
  MeshCheck r;
  const int nv = static_cast<int>(mesh.vertices.rows());
  const int nf = static_cast<int>(mesh.triangles.rows());
  r.vertices = nv;
  r.triangles = nf;
  if (nf == 0) {
    r.errors.push_back("mesh has no triangles");
    return r;
  }
  MessageList range("triangles with out-of-range vertex indices"), nonfinite("triangles with non-finite coordinates"),
      repeated("triangles with repeated vertex indices"), zero_area("triangles with zero area"),
      boundary("boundary edges"), nonmanifold("non-manifold edges"), misoriented("inconsistently oriented edges"),
      unused("unused vertices");
  const Topology t = build_topology(mesh, classify_triangles(mesh, &range, &nonfinite, &repeated, &zero_area));
  range.flush(r.errors);
  nonfinite.flush(r.errors);
  repeated.flush(r.errors);
  zero_area.flush(r.errors);

  for (size_t i = 0; i < t.uses.size();) {
    size_t j = i + 1;
    while (j < t.uses.size() && t.uses[j].a == t.uses[i].a && t.uses[j].b == t.uses[i].b) ++j;
    const std::string edge = "edge " + std::to_string(t.uses[i].a) + "-" + std::to_string(t.uses[i].b);
    const size_t n = j - i;
    if (n == 1) {
      boundary.add(edge + " is a boundary edge (used only by triangle " + std::to_string(t.uses[i].tri) + ")");
    } else if (n > 2) {
      std::string list;
      for (size_t k = i; k < j && k < i + 6; ++k) list += (k > i ? ", " : "") + std::to_string(t.uses[k].tri);
      if (n > 6) list += ", ...";
      nonmanifold.add(edge + " is non-manifold (shared by " + std::to_string(n) + " triangles: " + list + ")");
    } else if (t.uses[i].forward == t.uses[i + 1].forward) {
      misoriented.add("triangles " + std::to_string(t.uses[i].tri) + " and " + std::to_string(t.uses[i + 1].tri) +
                      " are inconsistently oriented (both traverse " + edge + " in the same direction)");
    }
    i = j;
  }
  r.closed = boundary.count() == 0 && nonmanifold.count() == 0;
  r.edge_manifold = nonmanifold.count() == 0;
  r.consistently_oriented = misoriented.count() == 0;
  boundary.flush(r.errors);
  nonmanifold.flush(r.errors);
  misoriented.flush(r.errors);

  std::vector<char> used(nv, 0);
  for (int f = 0; f < nf; ++f)
    for (int c = 0; c < 3; ++c) {
      const int i = mesh.triangles(f, c);
      if (i >= 0 && i < nv) used[i] = 1;
    }
  for (int v = 0; v < nv; ++v)
    if (!used[v]) unused.add("vertex " + std::to_string(v) + " is not used by any triangle");
  unused.flush(r.errors);

  const bool any_invalid = range.count() + nonfinite.count() + repeated.count() + zero_area.count() > 0;
  r.shells = t.shells;
  const std::vector<ShellInfo> info = shell_infos(mesh, t);
  bool outward = r.closed && r.consistently_oriented && !any_invalid;
  for (int s = 0; s < t.shells; ++s) {
    r.volume += info[s].volume;
    if (!info[s].closed || !info[s].oriented) continue;
    const bool inner = info[s].depth % 2 == 1;
    if (!inner && !(info[s].volume > 0)) {
      outward = false;
      r.errors.push_back("shell " + std::to_string(s) + " faces inward (signed volume " + fmt(info[s].volume) +
                         " m^3); an outer shell must face outward");
    } else if (inner && !(info[s].volume < 0)) {
      outward = false;
      r.errors.push_back("shell " + std::to_string(s) + " is a cavity inside another shell but faces outward (signed volume " +
                         fmt(info[s].volume) + " m^3); it must face into the cavity");
    }
  }
  r.outward = outward;

  // Statistics over usable triangles.
  r.smallest_angle_deg = 180.0;
  for (int f = 0; f < nf; ++f) {
    if (!t.valid[f]) continue;
    const Vec3 p[3] = {vtx(mesh, mesh.triangles(f, 0)), vtx(mesh, mesh.triangles(f, 1)), vtx(mesh, mesh.triangles(f, 2))};
    const detail::TriangleShape shape = detail::triangle_shape(p[0], p[1], p[2]);
    r.area += 0.5 * shape.twice_area;
    r.smallest_angle_deg = std::min(r.smallest_angle_deg, shape.min_angle_deg);
    r.worst_aspect_ratio = std::max(r.worst_aspect_ratio, shape.aspect);
  }
  if (r.smallest_angle_deg == 180.0) r.smallest_angle_deg = 0.0;

  const std::vector<std::pair<int, int>> pairs = find_self_intersections(mesh, t.valid);
  r.self_intersecting_pairs = static_cast<int>(pairs.size());
  r.self_intersections = pairs;
  if (!pairs.empty()) {
    std::string list;
    for (size_t k = 0; k < pairs.size() && k < 10; ++k)
      list += (k ? ", " : "") + std::to_string(pairs[k].first) + "/" + std::to_string(pairs[k].second);
    if (pairs.size() > 10) list += ", ...";
    r.warnings.push_back(std::to_string(pairs.size()) + " pair" + (pairs.size() > 1 ? "s" : "") +
                         " of triangles intersect each other (" + list + ")");
  }
  return r;
}

std::string self_intersection_example(const SurfaceMesh& mesh, const MeshCheck& check) {
  if (check.self_intersections.empty()) return "";
  const auto triangle = [&mesh](int f) {
    std::string text = "triangle " + std::to_string(f) + " (vertices ";
    for (int c = 0; c < 3; ++c) {
      const int i = mesh.triangles(f, c);
      text += (c ? ", " : "") + std::to_string(i) + " (" + fmt(mesh.vertices(i, 0)) + ", " + fmt(mesh.vertices(i, 1)) +
              ", " + fmt(mesh.vertices(i, 2)) + ")";
    }
    return text + ")";
  };
  const auto& [f, g] = check.self_intersections.front();
  return triangle(f) + " crosses " + triangle(g);
}

SurfaceMesh repair_orientation(const SurfaceMesh& mesh, std::vector<std::string>* repairs) {
  SurfaceMesh out = mesh;
  const int nf = static_cast<int>(mesh.triangles.rows());
  if (nf == 0) return out;
  const Topology t = build_topology(mesh, classify_triangles(mesh, nullptr, nullptr, nullptr, nullptr));
  auto flip = [&out](int f) { std::swap(out.triangles(f, 1), out.triangles(f, 2)); };

  // 1. Propagate orientation across manifold edges within each shell.
  std::vector<std::vector<std::pair<int, bool>>> nbr(nf);  // neighbour, same direction on the shared edge
  for (size_t i = 0; i < t.uses.size();) {
    size_t j = i + 1;
    while (j < t.uses.size() && t.uses[j].a == t.uses[i].a && t.uses[j].b == t.uses[i].b) ++j;
    if (j - i == 2) {
      const bool same = t.uses[i].forward == t.uses[i + 1].forward;
      nbr[t.uses[i].tri].push_back({t.uses[i + 1].tri, same});
      nbr[t.uses[i + 1].tri].push_back({t.uses[i].tri, same});
    }
    i = j;
  }
  std::vector<int> state(nf, -1);  // -1 unvisited, 0 keep, 1 flip
  std::vector<int> shell_flips(t.shells, 0);
  for (int seed = 0; seed < nf; ++seed) {
    if (!t.valid[seed] || state[seed] >= 0) continue;
    std::vector<int> comp{seed};
    state[seed] = 0;
    for (size_t k = 0; k < comp.size(); ++k) {
      const int f = comp[k];
      for (const auto& [g, same] : nbr[f]) {
        const int want = same ? 1 - state[f] : state[f];
        if (state[g] < 0) {
          state[g] = want;
          comp.push_back(g);
        }
      }
    }
    int flips = 0;
    for (int f : comp) flips += state[f];
    const bool invert = 2 * flips > static_cast<int>(comp.size());
    for (int f : comp) {
      if (invert) state[f] = 1 - state[f];
      if (state[f]) {
        flip(f);
        shell_flips[t.shell_of[f]]++;
      }
    }
  }
  std::vector<int> shell_size(t.shells, 0);
  for (int f = 0; f < nf; ++f)
    if (t.shell_of[f] >= 0) shell_size[t.shell_of[f]]++;
  for (int s = 0; s < t.shells; ++s)
    if (shell_flips[s] > 0 && repairs)
      repairs->push_back("made the orientation of shell " + std::to_string(s) + " consistent (flipped " +
                         std::to_string(shell_flips[s]) + " of " + std::to_string(shell_size[s]) + " triangles)");

  // 2. Global flips: outer shells outward, cavity shells inward.
  const Topology t2 = build_topology(out, t.valid);
  const std::vector<ShellInfo> info = shell_infos(out, t2);
  for (int s = 0; s < t2.shells; ++s) {
    if (!info[s].closed || !info[s].oriented) continue;
    const bool inner = info[s].depth % 2 == 1;
    const bool wrong = inner ? info[s].volume > 0 : info[s].volume < 0;
    if (!wrong) continue;
    for (int f = 0; f < nf; ++f)
      if (t2.shell_of[f] == s) flip(f);
    if (repairs)
      repairs->push_back("flipped all " + std::to_string(info[s].triangles) + " triangles of shell " + std::to_string(s) +
                         (inner ? " to face into the cavity" : " to face outward"));
  }
  return out;
}

}  // namespace organbem
