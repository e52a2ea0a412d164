// Organ phase machine (plugin/core/organ_state.cpp): rest -> deforming -> restoring -> rest with a scripted probe on
// box_patch_spec(4), each transition on time and recorded, no pop at any transition (re-contact during restoring
// included), reaction forces only while deforming, warnings counted instead of thrown.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "organbem/error.hpp"
#include "organbem/organ_state.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

constexpr double kLifted = std::numeric_limits<double>::quiet_NaN();  // tool script value: away from the organ

const std::shared_ptr<const OrganModel>& box_model() {
  static const std::shared_ptr<const OrganModel> model =
      build_organ_model(box_patch_spec(4, 1.0e4, 0.45, ModelOptions{}));
  return model;
}

/// The top vertex nearest the centre of the top face (x = y = 0, z = 0.05 m).
int top_center_vertex(const OrganModel& model) {
  const Vertices& x = model.spec.mesh.vertices;
  int best = -1;
  for (int v = 0; v < x.rows(); ++v)
    if (x(v, 2) > 0.05 - 1e-9 && (best < 0 || x.row(v).head<2>().norm() < x.row(best).head<2>().norm())) best = v;
  return best;
}

int a_fixed_vertex(const OrganModel& model) {
  for (int v = 0; v < model.layout.vertex_count; ++v)
    if (model.layout.free_index[v] < 0) return v;
  return -1;
}

double max_row_norm(const Vertices& m) { return m.rows() ? m.rowwise().norm().maxCoeff() : 0.0; }

/// What one step did, and the bound the no-pop rule allows it.
struct StepRecord {
  int n = 0;                                   ///< Step number (1-based).
  OrganPhase before = OrganPhase::kRest, after = OrganPhase::kRest;
  double jump = 0.0;   ///< Largest per-vertex |u_new - u_old| (m).
  double bound = 0.0;  ///< Tool's own motion (if in contact) + restoring decay of the step (+ rest snap) (m).
  double force_z = 0.0;     ///< z force on tool 0 (N).
  double force_norm = 0.0;  ///< Largest |force| + |torque| over the tools.
  bool contact = false;
};

/// Drives a state with a flat probe on one vertex: tool tip displacement d(n) along z (NaN = lifted away); the probe
/// is in contact when its tip is at or below the current surface (as a scene's collision detection would see it).
struct ProbeRun {
  const OrganModel& model;
  OrganState state;
  int vertex;
  ContactKind kind;
  double dt;
  std::vector<StepRecord> records;
  double previous_tip = kLifted;

  ProbeRun(const OrganModel& m, int v, ContactKind k, double step, const OrganStateOptions& options = {})
      : model(m), state(make_organ_state(m, options)), vertex(v), kind(k), dt(step) {}

  void advance(double tip) {
    StepRecord r;
    r.n = static_cast<int>(records.size()) + 1;
    r.before = state.phase;
    const Vertices u_old = state.displacement;
    const double surface = u_old(vertex, 2);
    r.contact = !std::isnan(tip) && tip < surface + 1e-9;
    state.contacts.clear();
    if (r.contact) {
      ContactConstraint c;
      c.vertex = vertex;
      c.tool = 0;
      c.kind = kind;
      c.target = Eigen::Vector3d(0.0, 0.0, tip);
      c.normal = Eigen::Vector3d(0.0, 0.0, -1.0);  // from the tool into the organ (downwards)
      state.contacts.push_back(c);
    }
    // Independent prediction of the restoring part's motion this step.
    Vertices pu, pv;
    if (!r.contact && state.phase == OrganPhase::kDeforming) {
      pu = u_old - state.rest_displacement;
      pv = state.velocity;
    } else {
      pu = state.restoring_displacement;
      pv = state.restoring_velocity;
    }
    Vertices qu = pu, qv = pv;
    restore_step(*state.options.restoring, dt, qu, qv);
    const double decay = max_row_norm(qu - pu);
    const double tool_motion = r.contact && !std::isnan(previous_tip) ? std::abs(tip - previous_tip) : 0.0;

    step(model, state, dt);

    r.after = state.phase;
    r.jump = max_row_norm(state.displacement - u_old);
    r.bound = tool_motion + decay + (r.after == OrganPhase::kRest && r.before != OrganPhase::kRest
                                         ? *state.options.rest_displacement
                                         : 0.0);
    r.force_z = state.tool_force.empty() ? 0.0 : state.tool_force[0].z();
    for (size_t t = 0; t < state.tool_force.size(); ++t)
      r.force_norm = std::max(r.force_norm, state.tool_force[t].norm() + state.tool_torque[t].norm());
    records.push_back(r);
    previous_tip = tip;
  }

