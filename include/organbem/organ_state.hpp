#pragma once
/// @file OrganState: everything about an organ that changes per step (phase, displacement, contacts, forces, events,
/// warnings), advanced by step(const OrganModel&, OrganState&, dt) against the shared immutable OrganModel.
///
/// Phases and transitions (each one appended to OrganState::events):
/// - rest -> deforming ("contact") when the contact solve keeps at least one of state.contacts active;
/// - deforming -> restoring ("release") when it keeps none; restoring -> deforming ("contact") on a kept one;
/// - restoring -> rest ("settled") when the largest vertex displacement and speed fall below the rest thresholds;
///   the remaining displacement (below rest_displacement) is then zeroed.
/// So callers may pass frictionless gap candidates (vertices near, not in, the tool): the Signorini active set
/// releases them and they change nothing, neither the surface nor the phase.
///
/// Superposition (the BEM response is linear): the surface is u = u_res + u_bem. u_res is the restoring part (zero
/// after rest); it keeps decaying by restore_step while deforming, and the contact constraints are solved for the
/// difference (target - u_res at the vertex), so contact never snaps the surface to the pure BEM shape. On release
/// the restoring part starts from the last surface with its last finite-difference velocity: no jump either way.
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "organbem/contact_solve.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/restoring.hpp"
#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Which computation pattern the organ is in.
enum class OrganPhase {
  kRest,       ///< No contact and negligible displacement: nothing is computed.
  kDeforming,  ///< At least one contact: the surface is the residual plus the BEM response to the contacts.
  kRestoring,  ///< No contact: every vertex is pulled back to rest by the damped spring (no connectivity used).
};

/// The phase's name: "rest", "deforming" or "restoring".
const char* organ_phase_name(OrganPhase phase);

/// One phase transition.
struct PhaseEvent {
  double time = 0.0;                    ///< Time of the first state in the new phase (s).
  OrganPhase from = OrganPhase::kRest;  ///< Phase before the step.
  OrganPhase to = OrganPhase::kRest;    ///< Phase after the step.
  std::string cause;                    ///< "contact", "release" or "settled".
};

/// Problems met inside step(), counted instead of thrown.
struct OrganWarnings {
  long contact_not_converged = 0;  ///< Steps whose active-set contact solve hit its iteration cap.
  long constraints_dropped = 0;    ///< Constraints ignored: vertex out of range, fixed or not loadable, duplicate
                                   ///< vertex, tool < 0, non-finite target, or zero / non-finite normal (frictionless).
  long nonfinite_solution = 0;     ///< Steps whose contact solution was not finite (the previous BEM part was kept).
  long bad_time_step = 0;          ///< step() calls with dt not finite or <= 0 (the state was left unchanged).
  long large_displacement = 0;     ///< Steps whose largest displacement exceeded options.large_displacement: linear
                                   ///< elasticity is far outside its small-strain range there (computed anyway).
};

/// Wall-clock times of the last step() (s), for run summaries; the physics never reads them.
struct OrganStepTimes {
  double constraint_solve = 0.0;  ///< evaluate_step: the contact solve and the tool forces (0 without contacts).
  double surface_update = 0.0;    ///< commit_step: full-surface response, restoring part, velocity, torques.
};

/// Settings of an organ state. An unset (std::nullopt) length or speed is relative to the organ's size
/// L = model.length_scale; make_organ_state fills every one in (OrganState::options).
struct OrganStateOptions {
  std::optional<RestoringOptions> restoring;  ///< Restoring spring; unset = default_restoring(model, density).
  double density = 1000.0;                    ///< Tissue density for the default restoring (kg/m^3).
  std::optional<double> rest_displacement;    ///< Rest when every |u_res| is below it (m, > 0); unset = 1e-4 L.
  std::optional<double> rest_velocity;        ///< ... and every restoring speed is below it (m/s, > 0); unset = 1e-3 L/s.
  int max_contact_iterations = 50;            ///< Active-set iteration cap of solve_contact (>= 1).
  std::optional<double> large_displacement;   ///< Count a warning when some |u| exceeds it (m, > 0; infinity: never,
                                              ///< the warning off); unset = a quarter of the smallest extent of the
                                              ///< organ's bounding box (its thickness: 25 % strain at least).
  double surface_interval = 0.0;    ///< Full-surface update period (s, >= 0). 0: the whole surface every step.
                                    ///< > 0: every step updates the reachable region (vertices of triangles with a
                                    ///< loadable corner: contacts, forces, collision surface); the rest of the surface
                                    ///< (the far part) at most this often, when contact starts or ends, and on
                                    ///< refresh_surface. The physics of the region is the same either way.
};

