// One chained pre-tick callback per Bullet world for its organs (plugin/bullet/world_hook.hpp).
#include "world_hook.hpp"

#include <algorithm>
#include <map>
#include <mutex>
#include <vector>

#include <BulletDynamics/Dynamics/btDiscreteDynamicsWorld.h>

#include "organbem/bullet_organ.hpp"

namespace organbem::detail {

namespace {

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

}  // namespace

void attach_to_world(btDiscreteDynamicsWorld* world, BulletOrgan* organ) {
  std::lock_guard<std::mutex> lock(registry_mutex());
  auto [it, inserted] = registry().try_emplace(world);
  if (inserted || PreTickAccess::get(world) != &world_pre_tick) {
    btInternalTickCallback current = PreTickAccess::get(world);
    if (current != &world_pre_tick) it->second.previous = current;
    // Keep the user's world info: their post-tick callback reads it too.
    world->setInternalTickCallback(&world_pre_tick, world->getWorldUserInfo(), true);
  }
  it->second.organs.push_back(organ);
}

void detach_from_world(btDiscreteDynamicsWorld* world, BulletOrgan* organ) {
  std::lock_guard<std::mutex> lock(registry_mutex());
  auto it = registry().find(world);
  if (it == registry().end()) return;
  auto& organs = it->second.organs;
  organs.erase(std::remove(organs.begin(), organs.end(), organ), organs.end());
  if (organs.empty() && PreTickAccess::get(world) == &world_pre_tick) {
    world->setInternalTickCallback(it->second.previous, world->getWorldUserInfo(), true);
    registry().erase(it);
  }
}

bool later_organs_load(btDiscreteDynamicsWorld* world, const BulletOrgan* organ, const btRigidBody* body,
                       Eigen::Vector3d& force, Eigen::Vector3d& torque) {
  force.setZero();
  torque.setZero();
  // Under the registry's lock, without copying the list (every dynamic instrument asks on every substep); the indices
  // are the organs' own, so the accessors' range checks never throw.
  std::lock_guard<std::mutex> lock(registry_mutex());
  const auto it = registry().find(world);
  if (it == registry().end()) return false;
  const auto& organs = it->second.organs;
  const auto self = std::find(organs.begin(), organs.end(), organ);
  bool any = false;
  for (auto o = self == organs.end() ? organs.end() : self + 1; o != organs.end(); ++o)
    for (int i = 0; i < (*o)->instrument_count(); ++i) {
      if ((*o)->body(i) != body) continue;
      force += (*o)->applied_force(i);
      torque += (*o)->applied_torque(i);
      any = true;
    }
  return any;
}

}  // namespace organbem::detail
