// Embedding example: a Bullet world built by hand, an organ registered with it, a dynamic probe resting on it.
// Linked through find_package(OrganBEM) as organbem::bullet; the user's step loop is unchanged.
#include <btBulletDynamicsCommon.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include <organbem/bullet_organ.hpp>
#include <organbem/mesh_generate.hpp>
#include <organbem/organ_model.hpp>

int main() {
  // The organ: a 10 x 10 x 5 cm block of G = 10 kPa, nu = 0.45 tissue, bottom fixed, top loadable.
  organbem::OrganModelSpec spec;
  spec.mesh = organbem::generate_mesh({"box", {{"size", {0.1, 0.1, 0.05}}, {"divisions", {4, 4, 2}}}});
  spec.material = {1.0e4, 0.45};
  const auto& v = spec.mesh.vertices;
  spec.bc.fixed.assign(v.rows(), 0);
  spec.loadable.assign(v.rows(), 0);
  for (int i = 0; i < v.rows(); ++i) {
    spec.bc.fixed[i] = v(i, 2) < 1e-9;
    spec.loadable[i] = v(i, 2) > 0.05 - 1e-9;
  }
  const std::shared_ptr<const organbem::OrganModel> model = organbem::build_organ_model(spec);

  // The user's world, as in any Bullet program.
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher(&config);
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world(&dispatcher, &broadphase, &solver, &config);
  world.setGravity(btVector3(0, 0, -9.81));

  // A 50 g spherical probe (r = 3 cm) over the middle of a top cell, 1 mm above the organ.
  btSphereShape shape(0.03f);
  const btScalar mass = 0.05f;
  btVector3 inertia(0, 0, 0);
  shape.calculateLocalInertia(mass, inertia);
  btDefaultMotionState motion(btTransform(btQuaternion::getIdentity(), btVector3(0.0125f, 0.0125f, 0.081f)));
  btRigidBody probe(btRigidBody::btRigidBodyConstructionInfo(mass, &motion, &shape, inertia));
  world.addRigidBody(&probe);

  organbem::BulletOrgan organ(&world, model);  // registers its action and pre-tick hook
  organ.add_instrument(&probe);                // shape taken from the body's collision shape

  for (int frame = 0; frame < 180; ++frame) world.stepSimulation(1.0f / 60.0f, 4, 1.0f / 240.0f);

  const Eigen::Vector3d f = organ.force(0);
  const double weight = 0.05 * 9.81;
  std::printf("after 3 s: force on the probe (%.6g, %.6g, %.6g) N, weight %.6g N, %d contact vertices, state %s\n",
              f.x(), f.y(), f.z(), weight, organ.contact_vertices(0), organbem::organ_phase_name(organ.state().phase));
  world.removeRigidBody(&probe);
  return std::isfinite(f.z()) && std::abs(f.z() - weight) < 0.01 * weight ? 0 : 1;
}
