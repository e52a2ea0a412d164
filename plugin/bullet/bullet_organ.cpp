// BulletOrgan: organ <-> btRigidBody instruments in a btDiscreteDynamicsWorld (include/organbem/bullet_organ.hpp).
// This file: construction, the substep (pre_tick: poses, implicit coupling, organ step phases, outputs) and haptics.
// The world hook is world_hook.cpp, the instruments and their constraints bullet_instruments.cpp, the coupling's
// Newton iteration the pure function solve_implicit_coupling (plugin/core/implicit_coupling.cpp).
#include "organbem/bullet_organ.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>
#include <utility>

#include <BulletDynamics/Dynamics/btActionInterface.h>
#include <BulletDynamics/Dynamics/btDiscreteDynamicsWorld.h>
#include <BulletCollision/CollisionShapes/btCollisionShape.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <LinearMath/btTransformUtil.h>

#include "instrument.hpp"
#include "organbem/bullet_shapes.hpp"
#include "organbem/error.hpp"
#include "organbem/implicit_coupling.hpp"
#include "world_hook.hpp"

namespace organbem {

using detail::from_bt;
using detail::to_bt;

namespace {

btDiscreteDynamicsWorld* require_world(btDiscreteDynamicsWorld* w) {
  if (!w) throw Error("bullet_organ.world: must not be null");
  return w;
}
std::shared_ptr<const OrganModel> require_model(std::shared_ptr<const OrganModel> m) {
  if (!m) throw Error("bullet_organ.model: must not be null");
  return m;
}

// The triangles with a loadable corner: only their vertices can carry a contact, so the collider covers (and refits)
// just them: a scene pays for the surface its tools can reach.
std::vector<char> collider_triangles(const OrganModel& model) {
  std::vector<char> covered = model.reachable.triangles;
  if (std::none_of(covered.begin(), covered.end(), [](char c) { return c != 0; }))
    covered.assign(covered.size(), 1);  // nothing loadable: keep the whole surface (no contact can form)
  return covered;
}

// True if the segment p0-p1 crosses a triangle of the surface (vertex positions x): Moller-Trumbore on the triangles
// whose bounding box meets the segment's. O(triangles); pre_tick calls it only for an instrument that moved more than
// the contact margin in a substep without touching.
bool segment_crosses_surface(const Vertices& x, const Triangles& tri, const Eigen::Vector3d& p0,
                             const Eigen::Vector3d& p1) {
  const Eigen::Vector3d lo = p0.cwiseMin(p1), hi = p0.cwiseMax(p1), d = p1 - p0;
  for (Eigen::Index f = 0; f < tri.rows(); ++f) {
    const Eigen::Vector3d a = x.row(tri(f, 0)), b = x.row(tri(f, 1)), c = x.row(tri(f, 2));
    if ((a.cwiseMax(b).cwiseMax(c).array() < lo.array()).any() || (a.cwiseMin(b).cwiseMin(c).array() > hi.array()).any())
      continue;
    const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = d.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-300) continue;
    const Eigen::Vector3d tv = p0 - a;
    const double u = tv.dot(pv) / det;
    if (u < 0.0 || u > 1.0) continue;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = d.dot(qv) / det, s = e2.dot(qv) / det;
    if (v >= 0.0 && u + v <= 1.0 && s >= 0.0 && s <= 1.0) return true;
  }
  return false;
}

// The tool-surface point of every constraint (#c by 3, m): rest position + target + the restoring part `ur` (the
// targets are relative to it; empty: none), interpolated over the corners for a face contact.
Eigen::MatrixX3d surface_points(const OrganModel& model, const std::vector<ContactConstraint>& sc, const Vertices& ur) {
  Eigen::MatrixX3d points(static_cast<Eigen::Index>(sc.size()), 3);
  for (size_t c = 0; c < sc.size(); ++c)
    points.row(static_cast<Eigen::Index>(c)) = constraint_surface_point(sc[c], model.spec.mesh.vertices, ur).transpose();
  return points;
}

// The tangent of a Coulomb solution as constraints (for the coupling's stiffness): sticking vertices as kStick,
// sliding ones as kFrictionless. Forward differences would need a step far below the penetration, which a light tool
// on a stiff organ does not have; the tangent does not. A sliding vertex keeps only its normal constraint (its
// tangential traction mu p turning with p is left out: Newton converges linearly there, to the same root).
std::vector<ContactConstraint> coulomb_tangent(const std::vector<ContactConstraint>& sc, const ContactSolution& sol) {
  std::vector<ContactConstraint> tangent = sc;
  for (size_t c = 0; c < tangent.size(); ++c)
    if (tangent[c].kind == ContactKind::kCoulomb)
      tangent[c].kind = c < sol.sliding.size() && sol.sliding[c] ? ContactKind::kFrictionless : ContactKind::kStick;
  return tangent;
}

// The rotation matrix of a rotation vector (rad).
Eigen::Matrix3d rotation_of(const Eigen::Vector3d& theta) {
  const double angle = theta.norm();
  return angle > 0.0 ? Eigen::AngleAxisd(angle, theta / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

}  // namespace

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
      collider_(model_->spec.mesh, collider_triangles(*model_)) {
  const double L = model_->length_scale;
  auto nonneg = [](double v, const char* field, const char* unit) {
    if (!std::isfinite(v) || v < 0.0) throw Error(std::string(field) + ": must be finite and >= 0 (" + unit + "), got " + error_number(v));
  };
  nonneg(options.damping_time, "bullet_organ.damping_time", "s");
  if (options.contact_margin) nonneg(*options.contact_margin, "bullet_organ.contact_margin", "m");
  if (options.grasp_margin) nonneg(*options.grasp_margin, "bullet_organ.grasp_margin", "m");
  nonneg(options.shadow_tolerance, "bullet_organ.shadow_tolerance", "float ulps");
  if (options.max_newton_iterations < 1)
    throw Error("bullet_organ.max_newton_iterations: must be >= 1, got " + std::to_string(options.max_newton_iterations));
  if (!(options.newton_tolerance > 0.0) || !std::isfinite(options.newton_tolerance))
    throw Error("bullet_organ.newton_tolerance: must be finite and > 0, got " + error_number(options.newton_tolerance));
  if (!options_.contact_margin) options_.contact_margin = 0.02 * L;
  if (!options_.grasp_margin) options_.grasp_margin = 0.02 * L;
  options_.state = state_.options;
  collider_.update(state_.displacement);
  const Vertices& rest = model_->spec.mesh.vertices;
  if (rest.rows()) {
    const Eigen::Vector3d lo = rest.colwise().minCoeff(), hi = rest.colwise().maxCoeff();
    centre_ = 0.5 * (lo + hi);
    range_ = 100.0 * std::max((hi - lo).norm(), L);
  }

  action_ = std::make_unique<Action>(this);
  world_->addAction(action_.get());
  detail::attach_to_world(world_, this);
}

BulletOrgan::~BulletOrgan() {
  for (auto& in : instruments_)
    if (in->pending) {
      in->body->applyCentralForce(-in->applied_force_bt);
      in->body->applyTorque(-in->applied_torque_bt);
    }
  world_->removeAction(action_.get());
  detail::detach_from_world(world_, this);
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

const OrganState& BulletOrgan::state() const {
  refresh_surface(*model_, state_);
  return state_;
}

HapticSnapshot BulletOrgan::coulomb_haptic_snapshot(int tool, const Pose& pose, const std::vector<ContactConstraint>& sc,
                                                   const ContactSolution& sol, const Eigen::MatrixX3d& points,
                                                   const Eigen::Vector3d& force) {
  // The friction solve has no factor: d traction / d [dy; dtheta] by forward differences, with a solver of its own
  // (state_.solver's warm start, hence the physics, stays as it is). A rigid tool motion moves every constraint target
  // of the tool rigidly (the Coulomb anchor and the gap together; a frictionless gap along its normal). 7 solves.
  const OrganModel& model = *model_;
  const Eigen::VectorXd& hat = state_.solver.hat_areas();
  const Eigen::Vector3d centre = pose.translation();
  HapticSnapshot snap;
  snap.pose = pose;
  snap.force = force;
  if (points.rows() != static_cast<Eigen::Index>(sc.size())) return snap;
  std::vector<Eigen::Vector3d> point(sc.size());
  for (size_t c = 0; c < sc.size(); ++c) point[c] = points.row(static_cast<Eigen::Index>(c)).transpose();
  const double eps_y = 1e-6 * model.length_scale, eps_r = 1e-6;
  auto solve_shifted = [&](const Eigen::Matrix<double, 6, 1>& twist) {
    std::vector<ContactConstraint> moved = sc;
    for (size_t c = 0; c < moved.size(); ++c) {
      if (moved[c].tool != tool) continue;
      const Eigen::Vector3d d = twist.head<3>() + twist.tail<3>().cross(point[c] - centre);
      moved[c].target += moved[c].kind == ContactKind::kFrictionless ? Eigen::Vector3d(moved[c].normal.normalized() *
                                                                                         moved[c].normal.normalized().dot(d))
                                                                      : d;
    }
    return haptic_solver_.solve(model, moved, model.basis.prescribed_response, state_.options.max_contact_iterations,
                                false);
  };
  const ContactSolution base = solve_shifted(Eigen::Matrix<double, 6, 1>::Zero());
  std::vector<ContactSolution> shifted;
  for (int k = 0; k < 6; ++k) {
    Eigen::Matrix<double, 6, 1> twist = Eigen::Matrix<double, 6, 1>::Zero();
    twist[k] = k < 3 ? eps_y : eps_r;
    shifted.push_back(solve_shifted(twist));
  }
  for (size_t c = 0; c < sc.size(); ++c) {
    if (sc[c].tool != tool || c >= sol.active.size() || !sol.active[c] || !(constraint_area(sc[c], hat) > 0.0)) continue;
    HapticContact h;
    h.stick = sc[c].kind == ContactKind::kStick;
    h.mu = sc[c].kind == ContactKind::kCoulomb ? sc[c].mu : -1.0;
    h.normal = sc[c].normal.normalized();
    h.point = point[c];
    h.weight = constraint_area(sc[c], hat);
    h.traction = sol.traction.row(static_cast<Eigen::Index>(c)).transpose();
    bool ok = c < size_t(base.traction.rows());
    for (int k = 0; k < 6 && ok; ++k) {
      ok = c < size_t(shifted[k].traction.rows());
      if (ok)
        h.dtraction.col(k) = (shifted[k].traction.row(static_cast<Eigen::Index>(c)) -
                              base.traction.row(static_cast<Eigen::Index>(c))).transpose() / (k < 3 ? eps_y : eps_r);
    }
    if (!ok || !h.dtraction.allFinite()) h.dtraction.setZero();
    snap.contacts.push_back(h);
  }
  return snap;
}

void BulletOrgan::pre_tick(double h) {
  if (!(h > 0.0) || !std::isfinite(h)) {
    ++stats_.warnings.bad_substeps;
    return;
  }
  ++stats_.substeps;
  const OrganModel& model = *model_;
  const size_t nt = instruments_.size();
  const btScalar eps = std::numeric_limits<btScalar>::epsilon();

  // Poses: kinematic ones as Bullet holds them; dynamic ones get the predicted rotation and a solved translation.
  std::vector<Pose> poses(nt);
  std::vector<int> dyn;            // instrument of each coupled body
  std::vector<CoupledBody> bodies;
  std::vector<Eigen::Matrix3d> start_rotation(nt, Eigen::Matrix3d::Identity());  // dynamic: R0 of the substep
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
    CoupledBody d;
    d.mass = 1.0 / double(in.body->getInvMass());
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
    d.linear_factor = from_bt(in.body->getLinearFactor()).asDiagonal();  // b is already factored by Bullet
    // Organs after this one on the world: their last substep's load on the body stands in for this one's.
    Eigen::Vector3d later_force, later_torque;
    const bool later = detail::later_organs_load(world_, this, in.body, later_force, later_torque);
    if (later) d.b += d.linear_factor * later_force;
    d.have_last = in.have_last;
    d.last_force = in.last_force;
    d.last_y = in.last_y;
    // Free in rotation (some angular factor, finite inertia): the rotation is solved with the translation, from
    // Bullet's orientation at the start of the substep; else it is the predicted one and the torque explicit.
    const Eigen::Vector3d af = from_bt(in.body->getAngularFactor());
    const btMatrix3x3& wi = in.body->getInvInertiaTensorWorld();
    Eigen::Matrix3d inv_inertia;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) inv_inertia(r, c) = double(wi[r][c]);
    if (af.cwiseAbs().maxCoeff() > 0.0 && inv_inertia.allFinite() && inv_inertia.determinant() > 0.0) {
      d.rotates = true;
      d.inverse_inertia = inv_inertia;
      d.w0 = from_bt(in.body->getAngularVelocity());
      d.torque_b = from_bt(in.body->getTotalTorque());  // already factored by Bullet, as b
      d.angular_factor = af.asDiagonal();
      if (later) d.torque_b += d.angular_factor * later_torque;
      d.last_torque = in.last_torque;
      btVector3 centre;
      btScalar radius = 0;
      in.body->getCollisionShape()->getBoundingSphere(centre, radius);
      d.radius = double(radius) + double(centre.length());
      poses[t].linear() = pose_from_bullet(wt).linear();
    }
    start_rotation[t] = poses[t].linear();
    dyn.push_back(static_cast<int>(t));
    bodies.push_back(d);
  }

  // Instruments with a non-finite pose or far away get no contact this substep (counted); where each one was.
  out_of_range_.assign(nt, 0);
  std::vector<Eigen::Vector3d> previous(nt);
  for (size_t t = 0; t < nt; ++t) {
    previous[t] = instruments_[t]->organ_position;
    if (!poses[t].matrix().allFinite() || !((poses[t].translation() - centre_).norm() <= range_)) {
      out_of_range_[t] = 1;
      ++stats_.warnings.tool_out_of_range;
    }
  }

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

  const auto t_coupling = Clock::now();
  CouplingResult cr;
  if (!dyn.empty()) {
    CouplingOptions co;
    co.h = h;
    co.damping_time = options_.damping_time;
    co.max_iterations = options_.max_newton_iterations;
    co.tolerance = options_.newton_tolerance;
    const bool any_rotates = std::any_of(bodies.begin(), bodies.end(), [](const CoupledBody& b) { return b.rotates; });
    auto forces = [&](const std::vector<Eigen::Vector3d>& y, const std::vector<Eigen::Vector3d>& theta,
                      std::vector<Eigen::Vector3d>& f, std::vector<Eigen::Vector3d>& torque) {
      for (size_t i = 0; i < dyn.size(); ++i) {
        poses[dyn[i]].translation() = y[i];
        if (bodies[i].rotates) {
          poses[dyn[i]].linear() = rotation_of(theta[i]) * start_rotation[dyn[i]];
        }
      }
      ++stats_.newton_iterations;
      query();
      if (any_rotates) {  // torques about the centres the bodies turn about
        ctx.centers.assign(nt, Eigen::Vector3d::Zero());
        for (size_t t = 0; t < nt; ++t) ctx.centers[t] = poses[t].translation();
      }
      evaluate_step(model, state_, ctx);
      for (size_t i = 0; i < dyn.size(); ++i) {
        f[i] = size_t(dyn[i]) < ctx.force.size() ? ctx.force[dyn[i]] : Eigen::Vector3d::Zero();
        torque[i] = size_t(dyn[i]) < ctx.torque.size() ? ctx.torque[dyn[i]] : Eigen::Vector3d::Zero();
      }
    };
    auto stiffness = [&](Eigen::MatrixXd& k) {  // from the factor of the last evaluation
      std::vector<char> friction(nt, 0);
      for (const ContactConstraint& c : ctx.contacts)
        if (c.kind == ContactKind::kCoulomb && c.tool >= 0 && c.tool < int(nt)) friction[c.tool] = 1;
      if (any_rotates) {
        // Every body's 6 x 6 block and the organ's coupling between bodies, from the rigid-motion response of the
        // evaluation's contacts (factor solves; for Coulomb contact, of its tangent: coulomb_tangent).
        if (ctx.contacts.empty() || ctx.solution.active.size() != ctx.contacts.size()) return;
        const Eigen::MatrixX3d points = surface_points(model, ctx.contacts, ctx.ur);
        std::vector<Eigen::Vector3d> centres(dyn.size());
        for (size_t i = 0; i < dyn.size(); ++i) centres[i] = poses[dyn[i]].translation();
        const bool coulomb = std::any_of(friction.begin(), friction.end(), [](char c) { return c != 0; });
        std::vector<ContactConstraint> tangent;
        if (coulomb) {
          tangent = coulomb_tangent(ctx.contacts, ctx.solution);
          haptic_solver_.solve(model, tangent, model.basis.prescribed_response, state_.options.max_contact_iterations,
                               false);
        }
        const Eigen::MatrixXd kk =
            coulomb ? haptic_solver_.rigid_motion_stiffness(tangent, ctx.solution, points, dyn, centres)
                    : state_.solver.rigid_motion_stiffness(ctx.contacts, ctx.solution, points, dyn, centres);
        if (kk.rows() == k.rows() && kk.cols() == k.cols() && kk.allFinite()) k = kk;
        return;
      }
      for (size_t i = 0; i < dyn.size(); ++i) {
        const int t = dyn[i];
        if (!friction[t]) {
          k.block<3, 3>(6 * i, 6 * i) = step_stiffness(state_, t);
          continue;
        }
        // Coulomb contact: the friction solve has no factor to differentiate, so -dF/dy by forward differences of
        // the evaluation (3 more contact solves; eps far below the penetration, far above the solve's 1e-10).
        const Eigen::Vector3d y = poses[t].translation();
        const Eigen::Vector3d f0 = size_t(t) < ctx.force.size() ? ctx.force[t] : Eigen::Vector3d::Zero();
        const double eps = 1e-7 * model.length_scale;
        Eigen::Matrix3d ki;
        for (int a = 0; a < 3; ++a) {
          poses[t].translation() = y + eps * Eigen::Vector3d::Unit(a);
          query();
          evaluate_step(model, state_, ctx);
          const Eigen::Vector3d fa = size_t(t) < ctx.force.size() ? ctx.force[t] : Eigen::Vector3d::Zero();
          ki.col(a) = -(fa - f0) / eps;
        }
        poses[t].translation() = y;
        k.block<3, 3>(6 * i, 6 * i) = ki.allFinite() ? ki : Eigen::Matrix3d::Zero();
      }
    };
    cr = solve_implicit_coupling(bodies, co, forces, stiffness);
    if (!cr.converged) ++stats_.newton_not_converged;
    for (size_t i = 0; i < dyn.size(); ++i) {
      poses[dyn[i]].translation() = cr.y[i];
      if (bodies[i].rotates) {
        poses[dyn[i]].linear() = rotation_of(cr.theta_c[i]) * start_rotation[dyn[i]];
      }
    }
  }

  stats_.last.coupling = dyn.empty() ? 0.0 : std::chrono::duration<double>(Clock::now() - t_coupling).count();

  // Commit at the final poses: the last evaluation when it was taken there (always, for dynamic instruments),
  // else (kinematic instruments only) the one query and evaluation of this substep.
  bool same = evaluated_poses.size() == nt;
  for (size_t t = 0; same && t < nt; ++t) same = evaluated_poses[t].matrix() == poses[t].matrix();
  if (!same) query();
  state_.tool_centers.assign(nt, Eigen::Vector3d::Zero());
  for (size_t t = 0; t < nt; ++t) state_.tool_centers[t] = poses[t].translation();
  Vertices ur_before;  // restoring part before the commit (energy check of dynamic instruments)
  if (!dyn.empty()) ur_before = state_.restoring_displacement;
  commit_step(model, state_, ctx);
  stats_.last.constraint_solve = state_.last_step_times.constraint_solve;
  stats_.last.surface_update = state_.last_step_times.surface_update;
  // Haptic snapshots of the enabled instruments: the committed contact set with its rigid-motion response.
  const bool any_haptics = std::any_of(instruments_.begin(), instruments_.end(), [](const auto& in) { return in->haptics; });
  const std::vector<ContactConstraint> sc = any_haptics ? solved_constraints(state_) : std::vector<ContactConstraint>{};
  const ContactSolution solution = any_haptics ? solved_solution(state_) : ContactSolution{};
  for (size_t t = 0; t < nt; ++t) {
    Instrument& in = *instruments_[t];
    if (!in.haptics) continue;
    auto snap = std::make_shared<HapticSnapshot>();
    snap->pose = poses[t];
    const bool coulomb = std::any_of(sc.begin(), sc.end(), [&](const ContactConstraint& c) {
      return c.tool == int(t) && c.kind == ContactKind::kCoulomb;
    });
    if (!sc.empty()) {
      const Eigen::MatrixX3d points = surface_points(model, sc, state_.restoring_displacement);
      *snap = coulomb ? coulomb_haptic_snapshot(static_cast<int>(t), poses[t], sc, solution, points,
                                                t < state_.tool_force.size() ? state_.tool_force[t]
                                                                             : Eigen::Vector3d::Zero())
                      : state_.solver.haptic_snapshot(static_cast<int>(t), sc, solution, points, poses[t]);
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
      ++stats_.warnings.nonfinite_forces;
      in.force.setZero();
      in.torque.setZero();
    }
    in.organ_position = poses[t].translation();
    in.active = 0;
    in.active_vertices = 0;
    in.face_triangles.clear();
    const Pose inv = poses[t].inverse(Eigen::Isometry);
    for (const auto& [v, n] : new_anchors[t]) {
      Instrument::Anchor a;
      a.point = inv * (model.spec.mesh.vertices.row(v).transpose() + state_.displacement.row(v).transpose());
      a.normal = inv.linear() * n;
      in.anchors.emplace(v, a);
    }
  }
  // Active constraints per instrument; stick anchors whose traction pulls on the tool are let go.
  for (const SolvedContact& r : state_.solved) {
    const ContactConstraint& c = r.constraint;
    if (c.tool < 0 || c.tool >= int(nt)) continue;
    Instrument& in = *instruments_[c.tool];
    const bool active = r.active;
    if (active) ++in.active;
    if (active && !is_face_contact(c)) ++in.active_vertices;
    if (active && is_face_contact(c)) in.face_triangles.push_back(c.face);
    auto a = in.anchors.find(c.vertex);
    if (a == in.anchors.end() || a->second.grasped) continue;
    const Eigen::Vector3d n = poses[c.tool].linear() * a->second.normal;
    if (!active || r.traction.dot(n) < 0.0)
      in.anchors.erase(a);
  }
  // Coulomb instruments: every active vertex is anchored at the tool point it reached (its target moved by the slip
  // when it slides: the history of Coulomb friction); a released one is let go.
  for (const SolvedContact& r : state_.solved) {
    const ContactConstraint& c = r.constraint;
    if (c.kind != ContactKind::kCoulomb || c.tool < 0 || c.tool >= int(nt)) continue;
    Instrument& in = *instruments_[c.tool];
    if (!r.active) {
      in.anchors.erase(c.vertex);
      continue;
    }
    Eigen::Vector3d slip = r.slip;
    if (!slip.allFinite()) slip.setZero();
    const Pose inv = poses[c.tool].inverse(Eigen::Isometry);
    Instrument::Anchor a;
    a.point = inv * (model.spec.mesh.vertices.row(c.vertex).transpose() + c.target + slip +
                     state_.restoring_displacement.row(c.vertex).transpose());
    a.normal = inv.linear() * c.normal.normalized();
    in.anchors[c.vertex] = a;
  }
  // Anchors whose vertex the step dropped (e.g. a vertex both tools claimed) are let go too.
  for (auto& inp : instruments_)
    for (auto it = inp->anchors.begin(); it != inp->anchors.end();) {
      const int v = it->first;
      const bool kept = std::any_of(state_.solved.begin(), state_.solved.end(), [&](const SolvedContact& r) {
        return r.constraint.vertex == v && instruments_[r.constraint.tool].get() == inp.get();
      });
      it = kept ? std::next(it) : inp->anchors.erase(it);
    }

  // Tunnelling: an instrument that moved more than the contact margin without touching, through the surface.
  for (size_t t = 0; t < nt; ++t) {
    const Eigen::Vector3d p1 = poses[t].translation();
    if (out_of_range_[t] || instruments_[t]->active > 0 || !previous[t].allFinite() ||
        !((p1 - previous[t]).norm() > *options_.contact_margin))
      continue;
    if (segment_crosses_surface(collider_.positions(), model.spec.mesh.triangles, previous[t], p1))
      ++stats_.warnings.tunnelling;
  }
  // Contact strain energy per instrument (Clapeyron: half the work of its tractions on the BEM displacement they made).
  std::vector<double> energy(nt, 0.0);
  {
    const Eigen::VectorXd& hat = state_.solver.hat_areas();
    for (const SolvedContact& r : state_.solved) {
      const ContactConstraint& c = r.constraint;
      const double area = constraint_area(c, hat);
      if (c.tool < 0 || c.tool >= int(nt) || !r.active || !(area > 0.0)) continue;
      const Eigen::Vector3d u =
          constraint_interpolate(c, state_.bem_displacement) - constraint_interpolate(c, state_.rest_displacement);
      energy[c.tool] += 0.5 * area * r.traction.dot(u);
    }
  }

  for (size_t i = 0; i < dyn.size(); ++i) {
    Instrument& in = *instruments_[dyn[i]];
    // A rotating body gets the torque its rotation was solved with (the last evaluation's, at the committed pose).
    if (bodies[i].rotates && i < cr.torque.size() && cr.torque[i].allFinite()) in.torque = cr.torque[i];
    in.applied = in.force;
    Eigen::Vector3d applied_torque = in.torque;
    // Energy: an elastic contact can give an instrument at most the strain energy it holds (backward Euler on a
    // passive force dissipates: KE1 - KE0 = W_ext + W_contact - m |dv|^2 / 2). Contact work (relative to the restoring
    // motion of the contact vertices) beyond that budget, by more than 1e-3 of the substep's external and kinetic
    // energy, is injected energy (a grasp let go on a stiff organ, a near-massless tool the coupling cannot resolve):
    // counted, and the force scaled down so that its work is the budget. The motion is the one Bullet integrates.
    const CoupledBody& d = bodies[i];
    const double hh = h * h;
    const Eigen::Vector3d dx = h * d.v0 + hh * (d.b + d.linear_factor * in.force) / d.mass;
    // The work relative to the surface: a restoring surface that carries the tool along does the work, not the
    // contact's strain energy.
    double surface_work = 0.0;  // the contact force's work through the restoring motion of its vertices
    {
      const Eigen::VectorXd& hat = state_.solver.hat_areas();
      for (const SolvedContact& r : state_.solved) {
        const ContactConstraint& c = r.constraint;
        const double area = constraint_area(c, hat);
        if (c.tool != dyn[i] || !r.active || !(area > 0.0) || ur_before.rows() != state_.restoring_displacement.rows())
          continue;
        const Eigen::Vector3d dur =
            constraint_interpolate(c, state_.restoring_displacement) - constraint_interpolate(c, ur_before);
        surface_work -= area * r.traction.dot(d.linear_factor * dur);
      }
    }
    const Eigen::Vector3d lf = d.linear_factor * in.force;
    double work = lf.dot(dx) - surface_work;
    const double e0 = in.contact_energy, e1 = energy[dyn[i]];
    const Eigen::Vector3d dx0 = h * d.v0 + hh * d.b / d.mass;  // the motion without the contact force
    double kinetic = 0.5 * d.mass * d.v0.squaredNorm(), external = std::abs(d.b.dot(dx0));
    // A rotating body: the same balance in its rotation, dtheta = h w0 + h^2 I^-1 (T_B + A T).
    const Eigen::Vector3d at = d.angular_factor * in.torque;
    const Eigen::Vector3d dth0 = h * d.w0 + hh * (d.inverse_inertia * d.torque_b);
    if (d.rotates) {
      work += at.dot(dth0 + hh * (d.inverse_inertia * at));
      Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
      bool invertible = false;
      d.inverse_inertia.computeInverseWithCheck(inertia, invertible);
      if (invertible) kinetic += 0.5 * d.w0.dot(inertia * d.w0);
      external += std::abs(d.torque_b.dot(dth0));
    }
    // A contact held since the last substep may give back the strain energy it held; one that formed in this substep
    // at most the energy the instrument brought into it (an elastic bounce), never more.
    const double budget = (in.had_contact ? e0 : kinetic + external) + 1e-3 * (external + kinetic) + 1e-300;
    bool limited = false;
    // No history (first substep, or the user moved the body): the energy the scene or user put in is not ours to judge.
    if (d.have_last && work > budget && std::isfinite(work)) {
      // Scale the contact force by alpha in [0, 1) so that its work is the budget: with dx(alpha) = dx0 + alpha h^2 L F
      // / m (dx0: the motion without it) and the surface's share S scaling with the force, W(alpha) = alpha (L F . dx0
      // - S) + alpha^2 h^2 |L F|^2 / m.
      ++stats_.warnings.energy_injection;
      limited = true;
      double lin = lf.dot(dx0) - surface_work;
      double quad = hh * lf.squaredNorm() / d.mass;
      if (d.rotates) {  // the torque scales with the force: its work alpha A T . dtheta0 + alpha^2 h^2 (A T) I^-1 (A T)
        lin += at.dot(dth0);
        quad += hh * at.dot(d.inverse_inertia * at);
      }
      double alpha = 0.0;
      if (quad > 0.0) {
        const double disc = lin * lin + 4.0 * quad * budget;
        alpha = disc >= 0.0 ? (-lin + std::sqrt(disc)) / (2.0 * quad) : 0.0;
      }
      if (!(alpha >= 0.0)) alpha = 0.0;
      in.applied = std::min(alpha, 1.0) * in.force;
      if (d.rotates) applied_torque = std::min(alpha, 1.0) * in.torque;
    }
    // What the organ still holds for this instrument: nothing once limited (the energy not given is dropped).
    in.had_contact = in.active > 0;
    in.contact_energy = limited || !std::isfinite(e1) ? 0.0 : e1;
    in.applied_force_bt = to_bt(in.applied);
    in.applied_torque_bt = to_bt(applied_torque);
    in.body->applyCentralForce(in.applied_force_bt);
    in.body->applyTorque(in.applied_torque_bt);
    in.pending = true;
    in.have_shadow = true;
    in.shadow_x0 = bodies[i].x0;
    in.shadow_h = h;
    // Force-only linear model for the next substep's first guess (the stiffness is never taken at the final pose).
    in.have_last = true;
    in.last_force = in.applied;  // the force Bullet got (the contact force unless energy-limited)
    in.last_y = poses[dyn[i]].translation();
    in.last_torque = applied_torque;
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