  /// First step whose phase after it is `p` at or after step `from` (1-based), or -1.
  int first(OrganPhase p, int from = 1) const {
    for (const StepRecord& r : records)
      if (r.n >= from && r.after == p && r.before != p) return r.n;
    return -1;
  }
};

/// First step n >= 1 after which the analytic restoring of (u0, v0) is below both rest thresholds.
int predicted_settling_steps(const OrganState& s, const Vertices& u0, const Vertices& v0, double dt) {
  const RestoringOptions& o = *s.options.restoring;
  for (int n = 1; n < 100000; ++n) {
    const Eigen::Matrix2d P = restoring_propagator(o.stiffness, o.damping, n * dt);  // one exact step of n dt
    if (max_row_norm(P(0, 0) * u0 + P(0, 1) * v0) < *s.options.rest_displacement &&
        max_row_norm(P(1, 0) * u0 + P(1, 1) * v0) < *s.options.rest_velocity)
      return n;
  }
  return -1;
}

void expect_no_pop(const ProbeRun& run, const char* label, double* worst_transition_ratio, double* worst_ratio) {
  for (const StepRecord& r : run.records) {
    const double ratio = r.bound > 0.0 ? r.jump / r.bound : (r.jump > 0.0 ? INFINITY : 0.0);
    *worst_ratio = std::max(*worst_ratio, ratio);
    if (r.before == r.after) continue;
    *worst_transition_ratio = std::max(*worst_transition_ratio, ratio);
    std::printf("  %s step %3d %-9s -> %-9s jump %.4g m, bound %.4g m (ratio %.3f)\n", label, r.n,
                organ_phase_name(r.before), organ_phase_name(r.after), r.jump, r.bound, ratio);
    EXPECT_LE(r.jump, r.bound * (1.0 + 1e-9) + 1e-15)
        << label << ": pop at step " << r.n << " " << organ_phase_name(r.before) << " -> " << organ_phase_name(r.after);
  }
}

void expect_forces_only_while_deforming(const ProbeRun& run) {
  for (const StepRecord& r : run.records) {
    if (r.after != OrganPhase::kDeforming) {
      EXPECT_EQ(r.force_norm, 0.0) << "step " << r.n;
    }
  }
}

/// Press (0.1 mm per step from 0.95 mm above to 3.05 mm deep), hold, lift off at 1 mm per step: the palpation scene.
/// The first contact step penetrates 0.05 mm (half a tool step) into the rest surface.
std::vector<double> palpation_script(int* contact_step, int* release_step) {
  std::vector<double> tip;
  for (int i = 0; i < 10; ++i) tip.push_back(kLifted);                   // rest
  for (int i = 0; i <= 40; ++i) tip.push_back(0.95e-3 - i * 1e-4);       // descend to -3.05 mm
  for (int i = 0; i < 20; ++i) tip.push_back(tip.back());                // hold
  for (int i = 1; i <= 8; ++i) tip.push_back(-3e-3 + i * 1e-3);          // lift off, faster than the organ follows
  for (int i = 0; i < 400; ++i) tip.push_back(kLifted);
  // Where the transitions must be: first tip below the (rest) surface; first tip above the held surface.
  *contact_step = -1;
  for (size_t i = 0; i < tip.size(); ++i)
    if (!std::isnan(tip[i]) && tip[i] < 1e-9) {
      *contact_step = static_cast<int>(i) + 1;
      break;
    }
  *release_step = 10 + 41 + 20 + 1;
  return tip;
}

