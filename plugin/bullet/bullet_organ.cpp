// BulletOrgan: organ <-> btRigidBody instruments in a btDiscreteDynamicsWorld (include/organbem/bullet_organ.hpp).
#include "organbem/bullet_organ.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>
#include <string>
#include <utility>

#include <BulletDynamics/Dynamics/btActionInterface.h>
#include <BulletDynamics/Dynamics/btDiscreteDynamicsWorld.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <LinearMath/btTransformUtil.h>

#include <Eigen/LU>

#include "organbem/bullet_shapes.hpp"
#include "organbem/error.hpp"

namespace organbem {

namespace {

btVector3 to_bt(const Eigen::Vector3d& v) {
  return btVector3(static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()), static_cast<btScalar>(v.z()));
}
Eigen::Vector3d from_bt(const btVector3& v) { return {double(v.x()), double(v.y()), double(v.z())}; }

// Reads the protected pre-tick callback of a world (a pointer to member named through a derived class is legal).
struct PreTickAccess : btDynamicsWorld {
  static btInternalTickCallback get(btDynamicsWorld* w) { return w->*(&PreTickAccess::m_internalPreTickCallback); }
};

// Per world: the pre-tick callback that was installed before the first organ, and the organs, in creation order.
struct WorldEntry {
  btInternalTickCallback previous = nullptr;
  std::vector<BulletOrgan*> organs;
};
std::mutex& registry_mutex() {
  static std::mutex m;
  return m;
}
std::map<btDynamicsWorld*, WorldEntry>& registry() {
  static std::map<btDynamicsWorld*, WorldEntry> r;
  return r;
}

void world_pre_tick(btDynamicsWorld* world, btScalar dt) {
  btInternalTickCallback previous = nullptr;
  std::vector<BulletOrgan*> organs;
  {
    std::lock_guard<std::mutex> lock(registry_mutex());
    auto it = registry().find(world);
    if (it == registry().end()) return;
    previous = it->second.previous;
    organs = it->second.organs;
  }
  if (previous) previous(world, dt);  // the user's callback first: it may apply forces we must see
  for (BulletOrgan* o : organs) o->pre_tick(static_cast<double>(dt));
}

btDiscreteDynamicsWorld* require_world(btDiscreteDynamicsWorld* w) {
  if (!w) throw Error("bullet_organ.world: must not be null");
  return w;
}
std::shared_ptr<const OrganModel> require_model(std::shared_ptr<const OrganModel> m) {
  if (!m) throw Error("bullet_organ.model: must not be null");
  return m;
}

bool loadable(const OrganModel& model, int v) {
  if (v < 0 || v >= model.layout.vertex_count || model.layout.free_index[v] < 0) return false;
  const auto& off = model.basis.vertex_node_offset;
  return static_cast<int>(off.size()) == model.layout.vertex_count + 1 && off[v + 1] > off[v];
}

// The triangles with a loadable corner: only their vertices can carry a contact, so the collider covers (and refits)
// just them: a scene pays for the surface its tools can reach.
std::vector<char> reachable_triangles(const OrganModel& model) {
  const Triangles& tri = model.spec.mesh.triangles;
  std::vector<char> covered(static_cast<size_t>(tri.rows()), 0);
  bool any = false;
  for (Eigen::Index f = 0; f < tri.rows(); ++f) {
    for (int k = 0; k < 3; ++k) covered[f] |= loadable(model, tri(f, k)) ? 1 : 0;
    any |= covered[f] != 0;
  }
  if (!any) covered.assign(covered.size(), 1);  // nothing loadable: keep the whole surface (no contact can form)
  return covered;
}

}  // namespace

struct BulletOrgan::Instrument {
  btRigidBody* body = nullptr;
  ToolGeometry geometry;
  InstrumentContact contact = InstrumentContact::kFrictionless;
  bool dynamic = false;

