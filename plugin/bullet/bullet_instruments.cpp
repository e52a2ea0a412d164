// BulletOrgan's instruments: adding them, poses, grasp and release, accessors, and the constraints of their contacts.
#include <algorithm>
#include <map>
#include <string>
#include <utility>

#include "instrument.hpp"
#include "organbem/bullet_shapes.hpp"
#include "organbem/error.hpp"
#include "organbem/face_contact.hpp"

namespace organbem {

using detail::from_bt;

const BulletOrgan::Instrument& BulletOrgan::check_index(int i) const {
  if (i < 0 || i >= instrument_count())
    throw Error("bullet_organ.instrument: index " + std::to_string(i) + " out of range [0, " +
                std::to_string(instrument_count()) + ")");
  return *instruments_[i];
}

int BulletOrgan::add_instrument(btRigidBody* body, InstrumentContact contact) {
  if (!body) throw Error("bullet_organ.instrument.body: must not be null");
  if (!body->getCollisionShape()) throw Error("bullet_organ.instrument.body: has no collision shape");
  BulletShapeOptions o;
  o.field = "bullet_organ.instrument[" + std::to_string(instrument_count()) + "].shape";
  return add(body, tool_shape_from_bullet(*body->getCollisionShape(), o).shape, contact);
}

int BulletOrgan::add_instrument(btRigidBody* body, const ToolShape& shape, InstrumentContact contact) {
  if (!body) throw Error("bullet_organ.instrument.body: must not be null");
  return add(body, shape, contact);
}

int BulletOrgan::add(btRigidBody* body, const ToolShape& shape, InstrumentContact contact) {
  for (const auto& in : instruments_)
    if (in->body == body) throw Error("bullet_organ.instrument.body: this body is already an instrument");
  auto in = std::make_unique<Instrument>(body, shape, contact);
  in->dynamic = !body->isStaticOrKinematicObject() && body->getInvMass() > 0;
  if (contact == InstrumentContact::kCoulomb) in->mu = std::max(0.0, double(body->getFriction()));
  if (in->dynamic) body->setActivationState(DISABLE_DEACTIVATION);
  in->organ_position = from_bt(body->getWorldTransform().getOrigin());
  instruments_.push_back(std::move(in));
  return instrument_count() - 1;
}

Pose BulletOrgan::current_pose(int i) const {
  const Instrument& in = *instruments_[i];
  const btTransform& wt = in.body->getWorldTransform();
  if (!in.dynamic && in.has_pose && wt == in.written) return in.pose;
  Pose pose = pose_from_bullet(wt);
  if (in.dynamic && in.have_shadow) pose.translation() = in.organ_position;
  return pose;
}

void BulletOrgan::set_pose(int i, const Pose& pose) {
  check_index(i);
  Instrument& in = *instruments_[i];
  if (in.dynamic)
    throw Error("bullet_organ.set_pose: instrument " + std::to_string(i) + " is dynamic (its pose is Bullet's)");
  in.pose = pose;
  in.has_pose = true;
  in.written = pose_to_bullet(pose);
  in.body->setWorldTransform(in.written);
  if (in.body->getMotionState()) in.body->getMotionState()->setWorldTransform(in.written);
}

BulletOrgan::Instrument& BulletOrgan::grasp_instrument(int i) {
  check_index(i);
  Instrument& in = *instruments_[i];
  if (in.contact != InstrumentContact::kGrasp)
    throw Error("bullet_organ.grasp: instrument " + std::to_string(i) + " is not a grasp instrument");
  return in;
}

void BulletOrgan::Instrument::hold(int v, const Eigen::Vector3d& local_point, const Eigen::Vector3d& local_normal) {
  Anchor a;
  a.point = local_point;  // where the vertex is now: no jump
  a.normal = local_normal;
  a.grasped = true;
  anchors[v] = a;
}

int BulletOrgan::grasp(int i, const Region& jaws) {
  Instrument& in = grasp_instrument(i);
  const Pose inv = current_pose(i).inverse(Eigen::Isometry);
  const auto& x = collider_.positions();
  int n = 0;
  for (int v = 0; v < static_cast<int>(x.rows()); ++v) {
    if (!vertex_loadable(*model_, v)) continue;
    const Eigen::Vector3d local = inv * Eigen::Vector3d(x.row(v).transpose());
    if (!region_contains(jaws, local)) continue;
    in.hold(v, local, Eigen::Vector3d::UnitZ());
    ++n;
  }
  return n;
}

int BulletOrgan::grasp(int i) {
  Instrument& in = grasp_instrument(i);
  const Pose pose = current_pose(i);
  const Pose inv = pose.inverse(Eigen::Isometry);
  const auto& x = collider_.positions();
  int n = 0;
  for (const VertexContact& c : collider_.find_contacts(in.geometry, pose, *options_.grasp_margin)) {
    if (c.distance > *options_.grasp_margin || !vertex_loadable(*model_, c.vertex)) continue;
    in.hold(c.vertex, inv * Eigen::Vector3d(x.row(c.vertex).transpose()), inv.linear() * c.normal);
    ++n;
  }
  return n;
}

void BulletOrgan::set_friction(int i, double mu) {
  check_index(i);
  Instrument& in = *instruments_[i];
  if (in.contact != InstrumentContact::kCoulomb)
    throw Error("bullet_organ.friction: instrument " + std::to_string(i) + " is not a coulomb instrument");
  validate_friction_coefficient(mu, "bullet_organ.friction");
  in.mu = mu;
}

void BulletOrgan::set_between_vertices(int i, bool on) {
  check_index(i);
  Instrument& in = *instruments_[i];
  if (on)
    validate_between_vertices(in.contact, "bullet_organ.between_vertices", "instrument " + std::to_string(i) + "'s");
  in.between_vertices = on;
  if (on && !in.face_geometry)
    in.face_geometry = std::make_shared<const ToolGeometry>(in.geometry.shape().rounded(*options_.contact_margin));
}

void BulletOrgan::release(int i) {
  check_index(i);
  Instrument& in = *instruments_[i];
  for (auto it = in.anchors.begin(); it != in.anchors.end();)
    it = it->second.grasped ? in.anchors.erase(it) : std::next(it);
}

Eigen::Vector3d BulletOrgan::force(int i) const {
  return check_index(i).force;
}
Eigen::Vector3d BulletOrgan::torque(int i) const {
  return check_index(i).torque;
}
Eigen::Vector3d BulletOrgan::applied_force(int i) const {
  return check_index(i).applied;
}
Eigen::Vector3d BulletOrgan::applied_torque(int i) const {
  return check_index(i).last_torque;
}
int BulletOrgan::contact_vertices(int i) const {
  return check_index(i).active;
}
int BulletOrgan::anchored_vertices(int i) const {
  return static_cast<int>(check_index(i).anchors.size());
}
Eigen::Vector3d BulletOrgan::organ_side_position(int i) const {
  return check_index(i).organ_position;
}
btRigidBody* BulletOrgan::body(int i) const {
  return check_index(i).body;
}

std::vector<ContactConstraint> BulletOrgan::build_constraints(
    const std::vector<Pose>& poses, std::vector<std::vector<std::pair<int, Eigen::Vector3d>>>* new_anchors) const {
  const OrganModel& model = *model_;
  const Vertices& rest = model.spec.mesh.vertices;
  const Vertices& u = state_.displacement;
  std::vector<ContactConstraint> out;
  if (new_anchors) new_anchors->assign(instruments_.size(), {});
  for (size_t t = 0; t < instruments_.size(); ++t) {
    const Instrument& in = *instruments_[t];
    const Pose& pose = poses[t];
    if (t < out_of_range_.size() && out_of_range_[t]) continue;  // counted by pre_tick: no contact this substep
    const bool coulomb = in.contact == InstrumentContact::kCoulomb;
    for (const auto& [v, a] : in.anchors) {
      if (coulomb && !a.grasped) continue;  // with the query below: normal gap from it, tangential target from the anchor
      ContactConstraint c;
      c.vertex = v;
      c.tool = static_cast<int>(t);
      c.kind = coulomb && !a.grasped ? ContactKind::kCoulomb : ContactKind::kStick;
      c.mu = in.mu;
      c.target = pose * a.point - rest.row(v).transpose();
      c.normal = pose.linear() * a.normal;
      out.push_back(c);
    }
    const size_t first = out.size();  // this tool's vertex contacts start here
    int penetrating = 0;
    const std::vector<VertexContact> contacts = collider_.find_contacts(in.geometry, pose, *options_.contact_margin);
    for (const VertexContact& vc : contacts) {
      const auto anchor = in.anchors.find(vc.vertex);
      const bool anchored = anchor != in.anchors.end();
      if (vc.distance > *options_.contact_margin || (anchored && (!coulomb || anchor->second.grasped)) ||
          !vertex_loadable(model, vc.vertex))
        continue;
      ContactConstraint c;
      c.vertex = vc.vertex;
      c.tool = static_cast<int>(t);
      // rest + u is inside by -distance along the normal: rest + (u - distance n) is the tool-surface point.
      c.target = u.row(vc.vertex).transpose() - vc.distance * vc.normal;
      c.normal = vc.normal;
      if (coulomb) {  // sticks where it touched: a new contact where the vertex is now, else at its anchor
        c.kind = ContactKind::kCoulomb;
        c.mu = in.mu;
        if (anchored) {
          const Eigen::Vector3d at = pose * anchor->second.point - rest.row(vc.vertex).transpose();
          c.target = at + c.normal * c.normal.dot(c.target - at);
        }
      }
      if (in.contact == InstrumentContact::kStick && vc.distance < 0.0) {
        c.kind = ContactKind::kStick;
        if (new_anchors) (*new_anchors)[t].emplace_back(vc.vertex, vc.normal);
      }
      if (vc.distance < 0.0) ++penetrating;
      out.push_back(c);
    }
    // Vertices in contact: penetrating now, or held by the last substep (a surface that follows a retracting tool
    // sits on it, outside by round-off, yet in contact).
    if (in.between_vertices)
      add_face_contacts(static_cast<int>(t), pose, std::max(penetrating, in.active_vertices), first, out);
  }
  // One constraint per vertex (two tools on one vertex): the first wins, a stick one over frictionless ones.
  return unique_constraints(out, model.layout.vertex_count);
}

void BulletOrgan::add_face_contacts(int t, const Pose& pose, int touching, size_t first,
                                    std::vector<ContactConstraint>& out) const {
  const Instrument& in = *instruments_[static_cast<size_t>(t)];
  if (touching >= 2 || !in.face_geometry || !has_face_contact(in.geometry.shape())) return;  // vertex contact resolves it
  const OrganModel& model = *model_;
  const Triangles& tri = model.spec.mesh.triangles;
  std::vector<int> held = in.face_triangles;  // the last substep's face contacts keep their triangle (hysteresis)
  std::sort(held.begin(), held.end());
  // Candidates: the triangles FCL finds within the contact margin of the tool (its shape grown by the margin).
  const std::vector<FaceContact> faces =
      between_vertex_contacts(tri, collider_.positions(), collider_.candidate_triangles(*in.face_geometry, pose),
                              in.geometry.shape(), pose, touching, *options_.contact_margin, held);
  // A fixed or grasped corner keeps its vertex contact.
  append_face_constraints(faces, tri, state_.displacement, t, first, out, [&](int v) {
    const auto a = in.anchors.find(v);
    return !vertex_loadable(model, v) || (a != in.anchors.end() && a->second.grasped);
  });
}

}  // namespace organbem
