// A visual mesh bound to the physics surface (include/organbem/visual_mapping.hpp).
#include "organbem/visual_mapping.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <unordered_map>

#include <Eigen/Geometry>

#include "organbem/error.hpp"
#include "organbem/detail/triangle_closest.hpp"

namespace organbem {

namespace {

// Orthonormal frame of a triangle: e1 along edge 0-1, n the face normal, e2 = n x e1 (columns).
Eigen::Matrix3d triangle_frame(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d e1 = (b - a).normalized();
  const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
  Eigen::Matrix3d f;
  f.col(0) = e1;
  f.col(1) = n.cross(e1);
  f.col(2) = n;
  return f;
}

}  // namespace

VisualMapping bind_visual(const SurfaceMesh& physics, const Vertices& visual) {
  const Vertices& x = physics.vertices;
  const Triangles& tri = physics.triangles;
  if (tri.rows() == 0) throw Error("visual_mapping: the physics mesh has no triangles");
  if (!x.allFinite()) throw Error("visual_mapping: the physics mesh has non-finite vertices");
  if (tri.minCoeff() < 0 || tri.maxCoeff() >= x.rows())
    throw Error("visual_mapping: a physics triangle has a vertex index out of range");
  for (Eigen::Index v = 0; v < visual.rows(); ++v)
    if (!visual.row(v).allFinite())
      throw Error("visual_mapping: visual vertex " + std::to_string(v) + " is not finite");
  const Eigen::Index nf = tri.rows();
  double edge = 0.0;
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = x.row(tri(f, 0)), b = x.row(tri(f, 1)), c = x.row(tri(f, 2));
    if (!((b - a).cross(c - a).norm() > 0.0))
      throw Error("visual_mapping: physics triangle " + std::to_string(f) + " has zero area");
    edge += (b - a).norm() + (c - b).norm() + (a - c).norm();
  }
  // Uniform grid of the triangles' bounding boxes, cells about two mean edges wide.
  const double h = std::max(2.0 * edge / (3.0 * static_cast<double>(nf)), 1e-300);
  const Eigen::Vector3d lo = x.colwise().minCoeff().transpose();
  auto cell_of = [&](const Eigen::Vector3d& p) -> Eigen::Vector3i {
    return ((p - lo) / h).array().floor().cast<int>();
  };
  auto key = [](const Eigen::Vector3i& c) {
    return (static_cast<std::int64_t>(c.x()) * 73856093) ^ (static_cast<std::int64_t>(c.y()) * 19349663) ^
           (static_cast<std::int64_t>(c.z()) * 83492791);
  };
  std::unordered_map<std::int64_t, std::vector<int>> grid;
  Eigen::Vector3i cmin = Eigen::Vector3i::Constant(std::numeric_limits<int>::max());
  Eigen::Vector3i cmax = Eigen::Vector3i::Constant(std::numeric_limits<int>::min());
  for (Eigen::Index f = 0; f < nf; ++f) {
    Eigen::Vector3d bl = x.row(tri(f, 0)), bh = bl;
    for (int k = 1; k < 3; ++k) {
      bl = bl.cwiseMin(x.row(tri(f, k)).transpose());
      bh = bh.cwiseMax(x.row(tri(f, k)).transpose());
    }
    const Eigen::Vector3i a = cell_of(bl), b = cell_of(bh);
    cmin = cmin.cwiseMin(a);
    cmax = cmax.cwiseMax(b);
    for (int i = a.x(); i <= b.x(); ++i)
      for (int j = a.y(); j <= b.y(); ++j)
        for (int k = a.z(); k <= b.z(); ++k) grid[key({i, j, k})].push_back(static_cast<int>(f));
  }
  VisualMapping m;
  m.bindings.resize(static_cast<size_t>(visual.rows()));
  std::vector<int> seen(static_cast<size_t>(nf), -1);
  for (Eigen::Index v = 0; v < visual.rows(); ++v) {
    const Eigen::Vector3d p = visual.row(v).transpose();
    const Eigen::Vector3i c = cell_of(p);
    double best = std::numeric_limits<double>::infinity();
    VisualBinding bind;
    // Shells of cells around p's cell: stop once the nearest possible point of the next shell is farther than the best.
    const int reach = (cmax - cmin).cwiseAbs().maxCoeff() + (c - cmin).cwiseAbs().maxCoeff() +
                      (c - cmax).cwiseAbs().maxCoeff() + 1;
    for (int r = 0; r <= reach; ++r) {
      if (std::isfinite(best) && (r - 1) * h > best) break;
      for (int i = -r; i <= r; ++i)
        for (int j = -r; j <= r; ++j)
          for (int k = -r; k <= r; ++k) {
            if (std::max({std::abs(i), std::abs(j), std::abs(k)}) != r) continue;
            const auto it = grid.find(key({c.x() + i, c.y() + j, c.z() + k}));
            if (it == grid.end()) continue;
            for (int f : it->second) {
              if (seen[f] == v) continue;
              seen[f] = static_cast<int>(v);
              const Eigen::Vector3d a = x.row(tri(f, 0)), b = x.row(tri(f, 1)), cc = x.row(tri(f, 2));
              const Eigen::Vector3d w = detail::closest_weights(p, a, b, cc);
              const double d = (p - (w[0] * a + w[1] * b + w[2] * cc)).norm();
              if (d < best) {
                best = d;
                bind.triangle = f;
                bind.weights = w;
              }
            }
          }
    }
    const int f = bind.triangle;
    const Eigen::Vector3d a = x.row(tri(f, 0)), b = x.row(tri(f, 1)), cc = x.row(tri(f, 2));
    const Eigen::Vector3d q = bind.weights[0] * a + bind.weights[1] * b + bind.weights[2] * cc;
    bind.offset = triangle_frame(a, b, cc).transpose() * (p - q);
    m.max_offset = std::max(m.max_offset, bind.offset.norm());
    m.bindings[static_cast<size_t>(v)] = bind;
  }
  return m;
}

