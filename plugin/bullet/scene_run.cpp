/// @file Scripted instrument scenes on a Bullet world: world building and the step loop; the files go through a
/// RunRecorder (organbem::io), which this file feeds with plain records converted from Bullet.
#include "organbem/scene_run.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <btBulletDynamicsCommon.h>

#include "organbem/bullet_organ.hpp"
#include "organbem/bullet_shapes.hpp"
#include "organbem/contact_detection.hpp"
#include "organbem/error.hpp"
#include "organbem/detail/hash.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/result_io.hpp"
#include "organbem/run_recorder.hpp"

namespace organbem {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string num(double value) { return json_number(value); }

PhaseTiming timing_of(std::vector<double> samples) {
  PhaseTiming t;
  t.samples = static_cast<long>(samples.size());
  if (samples.empty()) return t;
  std::sort(samples.begin(), samples.end());
  const std::size_t n = samples.size();
  t.median = n % 2 ? samples[n / 2] : 0.5 * (samples[n / 2 - 1] + samples[n / 2]);
  const std::size_t k = static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(n)));
  t.p99 = samples[std::min(n - 1, k == 0 ? 0 : k - 1)];
  return t;
}

/// Per-vertex traction (Pa) and contact flag of the active constraints.
void contact_fields(const OrganState& state, Eigen::Index vertices, Vertices& traction, std::vector<char>& flag) {
  traction = Vertices::Zero(vertices, 3);
  flag.assign(static_cast<std::size_t>(vertices), 0);
  if (state.phase != OrganPhase::kDeforming) return;
  for (const SolvedContact& r : state.solved) {
    if (!r.active) continue;
    const ContactConstraint& c = r.constraint;
    if (is_face_contact(c)) {  // its corners, with their share of the point's traction (weights_i area / hat_i)
      const Eigen::VectorXd& hat = state.solver.hat_areas();
      const double area = constraint_area(c, hat);
      for (int a = 0; a < 3; ++a) {
        const int v = c.corners[a];
        if (v < 0 || v >= vertices || v >= hat.size() || !(hat[v] > 0.0)) continue;
        flag[static_cast<std::size_t>(v)] = 1;
        traction.row(v) += (c.weights[a] * area / hat[v]) * r.traction.transpose();
      }
      continue;
    }
    const int v = c.vertex;
    if (v < 0 || v >= vertices) continue;
    flag[static_cast<std::size_t>(v)] = 1;
    traction.row(v) = r.traction.transpose();
  }
}

/// summary.json's values: the scene, the result and the counters of the organ and its Bullet coupling.
SceneRunSummary run_summary(const Scene& scene, const OrganModel& model, const SceneRunResult& result,
                            const BulletOrgan& organ) {
  SceneRunSummary s;
  s.scene = scene.file.string();
  s.mesh_source = scene.mesh_source;
  s.vertices = static_cast<long>(model.spec.mesh.vertices.rows());
  s.triangles = static_cast<long>(model.spec.mesh.triangles.rows());
  s.dt = scene.simulation.dt;
  s.substeps = std::max(1, scene.simulation.substeps);
  s.duration = scene.simulation.duration;
  s.steps = result.steps;
  s.frames = result.frames;
  s.model_seconds = result.model_seconds;
  s.model_from_cache = model.timings.from_cache;
  s.cache_note = result.cache_note;
  s.run_seconds = result.run_seconds;
  s.timings = {{"collision", result.collision},
               {"coupling", result.coupling},
               {"constraint_solve", result.contact_solve},
               {"surface_update", result.surface_update},
               {"restoring", result.restoring}};
  if (scene.haptics) s.timings.push_back({"haptic_query", result.haptic_query});
  s.events = result.event_log;
  s.states_visited = result.states_visited;
  s.transitions = result.events;
  const OrganWarnings& w = result.organ_warnings;
  const BulletOrganStats& stats = organ.stats();
  s.warnings = {{"contact_not_converged", w.contact_not_converged},
                {"constraints_dropped", w.constraints_dropped},
                {"nonfinite_solution", w.nonfinite_solution},
                {"bad_time_step", w.bad_time_step},
                {"large_displacement", w.large_displacement},
                {"newton_not_converged", stats.newton_not_converged},
                {"shadow_resyncs", stats.shadow_resyncs},
                {"tunnelling", stats.warnings.tunnelling},
                {"energy_injection", stats.warnings.energy_injection},
                {"tool_out_of_range", stats.warnings.tool_out_of_range},
                {"bad_substeps", stats.warnings.bad_substeps},
                {"nonfinite_forces", stats.warnings.nonfinite_forces}};
  s.messages = result.warnings;
  for (std::size_t i = 0; i < result.instruments.size(); ++i) {
    s.instruments.push_back(
        {result.instruments[i], result.peak_force[i], organ.organ_side_position(static_cast<int>(i))});
  }
  s.equilibrium_residual = result.equilibrium_residual;
  s.final_max_displacement = result.final_max_displacement;
  s.hash = result.hash;
  s.final_hash = result.final_hash;
  return s;
}

}  // namespace

