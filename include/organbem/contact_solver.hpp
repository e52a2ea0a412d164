#pragma once
/// @file ContactSolver: the incremental contact solve. Same problem and answers as solve_contact (contact_solve.hpp),
/// but it keeps its work between calls, so that a step costs what changed since the last one, not the cube of the
/// contact:
/// - compliance cache: the 3x3 basis blocks between the candidate vertices are read from the basis once, when a vertex
///   first becomes a candidate, and kept while it stays one;
/// - warm start: the active set of the previous call is the first guess;
/// - reference factor: the LU of one active set's small system is kept across iterations and steps; a later active set
///   is solved against it by a bordered (Schur-complement) update for the constraints that entered and a Woodbury
///   elimination of those that left, as the preconditioner of an iterative refinement on the current system (current
///   normals and targets) to 1e-13 relative residual. It is refactored only when the update would be larger than a
///   eighth of the set, or the refinement needed more than 4 + m/50 sweeps (the normals drifted from the reference);
/// - tractions first: the full-surface response x = base + columns t (O(n k), memory bound) is computed only on
///   request (`response`), so Newton loops and haptic queries that need only forces never touch it.
/// Small factorisations run with one OpenBLAS thread (BlasThreadScope): threads spinning in sched_yield cost more
/// than they bring below a few thousand unknowns and fight the caller's step loop.
#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "organbem/contact_solve.hpp"
#include "organbem/detail/dense_lu.hpp"
#include "organbem/haptic_probe.hpp"
#include "organbem/organ_model.hpp"

namespace organbem {

/// Counters of a ContactSolver (for tests, benchmarks and run summaries).
struct ContactSolverStats {
  long solves = 0;                 ///< solve() calls.
  long reused = 0;                 ///< solve() calls answered by the previous one (identical constraints and base).
  long active_set_iterations = 0;  ///< Active-set iterations (Newton steps for kCoulomb sets), all solves together.
  long factorizations = 0;         ///< Small LU factorisations from scratch (new reference sets).
  long bordered_solves = 0;        ///< Active-set solves answered through the reference factor.
  long refinement_iterations = 0;  ///< Iterative-refinement sweeps, all solves together.
  long gathered_vertices = 0;      ///< Vertex compliance columns read from the basis.
  long compactions = 0;            ///< Times the compliance cache dropped vertices that stopped being candidates.
};

/// Incremental contact solver bound to one model at a time (rebinding to another model clears it). Copyable; not
/// thread-safe (one per organ state).
class ContactSolver {
 public:
  /// Solves the constraints on top of `base` (scaled unknowns, n entries) exactly as solve_contact(model,
  /// constraints, base, max_iterations) does (same candidates, dropped constraints, active set; tractions equal to
  /// round-off), reusing what the previous calls left. `x` of the result is filled only when `response` is true
  /// (else it is empty). A set with a valid kCoulomb constraint is solved by solve_contact's Newton method, warm-
  /// started from the previous Coulomb solve's tractions at the same vertices (then equal to solve_contact within
  /// its 1e-10 tolerance, not to round-off; the cold solve_contact if the warm start does not converge); no
  /// compliance cache or factor is kept for it: stiffness() and haptic_snapshot() are empty until the next solve
  /// without one. Never throws.
  ContactSolution solve(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                        const Eigen::VectorXd& base, int max_iterations = 50, bool response = true);

  /// -dF/dy (N/m, 3 by 3) of tool `tool` at the last solve: the change of the force the organ exerts on the tool when
  /// the tool's constraint targets move rigidly by dy (frictionless: the gap changes by n . dy; kStick: the target by
  /// dy) with the active set kept; three solves with the factor the last solve already has. Zero when the tool had no
  /// active constraint or nothing was solved yet. Never throws.
  Eigen::Matrix3d stiffness(int tool);

  /// Haptic snapshot of tool `tool` at the last solve (see haptic_probe.hpp): its active contacts of `constraints`
  /// (the constraints of that solve) with their tractions from `solution`, contact points points.row(i) (world, m,
  /// one row per constraint) and the traction response to a rigid tool motion about `pose`'s origin (six solves with
  /// the factor in place). Empty contacts when the tool had none. Never throws.
  HapticSnapshot haptic_snapshot(int tool, const std::vector<ContactConstraint>& constraints,
                                 const ContactSolution& solution, const Eigen::MatrixX3d& points, const Pose& pose);

