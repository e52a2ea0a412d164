// Tool shapes: validation, convex hull, exact signed distance / closest point / normal, bounds.
#include "organbem/tool_shape.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <utility>

#include "organbem/detail/range_error.hpp"

#include "organbem/detail/format.hpp"
#include "organbem/detail/triangle_closest.hpp"

namespace organbem {
namespace {

std::string num(double v) { return detail::format_g(v, 9); }

// "FIELD: RULE (got VALUE)" for a length; the scene parser reports the same rule at the value's line and column.
void require_length(double v, const std::string& field, bool zero_allowed) {
  const char* rule = zero_allowed ? "must be >= 0 m" : "must be > 0 m";
  if (!std::isfinite(v) || !(zero_allowed ? v >= 0.0 : v > 0.0))
    throw RangeError(field, rule, field + ": " + rule + " (got " + num(v) + ")");
}

void require_positive(double v, const std::string& field) { require_length(v, field, false); }

void require_non_negative(double v, const std::string& field) { require_length(v, field, true); }

Eigen::AlignedBox3d transformed_box(const Eigen::AlignedBox3d& b, const Pose& pose) {
  Eigen::AlignedBox3d out;
  for (int i = 0; i < 8; ++i) out.extend(pose * b.corner(static_cast<Eigen::AlignedBox3d::CornerType>(i)));
  return out;
}

}  // namespace

Pose make_pose(const Eigen::Vector3d& position, const Eigen::Quaterniond& orientation) {
  Pose t = Pose::Identity();
  t.translate(position);
  t.rotate(orientation.normalized());
  return t;
}

const char* tool_shape_kind_name(ToolShapeKind kind) {
  static constexpr const char* kNames[] = {"sphere", "capsule", "cylinder", "box", "hull", "compound"};  // enum order
  const auto i = static_cast<std::size_t>(kind);
  return i < std::size(kNames) ? kNames[i] : "unknown";
}

// ---------------------------------------------------------------------------------------------------------------
// Convex hull: incremental (beneath-beyond) with a relative tolerance.
ConvexHull compute_convex_hull(const std::vector<Eigen::Vector3d>& points, const std::string& field) {
  const int n = static_cast<int>(points.size());
  if (n < 4) throw Error(field + ": a hull needs at least 4 points (got " + std::to_string(n) + ")");
  Eigen::AlignedBox3d box;
  for (int i = 0; i < n; ++i) {
    if (!points[i].allFinite()) throw Error(field + "[" + std::to_string(i) + "]: must be finite");
    box.extend(points[i]);
  }
  const double extent = box.diagonal().norm();
  const double eps = 1e-10 * extent;
  if (!(extent > 0.0)) throw Error(field + ": all points coincide");

  // Initial tetrahedron from extreme points.
  int i0 = 0;
  for (int i = 1; i < n; ++i)
    if (points[i].x() < points[i0].x()) i0 = i;
  int i1 = -1;
  double best = -1.0;
  for (int i = 0; i < n; ++i) {
    const double d = (points[i] - points[i0]).norm();
    if (d > best) best = d, i1 = i;
  }
  if (best <= eps) throw Error(field + ": all points coincide");
  const Eigen::Vector3d dir = (points[i1] - points[i0]).normalized();
  int i2 = -1;
  best = -1.0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d v = points[i] - points[i0];
    const double d = (v - v.dot(dir) * dir).norm();
    if (d > best) best = d, i2 = i;
  }
  if (best <= eps) throw Error(field + ": points are collinear (a hull needs volume)");
  const Eigen::Vector3d pn = (points[i1] - points[i0]).cross(points[i2] - points[i0]).normalized();
  int i3 = -1;
  best = -1.0;
  for (int i = 0; i < n; ++i) {
    const double d = std::abs(pn.dot(points[i] - points[i0]));
    if (d > best) best = d, i3 = i;
  }
  if (best <= eps) throw Error(field + ": points are coplanar (a hull needs volume)");

