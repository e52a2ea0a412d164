#pragma once
/// @file Contact constraints to tractions by the capacitance-matrix method on the deformation basis (James & Pai 1999).
///
/// Sign conventions (all physical units, m and Pa):
/// - `normal` is the unit tool-surface normal at the contact, pointing from the tool into the organ (for a sphere
///   pressing on a block: the sphere's outward normal, pointing down into the block).
/// - The nodal contact traction t_v is the traction the tool exerts on the organ's surface (sigma n_out of the organ),
///   applied through the vertex's linear hat function. A pushing tool gives t_v = p_v normal with p_v > 0
///   (compressive); p_v < 0 would pull on the tool, which frictionless contact cannot do.
/// - `target` is the displacement that puts the vertex onto the tool surface (rest position + target = tool surface
///   point). The frictionless gap is w_v = normal . (u_v - target): w_v < 0 is penetration. The frictionless contact
///   conditions are p_v >= 0, w_v >= 0, p_v w_v = 0 (Signorini), so a vertex outside the tool at rest may be passed
///   as a candidate too: its normal . target < 0 is its gap.
/// - Coulomb friction (kCoulomb): the tangential traction tau = t_v - p_v normal stays in the cone |tau| <= mu p_v;
///   the vertex sticks to its anchor (tangential part of `target`) while |tau| < mu p_v and slides with
///   tau = -mu p_v s / |s| otherwise, s being the slip: the tangential part of u_v - target (the vertex's motion
///   relative to the tool point it stuck to). The state is history-dependent: the caller moves each anchor by
///   ContactSolution::slip after a step (Kikuchi & Oden 1988, chapter 10; Alart & Curnier 1991).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/organ_model.hpp"