  struct Anchor {
    Eigen::Vector3d point;   // tool-local point the vertex follows (m)
    Eigen::Vector3d normal;  // tool-local outward normal there (release test of stick anchors)
    bool grasped = false;    // grasp anchors ignore the traction sign
  };
  std::map<int, Anchor> anchors;  // by vertex, ordered (deterministic)
  /// Anchors vertex v as grasped at the tool-frame point (and normal) given.
  void hold(int v, const Eigen::Vector3d& local_point, const Eigen::Vector3d& local_normal);
  bool has_pose = false;   // set_pose: double pose, valid while the body still holds `written`
  Pose pose = Pose::Identity();
  btTransform written;

  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();
  Eigen::Vector3d applied = Eigen::Vector3d::Zero();
  btVector3 applied_force_bt{0, 0, 0};
  btVector3 applied_torque_bt{0, 0, 0};
  bool pending = false;  // applied_*_bt are on the body and must be taken off after integration
  int active = 0;
  Eigen::Vector3d organ_position = Eigen::Vector3d::Zero();

  // Implicit coupling memory.
  bool have_shadow = false;
  Eigen::Vector3d shadow_x0 = Eigen::Vector3d::Zero();  // double start position of the last substep
  double shadow_h = 0.0;
  bool have_last = false;
  Eigen::Vector3d last_force = Eigen::Vector3d::Zero();  // F_bem at last_y
  Eigen::Vector3d last_y = Eigen::Vector3d::Zero();
  Eigen::Matrix3d last_k = Eigen::Matrix3d::Zero();

  // Haptics: the last substep's snapshot (read under BulletOrgan::haptic_mutex_).
  bool haptics = false;
  std::shared_ptr<const HapticSnapshot> haptic;

  Instrument(btRigidBody* b, ToolShape shape, InstrumentContact c) : body(b), geometry(std::move(shape)), contact(c) {}
};

class BulletOrgan::Action : public btActionInterface {
 public:
  explicit Action(BulletOrgan* o) : organ_(o) {}
  void updateAction(btCollisionWorld*, btScalar) override { organ_->post_integrate(); }
  void debugDraw(btIDebugDraw*) override {}

 private:
  BulletOrgan* organ_;
};

BulletOrgan::BulletOrgan(btDiscreteDynamicsWorld* world, std::shared_ptr<const OrganModel> model,
                         const BulletOrganOptions& options)
    : world_(require_world(world)),
      model_(require_model(std::move(model))),
      options_(options),
      state_(make_organ_state(*model_, options.state)),
      collider_(model_->spec.mesh, reachable_triangles(*model_)) {
  const double L = model_->length_scale;
  auto nonneg = [](double v, const char* field, const char* unit) {
    if (!std::isfinite(v) || v < 0.0) throw Error(std::string(field) + ": must be finite and >= 0 (" + unit + "), got " + error_number(v));
  };
  nonneg(options.damping_time, "bullet_organ.damping_time", "s");
  nonneg(options.contact_margin, "bullet_organ.contact_margin", "m");
  nonneg(options.grasp_margin, "bullet_organ.grasp_margin", "m");
  nonneg(options.shadow_tolerance, "bullet_organ.shadow_tolerance", "float ulps");
  if (options.max_newton_iterations < 1)
    throw Error("bullet_organ.max_newton_iterations: must be >= 1, got " + std::to_string(options.max_newton_iterations));
  if (!(options.newton_tolerance > 0.0) || !std::isfinite(options.newton_tolerance))
    throw Error("bullet_organ.newton_tolerance: must be finite and > 0, got " + error_number(options.newton_tolerance));
  if (options_.contact_margin == 0.0) options_.contact_margin = 0.02 * L;
  if (options_.grasp_margin == 0.0) options_.grasp_margin = 0.02 * L;
  options_.state = state_.options;
  collider_.update(state_.displacement);

  action_ = std::make_unique<Action>(this);
  world_->addAction(action_.get());
  std::lock_guard<std::mutex> lock(registry_mutex());
  auto [it, inserted] = registry().try_emplace(world_);
  if (inserted || PreTickAccess::get(world_) != &world_pre_tick) {
    btInternalTickCallback current = PreTickAccess::get(world_);
    if (current != &world_pre_tick) it->second.previous = current;
    // Keep the user's world info: their post-tick callback reads it too.
    world_->setInternalTickCallback(&world_pre_tick, world_->getWorldUserInfo(), true);
  }
  it->second.organs.push_back(this);
}

