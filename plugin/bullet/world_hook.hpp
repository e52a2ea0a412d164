// The world hook of BulletOrgan: one chained pre-tick callback per btDynamicsWorld, calling its organs in order.
#pragma once

#include <Eigen/Core>

class btDiscreteDynamicsWorld;
class btRigidBody;

namespace organbem {

class BulletOrgan;

namespace detail {

/// Registers `organ` with `world`: installs the organs' pre-tick callback once per world, chained after the callback
/// the user had installed (which runs first, with the user's world info kept). Never throws (but bad_alloc).
void attach_to_world(btDiscreteDynamicsWorld* world, BulletOrgan* organ);

/// Unregisters `organ`; the last organ of a world puts the user's callback back. Never throws.
void detach_from_world(btDiscreteDynamicsWorld* world, BulletOrgan* organ);

/// The force and torque (N, N m; before Bullet's linear / angular factors) that the organs registered with `world`
/// after `organ` applied to `body` in their last substep, summed; false (both zero) when no later organ has the body.
/// An organ's pre-tick runs before theirs: their load of this substep is not known yet, so the last one stands in for
/// it in the organ's implicit coupling (block Gauss-Seidel over the organs with a one-substep predictor; README
/// "Several organs"). Never throws.
bool later_organs_load(btDiscreteDynamicsWorld* world, const BulletOrgan* organ, const btRigidBody* body,
                       Eigen::Vector3d& force, Eigen::Vector3d& torque);

}  // namespace detail
}  // namespace organbem