void run_palpation(ContactKind kind, const char* label, double* worst_transition, double* worst) {
  const OrganModel& model = *box_model();
  const int v = top_center_vertex(model);
  ASSERT_GE(v, 0);
  const double dt = 1e-3;
  ProbeRun run(model, v, kind, dt);
  int contact_step = 0, release_step = 0;
  const std::vector<double> script = palpation_script(&contact_step, &release_step);
  Vertices u_release, v_release;
  for (size_t i = 0; i < script.size(); ++i) {
    if (static_cast<int>(i) + 1 == release_step) {
      u_release = run.state.displacement - run.state.rest_displacement;
      v_release = run.state.velocity;
    }
    run.advance(script[i]);
  }
  const OrganState& s = run.state;
  // Sequence and events.
  ASSERT_EQ(s.events.size(), 3u) << label;
  EXPECT_EQ(s.events[0].from, OrganPhase::kRest);
  EXPECT_EQ(s.events[0].to, OrganPhase::kDeforming);
  EXPECT_EQ(s.events[0].cause, "contact");
  EXPECT_EQ(s.events[1].from, OrganPhase::kDeforming);
  EXPECT_EQ(s.events[1].to, OrganPhase::kRestoring);
  EXPECT_EQ(s.events[1].cause, "release");
  EXPECT_EQ(s.events[2].from, OrganPhase::kRestoring);
  EXPECT_EQ(s.events[2].to, OrganPhase::kRest);
  EXPECT_EQ(s.events[2].cause, "settled");
  EXPECT_EQ(s.phase, OrganPhase::kRest);
  // Each transition within one step of where it must be.
  const int got_contact = run.first(OrganPhase::kDeforming);
  const int got_release = run.first(OrganPhase::kRestoring);
  const int got_rest = run.first(OrganPhase::kRest, got_release);
  const int want_rest = release_step - 1 + predicted_settling_steps(s, u_release, v_release, dt);
  std::printf("  %s: contact at step %d (expected %d), release %d (%d), rest %d (%d, analytic)\n", label, got_contact,
              contact_step, got_release, release_step, got_rest, want_rest);
  EXPECT_LE(std::abs(got_contact - contact_step), 1);
  EXPECT_LE(std::abs(got_release - release_step), 1);
  EXPECT_LE(std::abs(got_rest - want_rest), 1);
  EXPECT_NEAR(s.events[0].time, got_contact * dt, 1e-12);
  EXPECT_NEAR(s.events[1].time, got_release * dt, 1e-12);
  EXPECT_NEAR(s.events[2].time, got_rest * dt, 1e-12);
  // The probe held the vertex at the tool tip, and the organ pushed back on the tool.
  const StepRecord& held = run.records[release_step - 2];
  EXPECT_EQ(held.after, OrganPhase::kDeforming);
  EXPECT_GT(held.force_z, 0.0);
  std::printf("  %s: held at 3.05 mm, force on the tool %.4g N\n", label, held.force_z);
  expect_forces_only_while_deforming(run);
  expect_no_pop(run, label, worst_transition, worst);
  EXPECT_EQ(s.warnings.constraints_dropped, 0);
  EXPECT_EQ(s.warnings.contact_not_converged, 0);
  EXPECT_EQ(s.warnings.nonfinite_solution, 0);
  EXPECT_TRUE((s.displacement.array() == 0.0).all());
}

TEST(OrganState, PalpationGoesRestDeformingRestoringRestWithoutPop) {
  double worst_transition = 0.0, worst = 0.0;
  run_palpation(ContactKind::kFrictionless, "frictionless", &worst_transition, &worst);
  run_palpation(ContactKind::kStick, "stick", &worst_transition, &worst);
  std::printf("palpation: worst jump / bound at transitions %.4f, over all steps %.4f\n", worst_transition, worst);
}

