// Contact detection: organ surface in a refitted FCL BVHModel<AABB<double>>, FCL candidate triangles, exact vertex
// signed distances from ToolShape, and a BVH box query that catches tools entirely inside the organ.
#include "organbem/contact_detection.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <utility>

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/geometry/shape/convex.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/math/bv/AABB.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/detail/gjk_solver_libccd.h>
#include <fcl/narrowphase/detail/traversal/collision/mesh_shape_collision_traversal_node.h>
#include <fcl/narrowphase/detail/traversal/collision_node.h>

#include "organbem/error.hpp"

namespace organbem {
namespace {

using Clock = std::chrono::steady_clock;
using Mesh = fcl::BVHModel<fcl::AABBd>;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void check_fcl(int code, const char* what) {
  if (code != fcl::BVH_OK)
    throw Error(std::string("organ collider: FCL ") + what + " failed (BVHReturnCode " + std::to_string(code) + ")");
}

// FCL convex from a hull (faces = hull triangles, counter-clockwise from outside).
std::shared_ptr<fcl::CollisionGeometryd> fcl_convex(const ConvexHull& h) {
  auto verts = std::make_shared<std::vector<fcl::Vector3d>>(h.vertices.begin(), h.vertices.end());
  auto faces = std::make_shared<std::vector<int>>();
  faces->reserve(4 * h.triangles.size());
  for (const Eigen::Vector3i& t : h.triangles) {
    faces->push_back(3);
    faces->insert(faces->end(), {t[0], t[1], t[2]});
  }
  return std::make_shared<fcl::Convexd>(verts, static_cast<int>(h.triangles.size()), faces);
}

// Where a tool can be: a BVH node whose box lies farther than `reach` from it is skipped. Without it the tool's own
// bounding box decides, and that of a large or tilted tool covers far more of the surface than the tool touches (the
// benchmark's 0.3 m sphere's box holds the whole block, so every triangle went to FCL's narrow phase; a tilted
// instrument shaft's box, most of an organ). Sphere: the exact box-to-centre distance; every other shape through a
// capsule that contains it: a capsule itself, a cylinder the capsule of its axis and radius, a box, hull or compound
// the capsule along the longest side of its local bounding box with the half-diagonal of the other two as radius
// (rounding included); the capsule's axis' distance to the box centre less the box's half-diagonal is a lower bound
// of the distance (the distance to a segment is 1-Lipschitz), so nothing the tool reaches is skipped.
struct ToolReach {
  bool active = false;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();  // the core segment (a == b: sphere)
  double radius = 0.0;                                                        // its radius plus the reach (m)

  ToolReach() = default;
  ToolReach(const ToolShape& s, const Pose& pose, double reach) {
    active = true;
    switch (s.kind()) {
      case ToolShapeKind::kSphere:
      case ToolShapeKind::kCapsule:
      case ToolShapeKind::kCylinder: {
        const double half = s.kind() == ToolShapeKind::kSphere ? 0.0 : 0.5 * s.length();
        a = pose * Eigen::Vector3d(0.0, 0.0, -half);
        b = pose * Eigen::Vector3d(0.0, 0.0, half);
        radius = s.radius() + s.rounding() + reach;
        return;
      }
      default: {
        const Eigen::AlignedBox3d box = s.local_bounds();  // rounding included
        if (box.isEmpty()) {
          active = false;
          return;
        }
        const Eigen::Vector3d h = 0.5 * box.sizes();
        int k = 0;
        h.maxCoeff(&k);
        Eigen::Vector3d e = Eigen::Vector3d::Zero();
        e[k] = h[k];
        a = pose * (box.center() - e);
        b = pose * (box.center() + e);
        radius = std::sqrt(h.squaredNorm() - h[k] * h[k]) + reach;  // a == b (a point): the exact sphere test
        return;
      }
    }
  }

