#pragma once
/// @file BulletOrgan: one BEM organ coupled to the instruments (btRigidBody) of a user's btDiscreteDynamicsWorld,
/// without any change to the user's step loop (part of organbem::bullet).
///
/// Registration (constructor): a btActionInterface (world->addAction) and a pre-tick callback
/// (setInternalTickCallback(cb, world->getWorldUserInfo(), true)). A pre-tick callback the user had installed is kept
/// and called first, and the world user info is left untouched (the user's post-tick callback still sees its own);
/// several organs may share one world (see "Several organs on one world" below). The destructor removes the action
/// and, when the last organ of the world goes and our callback is still the installed one, puts the user's callback
/// back.
///
/// Order inside every Bullet substep (btDiscreteDynamicsWorld::internalSingleStepSimulation):
/// 1. pre-tick (ours): read every instrument's pose, find the organ vertices near or inside each tool
///    (OrganCollider over rest + current displacement), turn them into ContactConstraints, advance the organ once by
///    the substep, step(model, state, dt), and apply the reaction to every DYNAMIC instrument with
///    applyCentralForce / applyTorque (force and torque about the centre of mass);
/// 2. Bullet integrates (its solver turns total force into velocity, then position);
/// 3. updateAction (ours): remove exactly what step 1 added, so nothing accumulates over substeps and the body's
///    total force is the user's (+ gravity) again when Bullet clears it after the last substep. Forces the user
///    applied before stepSimulation, on these bodies or any other, are never cleared (world->clearForces() would).
/// Kinematic (and static) instruments only report their force; their pose is what Bullet holds for the substep.
///
/// Contacts. A vertex at signed distance d from the tool (d < 0 inside) with closest tool point q and tool normal n
/// (pointing into the organ) is at rest + u now; moving it onto q needs the displacement target = u - d n
/// (rest + target = q). Every vertex with d <= contact_margin becomes a constraint: frictionless ones with
/// d > 0 are Signorini gap candidates that the active set keeps released unless the organ would move into the tool.
/// Kinds per instrument: kFrictionless (normal only); kStick: a vertex that penetrates is anchored at q (stored in the
/// tool frame) and follows the tool with a full 3-D constraint until its traction would pull on the tool; kGrasp:
/// frictionless, and grasp(i) anchors every vertex inside the tool grown by grasp_margin at its current position, so
/// the tissue follows the tool (is pulled) until release(i).
///
/// Dynamic instruments: implicit coupling. The organ is quasi-static, so a light probe on a stiff organ is a stiff
/// spring (contact stiffness K ~ G a, a = contact size): explicit force coupling needs omega dt = sqrt(K/m) dt < 2 and
/// is unstable for e.g. 1 g on 1 MPa at 240 Hz (omega dt ~ 20). Instead, per substep of length h, with Bullet's own
/// update v1 = v0 + h (B + F) / m, x1 = x0 + h v1 (B = the body's other forces: gravity and the user's), the organ is
/// solved AT the end-of-substep position, i.e. F = F_bem(y) with the evaluation point
///   y = x1 + tau (x1 - x0) / h   (tau = damping_time: Kelvin-Voigt retardation of the tissue; F_bem(x + tau v)
///                                ~ F_bem(x) - tau K v, stiffness-proportional damping),
/// and x1 solves g(x1) = m (x1 - x0 - h v0) / h^2 - B - F_bem(y(x1)) = 0 by Newton's method with
/// J = m / h^2 + (1 + tau / h) K, K = -dF_bem/dy (3 by 3, per instrument) obtained from three extra contact solves
/// with the targets moved by the tool translation (the response is linear in the targets). This is backward Euler in
/// the translation (unconditionally stable, dissipative) with a physical contact damping; the organ is then advanced
/// once with the contacts at y and its force is applied unchanged (a body's linear factor, e.g. a probe guided along
/// one axis, enters g and J as Bullet applies it), so the force on the body is exactly minus the
/// force the tool exerts on the organ. Rotation is coupled the same way: a body free in rotation (non-zero angular
/// factor, finite inertia) solves its substep rotation theta with the translation, I (theta - h w0) / h^2 = T_B +
/// A T_bem(y, theta_c), theta_c = (1 + tau / h) theta, with the 6 x 6 stiffness -d[F; T]/d[y; theta] of its contacts
/// (ContactSolver::rigid_motion_stiffness; of the friction solve's tangent for Coulomb contact) in J, and gets the
/// torque of that evaluation (arms to the tool-surface points), so a flat tool resting freely on a few stiff contacts
/// comes to rest instead of rocking. Bullet's gyroscopic term is left out of the balance (second order in the angular
/// velocity). Bodies without rotation take their Newton steps one by one, each with its own 3 x 3 stiffness (the
/// organ's coupling between instruments left out of J); as soon as one rotates, all take them together with the
/// coupling between them, and block Gauss-Seidel with the one-body safeguard if that does not converge. Single precision: the position used for the organ is a double shadow of Bullet's
/// (advanced with the velocity Bullet integrated), resynchronised when Bullet's float position differs from it by
/// more than shadow_tolerance (the user moved the body): the organ force is then not quantised by float positions.
///
/// Several organs on one world: their pre-ticks run one after the other, in creation order, each with its own
/// contacts; organs do not touch each other. A kinematic instrument's force from each organ is exact (the pose is
/// given) and the forces add. For a dynamic instrument the organs' implicit couplings form one block Gauss-Seidel
/// sweep per substep: organ k's balance has, in B, the forces organs 1..k-1 applied in this substep (exactly, as Bullet
/// holds them) and the forces organs k+1..n applied in the last substep (the predictor for theirs, not known yet:
/// applied_force / applied_torque). Exact while at most one organ touches the instrument, and at rest; while it
/// touches several, organ k evaluates its contact at an end-of-substep position that is off by h^2 / m times the
/// change of the later organs' force over the substep.
#include <optional>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "organbem/contact_detection.hpp"
#include "organbem/haptic_probe.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/organ_state.hpp"
#include "organbem/region.hpp"
#include "organbem/tool_shape.hpp"

