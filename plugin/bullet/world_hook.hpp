// The world hook of BulletOrgan: one chained pre-tick callback per btDynamicsWorld, calling its organs in order.
#pragma once

class btDiscreteDynamicsWorld;

namespace organbem {

class BulletOrgan;

namespace detail {

/// Registers `organ` with `world`: installs the organs' pre-tick callback once per world, chained after the callback
/// the user had installed (which runs first, with the user's world info kept). Never throws (but bad_alloc).
void attach_to_world(btDiscreteDynamicsWorld* world, BulletOrgan* organ);

/// Unregisters `organ`; the last organ of a world puts the user's callback back. Never throws.
void detach_from_world(btDiscreteDynamicsWorld* world, BulletOrgan* organ);

}  // namespace detail
}  // namespace organbem
