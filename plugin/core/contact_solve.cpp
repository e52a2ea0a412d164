// Contact constraints to nodal tractions by the capacitance-matrix method (James & Pai, "ArtDefo", SIGGRAPH 1999,
// section 4: the response to a few prescribed displacements is a small dense solve on the precomputed basis rows).
//
// Cost for k candidate vertices, n unknowns and c load nodes per vertex (c = 1 away from load borders):
//   gather S (basis rows of the k vertices): 9 c k a reads for the a vertices that are ever active,
//   small LU per active-set iteration:      (2/3) m^3 flops, m = 3 (stick) or 1 (frictionless) per active vertex,
//   response x = base + columns * t:        3 c k n multiply-adds (memory bound: the k vertices' basis columns),
// i.e. O(k^3 + n k); the n x n LU of the model is never touched.
#include "organbem/contact_solve.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "organbem/contact_solver.hpp"
#include "organbem/detail/dense_lu.hpp"
#include "organbem/detail/range_error.hpp"
#include "contact_candidates.hpp"

namespace organbem {

namespace detail {

bool face_candidate(const OrganModel& model, const ContactConstraint& c, const Eigen::VectorXd& hat_areas,
                    Candidate& cand) {
  const Triangles& tri = model.spec.mesh.triangles;
  if (c.kind != ContactKind::kFrictionless || c.face >= tri.rows() || hat_areas.size() != model.layout.vertex_count)
    return false;
  if (!(c.corners.transpose() == tri.row(c.face)) || !c.weights.allFinite() || (c.weights.array() < 0.0).any() ||
      !(std::abs(c.weights.sum() - 1.0) <= 1e-9))
    return false;
  cand.corners = 3;
  cand.site = model.layout.vertex_count + c.face;
  cand.area = 0.0;
  for (int i = 0; i < 3; ++i) {
    const int v = c.corners[i];
    if (!vertex_loadable(model, v)) return false;
    cand.corner[i] = v;
    cand.corner_free[i] = model.layout.free_index[v];
    cand.row_weight[i] = c.weights[i];
    cand.area += c.weights[i] * hat_areas[v];
  }
  if (!(cand.area > 0.0) || !std::isfinite(cand.area)) return false;
  for (int i = 0; i < 3; ++i) cand.col_weight[i] = c.weights[i] * cand.area / hat_areas[cand.corner[i]];
  cand.vertex = cand.corner[0];
  cand.free_index = cand.corner_free[0];
  return true;
}

// Valid constraints, one per vertex (kStick first, then the lowest index), sorted by vertex (= memory order of rows);
// then the face contacts by triangle.
std::vector<Candidate> select_candidates(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                                         const Eigen::VectorXd* hat_areas) {
  std::vector<Candidate> all;
  all.reserve(constraints.size());
  std::vector<int> faces;
  for (size_t i = 0; i < constraints.size(); ++i) {
    const ContactConstraint& c = constraints[i];
    if (is_face_contact(c)) {
      faces.push_back(static_cast<int>(i));
      continue;
    }
    if (!vertex_loadable(model, c.vertex) || !c.target.allFinite()) continue;
    Candidate cand;
    cand.constraint = static_cast<int>(i);
    cand.vertex = c.vertex;
    cand.free_index = model.layout.free_index[c.vertex];
    cand.stick = c.kind == ContactKind::kStick;
    cand.coulomb = c.kind == ContactKind::kCoulomb;
    if (cand.coulomb) {
      if (!(c.mu >= 0.0) || !std::isfinite(c.mu)) continue;
      cand.mu = c.mu;
    }
    cand.target = c.target;
    if (!cand.stick) {
      const double len = c.normal.norm();
      if (!(len > 0.0) || !std::isfinite(len)) continue;
      cand.normal = c.normal / len;
    }
    cand.site = c.vertex;
    cand.corner[0] = c.vertex;
    cand.corner_free[0] = cand.free_index;
    all.push_back(cand);
  }
  const auto before = [](const Candidate& a, const Candidate& b) {
    if (a.vertex != b.vertex) return a.vertex < b.vertex;
    if (a.stick != b.stick) return a.stick;
    return a.constraint < b.constraint;
  };
  // Detection lists contacts by vertex already: the (large) candidates are sorted only when they are not.
  if (!std::is_sorted(all.begin(), all.end(), before)) std::sort(all.begin(), all.end(), before);
  std::vector<Candidate> out;
  out.reserve(all.size());
  for (const Candidate& c : all)
    if (out.empty() || out.back().vertex != c.vertex) out.push_back(c);
  if (!faces.empty() && !any_coulomb(out)) {
    const Eigen::VectorXd& hat = hat_areas ? *hat_areas : model.vertex_areas;
    // Corners taken by a vertex constraint or an earlier face contact (the rows would be nearly dependent).
    std::vector<int> taken;
    for (const Candidate& c : out) taken.push_back(c.vertex);
    std::sort(taken.begin(), taken.end());
    auto is_taken = [&](int v) { return std::binary_search(taken.begin(), taken.end(), v); };
    std::vector<Candidate> face_out;
    for (int i : faces) {
      const ContactConstraint& c = constraints[i];
      Candidate cand;
      cand.constraint = i;
      if (!c.target.allFinite() || !face_candidate(model, c, hat, cand)) continue;
      const double len = c.normal.norm();
      if (!(len > 0.0) || !std::isfinite(len)) continue;
      if (is_taken(cand.corner[0]) || is_taken(cand.corner[1]) || is_taken(cand.corner[2])) continue;
      cand.normal = c.normal / len;
      cand.target = c.target;
      for (int v : cand.corner) taken.insert(std::upper_bound(taken.begin(), taken.end(), v), v);
      face_out.push_back(cand);
    }
    std::sort(face_out.begin(), face_out.end(), [](const Candidate& a, const Candidate& b) { return a.site < b.site; });
    out.insert(out.end(), face_out.begin(), face_out.end());
  }
  int m = 0;
  for (Candidate& c : out) {
    c.offset = m;
    m += c.stick ? 3 : 1;
  }
  return out;
}

// Solves S z = r with LAPACK's LU (OpenBLAS, the model's own dense LU; faster than Eigen's for m > ~100), regularising
// a matrix that is singular to working precision.
bool solve_small(Eigen::MatrixXd& s, const Eigen::VectorXd& r, Eigen::VectorXd& z, bool& regularized) {
  z = r;
  if (s.rows() == 0) return true;
  DenseLu lu;
  const bool ok = dense_lu_try_factor(Eigen::MatrixXd(s), lu) == LuStatus::kOk && lu.rcond > 1e-13;
  if (!ok) {  // singular to working precision: regularise
    // Coincident or otherwise dependent constraints: a tiny Tikhonov shift (relative 1e-10 of the largest diagonal
    // compliance) picks one of the many tractions that meet them; the displacement error it causes is ~1e-10 relative.
    double d = s.diagonal().cwiseAbs().maxCoeff();
    if (!(d > 0.0) || !std::isfinite(d)) d = 1.0;
    s.diagonal().array() += 1e-10 * d;
    regularized = true;
    if (dense_lu_try_factor(Eigen::MatrixXd(s), lu) != LuStatus::kOk) {
      z.setZero();
      return false;
    }
  }
  Eigen::MatrixXd b = r;
  if (dense_lu_try_solve(lu, b) != LuStatus::kOk) {
    z.setZero();
    return false;
  }
  z = b.col(0);
  return z.allFinite();
}


void gather_compliance(const OrganModel& model, const std::vector<Candidate>& cand, int j,
                       Eigen::Matrix<double, Eigen::Dynamic, 3>& h) {
  const DeformationBasis& basis = model.basis;
  const int k = static_cast<int>(cand.size());
  h.setZero(3 * k, 3);
  if (any_face(cand)) {  // rows interpolated over the corners, columns spread over them (col_weight)
    const Candidate& cj = cand[j];
    for (int b = 0; b < cj.corners; ++b) {
      const int v = cj.corner[b];
      for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
        const int node = basis.vertex_nodes[q];
        for (int d = 0; d < 3; ++d) {
          double* hd = h.col(d).data();
          for (int i = 0; i < k; ++i)
            for (int a = 0; a < cand[i].corners; ++a) {
              const double f = cand[i].row_weight[a] * cj.col_weight[b];
              double buf[3];
              const double* src = basis_rows(basis, basis.node_column[node] + d, cand[i].corner_free[a], buf);
              hd[3 * i] += f * src[0];
              hd[3 * i + 1] += f * src[1];
              hd[3 * i + 2] += f * src[2];
            }
        }
      }
    }
    h *= model.length_scale / model.traction_scale;
    return;
  }
  const int v = cand[j].vertex;
  for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
    const int node = basis.vertex_nodes[q];
    for (int d = 0; d < 3; ++d) {
      double* hd = h.col(d).data();
      for (int i = 0; i < k; ++i) {
        double buf[3];
        const double* src = basis_rows(basis, basis.node_column[node] + d, cand[i].free_index, buf);
        hd[3 * i] += src[0];
        hd[3 * i + 1] += src[1];
        hd[3 * i + 2] += src[2];
      }
    }
  }
  h *= model.length_scale / model.traction_scale;
}

}  // namespace detail