  /// The 6 T x 6 T rigid-motion stiffness of the tools `tools` (T of them) at the last solve: block (a, b) is
  /// -d[F_a; T_a]/d[dy_b; dtheta_b] (N/m, N; N, N m/rad), F_a the force of the organ on tools[a] and T_a its torque
  /// about centres[a], when tool tools[b] moves rigidly about centres[b] (its constraint targets moving with it, as
  /// haptic_snapshot does, the contact arms turning with the tool): the organ couples the tools through the blocks
  /// a != b. Points as for haptic_snapshot. 6 T solves with the factor in place; zero when nothing was solved or no
  /// listed tool had an active constraint. Never throws.
  Eigen::MatrixXd rigid_motion_stiffness(const std::vector<ContactConstraint>& constraints,
                                         const ContactSolution& solution, const Eigen::MatrixX3d& points,
                                         const std::vector<int>& tools, const std::vector<Eigen::Vector3d>& centres);

  /// Forgets everything (cache, factor, warm start).
  void reset();

  /// Counters since construction or reset().
  const ContactSolverStats& stats() const { return stats_; }

  /// Hat-function areas A_v / 3 (m^2, #V) of the bound model's mesh (empty before the first solve).
  const Eigen::VectorXd& hat_areas() const {
    static const Eigen::VectorXd none;
    return model_ ? model_->vertex_areas : none;
  }

 private:
  struct Entry {
    int vertex = -1;  // identity: the vertex, or #V + triangle for a face contact
    int corners = 1;  // vertices interpolated: corner[0] = the vertex, or the face's three
    int corner[3] = {-1, -1, -1};
    double row_weight[3] = {1.0, 0.0, 0.0};  // gap interpolation
    double col_weight[3] = {1.0, 0.0, 0.0};  // hat traction per unit traction
    double area = 0.0;                       // hat area the traction acts on (m^2)
    bool stick = false;
    Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
    int offset = 0;  // first reduced unknown in its set
    int tool = 0;
    int constraint = -1;  // index into the solved constraints
  };
  struct Extension {  // a constraint outside the reference set, bordered onto it (frozen normal)
    Entry entry;
    Eigen::MatrixXd s_re;  // m_ref by w: reference rows x this entry's columns
    Eigen::MatrixXd s_er;  // w by m_ref
    Eigen::MatrixXd w;     // m_ref by w: F^-1 s_re
  };

  void bind(const OrganModel& model);
  int ensure_slot(int vertex);
  void ensure_column(int slot);
  void compact(const std::vector<int>& keep_vertices);
  // 3x3 physical compliance block (m/Pa): displacement of slot a per unit hat traction at slot b.
  Eigen::Map<Eigen::Matrix3d> block(int a, int b) {
    return Eigen::Map<Eigen::Matrix3d>(hb_.data() + 9 * (static_cast<size_t>(b) * cap_ + a));
  }
  // Frictionless vertex entries (one corner, one unknown): every entry of the list.
  static bool plain(const std::vector<Entry>& entries);
  struct PlainRows {  // plain row entries: slot, row of s, normal (3 per row)
    std::vector<int> slot, out;
    std::vector<double> normal;
  };
  PlainRows plain_rows(const std::vector<Entry>& rows) const;
  // The columns `cols` (plain entries, at their offsets) of s over the plain rows; s already sized.
  void build_plain_columns(const PlainRows& rows, const std::vector<Entry>& cols, Eigen::MatrixXd& s);
  // s(rows, cols) of the entries' offsets; resize false: s is already large enough (the other columns are kept).
  void build_system(const std::vector<Entry>& rows, const std::vector<Entry>& cols, Eigen::MatrixXd& s,
                    bool resize = true);
  bool factor_reference(const std::vector<Entry>& set, const Eigen::MatrixXd& system);  // system: S_set
  bool setup_preconditioner(const std::vector<Entry>& set);
  bool apply_preconditioner(const Eigen::VectorXd& b, Eigen::VectorXd& y) const;  // false: a solve failed
  // Solves (S_set + shift I) z = r for the entries `set` with s = S_set (m x m; columns of r); false if not finite.
  bool solve_set(const std::vector<Entry>& set, const Eigen::MatrixXd& s, const Eigen::MatrixXd& r, Eigen::MatrixXd& z);
  // S of the last solved set: every candidate's system when all were active, else its gathered rows and columns.
  const Eigen::MatrixXd& last_system() const { return last_all_ ? s_all_ : last_s_; }

  const OrganModel* model_ = nullptr;
  std::uint64_t key_ = 0;

