// Organ phase machine rest / deforming / restoring with superposed restoring and BEM parts
// (include/organbem/organ_state.hpp).
#include "organbem/organ_state.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "organbem/deformation_basis.hpp"
#include "organbem/detail/range_error.hpp"

namespace organbem {

namespace {

// A face contact: frictionless, on a mesh triangle with loadable corners and barycentric weights (as select_candidates).
bool valid_face(const OrganModel& model, const ContactConstraint& c) {
  const Triangles& tri = model.spec.mesh.triangles;
  if (c.kind != ContactKind::kFrictionless || c.face >= tri.rows() || !(c.corners.transpose() == tri.row(c.face)))
    return false;
  for (int v : c.corners)
    if (!vertex_loadable(model, v)) return false;
  return c.weights.allFinite() && (c.weights.array() >= 0.0).all() && std::abs(c.weights.sum() - 1.0) <= 1e-9;
}

bool valid_constraint(const OrganModel& model, const ContactConstraint& c) {
  if (c.tool < 0) return false;
  if (is_face_contact(c) ? !valid_face(model, c) : !vertex_loadable(model, c.vertex))
    return false;  // out of range, fixed or not loadable
  if (!c.target.allFinite()) return false;
  if (c.kind == ContactKind::kCoulomb && !(c.mu >= 0.0 && std::isfinite(c.mu))) return false;
  if (c.kind == ContactKind::kFrictionless || c.kind == ContactKind::kCoulomb) {
    const double len = c.normal.norm();
    if (!(len > 0.0) || !std::isfinite(len)) return false;
  }
  return true;
}

/// The valid constraints, first one per vertex kept (a kStick one wins over frictionless ones, as in solve_contact).
std::vector<ContactConstraint> valid_constraints(const OrganModel& model, const std::vector<ContactConstraint>& in,
                                                 long& dropped) {
  std::vector<ContactConstraint> valid;
  valid.reserve(in.size());
  for (const ContactConstraint& c : in) {
    if (valid_constraint(model, c)) valid.push_back(c);
    else ++dropped;
  }
  return unique_constraints(valid, model.layout.vertex_count, &dropped);
}

double max_row_norm(const Vertices& m) { return m.rows() ? m.rowwise().norm().maxCoeff() : 0.0; }

// True if some row of a - b is longer than `limit` (no temporary: this runs every step).
bool beyond(const Vertices& a, const Vertices& b, double limit) {
  const double l2 = limit * limit;
  for (Eigen::Index v = 0; v < a.rows(); ++v)
    if ((a.row(v) - b.row(v)).squaredNorm() > l2) return true;
  return false;
}

void transition(OrganState& s, OrganPhase to, double time, const char* cause) {
  s.events.push_back({time, s.phase, to, cause});
  s.phase = to;
}

void clear_contact_outputs(OrganState& s) {
  s.solved.clear();
  s.contact_unknowns.resize(0);
  s.contact_report = ContactSolveReport{};
  s.active_contacts = 0;
  for (auto& f : s.tool_force) f.setZero();
  for (auto& t : s.tool_torque) t.setZero();
}

// Vertex v's BEM displacement from the scaled unknowns x, as vertex_displacement computes it.
void set_vertex_displacement(const OrganModel& model, const Eigen::VectorXd& x, int v, Vertices& u) {
  const int fi = model.layout.free_index[v];
  if (fi >= 0) {
    if (3 * fi + 2 < x.size()) u.row(v) = model.length_scale * x.segment<3>(3 * fi).transpose();
  } else if (model.spec.bc.displacement.rows() == model.layout.vertex_count) {
    u.row(v) = model.spec.bc.displacement.row(v);
  } else {
    u.row(v).setZero();
  }
}

}  // namespace

void refresh_surface(const OrganModel& model, OrganState& s) {
  if (s.surface_current) return;
  s.surface_current = true;
  const Eigen::Index n = model.layout.size();
  if (s.contact_unknowns.size() != n || s.bem_displacement.rows() != model.layout.vertex_count) return;
  contact_response_rows(model, solved_constraints(s), solved_solution(s, /*with_unknowns=*/false),
                        model.basis.prescribed_response, model.reachable.far_rows, s.contact_unknowns,
                        &s.solver.hat_areas(), /*full_surface=*/true);  // the far part: bem.surface_precision
  const double lag = s.time - s.surface_time;
  for (int v : model.reachable.far_vertices) {
    const Eigen::RowVector3d old = s.bem_displacement.row(v);
    set_vertex_displacement(model, s.contact_unknowns, v, s.bem_displacement);
    s.displacement.row(v) = s.restoring_displacement.row(v) + s.bem_displacement.row(v);
    if (lag > 0.0) s.velocity.row(v) += (s.bem_displacement.row(v) - old) / lag;  // the BEM part's mean velocity
  }
  s.surface_time = s.time;
}

namespace {
}  // namespace

const char* organ_phase_name(OrganPhase phase) {
  switch (phase) {
    case OrganPhase::kRest:
      return "rest";
    case OrganPhase::kDeforming:
      return "deforming";
    case OrganPhase::kRestoring:
      return "restoring";
  }
  return "unknown";
}

void validate_organ_state_options(const OrganStateOptions& options) {
  // "organ_state.NAME: RULE, got VALUE"; the scene parser reports the same rule at the value's line and column.
  const auto refuse = [](const char* name, const char* rule, const std::string& value) {
    throw RangeError::got(std::string("organ_state.") + name, rule, value);
  };
  if (options.restoring) validate_restoring(*options.restoring);
  // An unset length or speed takes its default; a set one is a real value, so it must be > 0 (large_displacement:
  // infinity switches its warning off).
  const auto positive = [&](const char* name, const std::optional<double>& v, const char* rule, bool infinite_ok) {
    if (v && !(*v > 0.0 && (infinite_ok || std::isfinite(*v)))) refuse(name, rule, error_number(*v));
  };
  positive("rest_displacement", options.rest_displacement,
           "must be finite and > 0 m (leave it unset for the default)", false);
  positive("rest_velocity", options.rest_velocity, "must be finite and > 0 m/s (leave it unset for the default)",
           false);
  if (options.max_contact_iterations < 1)
    refuse("max_contact_iterations", "must be >= 1", std::to_string(options.max_contact_iterations));
  positive("large_displacement", options.large_displacement,
           "must be > 0 m (infinity: off) (leave it unset for the default)", true);
  if (!(options.surface_interval >= 0.0) || !std::isfinite(options.surface_interval))
    refuse("surface_interval", "must be finite and >= 0 s (0 = the whole surface every step)",
           error_number(options.surface_interval));
}

OrganState make_organ_state(const OrganModel& model, const OrganStateOptions& options) {
  validate_organ_state_options(options);
  OrganState s;
  s.options = options;
  if (!options.restoring) s.options.restoring = default_restoring(model, options.density);
  const double L = model.length_scale;
  if (!s.options.large_displacement) {
    const SurfaceMesh& mesh = model.spec.mesh;
    const double thickness =
        mesh.vertices.rows() ? (mesh.vertices.colwise().maxCoeff() - mesh.vertices.colwise().minCoeff()).minCoeff() : L;
    s.options.large_displacement = 0.25 * (thickness > 0.0 ? thickness : L);
  }
  if (!s.options.rest_displacement) s.options.rest_displacement = 1e-4 * L;
  if (!s.options.rest_velocity) s.options.rest_velocity = 1e-3 * L;

  const int nv = model.layout.vertex_count;
  s.rest_displacement = vertex_displacement(model, model.basis.prescribed_response);
  if (s.rest_displacement.rows() != nv || !s.rest_displacement.allFinite()) s.rest_displacement = Vertices::Zero(nv, 3);
  s.displacement = s.rest_displacement;
  s.bem_displacement = s.rest_displacement;
  s.velocity = Vertices::Zero(nv, 3);
  s.restoring_displacement = Vertices::Zero(nv, 3);
  s.restoring_velocity = Vertices::Zero(nv, 3);
  return s;
}

StepContext prepare_step(const OrganModel& model, const OrganState& s, double dt) {
  StepContext ctx;
  ctx.dt = dt;
  set_step_contacts(model, s, ctx, s.contacts);
  return ctx;
}

void set_step_contacts(const OrganModel& model, const OrganState& s, StepContext& ctx,
                       const std::vector<ContactConstraint>& in) {
  ctx.dropped = 0;
  ctx.contacts = valid_constraints(model, in, ctx.dropped);
  ctx.evaluated = false;
  if (ctx.contacts.empty() || !(ctx.dt > 0.0) || !std::isfinite(ctx.dt)) return;
  if (ctx.ur.rows() == 0) {
    // The residual keeps decaying; the BEM part is solved for what the residual does not already provide.
    ctx.ur = s.restoring_displacement;
    ctx.vr = s.restoring_velocity;
    restore_step(*s.options.restoring, ctx.dt, ctx.ur, ctx.vr);
  }
  for (ContactConstraint& c : ctx.contacts) c.target -= constraint_interpolate(c, ctx.ur);
}

void evaluate_step(const OrganModel& model, OrganState& s, StepContext& ctx) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  ctx.evaluated = true;
  int tools = static_cast<int>(s.tool_force.size());
  for (const ContactConstraint& c : ctx.contacts) tools = std::max(tools, c.tool + 1);
  for (const ContactConstraint& c : s.contacts) tools = std::max(tools, c.tool + 1);
  ctx.force.assign(tools, Eigen::Vector3d::Zero());
  ctx.torque.assign(tools, Eigen::Vector3d::Zero());
  if (ctx.contacts.empty()) {
    ctx.solution = ContactSolution{};
    ctx.solve_seconds = 0.0;
    return;
  }
  ctx.solution = s.solver.solve(model, ctx.contacts, model.basis.prescribed_response,
                                s.options.max_contact_iterations, false);
  for (int t = 0; t < tools; ++t) {
    const Eigen::Vector3d f = tool_force(ctx.contacts, ctx.solution, t, s.solver.hat_areas());
    if (f.allFinite()) ctx.force[t] = f;
  }
  if (!ctx.centers.empty()) {  // torques about the given centres, arms to the tool-surface points
    const Eigen::VectorXd& hat = s.solver.hat_areas();
    const ContactSolution& sol = ctx.solution;
    const size_t nc = ctx.contacts.size();
    if (sol.active.size() == nc && static_cast<size_t>(sol.traction.rows()) == nc) {
      std::vector<double> size(ctx.torque.size(), 0.0);  // sum of |arm| |f|: the torque's rounding scale
      for (size_t i = 0; i < nc; ++i) {
        const ContactConstraint& c = ctx.contacts[i];
        if (!sol.active[i] || c.tool < 0 || c.tool >= tools || size_t(c.tool) >= ctx.centers.size()) continue;
        // The tool-surface point (a face contact's interpolated over its corners) and the contact's force.
        const Eigen::Vector3d p = constraint_surface_point(c, model.spec.mesh.vertices, ctx.ur);
        const Eigen::Vector3d f =
            -constraint_area(c, hat) * sol.traction.row(static_cast<Eigen::Index>(i)).transpose();
        ctx.torque[c.tool] += (p - ctx.centers[c.tool]).cross(f);
        size[c.tool] += (p - ctx.centers[c.tool]).norm() * f.norm();
      }
      // A torque at the rounding level of its sum (a sphere's normal forces all point through its centre) is zero:
      // left in, it spins a light tool that nothing resists in rotation.
      for (size_t t = 0; t < ctx.torque.size(); ++t)
        if (!ctx.torque[t].allFinite() || ctx.torque[t].norm() <= 1e-12 * size[t]) ctx.torque[t].setZero();
    }
  }
  ctx.solve_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
}