namespace organbem {

/// How a tool's contact constrains a surface vertex.
enum class ContactKind {
  kFrictionless,  ///< Only the normal component is prescribed; tangential traction is zero; released if it would pull.
  kStick,         ///< The full 3-D displacement is prescribed (stick contact and grasped tissue).
  kCoulomb,       ///< Normal as kFrictionless; tangential Coulomb friction with coefficient `mu` about the stick anchor.
};

/// How an instrument's contact constrains the organ (BulletOrgan, scene files).
enum class InstrumentContact {
  kFrictionless,  ///< Normal constraint only, released when it would pull.
  kStick,         ///< Penetrating vertices stick to the tool point they hit until their traction would pull.
  kGrasp,         ///< Frictionless, plus grasp / release events: grasped vertices follow the tool whatever the traction.
  kCoulomb,       ///< Coulomb friction with the instrument's coefficient: vertices stick to the tool point they touched
                  ///< and slide (their anchor moving with the slip) when the tangential traction reaches mu p.
};

/// "frictionless", "stick", "grasp" or "coulomb".
const char* instrument_contact_name(InstrumentContact contact);

/// Throws Error (a RangeError) "FIELD: must be finite and >= 0, got MU" for a Coulomb friction coefficient out of range.
void validate_friction_coefficient(double mu, const std::string& field);

/// Throws Error (a RangeError) "FIELD: contact between vertices is for frictionless and grasp instruments (WHOSE
/// contact is C)" unless `contact` is one of those (face contacts; `whose` names the instrument, e.g. "this one's").
void validate_between_vertices(InstrumentContact contact, const std::string& field, const std::string& whose);

/// One displacement constraint at a free, loadable vertex.
struct ContactConstraint {
  int vertex = -1;                                    ///< Mesh vertex index.
  int tool = 0;                                       ///< Caller's tool index (for reaction forces).
  ContactKind kind = ContactKind::kFrictionless;      ///< Constraint kind.
  Eigen::Vector3d target = Eigen::Vector3d::Zero();   ///< Displacement the BEM response must have there (m);
                                                      ///< frictionless: only normal . target is used.
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< Unit tool-surface normal at the contact, pointing into the
                                                      ///< organ (normalised by the solver; unused for kStick).
  double mu = 0.0;  ///< kCoulomb: friction coefficient (-, finite, >= 0; else the constraint is dropped); kCoulomb's
                    ///< `target` is the stick anchor: its normal part is the gap as for kFrictionless, its tangential
                    ///< part the displacement the vertex has if it sticks. Unused for the other kinds.
  int face = -1;    ///< >= 0: a face contact (between vertices) at a point of this mesh triangle instead of a vertex
                    ///< (`vertex` is then ignored; kFrictionless only, else dropped). Its gap is
                    ///< normal . (sum_i weights_i u(corners_i) - target), `target` being the displacement that puts the
                    ///< point (rest sum_i weights_i x_i) on the tool; its traction acts at the point: corner i carries
                    ///< the nodal force weights_i F (F = traction * area of the point, see constraint_area).
  Eigen::Vector3i corners = Eigen::Vector3i::Constant(-1);  ///< Face contact: mesh.triangles.row(face) (else dropped).
  Eigen::Vector3d weights = Eigen::Vector3d::Zero();  ///< Face contact: barycentric weights of the point on `corners`
                                                      ///< (finite, >= 0, sum 1 within 1e-9; else dropped).
};

/// True if `c` is a face contact (c.face >= 0).
inline bool is_face_contact(const ContactConstraint& c) { return c.face >= 0; }

/// The constraint's point interpolated in a per-vertex field (#V by 3: rest positions, displacements): field.row(vertex),
/// or sum_i weights_i field.row(corners_i) for a face contact. Zero for indices outside the field. Never throws.
Eigen::Vector3d constraint_interpolate(const ContactConstraint& c, const Eigen::Matrix<double, Eigen::Dynamic, 3>& field);

/// The constraint's tool-surface point (m): rest + target + the shift the targets are relative to (a restoring part,
/// #V by 3; ignored unless it has one row per rest vertex), each interpolated for a face contact. Never throws.
Eigen::Vector3d constraint_surface_point(const ContactConstraint& c, const Eigen::Matrix<double, Eigen::Dynamic, 3>& rest,
                                         const Eigen::Matrix<double, Eigen::Dynamic, 3>& shift);

/// Area (m^2) the constraint's traction acts on: hat_areas[vertex] (A_v / 3), or sum_i weights_i hat_areas[corners_i]
/// for a face contact (so a face contact at a corner is that vertex's contact); 0 for indices outside hat_areas.
double constraint_area(const ContactConstraint& c, const Eigen::VectorXd& hat_areas);

/// One constraint per vertex, in first-seen order: the first on a vertex wins, except that a kStick one replaces a
/// non-stick one (one vertex carries one nodal traction). Vertices must lie in [0, vertex_count); `duplicates`
/// (optional) is increased by the number left out. Face contacts follow the vertex ones (in their order): one per
/// triangle, and none on a triangle with a corner that carries a vertex constraint or a corner of a face contact
/// already kept (their rows would be nearly dependent); corners outside [0, vertex_count) drop it. Never throws.
std::vector<ContactConstraint> unique_constraints(const std::vector<ContactConstraint>& constraints, int vertex_count,
                                                  long* duplicates = nullptr);

/// Result of a contact solve.
struct ContactSolution {
  Eigen::VectorXd x;                                  ///< Scaled unknowns (model layout), prescribed response included.
  std::vector<char> active;                           ///< Per constraint: kept (1) or released (0) by the active set.
  Eigen::Matrix<double, Eigen::Dynamic, 3> traction;  ///< Per constraint: nodal contact traction on the organ (Pa).
  int iterations = 0;                                 ///< Active-set iterations (linear solves of the small system).
  bool converged = true;                              ///< False if the iteration cap was hit (counted as a warning).
  int dropped = 0;            ///< Constraints dropped before the solve (invalid, fixed, not loadable, duplicate vertex).
  bool regularized = false;   ///< True if the small system was singular to working precision and was regularised.
  std::vector<char> sliding;  ///< Per constraint: 1 for an active kCoulomb constraint on the friction cone that slides
                              ///< (|tau| = mu p, slip != 0), 0 otherwise (sticking, other kinds, released, dropped).
  Eigen::Matrix<double, Eigen::Dynamic, 3> slip;  ///< Per constraint: the slip s (m, world frame, normal to `normal`)
                                                  ///< of a sliding kCoulomb vertex, the tangential part of u - target;
                                                  ///< zero otherwise. Anchor update for the next step: target += slip
                                                  ///< (the tangential anchor follows the vertex; history dependence).
};

/// A solution for `constraints` constraints with nothing solved yet: none active, zero tractions and slips (x empty).
ContactSolution empty_contact_solution(int constraints);


/// Solves for the nodal tractions that meet the constraints: O(k^3 + n k) for k constraints, never a full re-solve.
///
/// Never throws: constraints on non-loadable or fixed vertices are dropped (active = 0) and counted by the caller.
/// The same holds for an out-of-range vertex, a non-finite target or normal, a zero normal (frictionless) and every
/// constraint after the first on the same vertex (a kStick one wins over kFrictionless ones): one vertex carries one
/// nodal traction, and two rows for it would make the system singular. A system that is still singular to working
/// precision (e.g. coincident vertices) is solved with a tiny Tikhonov shift and `regularized` is set.
/// Frictionless constraints are unilateral: block principal pivoting (Judice & Pires 1994) with Murty's single-pivot
/// rule as the finite fallback picks the active set; at most `max_iterations` small solves, then `converged` = false
/// and the last (finite) iterate is returned. kStick constraints are always active.
/// With at least one valid kCoulomb constraint the whole set is solved instead as the nonlinear complementarity
/// problem of Coulomb friction on the same capacitance (compliance) blocks by a semi-smooth Newton method on the
/// Alart-Curnier equations (3 unknowns per kCoulomb vertex) with a backtracking line search: converged when the
/// residual is below 1e-10 relative to the largest traction; at most `max_iterations` Newton steps (each one small LU), then
/// `converged` = false with the last finite iterate. kCoulomb with an invalid `mu` (negative or not finite) is dropped.
/// Face contacts (ContactConstraint::face) are frictionless unknowns like a vertex's, on the interpolated gap, their
/// traction spread over the corners' hat tractions so that corner i carries weights_i of the point force; they are
/// dropped when a corner carries a vertex constraint or an earlier face contact, and in a set with a kCoulomb
/// constraint (the friction solve is vertex-based).
ContactSolution solve_contact(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                              int max_iterations = 50);

/// As above, on top of a given state: `base` (scaled unknowns, n entries) replaces the model's prescribed response as
/// the response without contact tractions (e.g. the response to other loads). A size mismatch drops every constraint
/// and returns x = base resized with the prescribed response (converged = false).
ContactSolution solve_contact(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                              const Eigen::VectorXd& base, int max_iterations = 50);

/// Force (N) and torque (N m, about `center`) the organ exerts on tool `tool`: minus the integrated contact tractions.
///
/// Consistent with the linear shape functions: the hat traction t_v integrates to t_v A_v / 3 (A_v = area of the
/// triangles incident to v), so force = -sum t_v A_v / 3 over the tool's active constraints. The torque arm is the
/// deformed vertex position (rest + displacement from solution.x), i.e. the point on the tool surface where the
/// force acts: torque = sum (x_v + u_v - center) x f_v. A face contact's force is -t constraint_area, acting at its
/// deformed point sum_i weights_i (x_i + u_i).
void tool_reaction(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                   const ContactSolution& solution, int tool, const Eigen::Vector3d& center, Eigen::Vector3d& force,
                   Eigen::Vector3d& torque);

/// #V by 3 vertex displacement (m) from scaled unknowns (fixed vertices: their prescribed displacement).
Vertices vertex_displacement(const OrganModel& model, const Eigen::VectorXd& x);

}  // namespace organbem