TEST(OrganState, RecontactDuringRestoringDoesNotPop) {
  const OrganModel& model = *box_model();
  const int v = top_center_vertex(model);
  const double dt = 1e-3;
  for (ContactKind kind : {ContactKind::kFrictionless, ContactKind::kStick}) {
    const char* label = kind == ContactKind::kStick ? "stick" : "frictionless";
    ProbeRun run(model, v, kind, dt);
    std::vector<double> tip;
    for (int i = 0; i <= 30; ++i) tip.push_back(0.5e-4 - i * 1e-4);  // press to -2.95 mm
    for (int i = 0; i < 5; ++i) tip.push_back(tip.back());           // hold
    tip.push_back(-1e-3);                                            // lift off to -1 mm (release)
    const int lift_off = static_cast<int>(tip.size());
    for (int i = 1; i <= 20; ++i) tip.push_back(-1e-3 - i * 1e-4);  // come back down onto the rising surface
    for (int i = 0; i < 10; ++i) tip.push_back(-3e-3);          // hold
    for (int i = 1; i <= 8; ++i) tip.push_back(-3e-3 + i * 1e-3);  // lift off
    for (int i = 0; i < 300; ++i) tip.push_back(kLifted);
    double residual_at_recontact = 0.0;
    for (double t : tip) {
      const OrganPhase before = run.state.phase;
      const double residual = run.state.restoring_displacement(v, 2);
      run.advance(t);
      if (before == OrganPhase::kRestoring && run.state.phase == OrganPhase::kDeforming)
        residual_at_recontact = residual;
    }
    const OrganState& s = run.state;
    ASSERT_EQ(s.events.size(), 5u) << label;
    const OrganPhase want[5][2] = {{OrganPhase::kRest, OrganPhase::kDeforming},
                                   {OrganPhase::kDeforming, OrganPhase::kRestoring},
                                   {OrganPhase::kRestoring, OrganPhase::kDeforming},
                                   {OrganPhase::kDeforming, OrganPhase::kRestoring},
                                   {OrganPhase::kRestoring, OrganPhase::kRest}};
    for (int i = 0; i < 5; ++i) {
      EXPECT_EQ(s.events[i].from, want[i][0]) << label << " event " << i;
      EXPECT_EQ(s.events[i].to, want[i][1]) << label << " event " << i;
    }
    EXPECT_EQ(run.first(OrganPhase::kRestoring), lift_off);
    // The residual was substantial at re-contact (so the superposition mattered) and the surface did not snap to the
    // pure BEM shape: the jump bound holds.
    std::printf("  %s: re-contact at %.4g s with restoring residual %.4g m at the probe\n", label, s.events[2].time,
                residual_at_recontact);
    EXPECT_LT(residual_at_recontact, -3e-4);
    double worst_transition = 0.0, worst = 0.0;
    expect_no_pop(run, label, &worst_transition, &worst);
    std::printf("re-contact (%s): worst jump / bound at transitions %.4f, over all steps %.4f\n", label,
                worst_transition, worst);
    expect_forces_only_while_deforming(run);
    EXPECT_EQ(s.phase, OrganPhase::kRest);
  }
}