namespace {

void check_displacement(const SurfaceMesh& physics, const Vertices& u) {
  if (u.rows() != physics.vertices.rows())
    throw Error("visual_mapping: the displacement has " + std::to_string(u.rows()) + " rows, the physics mesh " +
                std::to_string(physics.vertices.rows()) + " vertices");
}

}  // namespace

VisualMapping bind_visual(const SurfaceMesh& physics, const SurfaceMesh& visual) {
  const Eigen::Index nv = visual.vertices.rows();
  if (visual.triangles.rows() && (visual.triangles.minCoeff() < 0 || visual.triangles.maxCoeff() >= nv))
    throw Error("visual_mapping: a visual triangle has a vertex index out of range");
  VisualMapping m = bind_visual(physics, visual.vertices);
  Vertices n = Vertices::Zero(nv, 3);  // area-weighted: the unnormalised face normals summed
  for (Eigen::Index f = 0; f < visual.triangles.rows(); ++f) {
    const Eigen::Vector3d a = visual.vertices.row(visual.triangles(f, 0));
    const Eigen::Vector3d b = visual.vertices.row(visual.triangles(f, 1));
    const Eigen::Vector3d c = visual.vertices.row(visual.triangles(f, 2));
    const Eigen::RowVector3d fn = (b - a).cross(c - a).transpose();
    for (int k = 0; k < 3; ++k) n.row(visual.triangles(f, k)) += fn;
  }
  const Vertices& x = physics.vertices;
  for (Eigen::Index v = 0; v < nv; ++v) {
    const double len = n.row(v).norm();
    if (!(len > 0.0) || !std::isfinite(len)) continue;  // no triangle (or degenerate ones): keep the face normal
    VisualBinding& b = m.bindings[static_cast<size_t>(v)];
    const int f = b.triangle;
    const Eigen::Matrix3d frame =
        triangle_frame(x.row(physics.triangles(f, 0)), x.row(physics.triangles(f, 1)), x.row(physics.triangles(f, 2)));
    b.normal = frame.transpose() * (n.row(v).transpose() / len);
  }
  return m;
}