class btDiscreteDynamicsWorld;
class btRigidBody;

namespace organbem {


/// Settings of a BulletOrgan; an unset length is relative to the organ size L = model.length_scale (options() gives
/// them filled in).
struct BulletOrganOptions {
  OrganStateOptions state;          ///< Options of the organ state (restoring, rest thresholds, iteration cap).
  std::optional<double> contact_margin;  ///< Vertices within this distance outside a tool are gap candidates (m,
                                         ///< >= 0; 0: touching only); unset = 0.02 L.
  std::optional<double> grasp_margin;    ///< grasp(i) takes the vertices within this distance of the tool (m, >= 0);
                                         ///< unset = 0.02 L.
  double damping_time = 0.01;       ///< Kelvin-Voigt retardation time tau of the contact of dynamic instruments (s,
                                    ///< >= 0; 0 = no contact damping, backward Euler's own dissipation only).
  int max_newton_iterations = 30;   ///< Newton iterations of the implicit coupling per substep (>= 1).
  double newton_tolerance = 1e-10;  ///< Stop when |g| <= tol (|B| + |F| + m |x1 - x0| / h^2) (-, > 0).
  double shadow_tolerance = 64.0;   ///< Resync the double position when Bullet's differs by more than this many
                                    ///< float ulps of its magnitude (-, >= 0).
};

/// Wall-clock times of the last substep (s), for run summaries.
struct BulletOrganTimes {
  double collision = 0.0;         ///< Contact queries of the committed poses and the collider refit.
  double coupling = 0.0;          ///< Newton evaluations of the implicit coupling (dynamic instruments only).
  double constraint_solve = 0.0;  ///< The organ step's contact solve.
  double surface_update = 0.0;    ///< The rest of the organ step (surface, restoring part, tool forces).
};

/// Problems of fast or extreme instruments, counted per instrument and substep (never thrown; README "Warnings").
struct BulletOrganWarnings {
  long tunnelling = 0;         ///< An instrument's centre crossed the organ surface within one substep and no contact
                               ///< formed: it moved through the organ (too fast for the substep; substep finer).
  long energy_injection = 0;   ///< The contact did more work on a dynamic instrument in a substep than the organ's
                               ///< contact strain energy released; the excess was taken off the applied force.
  long tool_out_of_range = 0;  ///< An instrument's pose was not finite or more than 100 organ diagonals from the
                               ///< organ's centre: it got no contact that substep.
  long bad_substeps = 0;       ///< Pre-tick calls with a substep not finite or <= 0: skipped (the organ unchanged).
  long nonfinite_forces = 0;   ///< An instrument's force or torque was not finite: zeroed, not applied.
};

/// Counters of the coupling (for tests and reports).
struct BulletOrganStats {
  long substeps = 0;             ///< Pre-tick calls (organ steps).
  long newton_iterations = 0;    ///< Contact evaluations of the implicit coupling, all substeps together.
  long newton_not_converged = 0; ///< Substeps whose Newton loop hit max_newton_iterations.
  long shadow_resyncs = 0;       ///< Times a dynamic instrument's double position was reset to Bullet's.
  BulletOrganTimes last;         ///< Times of the last substep.
  BulletOrganWarnings warnings;  ///< Fast and extreme instruments.
};

/// One organ registered with a btDiscreteDynamicsWorld; instruments are the user's btRigidBody objects.
///
/// Not copyable or movable (the world holds pointers to it). The world and the bodies must outlive it. Not
/// thread-safe: use it from the thread that steps the world.
class BulletOrgan {
 public:
  /// Registers with `world` (action + chained pre-tick callback); throws Error naming "bullet_organ.world" (null),
  /// "bullet_organ.model" (null) or the bad option ("bullet_organ.damping_time", "bullet_organ.contact_margin",
  /// "bullet_organ.grasp_margin", "bullet_organ.max_newton_iterations", "bullet_organ.newton_tolerance",
  /// "bullet_organ.shadow_tolerance", "organ_state.*").
  BulletOrgan(btDiscreteDynamicsWorld* world, std::shared_ptr<const OrganModel> model,
              const BulletOrganOptions& options = {});
  /// Removes the action, restores the user's pre-tick callback when this was the world's last organ.
  ~BulletOrgan();
  BulletOrgan(const BulletOrgan&) = delete;
  BulletOrgan& operator=(const BulletOrgan&) = delete;