TEST(OrganState, SuperpositionMeetsTheTargetWhileTheResidualDecays) {
  const OrganModel& model = *box_model();
  const int v = top_center_vertex(model);
  // A second probe position: the top vertex 25 mm away along +x.
  int w = -1;
  const Vertices& x = model.spec.mesh.vertices;
  for (int i = 0; i < x.rows(); ++i)
    if ((x.row(i) - Eigen::RowVector3d(0.025, 0.0, 0.05)).norm() < 1e-9) w = i;
  ASSERT_GE(w, 0);
  const double dt = 1e-3;
  OrganState s = make_organ_state(model);
  // Press the centre to 2 mm, hold (zero velocity), release and restore for 15 ms.
  ContactConstraint c;
  c.vertex = v;
  c.kind = ContactKind::kStick;
  for (int i = 1; i <= 20; ++i) {
    c.target = Eigen::Vector3d(0.0, 0.0, -1e-4 * i);
    s.contacts = {c};
    step(model, s, dt);
  }
  for (int i = 0; i < 3; ++i) step(model, s, dt);
  ASSERT_EQ(s.phase, OrganPhase::kDeforming);
  EXPECT_NEAR(s.displacement(v, 2), -2e-3, 1e-12);
  EXPECT_LT(max_row_norm(s.velocity), 1e-9);
  s.contacts.clear();
  for (int i = 0; i < 15; ++i) step(model, s, dt);
  ASSERT_EQ(s.phase, OrganPhase::kRestoring);
  EXPECT_EQ(s.tool_force[0].norm(), 0.0);
  // Re-contact the neighbour at its current surface position: u_bem covers only the difference, the residual under
  // the centre stays and keeps decaying.
  ContactConstraint d = c;
  d.vertex = w;
  d.target = s.displacement.row(w).transpose();
  s.contacts = {d};
  const Vertices before = s.displacement;
  const Vertices residual_before = s.restoring_displacement;
  step(model, s, dt);
  ASSERT_EQ(s.phase, OrganPhase::kDeforming);
  EXPECT_LT((s.displacement.row(w).transpose() - d.target).norm(), 1e-12);
  EXPECT_LT(s.restoring_displacement.row(v).norm(), residual_before.row(v).norm());  // still decaying
  EXPECT_GT(s.restoring_displacement.row(v).norm(), 0.5 * residual_before.row(v).norm());
  EXPECT_TRUE(((s.displacement - s.restoring_displacement - s.bem_displacement).array().abs() < 1e-15).all());
  // Reaction on the tool: the force acts at the deformed position of the contact vertex (residual included).
  ASSERT_EQ(s.tool_force.size(), 1u);
  EXPECT_GT(s.tool_force[0].norm(), 0.0);
  const Eigen::Vector3d arm = (x.row(w) + s.displacement.row(w)).transpose();
  EXPECT_LT((s.tool_torque[0] - arm.cross(s.tool_force[0])).norm(), 1e-12 * arm.norm() * s.tool_force[0].norm());
  // Without superposition the surface would snap to the pure BEM response of the new contact.
  const Vertices pure = vertex_displacement(model, solve_contact(model, {d}).x);
  const double jump = max_row_norm(s.displacement - before), snap = max_row_norm(pure - before);
  std::printf("re-contact elsewhere: jump %.4g m with superposition, %.4g m if snapped to the pure BEM shape\n", jump,
              snap);
  EXPECT_LT(jump, 0.2 * snap);
}

TEST(OrganState, BadConstraintsAndTimeStepsAreCountedNotThrown) {
  const OrganModel& model = *box_model();
  const int top = top_center_vertex(model);
  const int fixed = a_fixed_vertex(model);
  ASSERT_GE(fixed, 0);
  OrganState s = make_organ_state(model);
  ContactConstraint c;
  c.vertex = fixed;
  c.target = Eigen::Vector3d(0.0, 0.0, -1e-3);
  c.normal = Eigen::Vector3d(0.0, 0.0, -1.0);
  s.contacts = {c};
  EXPECT_NO_THROW(step(model, s, 1e-3));
  EXPECT_EQ(s.warnings.constraints_dropped, 1);
  EXPECT_EQ(s.phase, OrganPhase::kRest);  // nothing valid: no contact
  ContactConstraint out_of_range = c, nan_target = c, zero_normal = c, bad_tool = c, duplicate = c;
  out_of_range.vertex = model.layout.vertex_count + 5;
  nan_target.vertex = top;
  nan_target.target.x() = std::numeric_limits<double>::quiet_NaN();
  zero_normal.vertex = top;
  zero_normal.normal.setZero();
  bad_tool.vertex = top;
  bad_tool.tool = -1;
  ContactConstraint good = c;
  good.vertex = top;
  duplicate.vertex = top;
  s.contacts = {out_of_range, nan_target, zero_normal, bad_tool, good, duplicate};
  EXPECT_NO_THROW(step(model, s, 1e-3));
  EXPECT_EQ(s.warnings.constraints_dropped, 1 + 5);
  EXPECT_EQ(s.phase, OrganPhase::kDeforming);
  EXPECT_EQ(s.solved.size(), 1u);
  EXPECT_EQ(s.active_contacts, 1);
  EXPECT_NEAR(s.displacement(top, 2), -1e-3, 1e-12);
  EXPECT_TRUE(s.displacement.allFinite());
  const Vertices u = s.displacement;
  for (double dt : {0.0, -1e-3, std::numeric_limits<double>::quiet_NaN()}) EXPECT_NO_THROW(step(model, s, dt));
  EXPECT_EQ(s.warnings.bad_time_step, 3);
  EXPECT_TRUE((s.displacement.array() == u.array()).all());
  EXPECT_NEAR(s.time, 2e-3, 1e-15);
}