BulletOrgan::~BulletOrgan() {
  for (auto& in : instruments_)
    if (in->pending) {
      in->body->applyCentralForce(-in->applied_force_bt);
      in->body->applyTorque(-in->applied_torque_bt);
    }
  world_->removeAction(action_.get());
  std::lock_guard<std::mutex> lock(registry_mutex());
  auto it = registry().find(world_);
  if (it == registry().end()) return;
  auto& organs = it->second.organs;
  organs.erase(std::remove(organs.begin(), organs.end(), this), organs.end());
  if (organs.empty() && PreTickAccess::get(world_) == &world_pre_tick) {
    world_->setInternalTickCallback(it->second.previous, world_->getWorldUserInfo(), true);
    registry().erase(it);
  }
}

void BulletOrgan::check_index(int i) const {
  if (i < 0 || i >= instrument_count())
    throw Error("bullet_organ.instrument: index " + std::to_string(i) + " out of range [0, " +
                std::to_string(instrument_count()) + ")");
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
    if (!loadable(*model_, v)) continue;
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
  for (const VertexContact& c : collider_.find_contacts(in.geometry, pose, options_.grasp_margin)) {
    if (c.distance > options_.grasp_margin || !loadable(*model_, c.vertex)) continue;
    in.hold(c.vertex, inv * Eigen::Vector3d(x.row(c.vertex).transpose()), inv.linear() * c.normal);
    ++n;
  }
  return n;
}

void BulletOrgan::release(int i) {
  check_index(i);
  Instrument& in = *instruments_[i];
  for (auto it = in.anchors.begin(); it != in.anchors.end();)
    it = it->second.grasped ? in.anchors.erase(it) : std::next(it);
}

void BulletOrgan::enable_haptics(int i) {
  check_index(i);
  instruments_[i]->haptics = true;
}

std::shared_ptr<const HapticSnapshot> BulletOrgan::haptic_snapshot(int i) const {
  check_index(i);
  const Instrument& in = *instruments_[i];
  if (!in.haptics)
    throw Error("bullet_organ.haptic_force: instrument " + std::to_string(i) + " has no haptics (enable_haptics)");
  std::lock_guard<std::mutex> lock(haptic_mutex_);
  return in.haptic;
}

Eigen::Vector3d BulletOrgan::haptic_force(int i, const Pose& pose, Eigen::Vector3d* torque) const {
  const std::shared_ptr<const HapticSnapshot> snap = haptic_snapshot(i);
  if (!snap) {
    if (torque) torque->setZero();
    return Eigen::Vector3d::Zero();
  }
  return organbem::haptic_force(*snap, pose, torque);
}