  // Compliance cache.
  std::vector<int> slot_of_;      // per vertex: slot or -1
  std::vector<int> slot_vertex_;  // per slot
  std::vector<char> column_ready_;
  std::vector<double> hb_;        // cap x cap 3x3 blocks, block (a, b) at 9 (b cap + a): physical compliance (m/Pa),
                                  // each block contiguous, so rows and columns of blocks stream
  int cap_ = 0;
  int slots_ = 0;

  // Reference factor and its extensions.
  std::vector<Entry> ref_;
  std::vector<int> ref_index_of_;  // per vertex: index into ref_ or -1
  DenseLu ref_lu_;
  double shift_ = 0.0;
  bool have_ref_ = false;
  bool stale_ = false;  // the last refinement was slow: refactor on the next solve
  std::vector<Extension> ext_;
  std::vector<Eigen::VectorXd> inv_col_;  // per reference unknown: column of F^-1 (empty until needed)
  // Preconditioner of the current set: reference part P, extensions E, left-out reference unknowns D.
  std::vector<int> pre_map_;       // per unknown of the set: its index in the extended [ref; ext] unknowns
  std::vector<int> pre_ext_;       // extension indices in use, in extended order
  std::vector<int> pre_ext_off_;   // extended offset of each used extension
  std::vector<int> pre_left_;      // reference unknowns left out (D)
  int pre_size_ = 0;               // m_ref + used extension unknowns
  Eigen::MatrixXd pre_s_er_, pre_w_;  // stacked over used extensions
  DenseLu pre_schur_;
  Eigen::MatrixXd pre_c_;          // extended by |D|: B^-1 e_d
  DenseLu pre_cdd_;
  bool pre_valid_ = false;
  std::vector<Entry> pre_set_;

  // Last solve (warm start, reuse, stiffness).
  std::vector<ContactConstraint> last_constraints_;
  Eigen::VectorXd last_base_;
  ContactSolution last_solution_;
  bool have_last_ = false;
  std::vector<char> was_active_;  // per vertex (warm start)
  std::vector<int> warm_vertices_;
  std::vector<Entry> last_set_;
  Eigen::MatrixXd last_s_;   // S of the last set when not every candidate was active
  Eigen::MatrixXd s_all_;    // S of every candidate of the last solve (unknowns in candidate order)
  bool last_all_ = false;
  std::vector<Eigen::Vector3d> friction_warm_;  // per vertex: traction (Pa) of the last Coulomb solve, else zero
  std::vector<int> friction_warm_vertices_;     // the vertices with a nonzero entry there
  ContactSolverStats stats_;
};

/// x = base + sum over the active constraints of the basis columns of their vertex times traction / G (scaled
/// unknowns, n entries): the full-surface response of a solution; O(n k) and memory bound. Face contacts spread over
/// their corners' columns, which needs the hat areas (#V, e.g. ContactSolver::hat_areas; computed from the mesh,
/// O(#F), when null and a face contact is active). full_surface: the step's full-surface update, which reads a dense
/// basis' float columns when it has them (bem.surface_precision: single). Never throws (a size mismatch gives x = base).
void contact_response(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                      const ContactSolution& solution, const Eigen::VectorXd& base, Eigen::VectorXd& x,
                      const Eigen::VectorXd* hat_areas = nullptr, bool full_surface = false);

/// As contact_response, but only on the row ranges [first, second) of x (n entries; resized to base first if it is
/// not): the other rows keep their values. O(rows k). `hat_areas` and `full_surface` as for contact_response. Never
/// throws (a size mismatch leaves x as it was or = base).
void contact_response_rows(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                           const ContactSolution& solution, const Eigen::VectorXd& base,
                           const std::vector<std::pair<int, int>>& rows, Eigen::VectorXd& x,
                           const Eigen::VectorXd* hat_areas = nullptr, bool full_surface = false);

/// Force (N) the organ exerts on tool `tool`: -sum t_v A_v / 3 over its active constraints (as tool_reaction; a face
/// contact's area is constraint_area), with the hat areas given (ContactSolver::hat_areas); needs no response x.
/// Never throws.
Eigen::Vector3d tool_force(const std::vector<ContactConstraint>& constraints, const ContactSolution& solution,
                           int tool, const Eigen::VectorXd& hat_areas);

/// A_v / 3 per vertex (m^2, #V): the integral of each vertex's hat function over the mesh.
Eigen::VectorXd vertex_hat_areas(const SurfaceMesh& mesh);

}  // namespace organbem