/// One solved contact of the last step: the valid constraint as solved and what the contact solve made of it.
struct SolvedContact {
  ContactConstraint constraint;                        ///< The constraint as solved: target minus u_res (m).
  bool active = false;                                 ///< Kept by the active set (a contact, not a released gap).
  Eigen::Vector3d traction = Eigen::Vector3d::Zero();  ///< Nodal contact traction on the organ (Pa); zero if released.
  bool sliding = false;                                ///< A kCoulomb constraint sliding on its friction cone.
  Eigen::Vector3d slip = Eigen::Vector3d::Zero();      ///< The slip of a sliding kCoulomb constraint (m), else zero.
};

/// How the last contact solve went (diagnostics; empty unless deforming).
struct ContactSolveReport {
  int iterations = 0;        ///< Active-set iterations (linear solves of the small system).
  bool converged = true;     ///< False if the iteration cap was hit (also counted in warnings).
  int dropped = 0;           ///< Constraints dropped before the solve (invalid, fixed, not loadable, duplicate).
  bool regularized = false;  ///< The small system was singular to working precision and was regularised.
};

/// Per-step state of one organ; make it with make_organ_state, advance it with step. Grouped as MuJoCo's mjData:
/// inputs the caller sets, the state step advances, outputs step writes, diagnostics, and what is derived or cached.
struct OrganState {
  // ---- Inputs: set by the caller before each step ----
  std::vector<ContactConstraint> contacts;    ///< This step's constraints, targets as total surface displacements
                                              ///< (m); empty = no contact.
  std::vector<Eigen::Vector3d> tool_centers;  ///< Per tool, the point torques are taken about (m); missing = origin.

  // ---- State: advanced by step ----
  OrganPhase phase = OrganPhase::kRest;  ///< Current phase.
  double time = 0.0;                     ///< Time of this state (s).
  long steps = 0;                        ///< Steps taken.
  Vertices displacement;            ///< #V by 3 surface displacement u = u_res + u_bem (m).
  Vertices velocity;                ///< #V by 3 surface velocity (m/s): finite difference while deforming, else u_res'.
  Vertices restoring_displacement;  ///< #V by 3 restoring part u_res, relative to the rest shape (m).
  Vertices restoring_velocity;      ///< #V by 3 velocity of the restoring part (m/s).
  Vertices bem_displacement;        ///< #V by 3 BEM response to the contacts, rest shape included (m).
  Eigen::VectorXd contact_unknowns; ///< The BEM unknowns of the last contact solve (model layout, scaled by 1 / L;
                                    ///< empty unless deforming): the far part's refresh and the reactions read it.
  double surface_time = 0.0;    ///< Time the whole surface was last computed (s); the far part is as of then.
  bool surface_current = true;  ///< False while the far part lags the region (surface_interval > 0, deforming).

  // ---- Outputs: written by step ----
  std::vector<SolvedContact> solved;         ///< One record per valid constraint as solved this step (empty unless
                                             ///< deforming), in the order of the deduplicated constraints.
  int active_contacts = 0;                   ///< Records kept by the active set this step.
  std::vector<Eigen::Vector3d> tool_force;   ///< Per tool index (every tool named in contacts so far): force the
                                             ///< organ exerts on the tool (N); zero unless deforming.
  std::vector<Eigen::Vector3d> tool_torque;  ///< Per tool index: its torque about tool_centers (N m), arms at the
                                             ///< deformed surface (rest + u); zero unless deforming.
  std::vector<PhaseEvent> events;            ///< Every transition so far, in order.

  // ---- Diagnostics ----
  OrganWarnings warnings;           ///< Counted problems.
  ContactSolveReport contact_report;  ///< The last contact solve.
  OrganStepTimes last_step_times;   ///< Times of the last step (s).

  // ---- Settings and what is derived from the model (constant after make_organ_state) or cached ----
  OrganStateOptions options;  ///< Resolved options: restoring and every threshold filled in.
  Vertices rest_displacement;  ///< #V by 3 rest shape: response to the prescribed displacements alone (m; zero when
                               ///< none is prescribed).
  ContactSolver solver;  ///< Cache of the incremental contact solve (compliance blocks, factor, warm start); the
                         ///< physics does not depend on what it holds, only the cost does.
};