using detail::Candidate;
using detail::solve_small;
using detail::select_candidates;

ContactSolution empty_contact_solution(int constraints) {
  const int nc = std::max(constraints, 0);
  ContactSolution sol;
  sol.active.assign(nc, 0);
  sol.traction.setZero(nc, 3);
  sol.sliding.assign(nc, 0);
  sol.slip.setZero(nc, 3);
  return sol;
}

ContactSolution solve_contact(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                              int max_iterations) {
  return solve_contact(model, constraints, model.basis.prescribed_response, max_iterations);
}

ContactSolution solve_contact(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                              const Eigen::VectorXd& base, int max_iterations) {
  const int nc = static_cast<int>(constraints.size());
  const int n = model.layout.size();
  ContactSolution sol = empty_contact_solution(nc);
  if (base.size() != n) {
    sol.x = model.basis.prescribed_response;
    sol.dropped = nc;
    sol.converged = false;
    return sol;
  }
  sol.x = base;
  std::vector<Candidate> cand = select_candidates(model, constraints);
  const int k = static_cast<int>(cand.size());
  sol.dropped = nc - k;
  if (k == 0) return sol;
  if (detail::any_coulomb(cand)) {
    detail::solve_friction(model, constraints, cand, base, max_iterations, sol);
    return sol;
  }

  const DeformationBasis& basis = model.basis;
  const double L = model.length_scale, G = model.traction_scale;

  // Reduced unknowns: 3 traction components per kStick vertex, the pressure p (t = p n) per frictionless vertex.
  int m = 0;
  for (Candidate& c : cand) {
    c.offset = m;
    m += c.stick ? 3 : 1;
  }
  // S (m x m): prescribed quantity (u for kStick, n . u for frictionless) per unit reduced unknown, from the physical
  // compliance H (m/Pa): 3x3 block (i, j) = displacement of vertex i per unit hat traction at vertex j, the hat traction
  // of a vertex being the sum of its load nodes' columns (one node unless static loads jump across it). Columns of S
  // are gathered lazily, when their vertex first enters the active set: candidates that never touch (gaps) cost only
  // their rows. r: target minus the value without contact tractions.
  Eigen::MatrixXd S(m, m);
  Eigen::VectorXd r(m);
  std::vector<char> have(k, 0);
  Eigen::Matrix<double, Eigen::Dynamic, 3> h(3 * k, 3);
  auto gather = [&](int j) {
    detail::gather_compliance(model, cand, j, h);
    const int o = cand[j].offset;
    for (int i = 0; i < k; ++i) {
      const int oi = cand[i].offset;
      const auto block = h.middleRows<3>(3 * i);
      if (cand[j].stick) {
        if (cand[i].stick)
          S.block<3, 3>(oi, o) = block;
        else
          S.block<1, 3>(oi, o).noalias() = cand[i].normal.transpose() * block;
      } else {
        const Eigen::Vector3d col = block * cand[j].normal;
        if (cand[i].stick)
          S.block<3, 1>(oi, o) = col;
        else
          S(oi, o) = cand[i].normal.dot(col);
      }
    }
    have[j] = 1;
  };
  const double scale = detail::target_residual(cand, base, L, r);

  // Active set. Frictionless i: p_i >= 0, gap w_i = (S z - r)_i >= 0, p_i w_i = 0. Initial guess: the vertices that
  // penetrate without contact tractions (r_i > 0). Block principal pivoting (Judice & Pires 1994) switches every
  // infeasible vertex while the number of infeasibilities drops (3 tries otherwise), then falls back to Murty's
  // single-pivot rule (largest infeasible index), which terminates finitely for a P-matrix (compliance is positive
  // definite up to the BEM's small asymmetry).
  std::vector<char> on(k, 1), used;  // used: the set z was solved with
  for (int i = 0; i < k; ++i)
    if (!cand[i].stick) on[i] = r[cand[i].offset] > 0.0;
  const double tol_w = 1e-10 * scale;
  max_iterations = std::max(1, max_iterations);
  int best = std::numeric_limits<int>::max(), tries = 3;
  std::vector<int> idx;
  idx.reserve(m);
  Eigen::VectorXd z = Eigen::VectorXd::Zero(m);  // full reduced solution (0 for released)
  Eigen::VectorXd za;
  Eigen::MatrixXd sa;
  Eigen::VectorXd ra;
  sol.converged = false;
  for (int it = 0; it < max_iterations; ++it) {
    idx.clear();
    for (int i = 0; i < k; ++i)
      if (on[i])
        for (int a = 0; a < (cand[i].stick ? 3 : 1); ++a) idx.push_back(cand[i].offset + a);
    used = on;
    for (int i = 0; i < k; ++i)
      if (on[i] && !have[i]) gather(i);
    sa = S(idx, idx);
    ra = r(idx);
    sol.iterations = it + 1;
    if (!solve_small(sa, ra, za, sol.regularized)) {
      za.setZero(static_cast<Eigen::Index>(idx.size()));  // cannot happen for finite input; stay finite regardless
      z.setZero();
      break;
    }
    z.setZero();
    z(idx) = za;
    const double tol_p = 1e-10 * (za.size() ? za.cwiseAbs().maxCoeff() : 0.0);
    const std::vector<int> bad = detail::violations(cand, on, z, tol_p, tol_w, [&](int i) {
      const int o = cand[i].offset;
      return idx.empty() ? -r[o] : S.row(o)(idx).dot(za) - r[o];
    });
    if (bad.empty()) {
      sol.converged = true;
      break;
    }
    detail::pivot(bad, on, best, tries);
  }

  // Response: x = base + columns * t / G over the active vertices' load nodes (the set of the last solve; at the
  // iteration cap it may still hold a pulling or a penetrating vertex, and converged = false says so).
  on = used;
  const double s = 1.0 / G;
  BasisTerms terms;  // a compressed basis adds them at the end, through its blocks
  for (int i = 0; i < k; ++i) {
    const int o = cand[i].offset;
    const Eigen::Vector3d t = cand[i].stick ? Eigen::Vector3d(z.segment<3>(o)) : Eigen::Vector3d(z[o] * cand[i].normal);
    if (!on[i]) continue;
    sol.active[cand[i].constraint] = 1;
    sol.traction.row(cand[i].constraint) = t.transpose();
    for (int b = 0; b < cand[i].corners; ++b)
      add_vertex_load(basis, cand[i].corner[b], t, cand[i].corners > 1 ? s * cand[i].col_weight[b] : s, terms, sol.x);
  }
  if (basis.compressed) add_basis_columns(basis, terms, {}, sol.x);
  return sol;
}