  struct Face {
    int v[3];
    Eigen::Vector3d n;
    double off;
    bool alive;
  };
  std::vector<Face> faces;
  const Eigen::Vector3d inner = 0.25 * (points[i0] + points[i1] + points[i2] + points[i3]);
  auto add_face = [&](int a, int b, int c) {
    Face f;
    f.v[0] = a, f.v[1] = b, f.v[2] = c;
    f.n = (points[b] - points[a]).cross(points[c] - points[a]);
    const double len = f.n.norm();
    f.n = len > 0.0 ? Eigen::Vector3d(f.n / len) : Eigen::Vector3d::UnitZ();
    f.off = f.n.dot(points[a]);
    if (f.n.dot(inner) - f.off > 0.0) {  // orient outward (only matters for the initial tetrahedron)
      std::swap(f.v[1], f.v[2]);
      f.n = -f.n;
      f.off = -f.off;
    }
    f.alive = true;
    faces.push_back(f);
  };
  add_face(i0, i1, i2);
  add_face(i0, i1, i3);
  add_face(i0, i2, i3);
  add_face(i1, i2, i3);

  std::map<std::pair<int, int>, int> edges;
  for (int i = 0; i < n; ++i) {
    if (i == i0 || i == i1 || i == i2 || i == i3) continue;
    const Eigen::Vector3d& p = points[i];
    edges.clear();
    bool any = false;
    for (Face& f : faces) {
      if (!f.alive || f.n.dot(p) - f.off <= eps) continue;
      any = true;
      f.alive = false;
      for (int k = 0; k < 3; ++k) edges[{f.v[k], f.v[(k + 1) % 3]}] = 1;
    }
    if (!any) continue;
    for (const auto& [e, unused] : edges) {
      (void)unused;
      if (edges.count({e.second, e.first})) continue;  // interior edge of the visible region
      Face f;
      f.v[0] = e.first, f.v[1] = e.second, f.v[2] = i;
      f.n = (points[e.second] - points[e.first]).cross(p - points[e.first]);
      const double len = f.n.norm();
      f.n = len > 0.0 ? Eigen::Vector3d(f.n / len) : Eigen::Vector3d::UnitZ();
      f.off = f.n.dot(p);
      f.alive = true;
      faces.push_back(f);
    }
    faces.erase(std::remove_if(faces.begin(), faces.end(), [](const Face& f) { return !f.alive; }), faces.end());
  }

  ConvexHull hull;
  std::vector<int> remap(n, -1);
  for (const Face& f : faces) {
    if (!f.alive) continue;
    Eigen::Vector3i t;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[f.v[k]];
      if (r < 0) {
        r = static_cast<int>(hull.vertices.size());
        hull.vertices.push_back(points[f.v[k]]);
      }
      t[k] = r;
    }
    hull.triangles.push_back(t);
  }
  for (const Eigen::Vector3i& t : hull.triangles) {
    const Eigen::Vector3d& a = hull.vertices[t[0]];
    Eigen::Vector3d nn = (hull.vertices[t[1]] - a).cross(hull.vertices[t[2]] - a);
    const double len = nn.norm();
    nn = len > 0.0 ? Eigen::Vector3d(nn / len) : Eigen::Vector3d::UnitZ();
    hull.normals.push_back(nn);
    hull.offsets.push_back(nn.dot(a));
  }
  return hull;
}

// ---------------------------------------------------------------------------------------------------------------
ToolShape ToolShape::sphere(double radius, const std::string& field) {
  require_positive(radius, field + ".sphere.radius");
  return round_shape(ToolShapeKind::kSphere, radius, 0.0);
}

ToolShape ToolShape::capsule(double radius, double length, const std::string& field) {
  require_positive(radius, field + ".capsule.radius");
  require_non_negative(length, field + ".capsule.length");
  return round_shape(ToolShapeKind::kCapsule, radius, length);
}