/// The constraints of state.solved, in order (for the solver-level functions that take constraints). Never throws
/// but bad_alloc.
std::vector<ContactConstraint> solved_constraints(const OrganState& state);

/// state.solved in the solver's form: per-constraint arrays in the same order, and x = state.contact_unknowns (an
/// O(unknowns) copy) when with_unknowns, else x empty. Never throws but bad_alloc.
ContactSolution solved_solution(const OrganState& state, bool with_unknowns = true);

/// One substep's work over one organ, computed once per phase: prepare_step (resolve the restoring part), then
/// set_step_contacts and evaluate_step as often as a coupling loop needs (each evaluation solves only the small
/// contact system and the tool forces), then commit_step once (writes the state from the last evaluation).
struct StepContext {
  double dt = 0.0;                          ///< Substep (s); not finite or <= 0: commit_step counts bad_time_step.
  std::vector<ContactConstraint> contacts;  ///< Valid constraints, one per vertex, targets minus the advanced u_res.
  long dropped = 0;                         ///< Constraints set_step_contacts dropped (counted by commit_step).
  Vertices ur;                              ///< Restoring part advanced by dt (#V by 3, m; empty until needed).
  Vertices vr;                              ///< Its velocity (m/s).
  ContactSolution solution;                 ///< Last evaluation: tractions and active set (x empty).
  std::vector<Eigen::Vector3d> force;       ///< Last evaluation: force the organ exerts on each tool (N).
  std::vector<Eigen::Vector3d> centers;     ///< Input (optional): tool centres (m) about which `torque` is taken.
  std::vector<Eigen::Vector3d> torque;      ///< Last evaluation: torque (N m) of that force about centers[t], arms
                                            ///< to the tool-surface points (rest + target); zero beyond centers.
  bool evaluated = false;                   ///< evaluate_step ran on the current contacts.
  double solve_seconds = 0.0;               ///< Time of the last evaluation (s).
};

/// Starts a substep of dt seconds; takes its contacts from state.contacts (set_step_contacts). Never throws.
StepContext prepare_step(const OrganModel& model, const OrganState& state, double dt);

/// Replaces the contacts of the substep (validated, one per vertex, targets shifted by the advanced restoring part)
/// and marks it unevaluated. Never throws (bad constraints are counted when committed).
void set_step_contacts(const OrganModel& model, const OrganState& state, StepContext& ctx,
                       const std::vector<ContactConstraint>& contacts);

/// Solves the substep's contact system (incrementally, with state.solver) and the tool forces; the surface is not
/// touched. O(what changed since the last evaluation). Never throws.
void evaluate_step(const OrganModel& model, OrganState& state, StepContext& ctx);

/// -dF/dy (N/m) of `tool` at the last evaluation (ContactSolver::stiffness). Never throws.
Eigen::Matrix3d step_stiffness(OrganState& state, int tool);

/// Writes the state from the last evaluation (evaluating first if needed): phase, surface (one full-surface update,
/// from the float basis with bem.surface_precision: single), velocity, tool forces and torques, warnings; time
/// advances by dt. Never throws.
void commit_step(const OrganModel& model, OrganState& state, StepContext& ctx);

/// Brings the far part of the surface (displacement, BEM part, velocity: the mean over the lag) up to date from the
/// last contact solution: one O(far rows x k) update (a full-surface one: bem.surface_precision applies) when
/// state.surface_current is false, nothing otherwise. Never throws.
void refresh_surface(const OrganModel& model, OrganState& state);

/// Throws Error (a RangeError naming the field) for an option out of range: restoring (validate_restoring),
/// rest_displacement, rest_velocity, max_contact_iterations, large_displacement, surface_interval.
void validate_organ_state_options(const OrganStateOptions& options);

/// A state at rest for the model (options checked by validate_organ_state_options); throws Error naming "restoring.*", "organ_state.rest_displacement",
/// "organ_state.rest_velocity", "organ_state.max_contact_iterations", "organ_state.large_displacement",
/// "organ_state.surface_interval" or "density" on a bad option.
OrganState make_organ_state(const OrganModel& model, const OrganStateOptions& options = {});

/// Advances the state by dt (s) with the contacts in state.contacts (see the file comment): prepare_step,
/// evaluate_step, commit_step. O(V) without contact; with k contacts the incremental solve plus one O(n k) surface
/// update. Never throws: bad constraints and bad dt are counted in warnings.
void step(const OrganModel& model, OrganState& state, double dt);

}  // namespace organbem