void tool_reaction(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                   const ContactSolution& solution, int tool, const Eigen::Vector3d& center, Eigen::Vector3d& force,
                   Eigen::Vector3d& torque) {
  force.setZero();
  torque.setZero();
  const SurfaceMesh& mesh = model.spec.mesh;
  const int nv = static_cast<int>(mesh.vertices.rows());
  const size_t nc = constraints.size();
  if (solution.active.size() != nc || static_cast<size_t>(solution.traction.rows()) != nc ||
      solution.x.size() != model.layout.size())
    return;
  // A_v / 3 for the tool's active vertices (and the corners of its face contacts): the integral of the hat function.
  std::vector<double> weight(nv, -1.0);
  bool any = false;
  auto in_range = [nv](int v) { return v >= 0 && v < nv; };
  for (size_t i = 0; i < nc; ++i) {
    const ContactConstraint& c = constraints[i];
    if (!solution.active[i] || c.tool != tool) continue;
    if (is_face_contact(c)) {
      for (int v : c.corners)
        if (in_range(v)) weight[v] = 0.0, any = true;
    } else if (in_range(c.vertex)) {
      weight[c.vertex] = 0.0;
      any = true;
    }
  }
  if (!any) return;
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    const int a = mesh.triangles(t, 0), b = mesh.triangles(t, 1), c = mesh.triangles(t, 2);
    if (weight[a] < 0.0 && weight[b] < 0.0 && weight[c] < 0.0) continue;
    const Eigen::Vector3d pa = mesh.vertices.row(a), pb = mesh.vertices.row(b), pc = mesh.vertices.row(c);
    const double third = (pb - pa).cross(pc - pa).norm() / 6.0;
    for (int v : {a, b, c})
      if (weight[v] >= 0.0) weight[v] += third;
  }
  const double L = model.length_scale;
  auto deformed = [&](int v) {  // rest + displacement of vertex v
    Eigen::Vector3d p = mesh.vertices.row(v).transpose();
    const int fi = model.layout.free_index[v];
    if (fi >= 0) p += L * solution.x.segment<3>(3 * fi);
    return p;
  };
  for (size_t i = 0; i < nc; ++i) {
    const ContactConstraint& c = constraints[i];
    if (!solution.active[i] || c.tool != tool) continue;
    const Eigen::Vector3d t = solution.traction.row(static_cast<Eigen::Index>(i)).transpose();
    if (is_face_contact(c)) {  // nodal forces w_b F at the corners: F at the interpolated point
      if (!in_range(c.corners[0]) || !in_range(c.corners[1]) || !in_range(c.corners[2])) continue;
      double area = 0.0;
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      for (int b = 0; b < 3; ++b) {
        area += c.weights[b] * weight[c.corners[b]];
        p += c.weights[b] * deformed(c.corners[b]);
      }
      const Eigen::Vector3d f = -area * t;
      force += f;
      torque += (p - center).cross(f);
      continue;
    }
    const int v = c.vertex;
    if (!in_range(v)) continue;
    const Eigen::Vector3d f = -weight[v] * t;
    const Eigen::Vector3d p = deformed(v);
    force += f;
    torque += (p - center).cross(f);
  }
}

