#pragma once
// Internal: the constraint selection shared by solve_contact (the from-scratch reference) and ContactSolver.
#include <algorithm>
#include <vector>

#include <Eigen/Core>

#include "organbem/contact_solve.hpp"
#include "organbem/organ_model.hpp"

namespace organbem::detail {

/// One valid constraint as the small system sees it.
struct Candidate {
  int constraint = -1;  ///< Index into the caller's constraints.
  int vertex = -1;      ///< Mesh vertex.
  int free_index = -1;  ///< Displacement block of the vertex.
  bool stick = false;   ///< kStick (3 unknowns) or frictionless / kCoulomb (1 unknown, t = p n, in these offsets).
  bool coulomb = false; ///< kCoulomb (solved by solve_friction, 3 unknowns there).
  double mu = 0.0;      ///< Friction coefficient (kCoulomb only, finite, >= 0).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< Unit normal (frictionless and kCoulomb).
  Eigen::Vector3d target = Eigen::Vector3d::Zero();   ///< Prescribed displacement (m).
  int offset = 0;       ///< First reduced unknown.
  int site = -1;        ///< Identity: the vertex, or #V + triangle for a face contact (sort key, warm starts).
  int corners = 1;      ///< Vertices the constraint interpolates: 1 (vertex) or 3 (face contact).
  int corner[3] = {-1, -1, -1};  ///< Those vertices (corner[0] = vertex for a vertex constraint).
  int corner_free[3] = {-1, -1, -1};  ///< Their displacement blocks.
  double row_weight[3] = {1.0, 0.0, 0.0};  ///< Gap interpolation weights (barycentric; 1 for a vertex).
  double col_weight[3] = {1.0, 0.0, 0.0};  ///< Hat traction of corner i per unit traction of the constraint:
                                           ///< weights_i area / (A_i / 3) (1 for a vertex), so the nodal forces are
                                           ///< weights_i times the point force.
  double area = 0.0;    ///< constraint_area (m^2; face contacts only, 0 for vertices: the caller's hat area).
};

/// True if some candidate is a face contact.
inline bool any_face(const std::vector<Candidate>& cand) {
  for (const Candidate& c : cand)
    if (c.corners > 1) return true;
  return false;
}

/// Fills the corner data of a face-contact candidate from its constraint and the hat areas (A_v / 3, #V). False if
/// the face is not a valid one: kind other than kFrictionless, triangle or corners not the mesh's, a corner not
/// loadable, weights not finite, negative or not summing to 1 (within 1e-9), or a zero area.
bool face_candidate(const OrganModel& model, const ContactConstraint& c, const Eigen::VectorXd& hat_areas,
                    Candidate& cand);

/// Valid constraints, one per vertex (kStick first, then the lowest index), sorted by vertex (= memory order of rows);
/// offsets filled (3 per kStick, 1 per frictionless). Face contacts (valid per face_candidate, deduplicated as
/// unique_constraints does) follow, by triangle; `hat_areas` (#V) is needed for them only (computed from the mesh
/// when null and a face contact is present). A set with a kCoulomb candidate drops its face contacts (the friction
/// solve is vertex-based).
std::vector<Candidate> select_candidates(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                                         const Eigen::VectorXd* hat_areas = nullptr);

/// h (3k by 3, resized): physical compliance (m/Pa) of every candidate i (rows 3i..3i+2) per unit hat traction at
/// candidate j, the sum of j's load nodes' basis columns times L / G.
void gather_compliance(const OrganModel& model, const std::vector<Candidate>& cand, int j,
                       Eigen::Matrix<double, Eigen::Dynamic, 3>& h);

/// Solves S z = r by LU (S consumed), with a relative 1e-10 Tikhonov shift (regularized = true) when S is singular
/// to working precision; false if no finite solution came out (z is then zero).
bool solve_small(Eigen::MatrixXd& s, const Eigen::VectorXd& r, Eigen::VectorXd& z, bool& regularized);

/// The Coulomb-friction solve of the candidates `cand` (select_candidates of `constraints`, at least one kCoulomb) on
/// top of `base` (n entries): fills sol.active, traction, sliding, slip, iterations, converged, regularized and, when
/// `response`, x (base plus the response to the tractions); sol's per-constraint arrays sized by the caller. `warm`
/// (optional, one world traction (Pa) per candidate) is the Newton method's first iterate instead of zero tractions.
/// Never throws.
void solve_friction(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                    const std::vector<Candidate>& cand, const Eigen::VectorXd& base, int max_iterations,
                    ContactSolution& sol, const Eigen::Matrix<double, Eigen::Dynamic, 3>* warm = nullptr,
                    bool response = true);

/// True if some candidate is kCoulomb.
inline bool any_coulomb(const std::vector<Candidate>& cand) {
  for (const Candidate& c : cand)
    if (c.coulomb) return true;
  return false;
}

/// r (m entries, sized by the caller): what the contact tractions must add at each candidate, target - L base
/// (kStick: 3 components; frictionless: along the normal). Returns the largest component (0 if not finite).
inline double target_residual(const std::vector<Candidate>& cand, const Eigen::VectorXd& base, double L,
                              Eigen::VectorXd& r) {
  double scale = 0.0;
  for (const Candidate& c : cand) {
    Eigen::Vector3d du = c.target - L * base.segment<3>(3 * c.free_index);
    if (c.corners > 1) {  // a face contact: the interpolated point's response
      Eigen::Vector3d u = Eigen::Vector3d::Zero();
      for (int a = 0; a < c.corners; ++a) u += c.row_weight[a] * base.segment<3>(3 * c.corner_free[a]);
      du = c.target - L * u;
    }
    scale = std::max(scale, du.cwiseAbs().maxCoeff());
    if (c.stick)
      r.segment<3>(c.offset) = du;
    else
      r[c.offset] = c.normal.dot(du);
  }
  return scale > 0.0 && r.allFinite() ? scale : 0.0;
}

/// The candidates violating the complementarity conditions: an active normal constraint pressing with z < -tol_p,
/// or a released one whose gap gap(i) (m, scaled) is below -tol_w. Stick candidates are never listed.
template <class Gap>
std::vector<int> violations(const std::vector<Candidate>& cand, const std::vector<char>& on, const Eigen::VectorXd& z,
                            double tol_p, double tol_w, const Gap& gap) {
  std::vector<int> bad;
  for (int i = 0; i < static_cast<int>(cand.size()); ++i) {
    if (cand[i].stick) continue;
    if (on[i] ? z[cand[i].offset] < -tol_p : gap(i) < -tol_w) bad.push_back(i);
  }
  return bad;
}

/// One block-principal-pivoting update (Judice & Pires 1994) of the active flags `on` from the infeasible candidates
/// `bad`: switch them all while their number drops (3 tries otherwise), then Murty's single pivot (the last one).
inline void pivot(const std::vector<int>& bad, std::vector<char>& on, int& best, int& tries) {
  const int count = static_cast<int>(bad.size());
  if (count < best) {
    best = count;
    tries = 3;
    for (int i : bad) on[i] = !on[i];
  } else if (tries > 0) {
    --tries;
    for (int i : bad) on[i] = !on[i];
  } else {
    on[bad.back()] = !on[bad.back()];
  }
}

}  // namespace organbem::detail