ToolShape ToolShape::cylinder(double radius, double length, const std::string& field) {
  require_positive(radius, field + ".cylinder.radius");
  require_positive(length, field + ".cylinder.length");
  return round_shape(ToolShapeKind::kCylinder, radius, length);
}

ToolShape ToolShape::round_shape(ToolShapeKind kind, double radius, double length) {
  ToolShape s;
  s.kind_ = kind;
  s.radius_ = radius;
  s.length_ = length;
  return s;
}

ToolShape ToolShape::box(const Eigen::Vector3d& size, const std::string& field) {
  for (int k = 0; k < 3; ++k) require_positive(size[k], field + ".box.size[" + std::to_string(k) + "]");
  ToolShape s;
  s.kind_ = ToolShapeKind::kBox;
  s.size_ = size;
  return s;
}

ToolShape ToolShape::convex_hull(const std::vector<Eigen::Vector3d>& points, const std::string& field) {
  ToolShape s;
  s.kind_ = ToolShapeKind::kConvexHull;
  s.hull_ = compute_convex_hull(points, field + ".hull.points");
  return s;
}

ToolShape ToolShape::compound(std::vector<ToolShapeChild> children, const std::string& field) {
  if (children.empty()) throw Error(field + ".compound.children: must have at least one child");
  for (std::size_t i = 0; i < children.size(); ++i) {
    const Eigen::Matrix3d r = children[i].pose.linear();
    if (!children[i].pose.matrix().allFinite() || !(r.transpose() * r).isIdentity(1e-6) || r.determinant() < 0.0)
      throw Error(field + ".compound.children[" + std::to_string(i) + "].pose: must be a finite rigid transform");
  }
  ToolShape s;
  s.kind_ = ToolShapeKind::kCompound;
  s.children_ = std::move(children);
  return s;
}

ToolShape ToolShape::rounded(double r, const std::string& field) const {
  require_non_negative(r, field + ".rounding");
  ToolShape s = *this;
  switch (kind_) {
    case ToolShapeKind::kSphere:
    case ToolShapeKind::kCapsule: s.radius_ += r; break;  // exact: still a sphere / capsule
    case ToolShapeKind::kCompound:
      for (ToolShapeChild& c : s.children_) c.shape = c.shape.rounded(r, field);
      break;
    default: s.rounding_ += r; break;
  }
  return s;
}