Vertices vertex_displacement(const OrganModel& model, const Eigen::VectorXd& x) {
  const int nv = model.layout.vertex_count;
  Vertices u = Vertices::Zero(nv, 3);
  const double L = model.length_scale;
  const bool prescribed = model.spec.bc.displacement.rows() == nv;
  for (int v = 0; v < nv; ++v) {
    const int fi = model.layout.free_index[v];
    if (fi >= 0) {
      if (3 * fi + 2 < x.size()) u.row(v) = L * x.segment<3>(3 * fi).transpose();
    } else if (prescribed) {
      u.row(v) = model.spec.bc.displacement.row(v);
    }
  }
  return u;
}

std::vector<ContactConstraint> unique_constraints(const std::vector<ContactConstraint>& constraints, int vertex_count,
                                                  long* duplicates) {
  std::vector<ContactConstraint> out;
  out.reserve(constraints.size());
  std::vector<int> slot;  // per vertex: index into out, or -1 (allocated lazily)
  bool faces = false;
  for (const ContactConstraint& c : constraints) {
    if (is_face_contact(c)) {
      faces = true;
      continue;
    }
    if (c.vertex < 0 || c.vertex >= vertex_count) continue;
    if (slot.empty()) slot.assign(static_cast<size_t>(vertex_count), -1);
    int& s = slot[static_cast<size_t>(c.vertex)];
    if (s < 0) {
      s = static_cast<int>(out.size());
      out.push_back(c);
    } else {
      if (duplicates) ++*duplicates;
      if (c.kind == ContactKind::kStick && out[static_cast<size_t>(s)].kind != ContactKind::kStick)
        out[static_cast<size_t>(s)] = c;
    }
  }
  if (!faces) return out;
  // Face contacts: none on a corner already carrying a constraint (vertex or earlier face), one per triangle.
  if (slot.empty()) slot.assign(static_cast<size_t>(vertex_count), -1);
  for (const ContactConstraint& c : constraints) {
    if (!is_face_contact(c)) continue;
    const bool in_range = (c.corners.array() >= 0).all() && (c.corners.array() < vertex_count).all();
    if (!in_range) continue;
    bool taken = false;
    for (int v : c.corners) taken = taken || slot[static_cast<size_t>(v)] >= 0;
    if (taken) {
      if (duplicates) ++*duplicates;
      continue;
    }
    for (int v : c.corners) slot[static_cast<size_t>(v)] = static_cast<int>(out.size());
    out.push_back(c);
  }
  return out;
}