  // Squared distance from point p to the box (0 inside it).
  static double squared_distance(const Eigen::Vector3d& p, const fcl::AABBd& bv) {
    return (p.cwiseMax(bv.min_).cwiseMin(bv.max_) - p).squaredNorm();
  }

  bool far_from(const fcl::AABBd& bv) const {
    if (!active) return false;
    if (a == b) return squared_distance(a, bv) > radius * radius;
    const Eigen::Vector3d c = 0.5 * (bv.min_ + bv.max_), ab = b - a;
    const double t = std::clamp((c - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    return (c - a - t * ab).norm() - 0.5 * (bv.max_ - bv.min_).norm() > radius;
  }
};

// FCL's mesh-shape traversal node with the reach test after FCL's own box overlap test; the narrow phase (leafTesting)
// is FCL's, so every triangle it reports is one FCL alone would report.
template <typename Shape, typename Solver>
struct ReachMeshShapeNode : fcl::detail::MeshShapeCollisionTraversalNode<fcl::AABBd, Shape, Solver> {
  using Base = fcl::detail::MeshShapeCollisionTraversalNode<fcl::AABBd, Shape, Solver>;
  const ToolReach* tool = nullptr;
  bool BVTesting(int b1, int b2) const override {
    return Base::BVTesting(b1, b2) || tool->far_from(this->model1->getBV(b1).bv);
  }
};

// Mesh (identity transform) vs shape with FCL's own traversal node. fcl::collide() on an AABB BVH would deep-copy the
// whole BVH on every call (BVHShapeCollider in FCL 0.7); with an identity mesh transform initialize() does not modify
// the model, so the shared, refitted BVH is used directly.
template <typename Shape>
void collide_mesh_shape(Mesh& mesh, const fcl::CollisionGeometryd& geometry, const fcl::Transform3d& tf,
                        const ToolReach& tool, const fcl::CollisionRequestd& request, fcl::CollisionResultd& result) {
  using Solver = fcl::detail::GJKSolver_libccd<double>;
  ReachMeshShapeNode<Shape, Solver> node;
  node.tool = &tool;
  fcl::Transform3d tf_mesh = fcl::Transform3d::Identity();
  Solver solver;
  solver.collision_tolerance = request.gjk_tolerance;
  if (!fcl::detail::initialize(node, mesh, tf_mesh, static_cast<const Shape&>(geometry), tf, &solver, request, result))
    throw Error("organ collider: FCL could not set up the mesh-shape traversal");
  fcl::detail::collide(&node);
}

// A point inside the tool (local frame): the centre of a primitive, the vertex centroid of a hull.
Eigen::Vector3d reference_point(const ToolShape& s) {
  switch (s.kind()) {
    case ToolShapeKind::kConvexHull: {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const Eigen::Vector3d& v : s.hull().vertices) c += v;
      return c / static_cast<double>(s.hull().vertices.size());
    }
    case ToolShapeKind::kCompound: return s.children().front().pose * reference_point(s.children().front().shape);
    default: return Eigen::Vector3d::Zero();
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
struct ToolGeometry::Impl {
  struct Leaf {
    std::shared_ptr<fcl::CollisionGeometryd> geometry;
    Pose local;  // leaf frame -> tool frame
  };
  std::vector<Leaf> leaves;

  void add(const ToolShape& s, const Pose& local) {
    const double r = s.rounding();
    std::shared_ptr<fcl::CollisionGeometryd> g;
    switch (s.kind()) {
      case ToolShapeKind::kSphere: g = std::make_shared<fcl::Sphered>(s.radius()); break;
      case ToolShapeKind::kCapsule:
        if (s.length() > 0.0) g = std::make_shared<fcl::Capsuled>(s.radius(), s.length());
        else g = std::make_shared<fcl::Sphered>(s.radius());
        break;
      // Rounded box / cylinder: the sharp shape grown by r contains the Minkowski sum (conservative candidates).
      case ToolShapeKind::kCylinder:
        g = std::make_shared<fcl::Cylinderd>(s.radius() + r, s.length() + 2.0 * r);
        break;
      case ToolShapeKind::kBox: g = std::make_shared<fcl::Boxd>(s.size() + Eigen::Vector3d::Constant(2.0 * r)); break;
      case ToolShapeKind::kConvexHull:
        if (r > 0.0) {  // hull of (vertices + cube of half size r) contains the rounded hull
          std::vector<Eigen::Vector3d> pts;
          for (const Eigen::Vector3d& v : s.hull().vertices)
            for (int c = 0; c < 8; ++c)
              pts.push_back(v + r * Eigen::Vector3d(c & 1 ? 1 : -1, c & 2 ? 1 : -1, c & 4 ? 1 : -1));
          g = fcl_convex(compute_convex_hull(pts));
        } else {
          g = fcl_convex(s.hull());
        }
        break;
      case ToolShapeKind::kCompound:
        for (const ToolShapeChild& c : s.children()) add(c.shape, local * c.pose);
        return;
    }
    g->computeLocalAABB();
    leaves.push_back({std::move(g), local});
  }
};

ToolGeometry::ToolGeometry(ToolShape shape) : shape_(std::move(shape)) {
  auto impl = std::make_shared<Impl>();
  impl->add(shape_, Pose::Identity());
  impl_ = std::move(impl);
}
ToolGeometry::~ToolGeometry() = default;
ToolGeometry::ToolGeometry(const ToolGeometry&) = default;
ToolGeometry& ToolGeometry::operator=(const ToolGeometry&) = default;
ToolGeometry::ToolGeometry(ToolGeometry&&) noexcept = default;
ToolGeometry& ToolGeometry::operator=(ToolGeometry&&) noexcept = default;
int ToolGeometry::leaf_count() const { return static_cast<int>(impl_->leaves.size()); }

// ---------------------------------------------------------------------------------------------------------------
struct OrganCollider::Impl {
  SurfaceMesh rest;
  Vertices current;
  std::shared_ptr<Mesh> mesh;
  std::unique_ptr<fcl::CollisionObjectd> object;  // identity transform; its AABB is refreshed on every update
  std::vector<fcl::Vector3d> scratch;
  std::vector<int> tri_index;  // BVH primitive -> mesh triangle (the covered triangles, in mesh order)
  bool partial = false;        // the BVH covers only some triangles
  double rest_extent = 0.0;    // bounding-box diagonal of the rest mesh (m)
  bool children_after_parents = false;  // every inner node's children have larger indices (checked once)
  double refit_seconds = 0.0;

  // The BVH refitted to `current`: the boxes of FCL's bottom-up refit (endReplaceModel(refit = true, bottomup =
  // true): each leaf the box of its triangle, each inner node the union of its children's, all exact minima and
  // maxima), in one backward pass over the nodes with inlined arithmetic instead of FCL's recursion through its
  // out-of-line box operators after copying every vertex twice (replaceSubModel, and prev_vertices). FCL's builder
  // numbers the children of a node after it (first_child = num_bvs; num_bvs += 2), so walking the array backwards
  // meets both children before their parent.
  void refit() {
    const auto t0 = Clock::now();
    const int n = static_cast<int>(current.rows());
    if (!children_after_parents) {  // a tree numbered otherwise (not FCL 0.7's builder): FCL's own refit
      for (int i = 0; i < n; ++i) scratch[i] = current.row(i).transpose();
      check_fcl(mesh->beginReplaceModel(), "beginReplaceModel");
      check_fcl(mesh->replaceSubModel(scratch), "replaceSubModel");
      check_fcl(mesh->endReplaceModel(true, true), "endReplaceModel(refit)");
    } else {
      for (int i = 0; i < n; ++i) mesh->vertices[i] = current.row(i).transpose();
    }
    for (int id = children_after_parents ? mesh->getNumBVs() - 1 : -1; id >= 0; --id) {
      fcl::BVNode<fcl::AABBd>& node = mesh->getBV(id);
      if (node.first_child < 0) {  // a leaf: primitive -(first_child + 1)
        const fcl::Triangle& t = mesh->tri_indices[-(node.first_child + 1)];
        const fcl::Vector3d &a = mesh->vertices[t[0]], &b = mesh->vertices[t[1]], &c = mesh->vertices[t[2]];
        node.bv.min_ = a.cwiseMin(b).cwiseMin(c);
        node.bv.max_ = a.cwiseMax(b).cwiseMax(c);
      } else {
        const fcl::AABBd &l = mesh->getBV(node.first_child).bv, &r = mesh->getBV(node.first_child + 1).bv;
        node.bv.min_ = l.min_.cwiseMin(r.min_);
        node.bv.max_ = l.max_.cwiseMax(r.max_);
      }
    }
    mesh->computeLocalAABB();
    object->computeAABB();
    refit_seconds = seconds_since(t0);
  }

  // Distinct triangles FCL reports intersecting the tool (sorted).
  std::vector<int> fcl_triangles(const ToolGeometry& tool, const Pose& pose) const {
    std::vector<int> tris;
    fcl::CollisionRequestd request(static_cast<std::size_t>(rest.triangles.rows()) + 1, false);
    request.gjk_solver_type = fcl::GST_LIBCCD;
    // A sphere or capsule is its own FCL geometry (rounding folded into the radius); the reach allows for FCL's
    // tolerance ten times over.
    const ToolReach reach(tool.shape(), pose, 10.0 * request.gjk_tolerance + 1e-9 * rest_extent);
    for (const ToolGeometry::Impl::Leaf& leaf : tool.impl_->leaves) {
      const fcl::Transform3d tf = pose * leaf.local;
      fcl::CollisionResultd result;
      const fcl::CollisionGeometryd& g = *leaf.geometry;
      switch (g.getNodeType()) {
        case fcl::GEOM_SPHERE: collide_mesh_shape<fcl::Sphered>(*mesh, g, tf, reach, request, result); break;
        case fcl::GEOM_CAPSULE: collide_mesh_shape<fcl::Capsuled>(*mesh, g, tf, reach, request, result); break;
        case fcl::GEOM_CYLINDER: collide_mesh_shape<fcl::Cylinderd>(*mesh, g, tf, reach, request, result); break;
        case fcl::GEOM_BOX: collide_mesh_shape<fcl::Boxd>(*mesh, g, tf, reach, request, result); break;
        case fcl::GEOM_CONVEX: collide_mesh_shape<fcl::Convexd>(*mesh, g, tf, reach, request, result); break;
        default: throw Error("organ collider: unexpected FCL node type " + std::to_string(g.getNodeType()));
      }
      for (std::size_t k = 0; k < result.numContacts(); ++k) {
        const fcl::Contactd& c = result.getContact(k);
        const int prim = c.o1 == mesh.get() ? c.b1 : c.b2;  // mesh first: b1 is the triangle (pair order, fcl#601)
        if (prim >= 0 && prim < static_cast<int>(tri_index.size())) tris.push_back(tri_index[prim]);
      }
    }
    std::sort(tris.begin(), tris.end());
    tris.erase(std::unique(tris.begin(), tris.end()), tris.end());
    return tris;
  }

  // fcl_triangles and box_vertices in one walk, for a tool that is one FCL sphere: a node is entered while FCL's
  // traversal would enter it or it is within the vertex walk's reach; at a leaf, FCL's own tests (its box overlap, the
  // reach, then its solver's sphere-triangle test, as its traversal runs them) give the triangle, and the reach and
  // the box test of each corner the vertices (as box_vertices). FCL's tests only shrink
  // from a node to its children (boxes nest; the sphere's reach is an exact distance), so a leaf whose own tests pass
  // is one FCL's traversal reaches: the same triangles and vertices. False (nothing done) for any other tool.
  bool sphere_walk(const ToolGeometry& tool, const Pose& pose, const Eigen::AlignedBox3d& box, double grow,
                   std::vector<int>& tris, std::vector<unsigned char>& flags, std::vector<int>& marked,
                   int& count) const {
    const auto& leaves = tool.impl_->leaves;
    if (leaves.size() != 1 || leaves[0].geometry->getNodeType() != fcl::GEOM_SPHERE ||
        tool.shape().kind() != ToolShapeKind::kSphere)
      return false;
    const fcl::Sphered& sphere = static_cast<const fcl::Sphered&>(*leaves[0].geometry);
    const fcl::Transform3d tf = pose * leaves[0].local;
    const fcl::CollisionRequestd request(static_cast<std::size_t>(rest.triangles.rows()) + 1, false);
    const ToolReach narrow(tool.shape(), pose, 10.0 * request.gjk_tolerance + 1e-9 * rest_extent);
    const ToolReach broad(tool.shape(), pose, grow);
    fcl::AABBd shape_box;
    fcl::computeBV(sphere, tf, shape_box);
    const Eigen::Vector3d centre = narrow.a;  // a sphere's reaches: one centre, two radii
    const double narrow2 = narrow.radius * narrow.radius, broad2 = broad.radius * broad.radius;
    fcl::detail::GJKSolver_libccd<double> solver;
    solver.collision_tolerance = request.gjk_tolerance;
    count = 0;
    std::vector<int> stack{0};
    while (!stack.empty()) {
      const int id = stack.back();
      stack.pop_back();
      const fcl::BVNode<fcl::AABBd>& node = mesh->getBV(id);
      // ToolReach::far_from inlined, the centre's distance to the box once for both reaches, and FCL's
      // AABB::overlap inlined for its own test. The vertex walk needs no box test: the query box holds the broad
      // reach's ball, and each vertex is tested against the box anyway.
      const double d2 = ToolReach::squared_distance(centre, node.bv);
      const bool in_fcl = !(d2 > narrow2) && !((node.bv.min_.array() > shape_box.max_.array()).any() ||
                                               (node.bv.max_.array() < shape_box.min_.array()).any());
      const bool in_box = !(d2 > broad2);
      if (!in_fcl && !in_box) continue;
      if (!node.isLeaf()) {
        stack.push_back(node.leftChild());
        stack.push_back(node.rightChild());
        continue;
      }
      const int prim = node.primitiveId();
      const int tri = tri_index[prim];
      if (in_fcl) {
        const fcl::Triangle& t = mesh->tri_indices[prim];
        if (solver.shapeTriangleIntersect(sphere, tf, mesh->vertices[t[0]], mesh->vertices[t[1]],
                                          mesh->vertices[t[2]], nullptr, nullptr, nullptr)) {
          tris.push_back(tri);
          for (int k = 0; k < 3; ++k) {
            const int v = rest.triangles(tri, k);
            if (!flags[v]) marked.push_back(v);
            flags[v] |= 1;
          }
        }
      }
      if (in_box) count += mark_in_box(tri, box, flags, marked);
    }
    std::sort(tris.begin(), tris.end());
    tris.erase(std::unique(tris.begin(), tris.end()), tris.end());
    return true;
  }

  // Ray parity (odd number of crossings = inside), walking the BVH with a slab test; skewed direction so that ties on
  // edges and vertices practically never happen.
  bool crosses(const Eigen::Vector3d& p, const Eigen::Vector3d& dir, int tri) const {
    const Eigen::Vector3d a = current.row(rest.triangles(tri, 0)).transpose();
    const Eigen::Vector3d e1 = current.row(rest.triangles(tri, 1)).transpose() - a;
    const Eigen::Vector3d e2 = current.row(rest.triangles(tri, 2)).transpose() - a;
    const Eigen::Vector3d h = dir.cross(e2);  // Moller-Trumbore
    const double det = e1.dot(h);
    if (det == 0.0) return false;
    const Eigen::Vector3d sv = p - a;
    const double u = sv.dot(h) / det;
    if (u < 0.0 || u > 1.0) return false;
    const Eigen::Vector3d q = sv.cross(e1);
    const double v = dir.dot(q) / det;
    if (v < 0.0 || u + v > 1.0) return false;
    return e2.dot(q) / det > 0.0;
  }

  bool inside(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d dir = Eigen::Vector3d(0.5773, 0.5801, 0.5747).normalized();
    int crossings = 0;
    if (partial) {  // the BVH does not cover the whole surface: every triangle (rare query, O(F))
      for (int tri = 0; tri < static_cast<int>(rest.triangles.rows()); ++tri) crossings += crosses(p, dir, tri);
      return crossings % 2 == 1;
    }
    const Eigen::Vector3d inv = dir.cwiseInverse();
    std::vector<int> stack{0};
    while (!stack.empty()) {
      const int id = stack.back();
      stack.pop_back();
      const fcl::BVNode<fcl::AABBd>& node = mesh->getBV(id);
      const Eigen::Vector3d t0 = (node.bv.min_ - p).cwiseProduct(inv), t1 = (node.bv.max_ - p).cwiseProduct(inv);
      const double tmin = std::max(t0.cwiseMin(t1).maxCoeff(), 0.0), tmax = t0.cwiseMax(t1).minCoeff();
      if (tmin > tmax) continue;
      if (!node.isLeaf()) {
        stack.push_back(node.leftChild());
        stack.push_back(node.rightChild());
        continue;
      }
      crossings += crosses(p, dir, tri_index[node.primitiveId()]);
    }
    return crossings % 2 == 1;
  }

  // Marks (flag bit 2) every vertex inside `box`, walking the refitted BVH past the nodes out of the tool's reach;
  // returns how many were marked.
  int box_vertices(const Eigen::AlignedBox3d& box, const ToolReach& tool, std::vector<unsigned char>& flags,
                   std::vector<int>& marked) const {
    const fcl::AABBd query(fcl::Vector3d(box.min()), fcl::Vector3d(box.max()));
    int count = 0;
    std::vector<int> stack{0};
    while (!stack.empty()) {
      const int id = stack.back();
      stack.pop_back();
      const fcl::BVNode<fcl::AABBd>& node = mesh->getBV(id);
      if (!node.bv.overlap(query) || tool.far_from(node.bv)) continue;
      if (!node.isLeaf()) {
        stack.push_back(node.leftChild());
        stack.push_back(node.rightChild());
        continue;
      }
      count += mark_in_box(tri_index[node.primitiveId()], box, flags, marked);
    }
    return count;
  }

  // Marks (flag bit 2) the corners of triangle `tri` inside the box not marked yet; returns how many.
  int mark_in_box(int tri, const Eigen::AlignedBox3d& box, std::vector<unsigned char>& flags,
                  std::vector<int>& marked) const {
    int count = 0;
    for (int k = 0; k < 3; ++k) {
      const int v = rest.triangles(tri, k);
      if (flags[v] & 2) continue;
      const Eigen::Vector3d x = current.row(v).transpose();
      if (!box.contains(x)) continue;
      if (!flags[v]) marked.push_back(v);
      flags[v] |= 2;
      ++count;
    }
    return count;
  }
};

OrganCollider::OrganCollider(const SurfaceMesh& rest) : OrganCollider(rest, std::vector<char>{}) {}

OrganCollider::OrganCollider(const SurfaceMesh& rest, const std::vector<char>& covered)
    : impl_(std::make_unique<Impl>()) {
  const int nv = static_cast<int>(rest.vertices.rows());
  const int nf = static_cast<int>(rest.triangles.rows());
  if (nv < 3 || nf < 1)
    throw Error("organ collider: the mesh is empty (" + std::to_string(nv) + " vertices, " + std::to_string(nf) +
                " triangles)");
  if (!rest.vertices.allFinite()) throw Error("organ collider: mesh vertices must be finite");
  if (rest.triangles.minCoeff() < 0 || rest.triangles.maxCoeff() >= nv)
    throw Error("organ collider: triangle vertex index out of range [0, " + std::to_string(nv) + ")");
  impl_->rest = rest;
  impl_->rest_extent = (rest.vertices.colwise().maxCoeff() - rest.vertices.colwise().minCoeff()).norm();
  impl_->current = rest.vertices;
  impl_->scratch.resize(nv);
  for (int i = 0; i < nv; ++i) impl_->scratch[i] = rest.vertices.row(i).transpose();
  if (!covered.empty() && static_cast<int>(covered.size()) != nf)
    throw Error("organ collider: the covered-triangle flags have " + std::to_string(covered.size()) +
                " entries, the mesh " + std::to_string(nf) + " triangles");
  std::vector<fcl::Triangle> tris;
  for (int f = 0; f < nf; ++f) {
    if (!covered.empty() && !covered[f]) continue;
    impl_->tri_index.push_back(f);
    tris.emplace_back(rest.triangles(f, 0), rest.triangles(f, 1), rest.triangles(f, 2));
  }
  if (tris.empty()) throw Error("organ collider: no triangle is covered");
  impl_->partial = static_cast<int>(tris.size()) < nf;
  impl_->mesh = std::make_shared<Mesh>();
  check_fcl(impl_->mesh->beginModel(static_cast<int>(tris.size()), nv), "beginModel");
  check_fcl(impl_->mesh->addSubModel(impl_->scratch, tris), "addSubModel");
  check_fcl(impl_->mesh->endModel(), "endModel");
  impl_->mesh->computeLocalAABB();
  impl_->children_after_parents = true;
  for (int id = 0; id < impl_->mesh->getNumBVs(); ++id) {
    const int c = impl_->mesh->getBV(id).first_child;
    if (c >= 0 && !(c > id && c + 1 < impl_->mesh->getNumBVs())) impl_->children_after_parents = false;
  }
  impl_->object = std::make_unique<fcl::CollisionObjectd>(impl_->mesh, fcl::Transform3d::Identity());
  impl_->object->computeAABB();
}

OrganCollider::~OrganCollider() = default;
OrganCollider::OrganCollider(OrganCollider&&) noexcept = default;
OrganCollider& OrganCollider::operator=(OrganCollider&&) noexcept = default;

void OrganCollider::update(const Vertices& displacement) {
  if (displacement.rows() != impl_->rest.vertices.rows())
    throw Error("organ collider: displacement has " + std::to_string(displacement.rows()) + " rows, the mesh " +
                std::to_string(impl_->rest.vertices.rows()) + " vertices");
  if (!displacement.allFinite()) throw Error("organ collider: displacement must be finite");
  // current = rest + displacement in one pass per coordinate; the same surface (an organ at rest) needs no refit.
  Impl& m = *impl_;
  const Eigen::Index n = m.rest.vertices.rows();
  bool same = true;
  for (int d = 0; d < 3; ++d) {
    const double* r = m.rest.vertices.col(d).data();
    const double* u = displacement.col(d).data();
    double* x = m.current.col(d).data();
    for (Eigen::Index i = 0; i < n; ++i) {
      const double v = r[i] + u[i];
      same = same && v == x[i];
      x[i] = v;
    }
  }
  if (!same) m.refit();
}

void OrganCollider::set_positions(const Vertices& positions) {
  if (positions.rows() != impl_->rest.vertices.rows())
    throw Error("organ collider: positions have " + std::to_string(positions.rows()) + " rows, the mesh " +
                std::to_string(impl_->rest.vertices.rows()) + " vertices");
  if (!positions.allFinite()) throw Error("organ collider: positions must be finite");
  impl_->current = positions;
  impl_->refit();
}

const SurfaceMesh& OrganCollider::rest() const { return impl_->rest; }
const Vertices& OrganCollider::positions() const { return impl_->current; }
bool OrganCollider::inside(const Eigen::Vector3d& p) const { return impl_->inside(p); }

int OrganCollider::vertex_count() const { return static_cast<int>(impl_->rest.vertices.rows()); }
int OrganCollider::triangle_count() const { return static_cast<int>(impl_->rest.triangles.rows()); }
double OrganCollider::last_refit_seconds() const { return impl_->refit_seconds; }

Eigen::AlignedBox3d OrganCollider::bounds() const {
  const fcl::AABBd& b = impl_->mesh->aabb_local;
  return Eigen::AlignedBox3d(b.min_, b.max_);
}

std::vector<int> OrganCollider::candidate_triangles(const ToolGeometry& tool, const Pose& pose) const {
  return impl_->fcl_triangles(tool, pose);
}

std::vector<VertexContact> OrganCollider::find_contacts(const ToolShape& tool, const Pose& pose, double margin,
                                                        ContactQueryStats* stats) const {
  return find_contacts(ToolGeometry(tool), pose, margin, stats);
}

std::vector<VertexContact> OrganCollider::find_contacts(const ToolGeometry& tool, const Pose& pose, double margin,
                                                        ContactQueryStats* stats) const {
  const auto t0 = Clock::now();
  ContactQueryStats st;
  std::vector<VertexContact> out;
  Eigen::AlignedBox3d box = tool.shape().world_bounds(pose);
  // Grow by the margin and a rounding guard so vertices exactly on the surface are not lost to round-off.
  const double grow = std::max(margin, 0.0) + 1e-12 * (1.0 + box.diagonal().norm());
  box = Eigen::AlignedBox3d(box.min() - Eigen::Vector3d::Constant(grow), box.max() + Eigen::Vector3d::Constant(grow));
  if (box.intersects(bounds())) {
    std::vector<unsigned char> flags(impl_->rest.vertices.rows(), 0);  // bit 1: FCL triangle, bit 2: in the box
    std::vector<int> marked;
    std::vector<int> tris;
    if (impl_->sphere_walk(tool, pose, box, grow, tris, flags, marked, st.box_vertices)) {
      st.fcl_triangles = static_cast<int>(tris.size());
    } else {
      tris = impl_->fcl_triangles(tool, pose);
      st.fcl_triangles = static_cast<int>(tris.size());
      for (int t : tris)
        for (int k = 0; k < 3; ++k) {
          const int v = impl_->rest.triangles(t, k);
          if (!flags[v]) marked.push_back(v);
          flags[v] |= 1;
        }
      // Only vertices within the margin of the tool are contacts (besides the corners of FCL's triangles).
      st.box_vertices = impl_->box_vertices(box, ToolReach(tool.shape(), pose, grow), flags, marked);
    }
    std::sort(marked.begin(), marked.end());
    st.evaluated = static_cast<int>(marked.size());
    // ToolShape::distance with the pose inverted once (the same products, so the same bits).
    const Pose inverse = pose.inverse(Eigen::Isometry);
    for (int v : marked) {
      ShapeDistance d = tool.shape().local_distance(inverse * impl_->current.row(v).transpose());
      d.point = pose * d.point;
      d.normal = pose.linear() * d.normal;
      const bool on_tri = flags[v] & 1;
      if (!(d.distance <= margin) && !on_tri) continue;
      out.push_back({v, d.distance, d.point, d.normal, on_tri});
      if (d.distance < 0.0) {
        ++st.penetrating;
        if (!on_tri) ++st.penetrating_off_fcl;
      }
    }
    if (st.penetrating == 0 && st.fcl_triangles == 0 && bounds().contains(box))
      st.tool_inside_organ = impl_->inside(pose * reference_point(tool.shape()));
  }
  st.seconds = seconds_since(t0);
  if (stats) *stats = st;
  return out;
}

}  // namespace organbem