// ---------------------------------------------------------------------------------------------------------------
ShapeDistance ToolShape::core_distance(const Eigen::Vector3d& p) const {
  ShapeDistance out;
  switch (kind_) {
    case ToolShapeKind::kSphere:
    case ToolShapeKind::kCapsule: {
      const double h = 0.5 * length_;
      const Eigen::Vector3d c(0.0, 0.0, std::clamp(p.z(), -h, h));
      const Eigen::Vector3d v = p - c;
      const double l = v.norm();
      Eigen::Vector3d nrm;
      if (l > 0.0) nrm = v / l;
      else nrm = kind_ == ToolShapeKind::kSphere || h == 0.0 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
      out.distance = l - radius_;
      out.normal = nrm;
      out.point = c + radius_ * nrm;
      return out;
    }
    case ToolShapeKind::kCylinder: {
      const double h = 0.5 * length_;
      const double rho = std::hypot(p.x(), p.y());
      const Eigen::Vector3d e = rho > 0.0 ? Eigen::Vector3d(p.x() / rho, p.y() / rho, 0.0) : Eigen::Vector3d::UnitX();
      const double sz = p.z() >= 0.0 ? 1.0 : -1.0;
      const double dr = rho - radius_, dz = std::abs(p.z()) - h;
      if (dr <= 0.0 && dz <= 0.0) {
        if (dr >= dz) {
          out.distance = dr;
          out.normal = e;
          out.point = radius_ * e + Eigen::Vector3d(0.0, 0.0, p.z());
        } else {
          out.distance = dz;
          out.normal = Eigen::Vector3d(0.0, 0.0, sz);
          out.point = Eigen::Vector3d(p.x(), p.y(), sz * h);
        }
        return out;
      }
      out.point = std::min(rho, radius_) * e + Eigen::Vector3d(0.0, 0.0, std::clamp(p.z(), -h, h));
      if (dr > 0.0 && dz <= 0.0) {
        out.distance = dr;
        out.normal = e;
      } else if (dr <= 0.0) {
        out.distance = dz;
        out.normal = Eigen::Vector3d(0.0, 0.0, sz);
      } else {
        const Eigen::Vector3d v = p - out.point;
        out.distance = v.norm();
        out.normal = v / out.distance;
      }
      return out;
    }
    case ToolShapeKind::kBox: {
      const Eigen::Vector3d a = 0.5 * size_;
      const Eigen::Vector3d d = p.cwiseAbs() - a;
      if ((d.array() <= 0.0).all()) {
        int k = 0;
        d.maxCoeff(&k);
        const double s = p[k] >= 0.0 ? 1.0 : -1.0;
        out.distance = d[k];
        out.point = p;
        out.point[k] = s * a[k];
        out.normal = Eigen::Vector3d::Unit(k) * s;
        return out;
      }
      out.point = p.cwiseMax(-a).cwiseMin(a);
      const Eigen::Vector3d v = p - out.point;
      out.distance = v.norm();
      out.normal = v / out.distance;
      return out;
    }
    case ToolShapeKind::kConvexHull: {
      const ConvexHull& h = hull_;
      int kmax = 0;
      double dmax = -std::numeric_limits<double>::infinity();
      for (std::size_t k = 0; k < h.triangles.size(); ++k) {
        const double d = h.normals[k].dot(p) - h.offsets[k];
        if (d > dmax) dmax = d, kmax = static_cast<int>(k);
      }
      if (dmax <= 0.0) {
        out.distance = dmax;
        out.normal = h.normals[kmax];
        out.point = p - dmax * h.normals[kmax];
        return out;
      }
      double best = std::numeric_limits<double>::infinity();
      for (const Eigen::Vector3i& t : h.triangles) {
        const Eigen::Vector3d q = detail::closest_point(p, h.vertices[t[0]], h.vertices[t[1]], h.vertices[t[2]]);
        const double d2 = (p - q).squaredNorm();
        if (d2 < best) best = d2, out.point = q;
      }
      out.distance = std::sqrt(best);
      // Near the surface the direction p - q loses precision; the most-violated face plane is the normal there.
      // (distance == dmax exactly when the closest point lies inside face kmax.)
      const bool on_face = out.distance <= dmax * (1.0 + 1e-9) || out.distance < 1e-13;
      out.normal = on_face ? h.normals[kmax] : Eigen::Vector3d((p - out.point) / out.distance);
      return out;
    }
    case ToolShapeKind::kCompound: {
      out.distance = std::numeric_limits<double>::infinity();
      for (const ToolShapeChild& c : children_) {
        const ShapeDistance r = c.shape.local_distance(c.pose.inverse(Eigen::Isometry) * p);
        if (r.distance < out.distance) {
          out.distance = r.distance;
          out.point = c.pose * r.point;
          out.normal = c.pose.linear() * r.normal;
        }
      }
      return out;
    }
  }
  return out;
}

ShapeDistance ToolShape::local_distance(const Eigen::Vector3d& p) const {
  ShapeDistance r = core_distance(p);
  if (rounding_ > 0.0) {
    r.distance -= rounding_;
    r.point += rounding_ * r.normal;
  }
  return r;
}

ShapeDistance ToolShape::distance(const Pose& pose, const Eigen::Vector3d& p) const {
  ShapeDistance r = local_distance(pose.inverse(Eigen::Isometry) * p);
  r.point = pose * r.point;
  r.normal = pose.linear() * r.normal;
  return r;
}

