/// @file Scripted instrument scenes on a Bullet world: world building and the step loop; the files go through a
/// RunRecorder (organbem::io), which this file feeds with plain records converted from Bullet.
#include "organbem/scene_run.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <system_error>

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

/// The problem counters of summary.json: the organ state's and its Bullet coupling's.
std::vector<NamedCount> warning_counts(const OrganWarnings& w, const BulletOrganStats& stats) {
  return {{"contact_not_converged", w.contact_not_converged},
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
}

/// summary.json's values of one organ (`r`: its result): mesh, model, states, warnings, instruments (its peak force),
/// equilibrium and final displacement.
SceneRunSummary organ_summary(const SceneOrgan& o, const OrganModel& model, const SceneRunResult& r,
                              const BulletOrgan& organ) {
  SceneRunSummary s;
  s.name = o.name;
  s.mesh_source = o.mesh_source;
  s.vertices = static_cast<long>(model.spec.mesh.vertices.rows());
  s.triangles = static_cast<long>(model.spec.mesh.triangles.rows());
  s.model_seconds = r.model_seconds;
  s.model_from_cache = model.timings.from_cache;
  s.cache_note = r.cache_note;
  s.states_visited = r.states_visited;
  s.transitions = r.events;
  s.warnings = warning_counts(r.organ_warnings, organ.stats());
  for (std::size_t i = 0; i < r.instruments.size(); ++i) {
    s.instruments.push_back({r.instruments[i], r.peak_force[i], organ.organ_side_position(static_cast<int>(i))});
  }
  s.equilibrium_residual = r.equilibrium_residual;
  s.final_max_displacement = r.final_max_displacement;
  s.final_hash = r.final_hash;
  return s;
}

/// The run's values of summary.json (over `s`, the organ's values for one organ, or the organs' together).
void run_part(const Scene& scene, const SceneRunResult& result, SceneRunSummary& s) {
  s.name.clear();
  s.scene = scene.file.string();
  s.dt = scene.simulation.dt;
  s.substeps = std::max(1, scene.simulation.substeps);
  s.duration = scene.simulation.duration;
  s.steps = result.steps;
  s.frames = result.frames;
  s.run_seconds = result.run_seconds;
  s.timings = {{"collision", result.collision},
               {"coupling", result.coupling},
               {"constraint_solve", result.contact_solve},
               {"surface_update", result.surface_update},
               {"restoring", result.restoring}};
  if (scene.haptics) s.timings.push_back({"haptic_query", result.haptic_query});
  s.events = result.event_log;
  s.messages = result.warnings;
  for (std::size_t i = 0; i < s.instruments.size() && i < result.peak_force.size(); ++i)
    s.instruments[i].peak_force = result.peak_force[i];
  s.hash = result.hash;
}

/// One organ of a run: its model, BulletOrgan, recorder and results.
struct OrganRun {
  const SceneOrgan* organ = nullptr;
  std::shared_ptr<const OrganModel> model;
  std::unique_ptr<BulletOrgan> bullet;
  // Its state as the loop reads it (phase, events, timings): a reference kept from the start, so that reading does not
  // bring a lagging far part of the surface up to date (BulletOrgan::state() does that: outputs only).
  const OrganState* state = nullptr;
  std::unique_ptr<RunRecorder> recorder;
  SceneRunResult result;        // its states, events, peak forces, equilibrium, final displacement
  std::size_t events_seen = 0;  // of its state.events
};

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
  const std::vector<const SceneOrgan*> organ_list = scene_organs(scene);
  const bool several = !scene.organs.empty();  // `organs:` (even of one): a folder per organ
  std::vector<OrganRun> runs(organ_list.size());
  for (std::size_t o = 0; o < runs.size(); ++o) {
    OrganRun& run = runs[o];
    run.organ = organ_list[o];
    run.result.name = run.organ->name;
    const auto model_start = Clock::now();
    if (!run.organ->cache_file.empty()) {
      run.model = load_or_build_organ_model(run.organ->spec, run.organ->cache_file, &run.result.cache_note);
    } else {
      run.model = build_organ_model(run.organ->spec);
    }
    run.result.model_seconds = seconds_since(model_start);
    result.model_seconds += run.result.model_seconds;
  }
  // Several organs: a message names its organ.
  const auto about = [&](const OrganRun& run) { return several ? "organ " + run.organ->name + ": " : std::string(); };

  // The instruments are rigid bodies of a Bullet world; each organ couples to them through its BulletOrgan (one code
  // path for kinematic, dynamic, stick and grasp instruments). Bodies do not collide with each other, nor do organs:
  // the organs are the bodies' only contact partners here.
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
  struct OrganGuard {  // the organs leave the world before its bodies and it go (declared after both: destroyed first)
    std::vector<OrganRun>& runs;
    ~OrganGuard() {
      for (OrganRun& run : runs) run.bullet.reset();
    }
  } organ_guard{runs};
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
  const SimulationSpec& sim = scene.simulation;
  const OutputSpec& out_spec = scene.output;
  if (several) {  // the run's summary.json: none of an earlier run left if this one fails
    fs::create_directories(out_dir);
    std::error_code ec;
    fs::remove(out_dir / "summary.json", ec);
  }
  for (OrganRun& run : runs) {
    BulletOrganOptions organ_options;
    organ_options.state.restoring = run.organ->restoring;
    organ_options.state.surface_interval = sim.surface_interval;
    run.bullet = std::make_unique<BulletOrgan>(&world, run.model, organ_options);
    run.state = &run.bullet->state();
    BulletOrgan& organ = *run.bullet;
    for (int i = 0; i < tools; ++i) {
      const InstrumentSpec& inst = scene.instruments[static_cast<std::size_t>(i)];
      organ.add_instrument(bodies[static_cast<std::size_t>(i)].get(), inst.shape, inst.contact);
      if (inst.contact == InstrumentContact::kCoulomb) organ.set_friction(i, inst.mu);
      if (inst.between_vertices) organ.set_between_vertices(i, true);
      if (inst.motion == InstrumentMotion::kKinematic) organ.set_pose(i, inst.script.pose(0.0));
    }
    run.result.instruments = result.instruments;
    run.result.peak_force.assign(static_cast<std::size_t>(tools), 0.0);
    run.result.states_visited.push_back(organ_phase_name(organ.state().phase));
    if (scene.haptics) organ.enable_haptics(scene.haptics->instrument);

    // A few sampled vertices for regression traces: six loadable vertices spread over the loadable list.
    const OrganModel& model = *run.model;
    std::vector<int> sampled;
    {
      std::vector<int> loadable;
      for (int v = 0; v < static_cast<int>(model.spec.mesh.vertices.rows()); ++v)
        if (vertex_loadable(model, v)) loadable.push_back(v);
      const std::size_t n = std::min<std::size_t>(6, loadable.size());
      for (std::size_t i = 0; i < n; ++i) sampled.push_back(loadable[(2 * i + 1) * loadable.size() / (2 * n)]);
    }
    RecorderOptions recording;
    recording.instruments = result.instruments;
    recording.sampled_vertices = sampled;
    recording.vtk = out_spec.vtk;
    recording.haptics = scene.haptics.has_value();
    recording.visual = run.organ->visual ? &*run.organ->visual : nullptr;
    recording.mesh = output_mesh(out_spec, *run.organ);
    run.recorder = std::make_unique<RunRecorder>(several ? out_dir / run.organ->name : out_dir, model.spec.mesh,
                                                 std::move(recording));
  }
  result.peak_force.assign(static_cast<std::size_t>(tools), 0.0);

  const long n_steps = std::max(1L, std::lround(sim.duration / sim.dt));
  const int substeps = std::max(1, sim.substeps);
  const double sub_dt = sim.dt / substeps;

  std::vector<double> t_collision, t_coupling, t_solve, t_update, t_restore;
  bool has_dynamic = false;
  for (const InstrumentSpec& inst : scene.instruments) has_dynamic |= inst.motion == InstrumentMotion::kDynamic;
  std::size_t next_snapshot = 0;
  const bool bar = options.progress && ::isatty(2);
  int last_percent = -1;

  double now = 0.0;  // exact multiple of sub_dt (no accumulated rounding)
  Fnv1a trajectory;  // every output frame's displacement and tool forces, organ by organ
  const auto output_frame = [&](long k) {
    const double t = now;
    for (OrganRun& run : runs) {
      const BulletOrgan& organ = *run.bullet;
      const OrganModel& model = *run.model;
      // The whole surface (with simulation.surface_interval > 0 its far part may lag until read).
      const OrganState& state = organ.state();
      // Equilibrium of the organ: the support reaction (traction integrated over the fixed vertices) must balance the
      // force the tools feel, within the BEM error.
      if (state.phase == OrganPhase::kDeforming && state.contact_unknowns.size() == model.layout.size()) {
        Eigen::Vector3d tools_sum = Eigen::Vector3d::Zero();
        for (const Eigen::Vector3d& f : state.tool_force) tools_sum += f;
        if (tools_sum.norm() > 0.0) {
          try {  // commit_step keeps only finite states, so this cannot throw; if it ever did, say so and go on
            const StaticSolution s = expand_solution(model, state.contact_unknowns, SurfaceLoad{});
            run.result.equilibrium_residual =
                std::max(run.result.equilibrium_residual, (s.reaction_force - tools_sum).norm() / tools_sum.norm());
          } catch (const Error& e) {
            result.warnings.push_back(about(run) + "frame at t = " + num(t) + " s: no equilibrium residual: " +
                                      e.what());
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
      if (run.recorder->writes_vtk())
        contact_fields(state, model.spec.mesh.vertices.rows(), record.traction, record.contact);
      run.recorder->frame(record, state.displacement);
      trajectory.doubles(state.displacement.data(), static_cast<std::size_t>(state.displacement.size()));
      for (int i = 0; i < tools; ++i) {
        const Eigen::Vector3d f = organ.force(i);
        trajectory.doubles(f.data(), 3);
      }
    }
    ++result.frames;
  };

  const auto maybe_snapshot = [&]() {
    while (next_snapshot < out_spec.snapshots.size() &&
           now >= out_spec.snapshots[next_snapshot] - 0.5 * sim.dt) {
      const double want = out_spec.snapshots[next_snapshot++];
      if (!options.snapshots) continue;
      for (OrganRun& run : runs) {
        const OrganState& state = run.bullet->state();  // the whole surface
        std::vector<PictureMarker> marks;
        for (std::size_t i = 0; i < scene.instruments.size() && i < state.tool_centers.size(); ++i)
          marks.push_back({scene.instruments[i].name, state.tool_centers[i]});
        const std::string warning = run.recorder->snapshot(want, now, state.displacement, marks);
        if (warning.empty()) {  // both: the physics and the visual picture
          result.snapshots_written += output_mesh(out_spec, *run.organ) == OutputMesh::kBoth ? 2 : 1;
        } else {
          result.warnings.push_back(about(run) + warning);
        }
      }
    }
  };

  std::vector<double> t_haptic;
  long haptic_q = 0;  // next haptic query: t = haptic_q / rate_hz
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
            int held = 0;
            std::string each;  // several organs: what each holds
            for (OrganRun& run : runs) {
              const int n = inst.jaws ? run.bullet->grasp(i, *inst.jaws) : run.bullet->grasp(i);
              held += n;
              each += (each.empty() ? " (" : ", ") + run.organ->name + " " + std::to_string(n);
            }
            result.event_log.push_back(inst.name + " grasp at t = " + num(e.t) + " s: " + std::to_string(held) +
                                       " vertices" + (several ? each + ")" : std::string()));
            if (held == 0) result.warnings.push_back(inst.name + ": the grasp at t = " + num(e.t) + " s held no vertex");
          } else {
            for (OrganRun& run : runs) run.bullet->release(i);
            result.event_log.push_back(inst.name + " release at t = " + num(e.t) + " s");
          }
        }
        if (inst.motion == InstrumentMotion::kKinematic) {
          for (OrganRun& run : runs) run.bullet->set_pose(i, inst.script.pose(t_new));
        } else {
          const Eigen::Vector3d f = inst.script.force(t_new);
          bodies[static_cast<std::size_t>(i)]->applyCentralForce(
              btVector3(btScalar(f.x()), btScalar(f.y()), btScalar(f.z())));
        }
      }
      std::vector<OrganPhase> before;
      for (const OrganRun& run : runs) before.push_back(run.state->phase);
      world.stepSimulation(btScalar(sub_dt), 0);  // one Bullet step = one organ step (each BulletOrgan's pre-tick)
      for (std::size_t o = 0; o < runs.size(); ++o) {
        OrganRun& run = runs[o];
        const OrganState& state = *run.state;
        const BulletOrganTimes& times = run.bullet->stats().last;
        t_collision.push_back(times.collision);
        if (has_dynamic) t_coupling.push_back(times.coupling);
        if (state.phase == OrganPhase::kDeforming) {
          t_solve.push_back(times.constraint_solve);
          t_update.push_back(times.surface_update);
          if (!state.surface_current) ++result.region_steps;  // the far part left lagging (surface_interval)
        } else if (before[o] == OrganPhase::kRestoring || state.phase == OrganPhase::kRestoring) {
          t_restore.push_back(times.constraint_solve + times.surface_update);
        }
      }
      // The haptic device between this substep and the next: queries at its own rate at the tool's script pose
      // (kinematic) or its current pose (dynamic), answered from the substep's snapshot of each organ (each organ's
      // force to its haptics.csv).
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
          std::vector<Eigen::Vector3d> f;
          for (const OrganRun& run : runs) f.push_back(run.bullet->haptic_force(hi, pose));
          t_haptic.push_back(seconds_since(q0));
          for (std::size_t o = 0; o < runs.size(); ++o) runs[o].recorder->haptic(next_haptic, f[o]);
        }
      }
      for (int i = 0; i < tools; ++i) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (OrganRun& run : runs) {
          const Eigen::Vector3d f = run.bullet->force(i);
          double& peak = run.result.peak_force[static_cast<std::size_t>(i)];
          peak = std::max(peak, f.norm());
          sum += f;
        }
        double& peak = result.peak_force[static_cast<std::size_t>(i)];
        peak = std::max(peak, sum.norm());  // one organ: its own force (0 + f is f)
      }
      for (OrganRun& run : runs) {
        const OrganState& state = *run.state;
        for (; run.events_seen < state.events.size(); ++run.events_seen)
          run.result.states_visited.push_back(organ_phase_name(state.events[run.events_seen].to));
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
                     30 - filled, "", percent, now, organ_phase_name(runs.front().state->phase));
        std::fflush(stderr);
      }
    }
  }
  if (bar) std::fprintf(stderr, "\n");
  result.run_seconds = seconds_since(run_start);

  Fnv1a final_displacements;  // several organs: every organ's final displacement
  for (OrganRun& run : runs) {
    const OrganState& state = run.bullet->state();
    run.result.events = state.events;
    run.result.final_max_displacement = max_displacement(state.displacement);
    run.result.final_hash = displacement_hash(state.displacement);
    run.result.organ_warnings = state.warnings;
    final_displacements.doubles(state.displacement.data(), static_cast<std::size_t>(state.displacement.size()));
  }
  result.hash = trajectory.hex();
  result.collision = timing_of(t_collision);
  result.coupling = timing_of(t_coupling);
  result.contact_solve = timing_of(t_solve);
  result.surface_update = timing_of(t_update);
  result.restoring = timing_of(t_restore);
  result.haptic_query = timing_of(t_haptic);

  if (!several) {  // the organ's results are the run's; its folder is the run's
    OrganRun& run = runs.front();
    SceneRunResult& r = run.result;
    result.states_visited = r.states_visited;
    result.events = r.events;
    result.final_max_displacement = r.final_max_displacement;
    result.equilibrium_residual = r.equilibrium_residual;
    result.final_hash = r.final_hash;
    result.organ_warnings = r.organ_warnings;
    result.cache_note = r.cache_note;
    SceneRunSummary summary = organ_summary(*run.organ, *run.model, r, *run.bullet);
    run_part(scene, result, summary);
    run.recorder->finish(summary);
    return result;
  }
  SceneRunSummary summary;
  std::vector<NamedCount> counts;
  for (OrganRun& run : runs) {
    run.recorder->close();
    SceneRunResult& r = run.result;
    result.final_max_displacement = std::max(result.final_max_displacement, r.final_max_displacement);
    result.equilibrium_residual = std::max(result.equilibrium_residual, r.equilibrium_residual);
    OrganWarnings& w = result.organ_warnings;
    w.contact_not_converged += r.organ_warnings.contact_not_converged;
    w.constraints_dropped += r.organ_warnings.constraints_dropped;
    w.nonfinite_solution += r.organ_warnings.nonfinite_solution;
    w.bad_time_step += r.organ_warnings.bad_time_step;
    w.large_displacement += r.organ_warnings.large_displacement;
    if (!r.cache_note.empty())
      result.cache_note += (result.cache_note.empty() ? "" : "; ") + run.organ->name + ": " + r.cache_note;
    summary.organs.push_back(organ_summary(*run.organ, *run.model, r, *run.bullet));
    const SceneRunSummary& o = summary.organs.back();
    summary.mesh_source += (summary.mesh_source.empty() ? "organs: " : ", ") + run.organ->name;
    summary.vertices += o.vertices;
    summary.triangles += o.triangles;
    if (counts.empty()) counts = o.warnings;
    else
      for (std::size_t c = 0; c < counts.size(); ++c) counts[c].count += o.warnings[c].count;
    result.organs.push_back(std::move(r));
  }
  result.final_hash = final_displacements.hex();
  summary.model_seconds = result.model_seconds;
  summary.model_from_cache = std::all_of(summary.organs.begin(), summary.organs.end(),
                                         [](const SceneRunSummary& o) { return o.model_from_cache; });
  summary.cache_note = result.cache_note;
  summary.warnings = counts;
  for (int i = 0; i < tools; ++i) {
    summary.instruments.push_back(
        {result.instruments[i], 0.0, runs.front().bullet->organ_side_position(i)});
  }
  summary.equilibrium_residual = result.equilibrium_residual;
  summary.final_max_displacement = result.final_max_displacement;
  summary.final_hash = result.final_hash;
  run_part(scene, result, summary);
  write_run_summary_json(out_dir / "summary.json", summary);
  return result;
}

}  // namespace organbem