Eigen::Vector3d BulletOrgan::force(int i) const {
  check_index(i);
  return instruments_[i]->force;
}
Eigen::Vector3d BulletOrgan::torque(int i) const {
  check_index(i);
  return instruments_[i]->torque;
}
Eigen::Vector3d BulletOrgan::applied_force(int i) const {
  check_index(i);
  return instruments_[i]->applied;
}
int BulletOrgan::contact_vertices(int i) const {
  check_index(i);
  return instruments_[i]->active;
}
int BulletOrgan::anchored_vertices(int i) const {
  check_index(i);
  return static_cast<int>(instruments_[i]->anchors.size());
}
Eigen::Vector3d BulletOrgan::organ_side_position(int i) const {
  check_index(i);
  return instruments_[i]->organ_position;
}
btRigidBody* BulletOrgan::body(int i) const {
  check_index(i);
  return instruments_[i]->body;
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
    for (const auto& [v, a] : in.anchors) {
      ContactConstraint c;
      c.vertex = v;
      c.tool = static_cast<int>(t);
      c.kind = ContactKind::kStick;
      c.target = pose * a.point - rest.row(v).transpose();
      c.normal = pose.linear() * a.normal;
      out.push_back(c);
    }
    for (const VertexContact& vc : collider_.find_contacts(in.geometry, pose, options_.contact_margin)) {
      if (vc.distance > options_.contact_margin || in.anchors.count(vc.vertex) || !loadable(model, vc.vertex)) continue;
      ContactConstraint c;
      c.vertex = vc.vertex;
      c.tool = static_cast<int>(t);
      // rest + u is inside by -distance along the normal: rest + (u - distance n) is the tool-surface point.
      c.target = u.row(vc.vertex).transpose() - vc.distance * vc.normal;
      c.normal = vc.normal;
      if (in.contact == InstrumentContact::kStick && vc.distance < 0.0) {
        c.kind = ContactKind::kStick;
        if (new_anchors) (*new_anchors)[t].emplace_back(vc.vertex, vc.normal);
      }
      out.push_back(c);
    }
  }
  // One constraint per vertex (two tools on one vertex): the first wins, a stick one over frictionless ones.
  std::vector<ContactConstraint> unique;
  unique.reserve(out.size());
  std::map<int, size_t> slot;
  for (const ContactConstraint& c : out) {
    auto [it, inserted] = slot.try_emplace(c.vertex, unique.size());
    if (inserted) {
      unique.push_back(c);
    } else if (c.kind == ContactKind::kStick && unique[it->second].kind != ContactKind::kStick) {
      unique[it->second] = c;
    }
  }
  return unique;
}