Eigen::AlignedBox3d ToolShape::local_bounds() const {
  Eigen::AlignedBox3d b;
  switch (kind_) {
    case ToolShapeKind::kSphere:
    case ToolShapeKind::kCapsule: {
      const Eigen::Vector3d e(radius_, radius_, radius_ + 0.5 * length_);
      b = Eigen::AlignedBox3d(-e, e);
      break;
    }
    case ToolShapeKind::kCylinder: {
      const Eigen::Vector3d e(radius_, radius_, 0.5 * length_);
      b = Eigen::AlignedBox3d(-e, e);
      break;
    }
    case ToolShapeKind::kBox: b = Eigen::AlignedBox3d(-0.5 * size_, 0.5 * size_); break;
    case ToolShapeKind::kConvexHull:
      for (const Eigen::Vector3d& v : hull_.vertices) b.extend(v);
      break;
    case ToolShapeKind::kCompound:
      for (const ToolShapeChild& c : children_) b.extend(c.shape.world_bounds(c.pose));
      break;
  }
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(rounding_);
  return Eigen::AlignedBox3d(b.min() - r, b.max() + r);
}

Eigen::AlignedBox3d ToolShape::world_bounds(const Pose& pose) const {
  Eigen::AlignedBox3d b;
  const Eigen::Matrix3d rot = pose.linear();
  switch (kind_) {
    case ToolShapeKind::kSphere:
    case ToolShapeKind::kCapsule: {
      const Eigen::Vector3d a = rot.col(2) * (0.5 * length_);
      const Eigen::Vector3d r = Eigen::Vector3d::Constant(radius_);
      const Eigen::Vector3d c = pose.translation();
      b.extend(c + a - r);
      b.extend(c + a + r);
      b.extend(c - a - r);
      b.extend(c - a + r);
      break;
    }
    case ToolShapeKind::kCylinder: {
      const Eigen::Vector3d ax = rot.col(2);
      Eigen::Vector3d e;
      for (int i = 0; i < 3; ++i)
        e[i] = 0.5 * length_ * std::abs(ax[i]) + radius_ * std::sqrt(std::max(0.0, 1.0 - ax[i] * ax[i]));
      b = Eigen::AlignedBox3d(pose.translation() - e, pose.translation() + e);
      break;
    }
    case ToolShapeKind::kBox: b = transformed_box(Eigen::AlignedBox3d(-0.5 * size_, 0.5 * size_), pose); break;
    case ToolShapeKind::kConvexHull:
      for (const Eigen::Vector3d& v : hull_.vertices) b.extend(pose * v);
      break;
    case ToolShapeKind::kCompound:
      for (const ToolShapeChild& c : children_) b.extend(c.shape.world_bounds(pose * c.pose));
      break;
  }
  const Eigen::Vector3d r = Eigen::Vector3d::Constant(rounding_);
  return Eigen::AlignedBox3d(b.min() - r, b.max() + r);
}

std::string ToolShape::describe() const {
  std::ostringstream o;
  o.precision(6);
  switch (kind_) {
    case ToolShapeKind::kSphere: o << "sphere(radius=" << radius_ << ")"; break;
    case ToolShapeKind::kCapsule: o << "capsule(radius=" << radius_ << ", length=" << length_ << ")"; break;
    case ToolShapeKind::kCylinder: o << "cylinder(radius=" << radius_ << ", length=" << length_ << ")"; break;
    case ToolShapeKind::kBox: o << "box(size=[" << size_.x() << ", " << size_.y() << ", " << size_.z() << "])"; break;
    case ToolShapeKind::kConvexHull:
      o << "hull(" << hull_.vertices.size() << " vertices, " << hull_.triangles.size() << " triangles)";
      break;
    case ToolShapeKind::kCompound:
      o << "compound(";
      for (std::size_t i = 0; i < children_.size(); ++i) o << (i ? ", " : "") << children_[i].shape.describe();
      o << ")";
      break;
  }
  if (rounding_ > 0.0) o << " rounded by " << rounding_;
  return o.str();
}

}  // namespace organbem