Eigen::Vector3d constraint_interpolate(const ContactConstraint& c, const Eigen::Matrix<double, Eigen::Dynamic, 3>& field) {
  const Eigen::Index n = field.rows();
  if (!is_face_contact(c)) return c.vertex >= 0 && c.vertex < n ? Eigen::Vector3d(field.row(c.vertex).transpose())
                                                                 : Eigen::Vector3d::Zero();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i) {
    if (c.corners[i] < 0 || c.corners[i] >= n) return Eigen::Vector3d::Zero();
    p += c.weights[i] * field.row(c.corners[i]).transpose();
  }
  return p;
}

Eigen::Vector3d constraint_surface_point(const ContactConstraint& c, const Eigen::Matrix<double, Eigen::Dynamic, 3>& rest,
                                         const Eigen::Matrix<double, Eigen::Dynamic, 3>& shift) {
  Eigen::Vector3d p = constraint_interpolate(c, rest) + c.target;
  if (shift.rows() == rest.rows()) p += constraint_interpolate(c, shift);
  return p;
}

double constraint_area(const ContactConstraint& c, const Eigen::VectorXd& hat_areas) {
  const Eigen::Index n = hat_areas.size();
  if (!is_face_contact(c)) return c.vertex >= 0 && c.vertex < n ? hat_areas[c.vertex] : 0.0;
  double a = 0.0;
  for (int i = 0; i < 3; ++i) {
    if (c.corners[i] < 0 || c.corners[i] >= n) return 0.0;
    a += c.weights[i] * hat_areas[c.corners[i]];
  }
  return a;
}

void validate_friction_coefficient(double mu, const std::string& field) {
  // The scene parser reports the same rule at the value's line and column.
  if (!(mu >= 0.0) || !std::isfinite(mu)) throw RangeError::got(field, "must be finite and >= 0", error_number(mu));
}

void validate_between_vertices(InstrumentContact contact, const std::string& field, const std::string& whose) {
  if (contact == InstrumentContact::kFrictionless || contact == InstrumentContact::kGrasp) return;
  const std::string rule = "contact between vertices is for frictionless and grasp instruments (" + whose +
                           " contact is " + instrument_contact_name(contact) + ")";
  throw RangeError(field, rule, field + ": " + rule);
}

const char* instrument_contact_name(InstrumentContact contact) {
  static constexpr const char* kNames[] = {"frictionless", "stick", "grasp", "coulomb"};  // enum order
  const auto i = static_cast<std::size_t>(contact);
  return i < std::size(kNames) ? kNames[i] : "frictionless";
}

}  // namespace organbem