  /// Adds an instrument with its shape converted from the body's collision shape (tool_shape_from_bullet, margins
  /// exact); returns its index (0, 1, ...). Dynamic bodies get DISABLE_DEACTIVATION (a sleeping body ignores the
  /// force). Throws Error for a null body, one already added or an unsupported collision shape.
  int add_instrument(btRigidBody* body, InstrumentContact contact = InstrumentContact::kFrictionless);
  /// Same with an explicit shape in the body's local (centre of mass) frame.
  int add_instrument(btRigidBody* body, const ToolShape& shape,
                     InstrumentContact contact = InstrumentContact::kFrictionless);

  /// Grasp event of instrument i (kind kGrasp): the vertices within grasp_margin of the tool now follow it; returns
  /// how many. Throws Error for a bad index or another kind.
  int grasp(int i);
  /// Grasp event with explicit jaws: the vertices whose current position, in the tool frame, lies inside `jaws`
  /// (a geometric region, m) follow the tool; returns how many. Throws Error for a bad index or another kind.
  int grasp(int i, const Region& jaws);
  /// Double-precision pose of kinematic instrument i (scripts, haptic devices): also written to the body (float);
  /// the organ uses it while the body's transform is still the one written here. Throws Error for a bad index or a
  /// dynamic instrument.
  void set_pose(int i, const Pose& pose);
  /// Release event: the grasped vertices of instrument i are let go (next substep). Throws Error for a bad index.
  void release(int i);
  /// Friction coefficient of a kCoulomb instrument (-, finite, >= 0; the body's getFriction() when added); throws
  /// Error for a bad index, another contact kind or a bad value. Takes effect at the next substep.
  void set_friction(int i, double mu);
  /// Contact between vertices for instrument i (off by default): while at most one organ vertex is in contact with it
  /// (penetrating now, or an active vertex contact of the last substep), the
  /// deepest point of each triangle it penetrates becomes a face contact (a constraint on the corners' interpolated
  /// displacement, its force spread to them by the same barycentric weights, face_contact.hpp) that replaces the
  /// vertex contacts on that triangle's corners; with two or more such vertices the contact is vertex-based as
  /// without it. Sphere and capsule tools (and compounds of them) only; other shapes are unaffected. Throws Error for
  /// a bad index or, when `on`, a stick or coulomb instrument (their contact stays vertex-based).
  void set_between_vertices(int i, bool on);

  /// Makes instrument i keep a haptic snapshot (haptic_probe.hpp) after every substep: six extra solves with the
  /// substep's factor, O(k^2) each; only for the instruments enabled. Throws Error for a bad index.
  void enable_haptics(int i);
  /// Force (N, world) of the organ on instrument i at `pose`, from the last substep's contact set (and its torque
  /// about the pose's origin in `torque` when not null). Equals force(i) at the substep's pose, is continuous in the
  /// pose and O(k). Thread-safe: may be called from any thread while another steps the world (add every instrument
  /// and enable haptics before that thread starts). Zero before the first substep. Throws Error for a bad index or
  /// an instrument without enable_haptics.
  Eigen::Vector3d haptic_force(int i, const Pose& pose, Eigen::Vector3d* torque = nullptr) const;
  /// The last substep's snapshot of instrument i (null before the first substep); thread-safe like haptic_force.
  /// Throws Error for a bad index or an instrument without enable_haptics.
  std::shared_ptr<const HapticSnapshot> haptic_snapshot(int i) const;