// Large displacement (issue 13: the option can be switched off): a vertex pulled 20 mm on a 50 mm thick block (the
// default threshold is a quarter of its thickness, 12.5 mm) is counted each step; with the threshold at infinity it never is,
// and the physics is the same.
TEST(OrganState, LargeDisplacementWarningCountsAndCanBeSwitchedOff) {
  const OrganModel& model = *box_model();
  ContactConstraint c;
  c.vertex = top_center_vertex(model);
  c.kind = ContactKind::kStick;
  c.target = Eigen::Vector3d(0.0, 0.0, 0.02);
  OrganStateOptions off;
  off.large_displacement = std::numeric_limits<double>::infinity();
  OrganState counted = make_organ_state(model), quiet = make_organ_state(model, off);
  EXPECT_NEAR(*counted.options.large_displacement, 0.0125, 1e-12);
  for (OrganState* s : {&counted, &quiet})
    for (int i = 0; i < 3; ++i) {
      s->contacts = {c};
      step(model, *s, 1e-3);
    }
  EXPECT_EQ(counted.warnings.large_displacement, 3);
  EXPECT_EQ(quiet.warnings.large_displacement, 0);
  EXPECT_EQ(counted.displacement, quiet.displacement);
}

TEST(OrganState, OptionsAreResolvedAndValidated) {
  const OrganModel& model = *box_model();
  const OrganState s = make_organ_state(model);
  EXPECT_EQ(s.phase, OrganPhase::kRest);
  EXPECT_NEAR(*s.options.rest_displacement, 1e-4 * model.length_scale, 1e-18);
  EXPECT_NEAR(*s.options.rest_velocity, 1e-3 * model.length_scale, 1e-18);
  ASSERT_TRUE(s.options.restoring.has_value());
  EXPECT_NEAR(restoring_damping_ratio(*s.options.restoring), 1.0, 1e-12);
  EXPECT_EQ(std::string(organ_phase_name(OrganPhase::kRest)), "rest");
  EXPECT_EQ(std::string(organ_phase_name(OrganPhase::kDeforming)), "deforming");
  EXPECT_EQ(std::string(organ_phase_name(OrganPhase::kRestoring)), "restoring");
  auto message = [&](OrganStateOptions o) {
    try {
      make_organ_state(model, o);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  OrganStateOptions o;
  o.rest_displacement = -1.0;
  EXPECT_TRUE(message(o).starts_with("organ_state.rest_displacement")) << message(o);
  o = {};
  o.rest_velocity = NAN;
  EXPECT_TRUE(message(o).starts_with("organ_state.rest_velocity")) << message(o);
  o = {};
  o.rest_displacement = 0.0;  // set means set: 0 is no longer "the default" (it would never rest)
  EXPECT_EQ(message(o), "organ_state.rest_displacement: must be finite and > 0 m (leave it unset for the default), got 0");
  o = {};
  o.large_displacement = -1.0;
  EXPECT_EQ(message(o), "organ_state.large_displacement: must be > 0 m (infinity: off) (leave it unset for the default), "
                        "got -1");
  o = {};
  o.max_contact_iterations = 0;
  EXPECT_TRUE(message(o).starts_with("organ_state.max_contact_iterations")) << message(o);
  o = {};
  o.restoring = RestoringOptions{-1.0, 1.0};
  EXPECT_TRUE(message(o).starts_with("restoring.stiffness")) << message(o);
  o = {};
  o.density = 0.0;
  EXPECT_TRUE(message(o).starts_with("density")) << message(o);
  o = {};
  o.restoring = restoring_from_frequency(5.0, 0.5);
  o.rest_displacement = 1e-6;
  const OrganState custom = make_organ_state(model, o);
  EXPECT_EQ(custom.options.rest_displacement, 1e-6);
  EXPECT_NEAR(restoring_frequency_hz(*custom.options.restoring), 5.0, 1e-12);
}

// A 100 x 100 x 40 mm block, bottom fixed, only the top face loadable: the region is the top and its ring.
std::shared_ptr<const OrganModel> top_block(SurfacePrecision precision) {
  OrganModelSpec spec = top_loadable_box_spec({0.1, 0.1, 0.04}, {8, 8, 3}, 1.0e4, 0.45);
  spec.options.surface_precision = precision;
  return build_organ_model(spec);
}

// A flat punch of radius 20 mm on the block's top, pressed 0.2 mm deeper per step n.
std::vector<ContactConstraint> punch_at(const OrganModel& model, int n) {
  const Eigen::RowVector3d c(0.0, 0.0, 0.04);
  std::vector<ContactConstraint> out;
  for (int v = 0; v < model.layout.vertex_count; ++v) {
    const Eigen::RowVector3d x = model.spec.mesh.vertices.row(v);
    if (x(2) < c(2) - 1e-9 || (x - c).head<2>().norm() > 0.02) continue;
    ContactConstraint k;
    k.vertex = v;
    k.normal = Eigen::Vector3d(0, 0, -1);
    k.target = Eigen::Vector3d(0, 0, -2e-4 * n);
    out.push_back(k);
  }
  return out;
}

// Region mode (surface_interval > 0, issue 9 section 4): every step solves the same contacts and updates the reachable
// region with the same arithmetic as the full-surface update, so forces and region displacements are bit-identical to
// the full mode's; the far part lags by at most the interval, and refresh_surface (or the next full update) makes the
// whole surface bit-identical again, with the far velocity the mean over the lag (the restoring part is zero here:
// contact starts from rest, so the BEM part is the whole displacement).
TEST(OrganState, RegionModeMatchesTheFullSurfaceInTheRegionAndAfterRefresh) {
  static const std::shared_ptr<const OrganModel> block = top_block(SurfacePrecision::double_precision);
  const OrganModel& model = *block;
  OrganStateOptions region_options;
  region_options.surface_interval = 0.035;  // dt = 0.01: a full update every 4th step
  OrganState full = make_organ_state(model), region = make_organ_state(model, region_options);
  ASSERT_FALSE(model.reachable.vertices.empty());
  ASSERT_FALSE(model.reachable.far_vertices.empty());
  int far_free = 0;
  for (int v : model.reachable.far_vertices) far_free += model.layout.free_index[v] >= 0;
  ASSERT_GT(far_free, 0);
  const double dt = 0.01;
  std::vector<Vertices> full_history{full.displacement};
  bool lagged = false;
  for (int n = 1; n <= 10; ++n) {
    full.contacts = region.contacts = punch_at(model, n);
    step(model, full, dt);
    step(model, region, dt);
    full_history.push_back(full.displacement);
    ASSERT_EQ(region.phase, OrganPhase::kDeforming);
    ASSERT_EQ(full.tool_force.size(), region.tool_force.size());
    EXPECT_TRUE(full.tool_force[0] == region.tool_force[0]) << "step " << n;
    EXPECT_TRUE(full.tool_torque[0] == region.tool_torque[0]) << "step " << n;
    for (int v : model.reachable.vertices)
      ASSERT_TRUE(full.displacement.row(v) == region.displacement.row(v)) << "step " << n << " vertex " << v;
    const bool same = (full.displacement.array() == region.displacement.array()).all();
    EXPECT_EQ(same, region.surface_current) << "step " << n;
    lagged |= !region.surface_current;
    if (n == 7) {  // the last full update was at step 5 (t = 0.05): a lag of two steps
      ASSERT_FALSE(region.surface_current);
      EXPECT_NEAR(region.surface_time, 0.05, 1e-15);
      refresh_surface(model, region);
      EXPECT_TRUE(region.surface_current);
      EXPECT_TRUE((full.displacement.array() == region.displacement.array()).all());
      const double scale = max_row_norm(full.displacement - full_history[5]) / 0.02;
      for (int v : model.reachable.far_vertices) {
        const Eigen::RowVector3d mean = (full.displacement.row(v) - full_history[5].row(v)) / 0.02;
        ASSERT_LE((region.velocity.row(v) - mean).norm(), 1e-9 * scale) << "vertex " << v;
      }
    }
  }
  EXPECT_TRUE(lagged);
  // Release: the far part of the last surface is completed first, then both restore from the same shape.
  full.contacts.clear();
  region.contacts.clear();
  step(model, full, dt);
  step(model, region, dt);
  EXPECT_EQ(region.phase, OrganPhase::kRestoring);
  EXPECT_TRUE(region.surface_current);
  EXPECT_LE(max_row_norm(full.displacement - region.displacement), 0.05 * max_row_norm(full.displacement));

  OrganStateOptions bad;
  bad.surface_interval = -1.0;
  try {
    make_organ_state(model, bad);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              "organ_state.surface_interval: must be finite and >= 0 s (0 = the whole surface every step), got -1");
  }
}

// bem.surface_precision: single (issue 9 section 4) on the punch above, 10 steps to 2 mm: the full-surface update
// reads the float copy of the basis, accumulated in double, and adds max |u_single - u_double| / max |u_double| =
// 2.06e-8 at most over the steps (bound 1e-6), not bit-identical (the float path is taken). The contact solve reads
// the double columns (forces bit-identical), and so does the region update (region mode: the region rows of a
// partial step bit-identical to the double state's). The copy is made at load as at build, from the same cache file
// (the option is not in the key); a compressed basis ignores it.
TEST(OrganState, SinglePrecisionSurfaceAddsUnderOnePpmOfTheDisplacement) {
  static const std::shared_ptr<const OrganModel> exact = top_block(SurfacePrecision::double_precision);
  static const std::shared_ptr<const OrganModel> single = top_block(SurfacePrecision::single_precision);
  const OrganModel& m = *single;
  EXPECT_EQ(m.key, exact->key);
  EXPECT_EQ(exact->basis.single_columns.size(), 0);
  EXPECT_TRUE(m.basis.single_columns == m.basis.columns.cast<float>());
  OrganStateOptions region_options;
  region_options.surface_interval = 0.035;  // dt = 0.01: a full update every 4th step
  OrganState d = make_organ_state(*exact), s = make_organ_state(m);
  OrganState dr = make_organ_state(*exact, region_options), sr = make_organ_state(m, region_options);
  double worst = 0.0;
  bool differs = false, partial = false;
  for (int n = 1; n <= 10; ++n) {
    d.contacts = s.contacts = dr.contacts = sr.contacts = punch_at(m, n);
    step(*exact, d, 0.01);
    step(m, s, 0.01);
    step(*exact, dr, 0.01);
    step(m, sr, 0.01);
    ASSERT_EQ(s.phase, OrganPhase::kDeforming);
    EXPECT_TRUE(s.tool_force[0] == d.tool_force[0]) << "step " << n;
    worst = std::max(worst, max_row_norm(s.displacement - d.displacement) / max_row_norm(d.displacement));
    differs |= !(s.displacement.array() == d.displacement.array()).all();
    if (!sr.surface_current) {  // a partial step: the region read the double columns
      partial = true;
      for (int v : m.reachable.vertices)
        ASSERT_TRUE(sr.displacement.row(v) == dr.displacement.row(v)) << "step " << n << " vertex " << v;
    }
  }
  std::printf("single-precision surface: max |u_single - u_double| / max |u_double| = %.3g\n", worst);
  EXPECT_LT(worst, 1e-6);
  EXPECT_TRUE(differs);
  EXPECT_TRUE(partial);
  refresh_surface(*exact, dr);
  refresh_surface(m, sr);  // the far part in single precision too
  EXPECT_FALSE((sr.displacement.array() == dr.displacement.array()).all());
  EXPECT_LT(max_row_norm(sr.displacement - dr.displacement), 1e-6 * max_row_norm(dr.displacement));

  // A cached double basis loads with the copy made (same key, same file); a compressed basis ignores the option.
  const std::string file = ::testing::TempDir() + "organbem_single_precision.obemcache";
  save_organ_model(*exact, file);
  std::string why;
  const std::shared_ptr<const OrganModel> loaded = load_organ_model(m.spec, file, &why);
  std::remove(file.c_str());
  ASSERT_TRUE(loaded) << why;
  EXPECT_TRUE(loaded->basis.single_columns == m.basis.single_columns);
  OrganModelSpec compressed = m.spec;
  compressed.options.basis = BasisStorage::compressed;
  EXPECT_EQ(build_organ_model(compressed)->basis.single_columns.size(), 0);

  ModelOptions bad;
  bad.surface_precision = static_cast<SurfacePrecision>(7);
  try {
    validate_model_options(bad);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "bem.surface_precision: must be double or single, got 7");
  }
}

}  // namespace
}  // namespace organbem