std::string displacement_hash(const Vertices& displacement) {
  Fnv1a h;
  h.doubles(displacement.data(), static_cast<std::size_t>(displacement.size()));
  return h.hex();
}

SceneRunResult run_scene(const Scene& scene, const fs::path& out_dir, const RunOptions& options) {
  if (scene.instruments.empty()) {
    throw Error(scene.file.string() + ": instruments: the scene has no instruments to run (a static scene is solved "
                                      "with `organbem solve`)");
  }
  if (!scene.variants.empty()) {
    throw Error(scene.file.string() + ": variants: the scene has " + std::to_string(scene.variants.size()) +
                " material variants; run each (scene_variant) into its own folder");
  }
  SceneRunResult result;
  result.warnings = scene.warnings;
  const auto model_start = Clock::now();
  std::shared_ptr<const OrganModel> model;
  if (!scene.cache_file.empty()) {
    model = load_or_build_organ_model(scene.spec, scene.cache_file, &result.cache_note);
  } else {
    model = build_organ_model(scene.spec);
  }
  result.model_seconds = seconds_since(model_start);
  const SurfaceMesh& mesh = model->spec.mesh;
  const Eigen::Index nv = mesh.vertices.rows();

  // The instruments are rigid bodies of a Bullet world; the organ couples to them through BulletOrgan (one code path
  // for kinematic, dynamic, stick and grasp instruments). Bodies do not collide with each other: the organ is their
  // only contact partner here.
  btDefaultCollisionConfiguration bt_config;
  btCollisionDispatcher bt_dispatcher(&bt_config);
  btDbvtBroadphase bt_broadphase;
  btSequentialImpulseConstraintSolver bt_solver;
  btDiscreteDynamicsWorld world(&bt_dispatcher, &bt_broadphase, &bt_solver, &bt_config);
  world.setGravity(btVector3(btScalar(scene.simulation.gravity.x()), btScalar(scene.simulation.gravity.y()),
                             btScalar(scene.simulation.gravity.z())));
  std::vector<std::unique_ptr<btCollisionShape>> bt_shapes;
  std::vector<std::unique_ptr<btRigidBody>> bodies;
  struct BodyGuard {  // remove the bodies before the world goes (declared after it: destroyed first)
    btDiscreteDynamicsWorld& w;
    std::vector<std::unique_ptr<btRigidBody>>& b;
    ~BodyGuard() {
      for (auto& body : b) w.removeRigidBody(body.get());
    }
  } guard{world, bodies};
  const int tools = static_cast<int>(scene.instruments.size());
  for (const InstrumentSpec& inst : scene.instruments) {
    const Eigen::AlignedBox3d box = inst.shape.local_bounds();
    // Inertia only (no contacts between bodies): exact for spheres, the local bounding box otherwise.
    if (inst.shape.kind() == ToolShapeKind::kSphere) {
      bt_shapes.push_back(std::make_unique<btSphereShape>(btScalar(inst.shape.radius())));
    } else {
      const Eigen::Vector3d half = 0.5 * box.sizes();
      bt_shapes.push_back(std::make_unique<btBoxShape>(btVector3(btScalar(half.x()), btScalar(half.y()),
                                                                 btScalar(half.z()))));
    }
    const bool dynamic = inst.motion == InstrumentMotion::kDynamic;
    const btScalar mass = dynamic ? btScalar(inst.mass) : btScalar(0);
    btVector3 inertia(0, 0, 0);
    if (dynamic) bt_shapes.back()->calculateLocalInertia(mass, inertia);
    btRigidBody::btRigidBodyConstructionInfo info(mass, nullptr, bt_shapes.back().get(), inertia);
    info.m_startWorldTransform = pose_to_bullet(inst.script.pose(0.0));
    info.m_linearDamping = 0;
    info.m_angularDamping = 0;
    auto body = std::make_unique<btRigidBody>(info);
    body->setCollisionFlags(body->getCollisionFlags() | btCollisionObject::CF_NO_CONTACT_RESPONSE |
                            (dynamic ? 0 : btCollisionObject::CF_KINEMATIC_OBJECT));
    body->setActivationState(DISABLE_DEACTIVATION);
    if (dynamic) {
      body->setLinearFactor(btVector3(btScalar(inst.linear_factor.x()), btScalar(inst.linear_factor.y()),
                                      btScalar(inst.linear_factor.z())));
      body->setAngularFactor(btVector3(btScalar(inst.angular_factor.x()), btScalar(inst.angular_factor.y()),
                                       btScalar(inst.angular_factor.z())));
    }
    world.addRigidBody(body.get());
    bodies.push_back(std::move(body));
    result.instruments.push_back(inst.name);
  }
  BulletOrganOptions organ_options;
  organ_options.state.restoring = scene.restoring;
  organ_options.state.surface_interval = scene.simulation.surface_interval;
  BulletOrgan organ(&world, model, organ_options);
  for (int i = 0; i < tools; ++i) {
    const InstrumentSpec& inst = scene.instruments[static_cast<std::size_t>(i)];
    organ.add_instrument(bodies[static_cast<std::size_t>(i)].get(), inst.shape, inst.contact);
    if (inst.contact == InstrumentContact::kCoulomb) organ.set_friction(i, inst.mu);
    if (inst.between_vertices) organ.set_between_vertices(i, true);
    if (inst.motion == InstrumentMotion::kKinematic) organ.set_pose(i, inst.script.pose(0.0));
  }
  const OrganState& state = organ.state();
  result.peak_force.assign(static_cast<std::size_t>(tools), 0.0);

  const SimulationSpec& sim = scene.simulation;
  const OutputSpec& out_spec = scene.output;
  const long n_steps = std::max(1L, std::lround(sim.duration / sim.dt));
  const int substeps = std::max(1, sim.substeps);
  const double sub_dt = sim.dt / substeps;

  // A few sampled vertices for regression traces: six loadable vertices spread over the loadable list.
  std::vector<int> sampled;
  {
    std::vector<int> loadable;
    for (int v = 0; v < static_cast<int>(nv); ++v)
      if (vertex_loadable(*model, v)) loadable.push_back(v);
    const std::size_t n = std::min<std::size_t>(6, loadable.size());
    for (std::size_t i = 0; i < n; ++i) sampled.push_back(loadable[(2 * i + 1) * loadable.size() / (2 * n)]);
  }
  RecorderOptions recording;
  recording.instruments = result.instruments;
  recording.sampled_vertices = sampled;
  recording.vtk = out_spec.vtk;
  recording.haptics = scene.haptics.has_value();
  recording.visual = scene.visual ? &*scene.visual : nullptr;
  RunRecorder recorder(out_dir, mesh, std::move(recording));

  std::vector<double> t_collision, t_coupling, t_solve, t_update, t_restore;
  bool has_dynamic = false;
  for (const InstrumentSpec& inst : scene.instruments) has_dynamic |= inst.motion == InstrumentMotion::kDynamic;
  result.states_visited.push_back(organ_phase_name(state.phase));
  std::size_t events_seen = 0;
  std::size_t next_snapshot = 0;
  const bool bar = options.progress && ::isatty(2);
  int last_percent = -1;

  double now = 0.0;  // exact multiple of sub_dt (no accumulated rounding)
  Fnv1a trajectory;  // every output frame's displacement and tool forces
  const auto output_frame = [&](long k) {
    organ.state();  // the whole surface (with simulation.surface_interval > 0 its far part may lag until read)
    const double t = now;
    // Equilibrium of the organ: the support reaction (traction integrated over the fixed vertices) must balance the
    // force the tools feel, within the BEM error.
    if (state.phase == OrganPhase::kDeforming && state.contact_unknowns.size() == model->layout.size()) {
      Eigen::Vector3d tools_sum = Eigen::Vector3d::Zero();
      for (const Eigen::Vector3d& f : state.tool_force) tools_sum += f;
      if (tools_sum.norm() > 0.0) {
        try {  // commit_step keeps only finite states, so this cannot throw; if it ever did, say so and go on
          const StaticSolution s = expand_solution(*model, state.contact_unknowns, SurfaceLoad{});
          result.equilibrium_residual =
              std::max(result.equilibrium_residual, (s.reaction_force - tools_sum).norm() / tools_sum.norm());
        } catch (const Error& e) {
          result.warnings.push_back("frame at t = " + num(t) + " s: no equilibrium residual: " + e.what());
        }
      }
    }
    FrameRecord record;
    record.step = k;
    record.t = t;
    record.state = organ_phase_name(state.phase);
    for (int i = 0; i < tools; ++i) {
      ToolFrame tool;
      if (i < static_cast<int>(state.tool_force.size())) tool.force = state.tool_force[i];
      if (i < static_cast<int>(state.tool_torque.size())) tool.torque = state.tool_torque[i];
      tool.contact_vertices = organ.contact_vertices(i);
      tool.position = organ.organ_side_position(i);
      tool.orientation = Eigen::Quaterniond(pose_from_bullet(organ.body(i)->getWorldTransform()).linear());
      record.tools.push_back(tool);
    }
    if (recorder.writes_vtk()) contact_fields(state, nv, record.traction, record.contact);
    recorder.frame(record, state.displacement);
    trajectory.doubles(state.displacement.data(), static_cast<std::size_t>(state.displacement.size()));
    for (int i = 0; i < tools; ++i) {
      const Eigen::Vector3d f = organ.force(i);
      trajectory.doubles(f.data(), 3);
    }
    ++result.frames;
  };

  const auto maybe_snapshot = [&]() {
    while (next_snapshot < out_spec.snapshots.size() &&
           now >= out_spec.snapshots[next_snapshot] - 0.5 * sim.dt) {
      const double want = out_spec.snapshots[next_snapshot++];
      if (!options.snapshots) continue;
      organ.state();  // the whole surface
      std::vector<PictureMarker> marks;
      for (std::size_t i = 0; i < scene.instruments.size() && i < state.tool_centers.size(); ++i)
        marks.push_back({scene.instruments[i].name, state.tool_centers[i]});
      const std::string warning = recorder.snapshot(want, now, state.displacement, marks);
      if (warning.empty()) {
        ++result.snapshots_written;
      } else {
        result.warnings.push_back(warning);
      }
    }
  };

  std::vector<double> t_haptic;
  long haptic_q = 0;  // next haptic query: t = haptic_q / rate_hz
  if (scene.haptics) organ.enable_haptics(scene.haptics->instrument);
  const auto run_start = Clock::now();
  output_frame(0);
  maybe_snapshot();
  for (long k = 1; k <= n_steps; ++k) {
    for (int j = 0; j < substeps; ++j) {
      const double t_old = (static_cast<double>(k - 1) * substeps + j) * sub_dt;
      const double t_new = t_old + sub_dt;
      for (int i = 0; i < tools; ++i) {
        const InstrumentSpec& inst = scene.instruments[static_cast<std::size_t>(i)];
        // Events inside (t_old, t_new] act at the start of this substep, at the tool's current pose.
        for (const ScriptEvent& e : inst.script.events_between(t_old, t_new)) {
          if (e.kind == ScriptEventKind::kGrasp) {
            const int held = inst.jaws ? organ.grasp(i, *inst.jaws) : organ.grasp(i);
            result.event_log.push_back(inst.name + " grasp at t = " + num(e.t) + " s: " + std::to_string(held) +
                                       " vertices");
            if (held == 0) result.warnings.push_back(inst.name + ": the grasp at t = " + num(e.t) + " s held no vertex");
          } else {
            organ.release(i);
            result.event_log.push_back(inst.name + " release at t = " + num(e.t) + " s");
          }
        }
        if (inst.motion == InstrumentMotion::kKinematic) {
          organ.set_pose(i, inst.script.pose(t_new));
        } else {
          const Eigen::Vector3d f = inst.script.force(t_new);
          bodies[static_cast<std::size_t>(i)]->applyCentralForce(
              btVector3(btScalar(f.x()), btScalar(f.y()), btScalar(f.z())));
        }
      }
      const OrganPhase before = state.phase;
      world.stepSimulation(btScalar(sub_dt), 0);  // one Bullet step = one organ step (BulletOrgan's pre-tick)
      const BulletOrganTimes& times = organ.stats().last;
      t_collision.push_back(times.collision);
      if (has_dynamic) t_coupling.push_back(times.coupling);
      if (state.phase == OrganPhase::kDeforming) {
        t_solve.push_back(times.constraint_solve);
        t_update.push_back(times.surface_update);
      } else if (before == OrganPhase::kRestoring || state.phase == OrganPhase::kRestoring) {
        t_restore.push_back(times.constraint_solve + times.surface_update);
      }
      // The haptic device between this substep and the next: queries at its own rate at the tool's script pose
      // (kinematic) or its current pose (dynamic), answered from the substep's snapshot.
      if (scene.haptics) {
        const int hi = scene.haptics->instrument;
        const InstrumentSpec& inst = scene.instruments[static_cast<std::size_t>(hi)];
        // Queries at t_q = q / rate in [t_new, t_new + sub_dt) and up to the end (those before the first substep get its
        // snapshot too).
        const double rate = scene.haptics->rate_hz;
        const double end = std::min(t_new + sub_dt - 1e-9 * sub_dt, sim.duration + 1e-9 * sub_dt);
        for (double next_haptic = static_cast<double>(haptic_q) / rate; next_haptic < end;
             next_haptic = static_cast<double>(++haptic_q) / rate) {
          const Pose pose = inst.motion == InstrumentMotion::kKinematic
                                ? inst.script.pose(next_haptic)
                                : pose_from_bullet(bodies[static_cast<std::size_t>(hi)]->getWorldTransform());
          const auto q0 = Clock::now();
          const Eigen::Vector3d f = organ.haptic_force(hi, pose);
          t_haptic.push_back(seconds_since(q0));
          recorder.haptic(next_haptic, f);
        }
      }
      for (; events_seen < state.events.size(); ++events_seen) {
        result.states_visited.push_back(organ_phase_name(state.events[events_seen].to));
      }
      for (int i = 0; i < tools; ++i) {
        result.peak_force[static_cast<std::size_t>(i)] =
            std::max(result.peak_force[static_cast<std::size_t>(i)], organ.force(i).norm());
      }
      ++result.steps;
      now = t_new;
    }
    if (k % out_spec.every == 0) output_frame(k);
    maybe_snapshot();
    if (bar) {
      const int percent = static_cast<int>(100 * k / n_steps);
      if (percent != last_percent) {
        last_percent = percent;
        const int filled = percent * 30 / 100;
        std::fprintf(stderr, "\r[%.*s%*s] %3d%%  t = %.3f s  %s   ", filled, "##############################",
                     30 - filled, "", percent, now, organ_phase_name(state.phase));
        std::fflush(stderr);
      }
    }
  }
  if (bar) std::fprintf(stderr, "\n");
  result.run_seconds = seconds_since(run_start);

  result.events = state.events;
  result.final_max_displacement = max_displacement(state.displacement);
  result.hash = trajectory.hex();
  result.final_hash = displacement_hash(state.displacement);
  result.collision = timing_of(t_collision);
  result.coupling = timing_of(t_coupling);
  result.contact_solve = timing_of(t_solve);
  result.surface_update = timing_of(t_update);
  result.restoring = timing_of(t_restore);
  result.haptic_query = timing_of(t_haptic);
  result.organ_warnings = state.warnings;

  recorder.finish(run_summary(scene, *model, result, organ));
  return result;
}

}  // namespace organbem
