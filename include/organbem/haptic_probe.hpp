#pragma once
/// @file HapticSnapshot: a tool's contact after an organ step, frozen so that force queries for new tool poses cost
/// O(k) and can run at a haptic device's rate, from its own thread, between world steps (the capacitance of the
/// active contacts, as James & Pai's capacitance-matrix method and SOFA's LCPForceFeedback do).
///
/// Model: the active set of the step is kept; a rigid tool motion (translation dy, small rotation dtheta about the
/// step's tool centre) changes every contact's prescribed value linearly (frictionless: the gap by
/// n . (dy + dtheta x (x - c)); kStick: the target by dy + dtheta x (x - c)), so the contact tractions are
/// z = z0 + Z [dy; dtheta] with Z = S^-1 dr from the step's factor (6 solves per step, for enabled tools only).
/// Frictionless pressures are clamped at zero (a contact that would pull lets go), so the force is continuous in the
/// pose, equals the step's force at the step's pose, and never pulls the tool into the organ.
/// Coulomb contacts (mu >= 0): 3 traction components, projected onto the friction cone and released when they would
/// pull; their Z comes from finite differences of the friction solve (BulletOrgan).
/// Accuracy: first order in the motion since the step. The normals are frozen, so the curvature term of a curved tool
/// (the normal turning under the tangential displacement) is left to the next step: on a 50 mm sphere 2.5 mm deep,
/// 10 um from the step's pose, the answer is 20x closer to a full step than the step's force is (tests/bullet/
/// test_haptics.cpp). Far from the step's pose (beyond the indentation) it is only a bound: the active set is frozen.
#include <vector>

#include <Eigen/Core>

#include "organbem/tool_shape.hpp"

namespace organbem {

/// One active contact of the snapshot's tool.
struct HapticContact {
  bool stick = false;                                 ///< kStick (3 traction components) or frictionless.
  double mu = -1.0;  ///< >= 0: a Coulomb contact (3 components), its traction projected onto the cone |t_t| <= mu p
                     ///< about `normal` and zero when p <= 0 (it lets go, never pulls); < 0: not Coulomb.
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< Unit normal into the organ (frictionless).
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    ///< Contact point on the tool surface at the step (world, m).
  double weight = 0.0;                                ///< Hat-function area A_v / 3 (m^2).
  Eigen::Vector3d traction = Eigen::Vector3d::Zero(); ///< Traction at the step (Pa): p n or the stick traction.
  Eigen::Matrix<double, 3, 6> dtraction = Eigen::Matrix<double, 3, 6>::Zero();  ///< d traction / d [dy; dtheta]
                                                                                 ///< (Pa/m, Pa/rad).
};

/// A tool's contacts after one step (immutable once built; share it as std::shared_ptr<const HapticSnapshot>).
struct HapticSnapshot {
  Pose pose = Pose::Identity();                     ///< Tool pose of the step.
  std::vector<HapticContact> contacts;              ///< Its active contacts.
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  ///< Force of the organ on the tool at `pose` (N).
  double time = 0.0;                                ///< Time of the step (s).
};

/// Force (N) the organ exerts on the tool at `pose` (and its torque about the pose's origin in `torque`, N m, when
/// not null), from the snapshot's frozen contact set. O(k); never throws; thread-safe on a const snapshot.
Eigen::Vector3d haptic_force(const HapticSnapshot& snapshot, const Pose& pose, Eigen::Vector3d* torque = nullptr);

/// The snapshot's 6 x 6 contact stiffness -d[F; T]/d[dy; dtheta] at its pose (N/m, N; N, N m/rad; T about the tool
/// centre, which moves with the tool): the tangent of haptic_force there with every contact active and inside its
/// cone, the turning of the contact arms included. Zero for an empty snapshot. O(k); never throws.
Eigen::Matrix<double, 6, 6> haptic_stiffness(const HapticSnapshot& snapshot);

}  // namespace organbem