Eigen::Matrix3d step_stiffness(OrganState& s, int tool) { return s.solver.stiffness(tool); }

void step(const OrganModel& model, OrganState& s, double dt) {
  StepContext ctx = prepare_step(model, s, dt);
  commit_step(model, s, ctx);
}

void commit_step(const OrganModel& model, OrganState& s, StepContext& ctx) {
  const double dt = ctx.dt;
  if (!(dt > 0.0) || !std::isfinite(dt)) {
    ++s.warnings.bad_time_step;
    return;
  }
  if (!ctx.evaluated) evaluate_step(model, s, ctx);
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  const double solve_seconds = ctx.solve_seconds;
  const RestoringOptions& restoring = *s.options.restoring;
  const double t_new = s.time + dt;
  s.warnings.constraints_dropped += ctx.dropped;
  std::vector<ContactConstraint>& contacts = ctx.contacts;

  bool touching = false;
  Vertices& ur = ctx.ur;  // the restoring part advanced by dt, when contacts were solved
  Vertices& vr = ctx.vr;
  if (!contacts.empty()) {
    ContactSolution& sol = ctx.solution;
    const bool any_active = std::any_of(sol.active.begin(), sol.active.end(), [](char a) { return a != 0; });
    bool finite = sol.traction.allFinite();
    Vertices u_bem;
    // Region mode (surface_interval > 0): the whole surface when contact starts or the interval is up, else only the
    // reachable region's rows, on top of the last solution's x (whose far rows are as of surface_time).
    const bool region_mode = s.options.surface_interval > 0.0;
    const bool partial = region_mode && s.phase == OrganPhase::kDeforming && s.contact_unknowns.size() == model.layout.size() &&
                         t_new - s.surface_time < s.options.surface_interval * (1.0 - 1e-12);
    if (finite && any_active) {
      if (partial) {
        sol.x = s.contact_unknowns;
        contact_response_rows(model, contacts, sol, model.basis.prescribed_response, model.reachable.rows, sol.x,
                              &s.solver.hat_areas());
        if (sol.x.allFinite()) {
          u_bem = s.bem_displacement;
          for (int v : model.reachable.vertices) set_vertex_displacement(model, sol.x, v, u_bem);
        }
      } else {
        contact_response(model, contacts, sol, model.basis.prescribed_response, sol.x, &s.solver.hat_areas(),
                         /*full_surface=*/true);  // the one full-surface update (bem.surface_precision)
        if (sol.x.size() == model.layout.size() && sol.x.allFinite()) u_bem = vertex_displacement(model, sol.x);
      }
      finite = u_bem.rows() == s.displacement.rows() && u_bem.allFinite();
    }
    // Only a constraint the active set keeps is a contact: candidates it releases (gaps) leave the phase alone.
    touching = !finite || any_active;
    if (touching) {
      if (s.phase != OrganPhase::kDeforming) transition(s, OrganPhase::kDeforming, t_new, "contact");
      s.restoring_displacement = std::move(ur);
      s.restoring_velocity = std::move(vr);
      if (!sol.converged) ++s.warnings.contact_not_converged;
      Vertices bem_before;
      if (region_mode && finite && !partial && !s.surface_current) bem_before = s.bem_displacement;
      if (finite) {
        s.bem_displacement = std::move(u_bem);
      } else {
        ++s.warnings.nonfinite_solution;  // keep the previous BEM part and report no traction
        sol = empty_contact_solution(static_cast<int>(contacts.size()));
        sol.converged = false;
      }
      Vertices u_new = s.restoring_displacement + s.bem_displacement;
      s.velocity = (u_new - s.displacement) / dt;
      if (bem_before.rows() && t_new - s.surface_time > dt) {
        // The far part caught up over the lag, not over dt: its BEM velocity is the mean over the lag.
        const double w = 1.0 / (t_new - s.surface_time) - 1.0 / dt;
        for (int v : model.reachable.far_vertices) s.velocity.row(v) += w * (s.bem_displacement.row(v) - bem_before.row(v));
      }
      s.displacement = std::move(u_new);
      if (region_mode && finite) {
        s.surface_current = !partial;
        if (!partial) s.surface_time = t_new;
      }
      s.active_contacts = 0;
      int tools = 0;
      for (size_t i = 0; i < contacts.size(); ++i) {
        tools = std::max(tools, contacts[i].tool + 1);
        if (i < sol.active.size() && sol.active[i]) ++s.active_contacts;
      }
      tools = std::max(tools, static_cast<int>(s.tool_force.size()));
      s.tool_force.assign(tools, Eigen::Vector3d::Zero());
      s.tool_torque.assign(tools, Eigen::Vector3d::Zero());
      if (sol.x.size() == model.layout.size()) {
        // Torque arms are the deformed positions (tool_reaction reads them from x): add the restoring part to the
        // displacement blocks of a copy, so the arm is the whole surface u_res + u_bem.
        ContactSolution arms = sol;
        const double inv_l = 1.0 / model.length_scale;
        for (int v = 0; v < model.layout.vertex_count; ++v) {
          const int fi = model.layout.free_index[v];
          if (fi >= 0) arms.x.segment<3>(3 * fi) += inv_l * s.restoring_displacement.row(v).transpose();
        }
        for (int t = 0; t < tools; ++t) {
          const bool used = std::any_of(contacts.begin(), contacts.end(),
                                        [t](const ContactConstraint& c) { return c.tool == t; });
          if (!used) continue;
          const Eigen::Vector3d center =
              t < static_cast<int>(s.tool_centers.size()) ? s.tool_centers[t] : Eigen::Vector3d::Zero();
          Eigen::Vector3d f = Eigen::Vector3d::Zero(), m = Eigen::Vector3d::Zero();
          tool_reaction(model, contacts, arms, t, center, f, m);
          if (f.allFinite() && m.allFinite()) {
            s.tool_force[t] = f;
            s.tool_torque[t] = m;
          }
        }
      }
      // The outputs: one record per solved contact; the unknowns kept for the far part and the next region update.
      s.solved.resize(contacts.size());
      for (size_t i = 0; i < contacts.size(); ++i) {
        SolvedContact& r = s.solved[i];
        const auto row = static_cast<Eigen::Index>(i);
        r.constraint = std::move(contacts[i]);
        r.active = i < sol.active.size() && sol.active[i];
        r.traction = row < sol.traction.rows() ? Eigen::Vector3d(sol.traction.row(row).transpose())
                                               : Eigen::Vector3d::Zero();
        r.sliding = i < sol.sliding.size() && sol.sliding[i];
        r.slip = row < sol.slip.rows() ? Eigen::Vector3d(sol.slip.row(row).transpose()) : Eigen::Vector3d::Zero();
      }
      s.contact_report = {sol.iterations, sol.converged, sol.dropped, sol.regularized};
      s.contact_unknowns = std::move(sol.x);
    }
  }
  if (!touching) {
    // Every tool the caller named keeps a (zero) force entry, touching or not.
    int tools = static_cast<int>(s.tool_force.size());
    for (const ContactConstraint& c : s.contacts) tools = std::max(tools, c.tool + 1);
    s.tool_force.resize(tools, Eigen::Vector3d::Zero());
    s.tool_torque.resize(tools, Eigen::Vector3d::Zero());
    const bool advanced = s.phase == OrganPhase::kRestoring && ur.rows() > 0;  // released candidates only
    if (s.phase == OrganPhase::kDeforming) {
      refresh_surface(model, s);  // region mode: the far part of the last surface first
      // Start from the last surface with the velocity it had: no jump.
      transition(s, OrganPhase::kRestoring, t_new, "release");
      s.restoring_displacement = s.displacement - s.rest_displacement;
      s.restoring_velocity = s.velocity;
      s.bem_displacement = s.rest_displacement;
    }
    clear_contact_outputs(s);
    if (s.phase == OrganPhase::kRestoring) {
      if (advanced) {  // already advanced for the contact solve: the same step, not a second one
        s.restoring_displacement = std::move(ur);
        s.restoring_velocity = std::move(vr);
      } else {
        restore_step(restoring, dt, s.restoring_displacement, s.restoring_velocity);
      }
      s.displacement = s.rest_displacement + s.restoring_displacement;
      s.velocity = s.restoring_velocity;
      if (max_row_norm(s.restoring_displacement) < *s.options.rest_displacement &&
          max_row_norm(s.restoring_velocity) < *s.options.rest_velocity) {
        transition(s, OrganPhase::kRest, t_new, "settled");
        s.restoring_displacement.setZero();
        s.restoring_velocity.setZero();
        s.displacement = s.rest_displacement;
        s.velocity.setZero();
      }
    }
  }
  if (s.phase != OrganPhase::kRest && beyond(s.displacement, s.rest_displacement, *s.options.large_displacement))
    ++s.warnings.large_displacement;
  s.time = t_new;
  ++s.steps;
  s.last_step_times.constraint_solve = solve_seconds;
  s.last_step_times.surface_update = std::chrono::duration<double>(Clock::now() - t_start).count();
}

std::vector<ContactConstraint> solved_constraints(const OrganState& state) {
  std::vector<ContactConstraint> out;
  out.reserve(state.solved.size());
  for (const SolvedContact& r : state.solved) out.push_back(r.constraint);
  return out;
}

ContactSolution solved_solution(const OrganState& state, bool with_unknowns) {
  ContactSolution sol = empty_contact_solution(static_cast<int>(state.solved.size()));
  for (size_t i = 0; i < state.solved.size(); ++i) {
    const SolvedContact& r = state.solved[i];
    const auto row = static_cast<Eigen::Index>(i);
    sol.active[i] = r.active ? 1 : 0;
    sol.traction.row(row) = r.traction.transpose();
    sol.sliding[i] = r.sliding ? 1 : 0;
    sol.slip.row(row) = r.slip.transpose();
  }
  if (with_unknowns) sol.x = state.contact_unknowns;
  sol.iterations = state.contact_report.iterations;
  sol.converged = state.contact_report.converged;
  sol.dropped = state.contact_report.dropped;
  sol.regularized = state.contact_report.regularized;
  return sol;
}

}  // namespace organbem
