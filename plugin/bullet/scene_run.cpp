/// @file Scripted instrument scenes on a Bullet world: the step loop, forces.csv, poses.csv, VTK frames, summary.json, PNG snapshots.
#include "organbem/scene_run.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>

#include <btBulletDynamicsCommon.h>

#include "organbem/bullet_organ.hpp"
#include "organbem/bullet_shapes.hpp"
#include "organbem/contact_detection.hpp"
#include "organbem/error.hpp"
#include "organbem/detail/hash.hpp"
#include "organbem/visual_mapping.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/result_io.hpp"
#include "organbem/subprocess.hpp"
#include "organbem/surface_png.hpp"

namespace organbem {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string num(double value) { return json_number(value); }

std::string fixed3(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.3f", value);
  return buffer;
}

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

std::ofstream open_file(const fs::path& path) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path.string() + ": cannot write the file");
  return out;
}

void close_file(std::ofstream& out, const fs::path& path) {
  out.close();
  if (!out) throw Error(path.string() + ": writing failed");
}

double max_norm(const Vertices& u) {
  double m = 0.0;
  for (Eigen::Index v = 0; v < u.rows(); ++v) m = std::max(m, u.row(v).norm());
  return m;
}

/// Per-vertex traction (Pa) and contact flag of the active constraints.
void contact_fields(const OrganState& state, Eigen::Index vertices, Vertices& traction, std::vector<char>& flag) {
  traction = Vertices::Zero(vertices, 3);
  flag.assign(static_cast<std::size_t>(vertices), 0);
  if (state.phase != OrganPhase::kDeforming) return;
  const auto& c = state.solved_contacts;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (i >= state.contact.active.size() || !state.contact.active[i]) continue;
    if (is_face_contact(c[i])) {  // its corners, with their share of the point's traction (weights_i area / hat_i)
      const Eigen::VectorXd& hat = state.solver.hat_areas();
      const double area = constraint_area(c[i], hat);
      for (int a = 0; a < 3; ++a) {
        const int v = c[i].corners[a];
        if (v < 0 || v >= vertices || v >= hat.size() || !(hat[v] > 0.0)) continue;
        flag[static_cast<std::size_t>(v)] = 1;
        if (static_cast<Eigen::Index>(i) < state.contact.traction.rows())
          traction.row(v) += (c[i].weights[a] * area / hat[v]) * state.contact.traction.row(static_cast<Eigen::Index>(i));
      }
      continue;
    }
    const int v = c[i].vertex;
    if (v < 0 || v >= vertices) continue;
    flag[static_cast<std::size_t>(v)] = 1;
    if (static_cast<Eigen::Index>(i) < state.contact.traction.rows()) {
      traction.row(v) = state.contact.traction.row(static_cast<Eigen::Index>(i));
    }
  }
}

void write_frame_vtp(const fs::path& path, const SurfaceMesh& mesh, const OrganState& state) {
  Vertices traction;
  std::vector<char> flag;
  const Eigen::Index nv = mesh.vertices.rows();
  contact_fields(state, nv, traction, flag);
  std::ostringstream o;
  o.precision(9);
  o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
    << "<PolyData>\n<Piece NumberOfPoints=\"" << nv << "\" NumberOfPolys=\"" << mesh.triangles.rows() << "\">\n"
    << "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) {
    const Eigen::RowVector3d p = mesh.vertices.row(v) + state.displacement.row(v);
    o << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  }
  o << "</DataArray>\n</Points>\n<Polys>\n<DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">\n";
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    o << mesh.triangles(f, 0) << ' ' << mesh.triangles(f, 1) << ' ' << mesh.triangles(f, 2) << '\n';
  }
  o << "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n";
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) o << 3 * (f + 1) << '\n';
  o << "</DataArray>\n</Polys>\n<PointData Vectors=\"displacement\">\n"
    << "<DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) {
    o << state.displacement(v, 0) << ' ' << state.displacement(v, 1) << ' ' << state.displacement(v, 2) << '\n';
  }
  o << "</DataArray>\n<DataArray type=\"Float64\" Name=\"traction\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) o << traction(v, 0) << ' ' << traction(v, 1) << ' ' << traction(v, 2) << '\n';
  o << "</DataArray>\n<DataArray type=\"UInt8\" Name=\"contact\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) o << (flag[static_cast<std::size_t>(v)] ? 1 : 0) << '\n';
  o << "</DataArray>\n</PointData>\n</Piece>\n</PolyData>\n</VTKFile>\n";
  std::ofstream out = open_file(path);
  out << o.str();
  close_file(out, path);
}