void BulletOrgan::pre_tick(double h) {
  if (!(h > 0.0) || !std::isfinite(h)) return;
  ++stats_.substeps;
  const OrganModel& model = *model_;
  const size_t nt = instruments_.size();
  const double tau = options_.damping_time;
  const double lead = 1.0 + tau / h;  // dy/dx1
  const btScalar eps = std::numeric_limits<btScalar>::epsilon();

  // Poses: kinematic ones as Bullet holds them; dynamic ones get the predicted rotation and a solved translation.
  std::vector<Pose> poses(nt);
  struct Dyn {
    int t;
    double mass, big_m;
    Eigen::Vector3d x0, v0, b, x1;
    Eigen::Matrix3d lam;  // Bullet's linear factor: locked axes get no force (b is already factored by Bullet)
  };
  std::vector<Dyn> dyn;
  for (size_t t = 0; t < nt; ++t) {
    Instrument& in = *instruments_[t];
    const btTransform& wt = in.body->getWorldTransform();
    if (!in.dynamic) {
      poses[t] = current_pose(static_cast<int>(t));
      continue;
    }
    btTransform predicted;
    btTransformUtil::integrateTransform(wt, in.body->getLinearVelocity(), in.body->getAngularVelocity(),
                                        static_cast<btScalar>(h), predicted);
    poses[t] = pose_from_bullet(predicted);
    Dyn d;
    d.t = static_cast<int>(t);
    d.mass = 1.0 / double(in.body->getInvMass());
    d.big_m = d.mass / (h * h);
    const Eigen::Vector3d xb = from_bt(wt.getOrigin());
    d.v0 = from_bt(in.body->getLinearVelocity());
    d.x0 = xb;
    if (in.have_shadow) {  // Bullet advanced x by shadow_h * v (its integrated velocity) from our double start
      const Eigen::Vector3d xs = in.shadow_x0 + in.shadow_h * d.v0;
      const double mag = std::max({xb.cwiseAbs().maxCoeff(), xs.cwiseAbs().maxCoeff(),
                                   (in.shadow_h * d.v0).cwiseAbs().maxCoeff()});
      if ((xs - xb).cwiseAbs().maxCoeff() <= options_.shadow_tolerance * double(eps) * mag) {
        d.x0 = xs;
      } else {
        ++stats_.shadow_resyncs;
        in.have_last = false;
      }
    }
    d.b = from_bt(in.body->getTotalForce());
    d.lam = from_bt(in.body->getLinearFactor()).asDiagonal();
    // First guess: the linear model of the last solve (exact at rest), else free flight.
    Eigen::Matrix3d j = d.big_m * Eigen::Matrix3d::Identity();
    Eigen::Vector3d rhs = d.big_m * (d.x0 + h * d.v0) + d.b;
    if (in.have_last) {
      j += lead * d.lam * in.last_k;
      rhs += d.lam * (in.last_force + in.last_k * (in.last_y + (tau / h) * d.x0));
    }
    d.x1 = j.partialPivLu().solve(rhs);
    if (!d.x1.allFinite()) d.x1 = d.x0 + h * d.v0 + d.b / d.big_m;
    dyn.push_back(d);
  }
  auto y_of = [&](const Dyn& d) -> Eigen::Vector3d { return lead * d.x1 - (tau / h) * d.x0; };

  // One organ substep in phases: every Newton evaluation replaces the contacts and solves only the small system and
  // the forces (evaluate_step); the commit writes the state from the last evaluation, at the final poses.
  StepContext ctx = prepare_step(model, state_, h);
  std::vector<std::vector<std::pair<int, Eigen::Vector3d>>> new_anchors;
  std::vector<Pose> evaluated_poses;
  double collision_seconds = 0.0;
  using Clock = std::chrono::steady_clock;
  auto query = [&]() {  // constraints at `poses`: one FCL query per instrument
    const auto t0 = Clock::now();
    const std::vector<ContactConstraint> cons = build_constraints(poses, &new_anchors);
    collision_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    state_.contacts = cons;
    set_step_contacts(model, state_, ctx, cons);
    evaluated_poses = poses;
  };

  // Contact force of every instrument at the poses, and -dF/dy of the dynamic ones when `with_k`.
  std::vector<Eigen::Vector3d> f(nt);
  std::vector<Eigen::Matrix3d> k(nt, Eigen::Matrix3d::Zero());
  const auto t_coupling = Clock::now();
  auto evaluate_at = [&](bool with_k) {
    if (!with_k || evaluated_poses.size() != nt) {
      ++stats_.newton_iterations;
      query();
      evaluate_step(model, state_, ctx);
      for (size_t t = 0; t < nt; ++t) f[t] = t < ctx.force.size() ? ctx.force[t] : Eigen::Vector3d::Zero();
    }
    if (!with_k) return;
    for (const Dyn& d : dyn) k[d.t] = step_stiffness(state_, d.t);  // from the factor of the last evaluation
  };

  bool fresh_k = false;
  if (!dyn.empty()) {
    auto residual = [&](const Dyn& d) -> Eigen::Vector3d {
      return d.big_m * (d.x1 - d.x0 - h * d.v0) - d.b - d.lam * f[d.t];
    };
    auto scale_of = [&](const Dyn& d) {
      return d.b.norm() + f[d.t].norm() + d.big_m * (d.x1 - d.x0 - h * d.v0).norm() + 1e-300;
    };
    // Safeguard for one dynamic instrument: Newton from the contact side can land just outside the contact (the
    // equilibrium penetration of a light probe on a stiff organ is far below the linearisation error), where K = 0
    // sends it back to free flight: a cycle. Once an iterate with contact (a) and one without (b) are known, the
    // root is bracketed on the segment a-b (g is monotone: J = m/h^2 + (1 + tau/h) K is positive definite) and
    // found by the Illinois variant of regula falsi on phi(s) = (b - a) . g(a + s (b - a)).
    const bool single = dyn.size() == 1;
    bool have_a = false, bracket = false;
    Eigen::Vector3d xa = Eigen::Vector3d::Zero(), xb = Eigen::Vector3d::Zero(), dir = Eigen::Vector3d::Zero();
    double phi_a = 0, phi_b = 0, s_a = 0, s_b = 1;
    int side = 0;
    bool converged = false;
    for (int it = 0; it < options_.max_newton_iterations; ++it) {
      for (const Dyn& d : dyn) poses[d.t].translation() = y_of(d);
      evaluate_at(false);
      fresh_k = false;
      converged = true;
      for (const Dyn& d : dyn)
        if (!(residual(d).norm() <= options_.newton_tolerance * scale_of(d))) converged = false;
      if (converged || it + 1 == options_.max_newton_iterations) break;
      if (single) {
        Dyn& d = dyn[0];
        const bool contact = f[d.t].squaredNorm() > 0.0;
        if (bracket) {
          const double phi = dir.dot(residual(d));
          const double s_now = (d.x1 - xa).dot(dir) / dir.squaredNorm();
          if (std::abs(phi) <= options_.newton_tolerance * scale_of(d) * dir.norm()) {
            converged = true;
            break;
          }
          if (phi < 0) {
            s_a = s_now, phi_a = phi;
            if (side == -1) phi_b *= 0.5;
            side = -1;
          } else {
            s_b = s_now, phi_b = phi;
            if (side == 1) phi_a *= 0.5;
            side = 1;
          }
          const double s_new = s_a - phi_a * (s_b - s_a) / (phi_b - phi_a);
          d.x1 = xa + s_new * dir;
          continue;
        }
        if (!contact && have_a) {  // bracketed
          xb = d.x1;
          dir = xb - xa;
          phi_b = dir.dot(residual(d));
          s_a = 0, s_b = 1, side = 0;
          bracket = dir.squaredNorm() > 0 && phi_a < 0 && phi_b > 0;
          if (bracket) {
            d.x1 = xa + (phi_a / (phi_a - phi_b)) * dir;
            continue;
          }
        }
        if (contact) {
          xa = d.x1;
          have_a = true;
        }
      }
      evaluate_at(true);  // same poses: f unchanged, k at them
      fresh_k = true;
      for (Dyn& d : dyn) {
        const Eigen::Vector3d g = residual(d);
        const Eigen::Matrix3d j = d.big_m * Eigen::Matrix3d::Identity() + lead * d.lam * k[d.t];
        const Eigen::Vector3d dx = j.partialPivLu().solve(g);
        if (dx.allFinite()) d.x1 -= dx;
      }
      if (single && have_a) {
        // phi_a along the direction of the step just taken (the bracket direction if the new point loses contact)
        const Dyn& d = dyn[0];
        const Eigen::Vector3d dx = d.x1 - xa;
        Eigen::Vector3d ga = d.big_m * (xa - d.x0 - h * d.v0) - d.b - d.lam * f[d.t];
        phi_a = dx.dot(ga);
      }
    }
    if (!converged) ++stats_.newton_not_converged;
    for (const Dyn& d : dyn) poses[d.t].translation() = y_of(d);
  }

  stats_.last.coupling = dyn.empty() ? 0.0 : std::chrono::duration<double>(Clock::now() - t_coupling).count();

  // Commit at the final poses: the last evaluation when it was taken there (always, for dynamic instruments),
  // else (kinematic instruments only) the one query and evaluation of this substep.
  bool same = evaluated_poses.size() == nt;
  for (size_t t = 0; same && t < nt; ++t) same = evaluated_poses[t].matrix() == poses[t].matrix();
  if (!same) query();
  state_.tool_centers.assign(nt, Eigen::Vector3d::Zero());
  for (size_t t = 0; t < nt; ++t) state_.tool_centers[t] = poses[t].translation();
  commit_step(model, state_, ctx);
  stats_.last.constraint_solve = state_.last_step_times.constraint_solve;
  stats_.last.surface_update = state_.last_step_times.surface_update;
  // Haptic snapshots of the enabled instruments: the committed contact set with its rigid-motion response.
  for (size_t t = 0; t < nt; ++t) {
    Instrument& in = *instruments_[t];
    if (!in.haptics) continue;
    auto snap = std::make_shared<HapticSnapshot>();
    snap->pose = poses[t];
    const std::vector<ContactConstraint>& sc = state_.solved_contacts;
    if (!sc.empty() && state_.contact.active.size() == sc.size()) {
      Eigen::MatrixX3d points(static_cast<Eigen::Index>(sc.size()), 3);
      for (size_t c = 0; c < sc.size(); ++c)  // the tool-surface point: rest + total target
        points.row(static_cast<Eigen::Index>(c)) = model.spec.mesh.vertices.row(sc[c].vertex) + sc[c].target.transpose() +
                                                   state_.restoring_displacement.row(sc[c].vertex);
      *snap = state_.solver.haptic_snapshot(static_cast<int>(t), sc, state_.contact, points, poses[t]);
    }
    snap->time = state_.time;
    std::lock_guard<std::mutex> lock(haptic_mutex_);
    in.haptic = std::move(snap);
  }
  const auto t_refit = Clock::now();
  collider_.update(state_.displacement);
  stats_.last.collision = collision_seconds + std::chrono::duration<double>(Clock::now() - t_refit).count();
  if (!dyn.empty()) stats_.last.coupling = std::max(0.0, stats_.last.coupling - collision_seconds);

  for (size_t t = 0; t < nt; ++t) {
    Instrument& in = *instruments_[t];
    in.force = t < state_.tool_force.size() ? state_.tool_force[t] : Eigen::Vector3d::Zero();
    in.torque = t < state_.tool_torque.size() ? state_.tool_torque[t] : Eigen::Vector3d::Zero();
    if (!in.force.allFinite() || !in.torque.allFinite()) {
      in.force.setZero();
      in.torque.setZero();
    }
    in.organ_position = poses[t].translation();
    in.active = 0;
    const Pose inv = poses[t].inverse(Eigen::Isometry);
    for (const auto& [v, n] : new_anchors[t]) {
      Instrument::Anchor a;
      a.point = inv * (model.spec.mesh.vertices.row(v).transpose() + state_.displacement.row(v).transpose());
      a.normal = inv.linear() * n;
      in.anchors.emplace(v, a);
    }
  }
  // Active constraints per instrument; stick anchors whose traction pulls on the tool are let go.
  for (size_t i = 0; i < state_.solved_contacts.size(); ++i) {
    const ContactConstraint& c = state_.solved_contacts[i];
    if (c.tool < 0 || c.tool >= int(nt)) continue;
    Instrument& in = *instruments_[c.tool];
    const bool active = i < state_.contact.active.size() && state_.contact.active[i];
    if (active) ++in.active;
    auto a = in.anchors.find(c.vertex);
    if (a == in.anchors.end() || a->second.grasped) continue;
    const Eigen::Vector3d n = poses[c.tool].linear() * a->second.normal;
    if (!active || (i < size_t(state_.contact.traction.rows()) && state_.contact.traction.row(i).dot(n) < 0.0))
      in.anchors.erase(a);
  }
  // Anchors whose vertex the step dropped (e.g. a vertex both tools claimed) are let go too.
  for (auto& inp : instruments_)
    for (auto it = inp->anchors.begin(); it != inp->anchors.end();) {
      const int v = it->first;
      const bool kept = std::any_of(state_.solved_contacts.begin(), state_.solved_contacts.end(),
                                    [&](const ContactConstraint& c) {
                                      return c.vertex == v && instruments_[c.tool].get() == inp.get();
                                    });
      it = kept ? std::next(it) : inp->anchors.erase(it);
    }

  for (Dyn& d : dyn) {
    Instrument& in = *instruments_[d.t];
    in.applied = in.force;
    in.applied_force_bt = to_bt(in.force);
    in.applied_torque_bt = to_bt(in.torque);
    in.body->applyCentralForce(in.applied_force_bt);
    in.body->applyTorque(in.applied_torque_bt);
    in.pending = true;
    in.have_shadow = true;
    in.shadow_x0 = d.x0;
    in.shadow_h = h;
    // Linear model for the next substep's first guess: the force at y, and the freshest stiffness.
    in.have_last = true;
    in.last_force = in.force;
    in.last_y = poses[d.t].translation();
    if (fresh_k) in.last_k = k[d.t];
    else if (in.force.isZero(0.0)) in.last_k.setZero();
  }
}

void BulletOrgan::post_integrate() {
  for (auto& in : instruments_) {
    if (!in->pending) continue;
    in->body->applyCentralForce(-in->applied_force_bt);
    in->body->applyTorque(-in->applied_torque_bt);
    in->pending = false;
  }
}

}  // namespace organbem
