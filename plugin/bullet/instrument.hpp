// BulletOrgan's instrument record and the small helpers its translation units share (private to plugin/bullet).
#pragma once

#include <map>
#include <memory>

#include <BulletDynamics/Dynamics/btRigidBody.h>

#include "organbem/bullet_organ.hpp"

namespace organbem {

namespace detail {

inline btVector3 to_bt(const Eigen::Vector3d& v) {
  return btVector3(static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()), static_cast<btScalar>(v.z()));
}
inline Eigen::Vector3d from_bt(const btVector3& v) { return {double(v.x()), double(v.y()), double(v.z())}; }

}  // namespace detail

/// One instrument: its body and shape, contact kind, anchors, coupling memory and last outputs.
struct BulletOrgan::Instrument {
  btRigidBody* body = nullptr;
  ToolGeometry geometry;
  InstrumentContact contact = InstrumentContact::kFrictionless;
  bool dynamic = false;
  double mu = 0.0;  // kCoulomb: friction coefficient
  bool between_vertices = false;  // face contacts where the tool passes between vertices (set_between_vertices)
  std::shared_ptr<const ToolGeometry> face_geometry;  // the shape grown by the contact margin: face candidates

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
  int active_vertices = 0;  // active vertex constraints (not face contacts) of the last substep
  std::vector<int> face_triangles;  // sorted triangles of the active face contacts of the last substep (hysteresis)
  Eigen::Vector3d organ_position = Eigen::Vector3d::Zero();

  // Implicit coupling memory: the double start position of the last substep and its force-only linear model.
  bool have_shadow = false;
  Eigen::Vector3d shadow_x0 = Eigen::Vector3d::Zero();
  double shadow_h = 0.0;
  bool have_last = false;
  Eigen::Vector3d last_force = Eigen::Vector3d::Zero();  // F_bem at last_y
  Eigen::Vector3d last_y = Eigen::Vector3d::Zero();
  Eigen::Vector3d last_torque = Eigen::Vector3d::Zero();  // torque applied with last_force (rotating instruments)
  double contact_energy = 0.0;  // organ strain energy of this instrument's contact after the last substep (J)
  bool had_contact = false;     // the last substep ended in contact (its contact_energy may be given back)

  // Haptics: the last substep's snapshot (read under BulletOrgan::haptic_mutex_).
  bool haptics = false;
  std::shared_ptr<const HapticSnapshot> haptic;

  Instrument(btRigidBody* b, ToolShape shape, InstrumentContact c) : body(b), geometry(std::move(shape)), contact(c) {}
};

}  // namespace organbem