namespace {

// One deformed physics triangle for a frame: its corners and frame, computed once per triangle rather than per visual
// vertex (100k visual vertices share about 3k triangles).
struct DeformedTriangle {
  Eigen::Vector3d corner[3];
  Eigen::Matrix3d frame;
};

// The deformed triangles of `physics` in a thread-local buffer that keeps its capacity: no allocation once a thread
// has mapped a physics mesh this large. Throws on a binding naming no triangle.
const std::vector<DeformedTriangle>& deformed_triangles(const SurfaceMesh& physics, const VisualMapping& mapping,
                                                        const Vertices& u) {
  for (size_t v = 0; v < mapping.bindings.size(); ++v) {
    const int t = mapping.bindings[v].triangle;
    if (t < 0 || t >= physics.triangles.rows())
      throw Error("visual_mapping: binding " + std::to_string(v) + " names no triangle of this physics mesh");
  }
  thread_local std::vector<DeformedTriangle> scratch;
  scratch.resize(static_cast<size_t>(physics.triangles.rows()));
  for (Eigen::Index t = 0; t < physics.triangles.rows(); ++t) {
    DeformedTriangle& d = scratch[static_cast<size_t>(t)];
    for (int k = 0; k < 3; ++k) {
      const int i = physics.triangles(t, k);
      d.corner[k] = (physics.vertices.row(i) + u.row(i)).transpose();
    }
    d.frame = triangle_frame(d.corner[0], d.corner[1], d.corner[2]);
  }
  return scratch;
}

// Visual vertex moved with its deformed triangle: the bound point plus the offset in the triangle's frame, and (when
// `normal` is not null) the rest normal in that frame.
inline void map_deformed(const DeformedTriangle& d, const VisualBinding& b, Eigen::Vector3d& position,
                         Eigen::Vector3d* normal) {
  const Eigen::Vector3d q = b.weights[0] * d.corner[0] + b.weights[1] * d.corner[1] + b.weights[2] * d.corner[2];
  position = q + d.frame * b.offset;
  if (normal) *normal = d.frame * b.normal;
}

}  // namespace

void map_visual_into(const SurfaceMesh& physics, const VisualMapping& mapping, const Vertices& u, Vertices& positions,
                     Vertices* normals) {
  check_displacement(physics, u);
  const Eigen::Index np = static_cast<Eigen::Index>(mapping.bindings.size());
  if (positions.rows() != np || (normals && normals->rows() != np))
    throw Error("visual_mapping: the position and normal buffers need " + std::to_string(np) + " rows, they have " +
                std::to_string(positions.rows()) +
                (normals ? " and " + std::to_string(normals->rows()) : std::string()));
  const std::vector<DeformedTriangle>& tri = deformed_triangles(physics, mapping, u);
  Eigen::Vector3d p, n;
  for (Eigen::Index v = 0; v < np; ++v) {
    const VisualBinding& b = mapping.bindings[static_cast<size_t>(v)];
    map_deformed(tri[static_cast<size_t>(b.triangle)], b, p, normals ? &n : nullptr);
    positions.row(v) = p.transpose();
    if (normals) normals->row(v) = n.transpose();
  }
}

Vertices map_visual(const SurfaceMesh& physics, const VisualMapping& mapping, const Vertices& u) {
  Vertices out(static_cast<Eigen::Index>(mapping.bindings.size()), 3);
  map_visual_into(physics, mapping, u, out, nullptr);  // one formula: the per-frame triangles of map_visual_into
  return out;
}

void map_visual_into(const SurfaceMesh& physics, const VisualMapping& mapping, const Vertices& u,
                     std::span<float> positions, std::span<float> normals) {
  check_displacement(physics, u);
  const size_t np = mapping.bindings.size();
  if (positions.size() != 3 * np || (!normals.empty() && normals.size() != 3 * np))
    throw Error("visual_mapping: the position and normal buffers need " + std::to_string(3 * np) +
                " floats, they have " + std::to_string(positions.size()) + " and " + std::to_string(normals.size()));
  const std::vector<DeformedTriangle>& tri = deformed_triangles(physics, mapping, u);
  Eigen::Vector3d p, n;
  const bool with_normals = !normals.empty();
  for (size_t v = 0; v < np; ++v) {
    const VisualBinding& b = mapping.bindings[v];
    map_deformed(tri[static_cast<size_t>(b.triangle)], b, p, with_normals ? &n : nullptr);
    for (int k = 0; k < 3; ++k) positions[3 * v + k] = static_cast<float>(p[k]);
    if (with_normals)
      for (int k = 0; k < 3; ++k) normals[3 * v + k] = static_cast<float>(n[k]);
  }
}

}  // namespace organbem