  int instrument_count() const { return static_cast<int>(instruments_.size()); }
  /// Force the organ exerts on instrument i in the last substep (N, world); throws Error for a bad index.
  Eigen::Vector3d force(int i) const;
  /// Torque of that force about the instrument's centre of mass (N m, world); throws Error for a bad index.
  Eigen::Vector3d torque(int i) const;
  /// The force handed to Bullet (applyCentralForce, before narrowing to btScalar) in the last substep (N); zero for
  /// kinematic instruments. Throws Error for a bad index.
  Eigen::Vector3d applied_force(int i) const;
  /// The torque handed to Bullet (applyTorque) in the last substep (N m, about the centre of mass); zero for
  /// kinematic instruments. Throws Error for a bad index.
  Eigen::Vector3d applied_torque(int i) const;
  /// Constraints of instrument i kept active by the last contact solve; throws Error for a bad index.
  int contact_vertices(int i) const;
  /// Vertices of instrument i currently anchored (stick or grasp); throws Error for a bad index.
  int anchored_vertices(int i) const;
  /// Position of instrument i used for the organ in the last substep (m, world; double shadow for dynamic ones);
  /// throws Error for a bad index.
  Eigen::Vector3d organ_side_position(int i) const;
  btRigidBody* body(int i) const;  ///< The instrument's body; throws Error for a bad index.

  /// Current organ state. With options.state.surface_interval > 0 the first call after a substep that left the far
  /// part of the surface behind brings it up to date (one O(far rows x contacts) update, refresh_surface); otherwise
  /// free. force(), contact_vertices(), collider() and the haptic queries never need it.
  const OrganState& state() const;
  const OrganModel& model() const { return *model_; }              ///< The shared immutable model.
  std::shared_ptr<const OrganModel> model_ptr() const { return model_; }
  const OrganCollider& collider() const { return collider_; }      ///< The organ surface after the last substep; its
                                                                   ///< BVH covers the triangles with a loadable corner.
  const BulletOrganStats& stats() const { return stats_; }
  const BulletOrganOptions& options() const { return options_; }   ///< Resolved options (margins filled in).
  btDiscreteDynamicsWorld* world() const { return world_; }

  /// One substep as the pre-tick callback does it (dt in s); public for worlds driven by hand. Never throws.
  void pre_tick(double dt);
  /// Removes the forces pre_tick applied (the action's updateAction calls it). Never throws.
  void post_integrate();

 private:
  /// Haptic snapshot of Coulomb instrument `tool` at `pose` from the contacts given (tool-surface `points`, #c by 3 m)
  /// and their solution, whose force on the tool is `force` (finite differences; never throws).
  HapticSnapshot coulomb_haptic_snapshot(int tool, const Pose& pose, const std::vector<ContactConstraint>& sc,
                                         const ContactSolution& sol, const Eigen::MatrixX3d& points,
                                         const Eigen::Vector3d& force);
  struct Instrument;
  class Action;

  /// Instrument i; throws Error for an index out of range.
  const Instrument& check_index(int i) const;
  /// Instrument i, checked to be a grasp instrument; throws Error otherwise.
  Instrument& grasp_instrument(int i);
  /// Pose of instrument i as the organ sees it: set_pose while valid, the double shadow of a dynamic one, else Bullet.
  Pose current_pose(int i) const;
  int add(btRigidBody* body, const ToolShape& shape, InstrumentContact contact);
  /// Constraints of every instrument at the given poses; vertices that become stick anchors (with their tool
  /// normal) per instrument in `new_anchors` when not null.
  std::vector<ContactConstraint> build_constraints(
      const std::vector<Pose>& poses, std::vector<std::vector<std::pair<int, Eigen::Vector3d>>>* new_anchors) const;
  /// Face contacts of instrument t (set_between_vertices) at `pose`, given how many vertices touch it: appended
  /// to `out`, replacing its vertex contacts out[first...] on their corners (face_contact.hpp's rule).
  void add_face_contacts(int t, const Pose& pose, int touching, size_t first, std::vector<ContactConstraint>& out) const;

  btDiscreteDynamicsWorld* world_;
  std::shared_ptr<const OrganModel> model_;
  BulletOrganOptions options_;
  std::vector<char> out_of_range_;  // per instrument, this substep: pose not finite or far away (no contact)
  Eigen::Vector3d centre_ = Eigen::Vector3d::Zero();  // rest bounding-box centre (m)
  double range_ = 0.0;                                 // 100 rest bounding-box diagonals (m)
  ContactSolver haptic_solver_;  // Coulomb haptic snapshots by finite differences (keeps state_.solver's warm start)
  mutable OrganState state_;  // mutable: state() completes the far part of the surface on read
  OrganCollider collider_;
  std::vector<std::unique_ptr<Instrument>> instruments_;
  std::unique_ptr<Action> action_;
  BulletOrganStats stats_;
  mutable std::mutex haptic_mutex_;  // guards every Instrument::haptic snapshot pointer
};

}  // namespace organbem