void json_timing(std::ostream& o, const char* name, const PhaseTiming& t, bool last) {
  o << "    " << json_quote(name) << ": {\"samples\": " << t.samples << ", \"median_s\": " << num(t.median)
    << ", \"p99_s\": " << num(t.p99) << "}" << (last ? "\n" : ",\n");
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

  fs::create_directories(out_dir);
  // An output folder used before: clear what this run writes, so that no stale frame, snapshot or summary of an
  // earlier run stays beside this one's files (a failed run then leaves no old summary.json either).
  {
    std::error_code ec;
    for (const char* name : {"summary.json", "forces.csv", "poses.csv", "samples.csv", "haptics.csv", "frames.pvd"})
      fs::remove(out_dir / name, ec);
    fs::remove_all(out_dir / "frames", ec);
    for (const auto& e : fs::directory_iterator(out_dir, ec)) {
      const std::string n = e.path().filename().string();
      if (n.rfind("snapshot_", 0) == 0 && e.path().extension() == ".png") fs::remove(e.path(), ec);
    }
  }
  const fs::path csv_path = out_dir / "forces.csv";
  std::ofstream csv = open_file(csv_path);
  csv << "t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement\n";
  csv.precision(10);
  const fs::path poses_path = out_dir / "poses.csv";
  std::ofstream poses = open_file(poses_path);
  poses << "t,instrument,x,y,z,qw,qx,qy,qz\n";
  poses.precision(12);
  // A few sampled vertices for regression traces: six loadable vertices spread over the loadable list.
  std::vector<int> sampled;
  {
    std::vector<int> loadable;
    for (int v = 0; v < static_cast<int>(nv); ++v)
      if (vertex_loadable(*model, v)) loadable.push_back(v);
    const std::size_t n = std::min<std::size_t>(6, loadable.size());
    for (std::size_t i = 0; i < n; ++i) sampled.push_back(loadable[(2 * i + 1) * loadable.size() / (2 * n)]);
  }
  const fs::path samples_path = out_dir / "samples.csv";
  std::ofstream samples = open_file(samples_path);
  samples << "t,vertex,ux,uy,uz\n";
  samples.precision(10);
  std::ostringstream pvd;
  pvd << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      << "<Collection>\n";
  if (out_spec.vtk) fs::create_directories(out_dir / "frames");
  // organ.visual: the rendered surface follows the physics one (bound once, written beside each frame as part 1).
  std::optional<VisualMapping> visual_map;
  if (scene.visual && out_spec.vtk) visual_map = bind_visual(mesh, scene.visual->vertices);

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
    const double max_u = max_norm(state.displacement);
    // Equilibrium of the organ: the support reaction (traction integrated over the fixed vertices) must balance the
    // force the tools feel, within the BEM error.
    if (state.phase == OrganPhase::kDeforming && state.contact.x.size() == model->layout.size()) {
      Eigen::Vector3d tools_sum = Eigen::Vector3d::Zero();
      for (const Eigen::Vector3d& f : state.tool_force) tools_sum += f;
      if (tools_sum.norm() > 0.0) {
        try {  // commit_step keeps only finite states, so this cannot throw; if it ever did, say so and go on
          const StaticSolution s = expand_solution(*model, state.contact.x, SurfaceLoad{});
          result.equilibrium_residual =
              std::max(result.equilibrium_residual, (s.reaction_force - tools_sum).norm() / tools_sum.norm());
        } catch (const Error& e) {
          result.warnings.push_back("frame at t = " + num(t) + " s: no equilibrium residual: " + e.what());
        }
      }
    }
    for (int i = 0; i < tools; ++i) {
      const Eigen::Vector3d f = i < static_cast<int>(state.tool_force.size()) ? state.tool_force[i]
                                                                                : Eigen::Vector3d::Zero();
      const Eigen::Vector3d m = i < static_cast<int>(state.tool_torque.size()) ? state.tool_torque[i]
                                                                                 : Eigen::Vector3d::Zero();
      csv << t << ',' << scene.instruments[static_cast<std::size_t>(i)].name << ',' << f.x() << ',' << f.y() << ','
          << f.z() << ',' << m.x() << ',' << m.y() << ',' << m.z() << ',' << organ.contact_vertices(i) << ','
          << organ_phase_name(state.phase) << ',' << max_u << '\n';
      const Eigen::Vector3d x = organ.organ_side_position(i);
      const Eigen::Quaterniond q(pose_from_bullet(organ.body(i)->getWorldTransform()).linear());
      poses << t << ',' << scene.instruments[static_cast<std::size_t>(i)].name << ',' << x.x() << ',' << x.y() << ','
            << x.z() << ',' << q.w() << ',' << q.x() << ',' << q.y() << ',' << q.z() << '\n';
    }
    trajectory.doubles(state.displacement.data(), static_cast<std::size_t>(state.displacement.size()));
    for (int i = 0; i < tools; ++i) {
      const Eigen::Vector3d f = organ.force(i);
      trajectory.doubles(f.data(), 3);
    }
    for (const int v : sampled) {
      samples << t << ',' << v << ',' << state.displacement(v, 0) << ',' << state.displacement(v, 1) << ','
              << state.displacement(v, 2) << '\n';
    }
    if (out_spec.vtk) {
      char name[64];
      std::snprintf(name, sizeof(name), "frames/frame_%05ld.vtp", k);
      write_frame_vtp(out_dir / name, mesh, state);
      pvd << "  <DataSet timestep=\"" << num(t) << "\" group=\"\" part=\"0\" file=\"" << name << "\"/>\n";
      if (visual_map) {
        OrganState shown;  // the visual surface's displacement; no contact fields
        shown.displacement = map_visual(mesh, *visual_map, state.displacement) - scene.visual->vertices;
        std::snprintf(name, sizeof(name), "frames/visual_%05ld.vtp", k);
        write_frame_vtp(out_dir / name, *scene.visual, shown);
        pvd << "  <DataSet timestep=\"" << num(t) << "\" group=\"\" part=\"1\" file=\"" << name << "\"/>\n";
      }
    }
    ++result.frames;
  };

  const auto maybe_snapshot = [&]() {
    while (next_snapshot < out_spec.snapshots.size() &&
           now >= out_spec.snapshots[next_snapshot] - 0.5 * sim.dt) {
      const double want = out_spec.snapshots[next_snapshot++];
      if (!options.snapshots) continue;
      organ.state();  // the whole surface
      const fs::path png = out_dir / ("snapshot_" + fixed3(want) + ".png");
      std::vector<PictureMarker> marks;
      for (std::size_t i = 0; i < scene.instruments.size() && i < state.tool_centers.size(); ++i)
        marks.push_back({scene.instruments[i].name, state.tool_centers[i]});
      const std::string why =
          write_surface_png(png, mesh, state.displacement,
                            "t = " + fixed3(now) + " s, max |u| = " + fixed3(1000.0 * max_norm(state.displacement)) + " mm",
                            marks);
      if (why.empty()) {
        ++result.snapshots_written;
      } else {
        result.warnings.push_back("snapshot at t = " + fixed3(want) + " s skipped: " + why);
      }
    }
  };

  std::ofstream haptics_csv;
  std::vector<double> t_haptic;
  long haptic_q = 0;  // next haptic query: t = haptic_q / rate_hz
  if (scene.haptics) {
    organ.enable_haptics(scene.haptics->instrument);
    haptics_csv = open_file(out_dir / "haptics.csv");
    haptics_csv << "t,fx,fy,fz\n";
    haptics_csv.precision(10);
  }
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
          haptics_csv << next_haptic << ',' << f.x() << ',' << f.y() << ',' << f.z() << '\n';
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
  close_file(csv, csv_path);
  close_file(poses, poses_path);
  close_file(samples, samples_path);
  if (out_spec.vtk) {
    pvd << "</Collection>\n</VTKFile>\n";
    const fs::path pvd_path = out_dir / "frames.pvd";
    std::ofstream p = open_file(pvd_path);
    p << pvd.str();
    close_file(p, pvd_path);
  }

  result.events = state.events;
  result.final_max_displacement = max_norm(state.displacement);
  result.hash = trajectory.hex();
  result.final_hash = displacement_hash(state.displacement);
  result.collision = timing_of(t_collision);
  result.coupling = timing_of(t_coupling);
  result.contact_solve = timing_of(t_solve);
  result.surface_update = timing_of(t_update);
  result.restoring = timing_of(t_restore);
  result.haptic_query = timing_of(t_haptic);
  result.organ_warnings = state.warnings;

  // --- summary.json ---
  std::ostringstream o;
  o << "{\n  \"scene\": " << json_quote(scene.file.string()) << ",\n  \"mesh_source\": " << json_quote(scene.mesh_source)
    << ",\n  \"vertices\": " << nv << ",\n  \"triangles\": " << mesh.triangles.rows()
    << ",\n  \"dt\": " << num(sim.dt) << ",\n  \"substeps\": " << substeps << ",\n  \"duration\": " << num(sim.duration)
    << ",\n  \"steps\": " << result.steps << ",\n  \"frames\": " << result.frames
    << ",\n  \"model_seconds\": " << num(result.model_seconds) << ",\n  \"model_from_cache\": "
    << (model->timings.from_cache ? "true" : "false") << ",\n  \"cache_note\": " << json_quote(result.cache_note)
    << ",\n  \"run_seconds\": " << num(result.run_seconds) << ",\n  \"timings\": {\n";
  json_timing(o, "collision", result.collision, false);
  json_timing(o, "coupling", result.coupling, false);
  json_timing(o, "constraint_solve", result.contact_solve, false);
  json_timing(o, "surface_update", result.surface_update, false);
  json_timing(o, "restoring", result.restoring, !scene.haptics);
  if (scene.haptics) json_timing(o, "haptic_query", result.haptic_query, true);
  o << "  },\n  \"timings_note\": \"per organ step; collision = contact queries + BVH refit; coupling = implicit "
       "Newton solves of dynamic instruments; constraint_solve = capacitance solve while deforming; surface_update = "
       "the rest of the organ step while deforming; restoring = organ step while restoring\",\n  \"events\": [";
  for (std::size_t i = 0; i < result.event_log.size(); ++i) o << (i ? ", " : "") << json_quote(result.event_log[i]);
  o << "],\n  \"states_visited\": [";
  for (std::size_t i = 0; i < result.states_visited.size(); ++i) {
    o << (i ? ", " : "") << json_quote(result.states_visited[i]);
  }
  o << "],\n  \"transitions\": [";
  for (std::size_t i = 0; i < result.events.size(); ++i) {
    const PhaseEvent& e = result.events[i];
    o << (i ? ",\n" : "\n") << "    {\"time\": " << num(e.time) << ", \"from\": " << json_quote(organ_phase_name(e.from))
      << ", \"to\": " << json_quote(organ_phase_name(e.to)) << ", \"cause\": " << json_quote(e.cause) << "}";
  }
  o << (result.events.empty() ? "]" : "\n  ]") << ",\n  \"warnings\": {\"contact_not_converged\": "
    << state.warnings.contact_not_converged << ", \"constraints_dropped\": " << state.warnings.constraints_dropped
    << ", \"nonfinite_solution\": " << state.warnings.nonfinite_solution
    << ", \"bad_time_step\": " << state.warnings.bad_time_step
    << ", \"large_displacement\": " << state.warnings.large_displacement
    << ", \"newton_not_converged\": " << organ.stats().newton_not_converged
    << ", \"shadow_resyncs\": " << organ.stats().shadow_resyncs
    << ", \"tunnelling\": " << organ.stats().warnings.tunnelling
    << ", \"energy_injection\": " << organ.stats().warnings.energy_injection
    << ", \"tool_out_of_range\": " << organ.stats().warnings.tool_out_of_range
    << ", \"bad_substeps\": " << organ.stats().warnings.bad_substeps
    << ", \"nonfinite_forces\": " << organ.stats().warnings.nonfinite_forces << "},\n  \"messages\": [";
  for (std::size_t i = 0; i < result.warnings.size(); ++i) o << (i ? ", " : "") << json_quote(result.warnings[i]);
  o << "],\n  \"instruments\": [";
  for (int i = 0; i < tools; ++i) {
    o << (i ? ",\n" : "\n") << "    {\"name\": " << json_quote(result.instruments[static_cast<std::size_t>(i)])
      << ", \"peak_force\": " << num(result.peak_force[static_cast<std::size_t>(i)])
      << ", \"final_position\": [" << num(organ.organ_side_position(i).x()) << ", "
      << num(organ.organ_side_position(i).y()) << ", " << num(organ.organ_side_position(i).z()) << "]}";
  }
  o << "\n  ],\n  \"equilibrium_residual\": " << num(result.equilibrium_residual)
    << ",\n  \"final_max_displacement\": " << num(result.final_max_displacement)
    << ",\n  \"hash\": " << json_quote(result.hash) << ",\n  \"final_hash\": " << json_quote(result.final_hash)
    << "\n}\n";
  const fs::path summary_path = out_dir / "summary.json";
  std::ofstream s = open_file(summary_path);
  s << o.str();
  close_file(s, summary_path);
  return result;
}

}  // namespace organbem
