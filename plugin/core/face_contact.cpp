// Contact between vertices: deepest triangle points in sphere and capsule tools (include/organbem/face_contact.hpp).
#include "organbem/face_contact.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "organbem/detail/triangle_closest.hpp"

namespace organbem {

namespace {

// Closest points of the segment p0-p1 (world) and triangle abc: the segment parameter and the triangle weights.
// A segment crossing the triangle gives the crossing (distance 0).
void segment_triangle(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& a,
                      const Eigen::Vector3d& b, const Eigen::Vector3d& c, double& s_best, Eigen::Vector3d& w_best) {
  const Eigen::Vector3d v[3] = {a, b, c};
  double best = std::numeric_limits<double>::infinity();
  auto consider = [&](double s, const Eigen::Vector3d& w) {
    const Eigen::Vector3d p = p0 + s * (p1 - p0), q = w[0] * a + w[1] * b + w[2] * c;
    const double d = (p - q).squaredNorm();
    if (d < best) best = d, s_best = s, w_best = w;
  };
  consider(0.0, detail::closest_weights(p0, a, b, c));
  if ((p1 - p0).squaredNorm() > 0.0) {
    consider(1.0, detail::closest_weights(p1, a, b, c));
    for (int e = 0; e < 3; ++e) {
      double s = 0.0, t = 0.0;
      detail::closest_segment_params(p0, p1, v[e], v[(e + 1) % 3], s, t);
      Eigen::Vector3d w = Eigen::Vector3d::Zero();
      w[e] = 1.0 - t;
      w[(e + 1) % 3] = t;
      consider(s, w);
    }
    // Crossing: the segment meets the plane inside the triangle.
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const double h0 = n.dot(p0 - a), h1 = n.dot(p1 - a);
    if ((h0 <= 0.0) != (h1 <= 0.0)) {
      const double s = h0 / (h0 - h1);
      const Eigen::Vector3d w = detail::closest_weights(p0 + s * (p1 - p0), a, b, c);
      consider(s, w);
    }
  }
}

// One leaf (sphere or capsule, world pose): the deepest point of the triangle.
void leaf_contact(const ToolShape& leaf, const Pose& pose, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                  const Eigen::Vector3d& c, FaceContact& out) {
  const double radius = leaf.radius() + leaf.rounding();
  const double half = leaf.kind() == ToolShapeKind::kCapsule ? 0.5 * leaf.length() : 0.0;
  const Eigen::Vector3d p0 = pose * Eigen::Vector3d(0, 0, -half), p1 = pose * Eigen::Vector3d(0, 0, half);
  double s = 0.0;
  Eigen::Vector3d w = Eigen::Vector3d(1.0, 0.0, 0.0);
  segment_triangle(p0, p1, a, b, c, s, w);
  const Eigen::Vector3d n_tri = (b - a).cross(c - a).normalized();
  Eigen::Vector3d core = p0 + s * (p1 - p0);
  const Eigen::Vector3d x = w[0] * a + w[1] * b + w[2] * c;
  const bool interior = (w.array() > 1e-12).all();
  double delta = (x - core).norm();
  if (interior && delta <= 1e-12 * radius && half > 0.0) {
    // The axis crosses the triangle: the end that passed to the organ side is the deepest (the point goes below it).
    const Eigen::Vector3d end = n_tri.dot(p0 - x) < n_tri.dot(p1 - x) ? p0 : p1;
    const Eigen::Vector3d we = detail::closest_weights(end, a, b, c);
    if ((we.array() > 1e-12).all()) {
      w = we;
      core = end;
      delta = (w[0] * a + w[1] * b + w[2] * c - core).norm();
    }
  }
  const Eigen::Vector3d xp = w[0] * a + w[1] * b + w[2] * c;
  // sigma = -1: the core is on the organ side of the plane over the triangle's interior (it passed through).
  const double sigma = interior && n_tri.dot(core - xp) < 0.0 ? -1.0 : 1.0;
  Eigen::Vector3d normal = delta > 1e-12 * radius ? Eigen::Vector3d(sigma * (xp - core) / delta) : Eigen::Vector3d(-n_tri);
  const double distance = sigma * delta - radius;
  if (distance < out.distance) {
    out.weights = w;
    out.distance = distance;
    out.normal = normal;
    out.point = xp - distance * normal;
  }
}

// The smallest sphere or capsule radius among the leaves (m).
double smallest_radius(const ToolShape& tool) {
  if (tool.kind() != ToolShapeKind::kCompound) return tool.radius() + tool.rounding();
  double r = std::numeric_limits<double>::infinity();
  for (const ToolShapeChild& child : tool.children()) r = std::min(r, smallest_radius(child.shape));
  return std::isfinite(r) ? r : 0.0;
}

bool leaf_supported(const ToolShape& s) {
  return s.kind() == ToolShapeKind::kSphere || s.kind() == ToolShapeKind::kCapsule;
}

void compound_contact(const ToolShape& tool, const Pose& pose, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c, FaceContact& out) {
  if (tool.kind() == ToolShapeKind::kCompound) {
    for (const ToolShapeChild& child : tool.children()) compound_contact(child.shape, pose * child.pose, a, b, c, out);
    return;
  }
  leaf_contact(tool, pose, a, b, c, out);
}

}  // namespace

bool has_face_contact(const ToolShape& tool) {
  if (tool.kind() != ToolShapeKind::kCompound) return leaf_supported(tool);
  for (const ToolShapeChild& child : tool.children())
    if (!has_face_contact(child.shape)) return false;
  return !tool.children().empty();
}

bool triangle_contact(const ToolShape& tool, const Pose& pose, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c, FaceContact& out) {
  if (!has_face_contact(tool)) return false;
  const double area2 = (b - a).cross(c - a).norm();
  if (!(area2 > 0.0) || !std::isfinite(area2)) return false;
  FaceContact f;
  f.triangle = out.triangle;
  f.distance = std::numeric_limits<double>::infinity();
  compound_contact(tool, pose, a, b, c, f);
  if (!std::isfinite(f.distance) || !f.weights.allFinite() || !f.normal.allFinite()) return false;
  const double sum = f.weights.sum();
  f.weights /= sum;
  out = f;
  return true;
}

std::vector<FaceContact> between_vertex_contacts(const Triangles& triangles, const Vertices& x,
                                                 const std::vector<int>& candidates, const ToolShape& tool,
                                                 const Pose& pose, int penetrating_vertices, double margin,
                                                 const std::vector<int>& held) {
  std::vector<FaceContact> found;
  if (penetrating_vertices >= 2 || !has_face_contact(tool)) return found;
  const Eigen::Index nv = x.rows();
  for (int t : candidates) {
    if (t < 0 || t >= triangles.rows()) continue;
    const Eigen::Vector3i tri = triangles.row(t).transpose();
    if ((tri.array() < 0).any() || (tri.array() >= nv).any()) continue;
    FaceContact f;
    f.triangle = t;
    if (!triangle_contact(tool, pose, x.row(tri[0]).transpose(), x.row(tri[1]).transpose(), x.row(tri[2]).transpose(), f))
      continue;
    if (f.distance <= margin) found.push_back(f);
  }
  const double hold = 1e-2 * smallest_radius(tool);
  auto rank = [&](const FaceContact& f) {
    return std::binary_search(held.begin(), held.end(), f.triangle) ? f.distance - hold : f.distance;
  };
  std::sort(found.begin(), found.end(), [&](const FaceContact& p, const FaceContact& q) {
    const double rp = rank(p), rq = rank(q);
    return rp != rq ? rp < rq : p.triangle < q.triangle;
  });
  std::vector<FaceContact> kept;
  std::vector<int> taken;
  for (const FaceContact& f : found) {
    const Eigen::Vector3i tri = triangles.row(f.triangle).transpose();
    bool shared = false;
    for (int v : taken) shared = shared || v == tri[0] || v == tri[1] || v == tri[2];
    if (shared) continue;
    kept.push_back(f);
    taken.insert(taken.end(), {tri[0], tri[1], tri[2]});
  }
  std::sort(kept.begin(), kept.end(), [](const FaceContact& p, const FaceContact& q) { return p.triangle < q.triangle; });
  return kept;
}

void append_face_constraints(const std::vector<FaceContact>& faces, const Triangles& triangles, const Vertices& u,
                             int tool, size_t first, std::vector<ContactConstraint>& constraints,
                             const std::function<bool(int)>& keep_vertex) {
  for (const FaceContact& f : faces) {
    if (f.triangle < 0 || f.triangle >= triangles.rows()) continue;
    ContactConstraint c;
    c.face = f.triangle;
    c.corners = triangles.row(f.triangle).transpose();
    bool keep = false;
    for (int v : c.corners) keep = keep || v < 0 || v >= u.rows() || (keep_vertex && keep_vertex(v));
    if (keep) continue;
    c.tool = tool;
    c.kind = ContactKind::kFrictionless;
    c.weights = f.weights;
    c.normal = f.normal;
    c.target = constraint_interpolate(c, u) - f.distance * f.normal;
    std::vector<ContactConstraint> kept(constraints.begin(), constraints.begin() + static_cast<std::ptrdiff_t>(
                                                                 std::min(first, constraints.size())));
    for (size_t i = kept.size(); i < constraints.size(); ++i) {
      const ContactConstraint& o = constraints[i];
      const bool corner = !is_face_contact(o) && (o.vertex == c.corners[0] || o.vertex == c.corners[1] ||
                                                  o.vertex == c.corners[2]);
      if (!corner) kept.push_back(o);
    }
    kept.push_back(c);
    constraints.swap(kept);
  }
}

}  // namespace organbem
