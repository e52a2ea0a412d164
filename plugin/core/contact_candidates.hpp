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
};

/// Valid constraints, one per vertex (kStick first, then the lowest index), sorted by vertex (= memory order of rows);
/// offsets filled (3 per kStick, 1 per frictionless).
std::vector<Candidate> select_candidates(const OrganModel& model, const std::vector<ContactConstraint>& constraints);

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
    const Eigen::Vector3d du = c.target - L * base.segment<3>(3 * c.free_index);
    scale = std::max(scale, du.cwiseAbs().maxCoeff());
    if (c.stick)
      r.segment<3>(c.offset) = du;
    else
      r[c.offset] = c.normal.dot(du);
  }
  return scale > 0.0 && r.allFinite() ? scale : 0.0;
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
