// Incremental contact solve (include/organbem/contact_solver.hpp).
//
// Notation: the set A (entries, sorted by vertex) has m reduced unknowns; S_A (m x m) maps them to the prescribed
// quantities (u for kStick, n . u for frictionless) through the cached 3x3 compliance blocks. The reference set R has
// the LU factor F of S_R + shift I (normals frozen at factor time). For a later set A = P + E (P: entries of R, E: new
// ones) with D = R \ A left out, the preconditioner M is S restricted to A with the normals of R and of each entry of
// E frozen when it first entered:
//   B = [F  S_RE; S_ER  S_EE + shift I]   (extended unknowns [R; E]),  Schur complement Sigma = S_EE - S_ER F^-1 S_RE,
//   M^-1 b = the [P; E] part of B^-1 (b + U mu), mu chosen so that the D part is zero (Woodbury with C = B^-1 U).
// M equals S_A when no normal changed, so the refinement z += M^-1 (r - S_A z) converges in one sweep then, and in a
// few when the tool moved (the normals turn by about its motion over its radius per step).
#include "organbem/contact_solver.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <Eigen/Geometry>

#include "contact_candidates.hpp"
#include "organbem/detail/column_sum.hpp"
#include "organbem/error.hpp"

namespace organbem {

namespace {

constexpr int kMaxRefinement = 10;       // sweeps before refactoring at once
constexpr double kResidualTol = 1e-13;   // relative to max |r| (tractions then agree with a direct LU to ~1e-11)
// A solve that needed more sweeps than 4 + m / 50 marks the reference stale (the normals drifted from those it was
// factored with); the next solve refactors. A sweep costs ~4 m^2 flops, a factorisation 2/3 m^3.
int stale_sweeps(int m) { return 4 + m / 50; }

bool same_constraints(const std::vector<ContactConstraint>& a, const std::vector<ContactConstraint>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    const ContactConstraint& x = a[i];
    const ContactConstraint& y = b[i];
    if (x.vertex != y.vertex || x.tool != y.tool || x.kind != y.kind || x.target != y.target || x.normal != y.normal ||
        (x.kind == ContactKind::kCoulomb && x.mu != y.mu) || x.face != y.face ||
        (x.face >= 0 && (x.corners != y.corners || x.weights != y.weights)))
      return false;
  }
  return true;
}

// out = s(index, index), copying runs of consecutive indices at once (an active set is mostly such runs).
void gather_rows_columns(const Eigen::MatrixXd& s, const std::vector<int>& index, Eigen::MatrixXd& out) {
  const Eigen::Index m = static_cast<Eigen::Index>(index.size());
  out.resize(m, m);
  std::vector<std::pair<Eigen::Index, Eigen::Index>> runs;  // (first position, length)
  for (Eigen::Index p = 0; p < m; ++p) {
    if (!runs.empty() && index[p] == index[runs.back().first] + runs.back().second) ++runs.back().second;
    else runs.emplace_back(p, 1);
  }
  for (Eigen::Index q = 0; q < m; ++q) {
    const double* src = s.data() + static_cast<Eigen::Index>(index[q]) * s.rows();
    double* dst = out.data() + q * m;
    for (const auto& [p, len] : runs) std::copy_n(src + index[p], len, dst + p);
  }
}

bool same_vector(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() && (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
}

}  // namespace

Eigen::VectorXd vertex_hat_areas(const SurfaceMesh& mesh) {
  Eigen::VectorXd w = Eigen::VectorXd::Zero(mesh.vertices.rows());
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    const int a = mesh.triangles(t, 0), b = mesh.triangles(t, 1), c = mesh.triangles(t, 2);
    const Eigen::Vector3d pa = mesh.vertices.row(a), pb = mesh.vertices.row(b), pc = mesh.vertices.row(c);
    const double third = (pb - pa).cross(pc - pa).norm() / 6.0;
    for (int v : {a, b, c}) w[v] += third;
  }
  return w;
}

Eigen::Vector3d tool_force(const std::vector<ContactConstraint>& constraints, const ContactSolution& solution,
                           int tool, const Eigen::VectorXd& hat_areas) {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  const size_t nc = constraints.size();
  if (solution.active.size() != nc || static_cast<size_t>(solution.traction.rows()) != nc) return force;
  for (size_t i = 0; i < nc; ++i) {
    const int v = constraints[i].vertex;
    if (!solution.active[i] || constraints[i].tool != tool) continue;
    if (is_face_contact(constraints[i])) {
      force += -constraint_area(constraints[i], hat_areas) * solution.traction.row(static_cast<Eigen::Index>(i)).transpose();
      continue;
    }
    if (v < 0 || v >= hat_areas.size()) continue;
    force += -hat_areas[v] * solution.traction.row(static_cast<Eigen::Index>(i)).transpose();
  }
  return force;
}

namespace {

// The (column, factor) terms of a solution's response, in the order solve_contact adds them (vertex order).
BasisTerms response_terms(const OrganModel& model,
                                                             const std::vector<ContactConstraint>& constraints,
                                                             const ContactSolution& solution,
                                                             const Eigen::VectorXd* hat_areas) {
  BasisTerms terms;
  const size_t nc = constraints.size();
  std::vector<int> order, faces;
  for (size_t i = 0; i < nc; ++i) {
    if (!solution.active[i]) continue;
    if (is_face_contact(constraints[i])) faces.push_back(int(i));
    else if (vertex_loadable(model, constraints[i].vertex)) order.push_back(int(i));
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return constraints[a].vertex < constraints[b].vertex; });
  const DeformationBasis& basis = model.basis;
  const double s = 1.0 / model.traction_scale;
  // Face contacts after the vertices (as solve_contact adds them): every corner's columns times its column weight.
  BasisTerms face_terms;
  if (!faces.empty()) {
    const Eigen::VectorXd& hat =
        hat_areas && hat_areas->size() == model.layout.vertex_count ? *hat_areas : model.vertex_areas;
    std::stable_sort(faces.begin(), faces.end(),
                     [&](int a, int b) { return constraints[a].face < constraints[b].face; });
    for (int i : faces) {
      detail::Candidate c;
      if (!detail::face_candidate(model, constraints[i], hat, c)) continue;
      const Eigen::Vector3d t = solution.traction.row(i).transpose();
      for (int b = 0; b < 3; ++b) {
        const int v = c.corner[b];
        for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
          const int c0 = basis.node_column[basis.vertex_nodes[q]];
          for (int d = 0; d < 3; ++d)
            if (t[d] != 0.0) face_terms.emplace_back(c0 + d, t[d] * (s * c.col_weight[b]));
        }
      }
    }
  }
  for (int i : order) {
    const Eigen::Vector3d t = solution.traction.row(i).transpose();
    const int v = constraints[i].vertex;
    for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
      const int c0 = basis.node_column[basis.vertex_nodes[q]];
      for (int d = 0; d < 3; ++d)
        if (t[d] != 0.0) terms.emplace_back(c0 + d, t[d] * s);
    }
  }
  terms.insert(terms.end(), face_terms.begin(), face_terms.end());
  return terms;
}

// x[r] += f * col[r] for every term, on the row ranges given (none: no row; add_basis_columns reads "none" as all).
void accumulate_rows(const DeformationBasis& basis, const BasisTerms& terms,
                     const std::vector<std::pair<Eigen::Index, Eigen::Index>>& ranges, Eigen::VectorXd& xv,
                     bool full_surface) {
  if (!ranges.empty()) add_basis_columns(basis, terms, ranges, xv, full_surface);
}

bool response_sizes_match(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                          const ContactSolution& solution, const Eigen::VectorXd& base) {
  const size_t nc = constraints.size();
  return base.size() == model.layout.size() && solution.active.size() == nc &&
         static_cast<size_t>(solution.traction.rows()) == nc;
}

}  // namespace

void contact_response(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                      const ContactSolution& solution, const Eigen::VectorXd& base, Eigen::VectorXd& x,
                      const Eigen::VectorXd* hat_areas, bool full_surface) {
  x = base;
  if (!response_sizes_match(model, constraints, solution, base)) return;
  accumulate_rows(model.basis, response_terms(model, constraints, solution, hat_areas), {{0, x.size()}}, x,
                  full_surface);
}

void contact_response_rows(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                           const ContactSolution& solution, const Eigen::VectorXd& base,
                           const std::vector<std::pair<int, int>>& rows, Eigen::VectorXd& x,
                           const Eigen::VectorXd* hat_areas, bool full_surface) {
  const Eigen::Index n = model.layout.size();
  if (x.size() != n) x = base;
  if (!response_sizes_match(model, constraints, solution, base)) return;
  std::vector<std::pair<Eigen::Index, Eigen::Index>> ranges;
  for (const auto& [b, e] : rows) {
    if (b < 0 || e > n || b >= e) continue;
    x.segment(b, e - b) = base.segment(b, e - b);
    ranges.emplace_back(b, e);
  }
  accumulate_rows(model.basis, response_terms(model, constraints, solution, hat_areas), ranges, x, full_surface);
}

void ContactSolver::reset() { *this = ContactSolver(); }

void ContactSolver::bind(const OrganModel& model) {
  if (model_ == &model && key_ == model.key && static_cast<int>(slot_of_.size()) == model.layout.vertex_count) return;
  reset();
  model_ = &model;
  key_ = model.key;
  const int nv = model.layout.vertex_count;
  const int sites = nv + static_cast<int>(model.spec.mesh.triangles.rows());  // vertices, then face contacts
  slot_of_.assign(nv, -1);
  ref_index_of_.assign(sites, -1);
  was_active_.assign(sites, -1);
}

int ContactSolver::ensure_slot(int vertex) {
  int& s = slot_of_[vertex];
  if (s >= 0) return s;
  if (slots_ == cap_) {
    const int grown = std::max(64, 2 * cap_);
    std::vector<double> h(9 * static_cast<size_t>(grown) * grown, 0.0);
    for (int j = 0; j < slots_; ++j)
      std::copy_n(hb_.data() + 9 * static_cast<size_t>(j) * cap_, 9 * static_cast<size_t>(slots_),
                  h.data() + 9 * static_cast<size_t>(j) * grown);
    hb_.swap(h);
    cap_ = grown;
  }
  s = slots_++;
  slot_vertex_.push_back(vertex);
  column_ready_.push_back(0);
  // Blocks of the new slot's rows in every column already gathered.
  const OrganModel& model = *model_;
  const DeformationBasis& basis = model.basis;
  const int fi = model.layout.free_index[vertex];
  const double lg = model.length_scale / model.traction_scale;
  for (int j = 0; j < slots_ - 1; ++j) {
    if (!column_ready_[j]) continue;
    const int v = slot_vertex_[j];
    Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
    double buf[3];
    for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
      const int c0 = basis.node_column[basis.vertex_nodes[q]];
      for (int d = 0; d < 3; ++d) b.col(d) += Eigen::Map<const Eigen::Vector3d>(basis_rows(basis, c0 + d, fi, buf));
    }
    block(s, j) = lg * b;
  }
  return s;
}

void ContactSolver::ensure_column(int slot) {
  if (column_ready_[slot]) return;
  const OrganModel& model = *model_;
  const DeformationBasis& basis = model.basis;
  const int v = slot_vertex_[slot];
  const double lg = model.length_scale / model.traction_scale;
  double* col = hb_.data() + 9 * static_cast<size_t>(slot) * cap_;  // blocks (i, slot), i = 0, 1, ...
  std::fill_n(col, 9 * static_cast<size_t>(slots_), 0.0);
  double buf[3];
  for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
    const int c0 = basis.node_column[basis.vertex_nodes[q]];
    for (int d = 0; d < 3; ++d) {
      for (int i = 0; i < slots_; ++i) {
        const double* p = basis_rows(basis, c0 + d, model.layout.free_index[slot_vertex_[i]], buf);
        double* dst = col + 9 * static_cast<size_t>(i) + 3 * d;  // column d of the 3x3 block
        dst[0] += p[0];
        dst[1] += p[1];
        dst[2] += p[2];
      }
    }
  }
  for (size_t k = 0; k < 9 * static_cast<size_t>(slots_); ++k) col[k] *= lg;
  column_ready_[slot] = 1;
  ++stats_.gathered_vertices;
}

void ContactSolver::compact(const std::vector<int>& keep_vertices) {
  std::vector<int> old_slots;
  for (int v : keep_vertices)
    if (slot_of_[v] >= 0) old_slots.push_back(slot_of_[v]);
  std::sort(old_slots.begin(), old_slots.end());
  old_slots.erase(std::unique(old_slots.begin(), old_slots.end()), old_slots.end());  // a vertex listed twice
  const int n = static_cast<int>(old_slots.size());
  const int cap = std::max(64, 2 * n);
  std::vector<double> h(9 * static_cast<size_t>(cap) * cap, 0.0);
  std::vector<int> vertex(n);
  std::vector<char> ready(n);
  for (int b = 0; b < n; ++b) {
    ready[b] = column_ready_[old_slots[b]];
    vertex[b] = slot_vertex_[old_slots[b]];
    if (!ready[b]) continue;
    for (int a = 0; a < n; ++a)
      std::copy_n(hb_.data() + 9 * (static_cast<size_t>(old_slots[b]) * cap_ + old_slots[a]), 9,
                  h.data() + 9 * (static_cast<size_t>(b) * cap + a));
  }
  for (int v : slot_vertex_) slot_of_[v] = -1;
  for (int a = 0; a < n; ++a) slot_of_[vertex[a]] = a;
  slot_vertex_ = std::move(vertex);
  column_ready_ = std::move(ready);
  slots_ = n;
  hb_.swap(h);
  cap_ = cap;
  ++stats_.compactions;
}

bool ContactSolver::plain(const std::vector<Entry>& entries) {
  return std::all_of(entries.begin(), entries.end(), [](const Entry& e) { return e.corners == 1 && !e.stick; });
}

ContactSolver::PlainRows ContactSolver::plain_rows(const std::vector<Entry>& rows) const {
  const size_t nr = rows.size();
  PlainRows t;
  t.slot.resize(nr);
  t.out.resize(nr);
  t.normal.resize(3 * nr);
  for (size_t i = 0; i < nr; ++i) {
    t.slot[i] = slot_of_[rows[i].corner[0]];
    t.out[i] = rows[i].offset;
    for (int d = 0; d < 3; ++d) t.normal[3 * i + d] = rows[i].normal[d];
  }
  return t;
}

void ContactSolver::build_plain_columns(const PlainRows& rows, const std::vector<Entry>& cols, Eigen::MatrixXd& s) {
  // s(i, j) = n_i . (H_ij n_j): with many rows, H(:, j) n_j streamed over every cached slot and then one dot per row;
  // with few (a bordered update's one row), each row's block by its slot. The same products in the same order as
  // build_system's general case either way, so the same bits.
  const size_t nr = rows.slot.size();
  const bool stream = 4 * nr >= static_cast<size_t>(slots_);
  Eigen::Matrix<double, 3, Eigen::Dynamic> w(3, stream ? slots_ : 0);
  for (const Entry& cj : cols) {
    const int sj = slot_of_[cj.corner[0]];
    ensure_column(sj);
    const double* col = hb_.data() + 9 * static_cast<size_t>(sj) * cap_;
    double* out = s.data() + static_cast<size_t>(cj.offset) * s.rows();
    const auto normal = [&](size_t i) { return Eigen::Map<const Eigen::Vector3d>(rows.normal.data() + 3 * i); };
    if (stream) {
      for (int a = 0; a < slots_; ++a) w.col(a).noalias() = Eigen::Map<const Eigen::Matrix3d>(col + 9 * a) * cj.normal;
      for (size_t i = 0; i < nr; ++i) out[rows.out[i]] = normal(i).dot(w.col(rows.slot[i]));
    } else {
      for (size_t i = 0; i < nr; ++i) {
        const Eigen::Map<const Eigen::Matrix3d> b(col + 9 * static_cast<size_t>(rows.slot[i]));
        const Eigen::Vector3d c = b * cj.normal;
        out[rows.out[i]] = normal(i).dot(c);
      }
    }
  }
}

void ContactSolver::build_system(const std::vector<Entry>& rows, const std::vector<Entry>& cols, Eigen::MatrixXd& s,
                                 bool resize) {
  const int mr = rows.empty() ? 0 : rows.back().offset + (rows.back().stick ? 3 : 1);
  const int mc = cols.empty() ? 0 : cols.back().offset + (cols.back().stick ? 3 : 1);
  if (resize) s.resize(mr, mc);
  if (plain(rows) && plain(cols)) {
    build_plain_columns(plain_rows(rows), cols, s);
    return;
  }
  for (const Entry& cj : cols) {
    for (int c = 0; c < cj.corners; ++c) ensure_column(slot_of_[cj.corner[c]]);
    const int sj = slot_of_[cj.corner[0]];
    for (const Entry& ci : rows) {
      auto put = [&](const auto& b) {
        if (cj.stick) {
          if (ci.stick)
            s.block<3, 3>(ci.offset, cj.offset) = b;
          else
            s.block<1, 3>(ci.offset, cj.offset).noalias() = ci.normal.transpose() * b;
        } else {
          const Eigen::Vector3d c = b * cj.normal;
          if (ci.stick)
            s.block<3, 1>(ci.offset, cj.offset) = c;
          else
            s(ci.offset, cj.offset) = ci.normal.dot(c);
        }
      };
      if (ci.corners == 1 && cj.corners == 1) {
        put(block(slot_of_[ci.corner[0]], sj));
        continue;
      }
      // A face contact: rows interpolated over its corners, columns spread over them.
      Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
      for (int a = 0; a < ci.corners; ++a)
        for (int c = 0; c < cj.corners; ++c)
          b += (ci.row_weight[a] * cj.col_weight[c]) * block(slot_of_[ci.corner[a]], slot_of_[cj.corner[c]]);
      put(b);
    }
  }
}

bool ContactSolver::factor_reference(const std::vector<Entry>& set, const Eigen::MatrixXd& system) {
  have_ref_ = false;
  pre_valid_ = false;
  for (const Entry& e : ref_) ref_index_of_[e.vertex] = -1;
  ref_.clear();
  ext_.clear();
  inv_col_.clear();
  Eigen::MatrixXd s = system;
  ++stats_.factorizations;
  bool ok = false;
  shift_ = 0.0;
  ok = dense_lu_try_factor(Eigen::MatrixXd(system), ref_lu_) == LuStatus::kOk && ref_lu_.rcond > 1e-13;
  if (!ok) {  // as solve_contact: a tiny Tikhonov shift for dependent constraints (coincident vertices)
    double d = s.rows() ? s.diagonal().cwiseAbs().maxCoeff() : 1.0;
    if (!(d > 0.0) || !std::isfinite(d)) d = 1.0;
    shift_ = 1e-10 * d;
    s.diagonal().array() += shift_;
    if (dense_lu_try_factor(std::move(s), ref_lu_) != LuStatus::kOk) return false;
  }
  ref_ = set;
  stale_ = false;
  for (int i = 0; i < static_cast<int>(ref_.size()); ++i) ref_index_of_[ref_[i].vertex] = i;
  inv_col_.assign(ref_lu_.lu.rows(), Eigen::VectorXd());
  have_ref_ = true;
  return true;
}

bool ContactSolver::setup_preconditioner(const std::vector<Entry>& set) {
  pre_valid_ = false;
  const int m_ref = static_cast<int>(ref_lu_.lu.rows());
  const int m = set.empty() ? 0 : set.back().offset + (set.back().stick ? 3 : 1);
  pre_map_.assign(m, -1);
  std::vector<char> kept(m_ref, 0);
  std::vector<int> ext_entries;  // indices into set
  pre_ext_.clear();
  for (int i = 0; i < static_cast<int>(set.size()); ++i) {
    const Entry& e = set[i];
    const int r = ref_index_of_[e.vertex];
    if (r >= 0 && ref_[r].stick == e.stick) {
      for (int a = 0; a < (e.stick ? 3 : 1); ++a) {
        pre_map_[e.offset + a] = ref_[r].offset + a;
        kept[ref_[r].offset + a] = 1;
      }
    } else {
      ext_entries.push_back(i);
    }
  }
  pre_left_.clear();
  for (int u = 0; u < m_ref; ++u)
    if (!kept[u]) pre_left_.push_back(u);
  int m_ext = 0;
  for (int i : ext_entries) m_ext += set[i].stick ? 3 : 1;
  const int changed = m_ext + static_cast<int>(pre_left_.size());
  if (changed > std::max(8, m_ref / 8)) return false;

  // Extensions: reuse the bordered data of an entry that entered earlier (same vertex and kind), else compute it.
  pre_ext_off_.clear();
  int off = m_ref;
  for (int i : ext_entries) {
    const Entry& e = set[i];
    int found = -1;
    for (int x = 0; x < static_cast<int>(ext_.size()); ++x)
      if (ext_[x].entry.vertex == e.vertex && ext_[x].entry.stick == e.stick) {
        found = x;
        break;
      }
    if (found < 0) {
      Extension x;
      x.entry = e;
      x.entry.offset = 0;
      const std::vector<Entry> one{x.entry};
      build_system(ref_, one, x.s_re);
      build_system(one, ref_, x.s_er);
      x.w = x.s_re;
      if (dense_lu_try_solve(ref_lu_, x.w) != LuStatus::kOk) return false;
      ext_.push_back(std::move(x));
      found = static_cast<int>(ext_.size()) - 1;
    }
    pre_ext_.push_back(found);
    pre_ext_off_.push_back(off);
    for (int a = 0; a < (e.stick ? 3 : 1); ++a) pre_map_[e.offset + a] = off + a;
    off += e.stick ? 3 : 1;
  }
  pre_size_ = off;
  pre_s_er_.resize(m_ext, m_ref);
  pre_w_.resize(m_ref, m_ext);
  std::vector<Entry> ext_set;
  int eo = 0;
  for (int x : pre_ext_) {
    const int w = static_cast<int>(ext_[x].w.cols());
    pre_s_er_.middleRows(eo, w) = ext_[x].s_er;
    pre_w_.middleCols(eo, w) = ext_[x].w;
    Entry e = ext_[x].entry;
    e.offset = eo;
    ext_set.push_back(e);
    eo += w;
  }
  if (m_ext > 0) {
    Eigen::MatrixXd see;
    build_system(ext_set, ext_set, see);
    see.diagonal().array() += shift_;
    see.noalias() -= pre_s_er_ * pre_w_;
    if (dense_lu_try_factor(std::move(see), pre_schur_) != LuStatus::kOk) return false;
    if (!(pre_schur_.rcond > 1e-13)) return false;
  }
  // Left-out reference unknowns: columns of B^-1 at them (F^-1 columns cached while the reference lives).
  const int md = static_cast<int>(pre_left_.size());
  pre_c_.resize(pre_size_, md);
  for (int k = 0; k < md; ++k) {
    const int d = pre_left_[k];
    if (inv_col_[d].size() == 0) {
      Eigen::MatrixXd e = Eigen::MatrixXd::Zero(m_ref, 1);
      e(d, 0) = 1.0;
      if (dense_lu_try_solve(ref_lu_, e) != LuStatus::kOk) return false;
      inv_col_[d] = e.col(0);
    }
    const Eigen::VectorXd& x0 = inv_col_[d];
    if (m_ext > 0) {
      Eigen::MatrixXd xe = -(pre_s_er_ * x0);
      if (dense_lu_try_solve(pre_schur_, xe) != LuStatus::kOk) return false;
      pre_c_.col(k).head(m_ref) = x0 - pre_w_ * xe.col(0);
      pre_c_.col(k).tail(m_ext) = xe.col(0);
    } else {
      pre_c_.col(k) = x0;
    }
  }
  if (md > 0) {
    Eigen::MatrixXd cdd(md, md);
    for (int a = 0; a < md; ++a)
      for (int b = 0; b < md; ++b) cdd(a, b) = pre_c_(pre_left_[a], b);
    if (dense_lu_try_factor(std::move(cdd), pre_cdd_) != LuStatus::kOk) return false;
    if (!(pre_cdd_.rcond > 1e-13)) return false;
  }
  if (m_ext > 0 || md > 0) ++stats_.bordered_solves;
  pre_set_ = set;
  pre_valid_ = true;
  return true;
}

bool ContactSolver::apply_preconditioner(const Eigen::VectorXd& b, Eigen::VectorXd& y) const {
  const int m_ref = static_cast<int>(ref_lu_.lu.rows());
  const int m_ext = pre_size_ - m_ref;
  Eigen::MatrixXd ext = Eigen::MatrixXd::Zero(pre_size_, 1);
  for (int u = 0; u < static_cast<int>(pre_map_.size()); ++u) ext(pre_map_[u], 0) = b[u];
  Eigen::MatrixXd yr = ext.topRows(m_ref);
  if (dense_lu_try_solve(ref_lu_, yr) != LuStatus::kOk) return false;
  if (m_ext > 0) {
    Eigen::MatrixXd ye = ext.bottomRows(m_ext) - pre_s_er_ * yr;
    if (dense_lu_try_solve(pre_schur_, ye) != LuStatus::kOk) return false;
    ext.topRows(m_ref) = yr - pre_w_ * ye;
    ext.bottomRows(m_ext) = ye;
  } else {
    ext.topRows(m_ref) = yr;
  }
  const int md = static_cast<int>(pre_left_.size());
  if (md > 0) {
    Eigen::MatrixXd mu(md, 1);
    for (int k = 0; k < md; ++k) mu(k, 0) = -ext(pre_left_[k], 0);
    if (dense_lu_try_solve(pre_cdd_, mu) != LuStatus::kOk) return false;
    ext.col(0).noalias() += pre_c_ * mu.col(0);
  }
  y.resize(static_cast<Eigen::Index>(pre_map_.size()));
  for (int u = 0; u < static_cast<int>(pre_map_.size()); ++u) y[u] = ext(pre_map_[u], 0);
  return true;
}

bool ContactSolver::solve_set(const std::vector<Entry>& set, const Eigen::MatrixXd& s, const Eigen::MatrixXd& r,
                              Eigen::MatrixXd& z) {
  const int m = static_cast<int>(r.rows());
  z.setZero(m, r.cols());
  last_set_ = set;  // the set the stiffness is taken on (empty: nothing active)
  if (m == 0) return true;
  auto same = [](const std::vector<Entry>& a, const std::vector<Entry>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i)
      if (a[i].vertex != b[i].vertex || a[i].stick != b[i].stick) return false;
    return true;
  };
  Eigen::MatrixXd shifted;
  for (int attempt = 0; attempt < 2; ++attempt) {
    bool ready = false;
    if (attempt == 0 && have_ref_ && !stale_) ready = (pre_valid_ && same(pre_set_, set)) || setup_preconditioner(set);
    if (!ready && (!factor_reference(set, s) || !setup_preconditioner(set))) return false;
    const Eigen::MatrixXd* sp = &s;
    if (shift_ > 0.0) {  // the regularised system of the reference
      shifted = s;
      shifted.diagonal().array() += shift_;
      sp = &shifted;
    }
    bool converged = true;
    int sweeps = 0;
    for (int c = 0; c < r.cols() && converged; ++c) {
      const Eigen::VectorXd rc = r.col(c);
      const double tol = kResidualTol * std::max(rc.cwiseAbs().maxCoeff(), std::numeric_limits<double>::min());
      Eigen::VectorXd zc, dz;
      converged = false;
      if (!apply_preconditioner(rc, zc)) break;
      double last = std::numeric_limits<double>::infinity();
      for (int it = 0; it <= kMaxRefinement; ++it) {
        const Eigen::VectorXd res = rc - *sp * zc;
        const double norm = res.cwiseAbs().maxCoeff();
        if (!std::isfinite(norm)) break;
        // Converged, or stalled at round-off (a direct LU's own floor is of this order).
        if (norm <= tol || (norm <= 100.0 * tol && norm > 0.5 * last)) {
          converged = true;
          break;
        }
        if (it == kMaxRefinement) break;
        last = norm;
        ++sweeps;
        ++stats_.refinement_iterations;
        if (!apply_preconditioner(res, dz)) break;
        zc += dz;
      }
      if (converged) z.col(c) = zc;
    }
    if (converged) {
      stale_ = sweeps > stale_sweeps(m) * static_cast<int>(r.cols());
      return z.allFinite();
    }
  }
  return false;
}

Eigen::Matrix3d ContactSolver::stiffness(int tool) {
  Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
  if (!have_last_ || last_set_.empty() || !model_) return k;
  const int m = static_cast<int>(last_system().rows());
  Eigen::MatrixXd dr = Eigen::MatrixXd::Zero(m, 3);
  bool any = false;
  for (const Entry& e : last_set_) {
    if (e.tool != tool) continue;
    any = true;
    if (e.stick)
      dr.block<3, 3>(e.offset, 0).setIdentity();
    else
      dr.block<1, 3>(e.offset, 0) = e.normal.transpose();
  }
  if (!any) return k;
  // The same system as the last solve (its matrix and preconditioner are still in place).
  const std::vector<Entry> set = last_set_;
  Eigen::MatrixXd dz;
  if (!solve_set(set, last_system(), dr, dz)) return k;
  for (const Entry& e : set) {
    if (e.tool != tool) continue;
    const double w = e.area;
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d dt = e.stick ? Eigen::Vector3d(dz.block<3, 1>(e.offset, c)) : Eigen::Vector3d(dz(e.offset, c) * e.normal);
      k.col(c) += w * dt;
    }
  }
  return k.allFinite() ? k : Eigen::Matrix3d::Zero();
}

HapticSnapshot ContactSolver::haptic_snapshot(int tool, const std::vector<ContactConstraint>& constraints,
                                             const ContactSolution& solution, const Eigen::MatrixX3d& points,
                                             const Pose& pose) {
  HapticSnapshot snap;
  snap.pose = pose;
  const size_t nc = constraints.size();
  if (!have_last_ || last_set_.empty() || !model_ || solution.active.size() != nc ||
      static_cast<size_t>(solution.traction.rows()) != nc || static_cast<size_t>(points.rows()) != nc)
    return snap;
  const int m = static_cast<int>(last_system().rows());
  const Eigen::Vector3d c = pose.translation();
  Eigen::MatrixXd dr = Eigen::MatrixXd::Zero(m, 6);
  bool any = false;
  for (const Entry& e : last_set_) {
    if (e.tool != tool || e.constraint < 0 || static_cast<size_t>(e.constraint) >= nc || !solution.active[e.constraint])
      continue;
    any = true;
    const Eigen::Vector3d arm = points.row(e.constraint).transpose() - c;
    if (e.stick) {  // the target moves by dy + dtheta x arm = dy - [arm]x dtheta
      dr.block<3, 3>(e.offset, 0).setIdentity();
      Eigen::Matrix3d cross;
      cross << 0, -arm.z(), arm.y(), arm.z(), 0, -arm.x(), -arm.y(), arm.x(), 0;
      dr.block<3, 3>(e.offset, 3) = -cross;
    } else {  // the gap changes by n . dy + (arm x n) . dtheta
      dr.block<1, 3>(e.offset, 0) = e.normal.transpose();
      dr.block<1, 3>(e.offset, 3) = arm.cross(e.normal).transpose();
    }
  }
  if (!any) return snap;
  const std::vector<Entry> set = last_set_;
  Eigen::MatrixXd dz;
  if (!solve_set(set, last_system(), dr, dz)) return snap;
  for (const Entry& e : set) {
    if (e.tool != tool || e.constraint < 0 || static_cast<size_t>(e.constraint) >= nc || !solution.active[e.constraint])
      continue;
    HapticContact h;
    h.stick = e.stick;
    h.normal = e.normal;
    h.point = points.row(e.constraint).transpose();
    h.weight = e.area;
    h.traction = solution.traction.row(e.constraint).transpose();
    if (e.stick)
      h.dtraction = dz.middleRows<3>(e.offset);
    else
      h.dtraction = e.normal * dz.row(e.offset);
    if (!h.dtraction.allFinite()) h.dtraction.setZero();
    snap.contacts.push_back(h);
  }
  // The step's force in the constraints' order (as tool_force sums it), so that the pose of the step gives it exactly.
  snap.force = tool_force(constraints, solution, tool, hat_areas());
  return snap;
}

namespace {

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& v) {
  Eigen::Matrix3d c;
  c << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return c;
}

// Adds one contact's share to d[F; T]/d[q] of its tool (6 x 6 block `d` of the columns of the moving tool): F = -w t,
// T = arm x F with dF = -w dt, dT = [arm]x dF; the moving tool's own block also gets the turning of the arm,
// d/dtheta of (dtheta x arm) x F = [F]x [arm]x dtheta.
template <typename Block>
void add_contact_stiffness(Block d, const Eigen::Matrix<double, 3, 6>& dtraction, double weight,
                           const Eigen::Vector3d& traction, const Eigen::Vector3d& arm, bool own) {
  const Eigen::Matrix<double, 3, 6> df = -weight * dtraction;
  d.template topRows<3>() += df;
  d.template bottomRows<3>() += cross_matrix(arm) * df;
  if (own) d.template bottomRightCorner<3, 3>() += cross_matrix(-weight * traction) * cross_matrix(arm);
}

}  // namespace

Eigen::Matrix<double, 6, 6> haptic_stiffness(const HapticSnapshot& snap) {
  Eigen::Matrix<double, 6, 6> d = Eigen::Matrix<double, 6, 6>::Zero();
  for (const HapticContact& h : snap.contacts)
    add_contact_stiffness(d.block<6, 6>(0, 0), h.dtraction, h.weight, h.traction, h.point - snap.pose.translation(),
                          true);
  return d.allFinite() ? Eigen::Matrix<double, 6, 6>(-d) : Eigen::Matrix<double, 6, 6>::Zero();
}

Eigen::MatrixXd ContactSolver::rigid_motion_stiffness(const std::vector<ContactConstraint>& constraints,
                                                      const ContactSolution& solution, const Eigen::MatrixX3d& points,
                                                      const std::vector<int>& tools,
                                                      const std::vector<Eigen::Vector3d>& centres) {
  const int nt = static_cast<int>(tools.size());
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(6 * nt, 6 * nt);
  const size_t nc = constraints.size();
  if (!have_last_ || last_set_.empty() || !model_ || solution.active.size() != nc || centres.size() != tools.size() ||
      static_cast<size_t>(solution.traction.rows()) != nc || static_cast<size_t>(points.rows()) != nc)
    return k;
  auto slot = [&](int tool) {
    for (int a = 0; a < nt; ++a)
      if (tools[a] == tool) return a;
    return -1;
  };
  auto used = [&](const Entry& e) {
    return e.constraint >= 0 && static_cast<size_t>(e.constraint) < nc && solution.active[e.constraint] &&
           slot(e.tool) >= 0;
  };
  // Right-hand sides: 6 per tool, each moving only that tool's targets (as haptic_snapshot).
  const int m = static_cast<int>(last_system().rows());
  Eigen::MatrixXd dr = Eigen::MatrixXd::Zero(m, 6 * nt);
  bool any = false;
  for (const Entry& e : last_set_) {
    if (!used(e)) continue;
    any = true;
    const int a = slot(e.tool);
    const Eigen::Vector3d arm = points.row(e.constraint).transpose() - centres[a];
    if (e.stick) {
      dr.block<3, 3>(e.offset, 6 * a).setIdentity();
      dr.block<3, 3>(e.offset, 6 * a + 3) = -cross_matrix(arm);
    } else {
      dr.block<1, 3>(e.offset, 6 * a) = e.normal.transpose();
      dr.block<1, 3>(e.offset, 6 * a + 3) = arm.cross(e.normal).transpose();
    }
  }
  if (!any) return k;
  const std::vector<Entry> set = last_set_;
  Eigen::MatrixXd dz;
  if (!solve_set(set, last_system(), dr, dz)) return k;
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(6 * nt, 6 * nt);
  for (const Entry& e : set) {
    if (!used(e)) continue;
    const int a = slot(e.tool);
    const Eigen::Vector3d arm = points.row(e.constraint).transpose() - centres[a];
    const Eigen::Vector3d t = solution.traction.row(e.constraint).transpose();
    for (int b = 0; b < nt; ++b) {
      const Eigen::Matrix<double, 3, 6> dt =
          e.stick ? Eigen::Matrix<double, 3, 6>(dz.block(e.offset, 6 * b, 3, 6))
                  : Eigen::Matrix<double, 3, 6>(e.normal * dz.block(e.offset, 6 * b, 1, 6));
      add_contact_stiffness(d.block<6, 6>(6 * a, 6 * b), dt, e.area, t, arm, a == b);
    }
  }
  if (d.allFinite()) k = -d;
  return k;
}

Eigen::Vector3d haptic_force(const HapticSnapshot& snap, const Pose& pose, Eigen::Vector3d* torque) {
  Eigen::Vector3d force = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
  const Eigen::Vector3d dy = pose.translation() - snap.pose.translation();
  const Eigen::AngleAxisd rot(pose.linear() * snap.pose.linear().transpose());
  const Eigen::Vector3d dtheta = rot.angle() * rot.axis();
  const bool at_step = dy.isZero(0.0) && dtheta.isZero(0.0);
  Eigen::Matrix<double, 6, 1> twist;
  twist << dy, dtheta;
  for (const HapticContact& h : snap.contacts) {
    Eigen::Vector3d t = h.traction;
    if (!at_step) {
      t += h.dtraction * twist;
      if (h.mu >= 0.0) {  // Coulomb: no pull, tangential part inside the cone
        const double p = t.dot(h.normal);
        if (p <= 0.0) {
          t.setZero();
        } else {
          Eigen::Vector3d tau = t - p * h.normal;
          const double n = tau.norm();
          if (n > h.mu * p) tau *= h.mu * p / n;
          t = p * h.normal + tau;
        }
      } else if (!h.stick) {
        t = std::max(0.0, t.dot(h.normal)) * h.normal;  // a frictionless contact lets go, never pulls
      }
    }
    const Eigen::Vector3d f = -h.weight * t;
    force += f;
    if (torque) {
      const Eigen::Vector3d arm = rot * (h.point - snap.pose.translation());  // the point moves with the tool
      moment += arm.cross(f);
    }
  }
  if (at_step) force = snap.force;  // bit-identical to the step's force
  if (!force.allFinite()) force.setZero();
  if (torque) *torque = moment.allFinite() ? moment : Eigen::Vector3d::Zero();
  return force;
}

ContactSolution ContactSolver::solve(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                                     const Eigen::VectorXd& base, int max_iterations, bool response) {
  bind(model);
  ++stats_.solves;
  if (have_last_ && same_constraints(constraints, last_constraints_) && same_vector(base, last_base_)) {
    ++stats_.reused;
    if (response && last_solution_.x.size() != model.layout.size())
      contact_response(model, constraints, last_solution_, base, last_solution_.x, &hat_areas());
    ContactSolution out = last_solution_;
    if (!response) out.x.resize(0);
    return out;
  }
  BlasThreadScope one_thread(1);
  const int nc = static_cast<int>(constraints.size());
  const int n = model.layout.size();
  ContactSolution sol = empty_contact_solution(nc);
  auto finish = [&](ContactSolution&& out) {
    last_constraints_ = constraints;
    last_base_ = base;
    last_solution_ = out;
    have_last_ = true;
    if (!response) out.x.resize(0);
    return std::move(out);
  };
  if (base.size() != n) {
    sol.x = model.basis.prescribed_response;
    sol.dropped = nc;
    sol.converged = false;
    last_set_.clear();
    return finish(std::move(sol));
  }
  std::vector<detail::Candidate> cand = detail::select_candidates(model, constraints, &hat_areas());
  const int k = static_cast<int>(cand.size());
  sol.dropped = nc - k;
  if (k == 0) {
    if (response) sol.x = base;
    last_set_.clear();
    for (int v : warm_vertices_) was_active_[v] = -1;
    warm_vertices_.clear();
    return finish(std::move(sol));
  }
  if (detail::any_coulomb(cand)) {
    // Coulomb friction: the reference's Newton method (Alart-Curnier), warm-started from the last Coulomb solve's
    // tractions at the same vertices (the cold reference solve_contact if that does not converge); no compliance
    // cache or factor kept (stiffness and haptic snapshots are empty after it).
    last_set_.clear();
    for (int v : warm_vertices_) was_active_[v] = -1;
    warm_vertices_.clear();
    Eigen::Matrix<double, Eigen::Dynamic, 3> warm = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(k, 3);
    bool any_warm = false;
    for (int i = 0; i < k; ++i)
      if (cand[i].vertex < static_cast<int>(friction_warm_.size())) {
        warm.row(i) = friction_warm_[cand[i].vertex].transpose();
        any_warm = any_warm || !friction_warm_[cand[i].vertex].isZero(0.0);
      }
    ContactSolution out = sol;
    if (any_warm) detail::solve_friction(model, constraints, cand, base, max_iterations, out, &warm, response);
    if (!any_warm || !out.converged) {
      const int warm_steps = any_warm ? out.iterations : 0;
      out = solve_contact(model, constraints, base, max_iterations);
      stats_.active_set_iterations += warm_steps;
    }
    stats_.active_set_iterations += out.iterations;
    for (int v : friction_warm_vertices_) friction_warm_[v].setZero();
    friction_warm_vertices_.clear();
    friction_warm_.resize(model.layout.vertex_count, Eigen::Vector3d::Zero());
    for (int i = 0; i < nc; ++i)
      if (out.active[i]) {
        friction_warm_[constraints[i].vertex] = out.traction.row(i).transpose();
        friction_warm_vertices_.push_back(constraints[i].vertex);
      }
    return finish(std::move(out));
  }
  // Compliance cache: drop the vertices that stopped being candidates once they dominate it.
  int corner_count = 0;  // vertices the candidates need in the cache (a face contact: its three corners)
  for (const auto& c : cand) corner_count += c.corners;
  if (slots_ > 2 * corner_count + 64) {
    std::vector<int> keep;
    keep.reserve(k);
    for (const auto& c : cand)
      for (int a = 0; a < c.corners; ++a) keep.push_back(c.corner[a]);
    // The reference factor's entries and its extensions keep their blocks too: a later bordered update reads them
    // (a reference vertex that is no candidate now is a left-out unknown of the next preconditioner).
    for (const Entry& e : ref_)
      for (int a = 0; a < e.corners; ++a) keep.push_back(e.corner[a]);
    for (const Extension& x : ext_)
      for (int a = 0; a < x.entry.corners; ++a) keep.push_back(x.entry.corner[a]);
    compact(keep);
  }
  for (int i = 0; i < k; ++i)  // every corner of every candidate gets a slot (in this order: the same layout as before)
    for (int a = cand[i].corners - 1; a >= 0; --a) ensure_slot(cand[i].corner[a]);
  const int m = cand.back().offset + (cand.back().stick ? 3 : 1);

  const double L = model.length_scale;
  Eigen::VectorXd r(m);
  const double scale = detail::target_residual(cand, base, L, r);

  // Warm start: a vertex keeps its last status; a new one starts active if it penetrates without contact tractions.
  std::vector<char> on(k, 1), used;
  for (int i = 0; i < k; ++i) {
    if (cand[i].stick) continue;
    const signed char w = static_cast<signed char>(was_active_[cand[i].site]);
    on[i] = w >= 0 ? static_cast<char>(w) : static_cast<char>(r[cand[i].offset] > 0.0);
  }
  const double tol_w = 1e-10 * scale;
  max_iterations = std::max(1, max_iterations);
  int best = std::numeric_limits<int>::max(), tries = 3;
  std::vector<Entry> set;
  std::vector<int> set_of_cand(k, -1);
  Eigen::MatrixXd za;
  Eigen::VectorXd u_all;
  Eigen::VectorXd z = Eigen::VectorXd::Zero(m);
  sol.converged = false;
  auto entry_of = [&](int i, int offset) {
    Entry e;
    e.vertex = cand[i].site;
    e.corners = cand[i].corners;
    for (int a = 0; a < 3; ++a) {
      e.corner[a] = cand[i].corner[a];
      e.row_weight[a] = cand[i].row_weight[a];
      e.col_weight[a] = cand[i].col_weight[a];
    }
    e.area = cand[i].corners > 1 ? cand[i].area : hat_areas()[cand[i].vertex];
    e.stick = cand[i].stick;
    e.normal = cand[i].normal;
    e.offset = offset;
    e.tool = constraints[cand[i].constraint].tool;
    e.constraint = cand[i].constraint;
    return e;
  };
  // The system of every candidate, built once per call, a column when its candidate is first active (one pass over
  // the cached compliance blocks): an active set's system is its rows and columns (the same products, so the same
  // bits), and a released candidate's gap is its row times the active tractions.
  std::vector<Entry> all;
  all.reserve(k);
  for (int i = 0; i < k; ++i) all.push_back(entry_of(i, cand[i].offset));
  s_all_.resize(m, m);
  std::vector<char> column_built(k, 0);
  std::vector<int> index;  // per unknown of the active set: its unknown among all candidates
  std::vector<Entry> new_columns;
  const bool all_plain = plain(all);
  const PlainRows all_rows = all_plain ? plain_rows(all) : PlainRows();
  for (int it = 0; it < max_iterations; ++it) {
    new_columns.clear();
    for (int i = 0; i < k; ++i) {
      if (!on[i] || column_built[i]) continue;
      new_columns.push_back(all[i]);
      column_built[i] = 1;
    }
    if (!new_columns.empty()) {
      if (all_plain) build_plain_columns(all_rows, new_columns, s_all_);
      else build_system(all, new_columns, s_all_, false);
    }
    set.clear();
    index.clear();
    Eigen::Index ma = 0;
    for (int i = 0; i < k; ++i) {
      set_of_cand[i] = -1;
      if (!on[i]) continue;
      set_of_cand[i] = static_cast<int>(ma);
      set.push_back(entry_of(i, static_cast<int>(ma)));
      for (int a = 0; a < (cand[i].stick ? 3 : 1); ++a) index.push_back(cand[i].offset + a);
      ma += cand[i].stick ? 3 : 1;
    }
    Eigen::MatrixXd ra(ma, 1);
    for (int i = 0; i < k; ++i)
      if (on[i]) ra.middleRows(set_of_cand[i], cand[i].stick ? 3 : 1) = r.segment(cand[i].offset, cand[i].stick ? 3 : 1);
    used = on;
    sol.iterations = it + 1;
    last_all_ = ma == m;
    if (!last_all_) gather_rows_columns(s_all_, index, last_s_);
    if (!solve_set(set, last_system(), ra, za)) {
      z.setZero();
      sol.regularized = sol.regularized || shift_ > 0.0;
      break;
    }
    sol.regularized = sol.regularized || shift_ > 0.0;
    z.setZero();
    for (int i = 0; i < k; ++i)
      if (on[i]) z.segment(cand[i].offset, cand[i].stick ? 3 : 1) = za.col(0).segment(set_of_cand[i], cand[i].stick ? 3 : 1);
    const double tol_p = 1e-10 * (za.size() ? za.cwiseAbs().maxCoeff() : 0.0);
    // Normal displacements at every candidate under the current tractions, n_i . sum_j H_ij t_j: the active columns
    // of the system, streamed (a released candidate's gap is its entry less its target).
    bool any_released = false;
    for (int i = 0; i < k && !any_released; ++i) any_released = !on[i] && !cand[i].stick;
    u_all.setZero(m);
    for (size_t p = 0; any_released && p < index.size(); ++p)
      u_all.noalias() += za(static_cast<Eigen::Index>(p), 0) * s_all_.col(index[p]);
    const std::vector<int> bad = detail::violations(cand, on, z, tol_p, tol_w,
                                                    [&](int i) { return u_all[cand[i].offset] - r[cand[i].offset]; });
    ++stats_.active_set_iterations;
    if (bad.empty()) {
      sol.converged = true;
      break;
    }
    detail::pivot(bad, on, best, tries);
  }
  on = used;
  // Warm start of the next call and the set the stiffness is taken on.
  for (int v : warm_vertices_) was_active_[v] = -1;
  warm_vertices_.clear();
  for (int i = 0; i < k; ++i) {
    was_active_[cand[i].site] = on[i] ? 1 : 0;
    warm_vertices_.push_back(cand[i].site);
    if (!on[i]) continue;
    const int o = cand[i].offset;
    const Eigen::Vector3d t = cand[i].stick ? Eigen::Vector3d(z.segment<3>(o)) : Eigen::Vector3d(z[o] * cand[i].normal);
    sol.active[cand[i].constraint] = 1;
    sol.traction.row(cand[i].constraint) = t.transpose();
  }
  if (response) contact_response(model, constraints, sol, base, sol.x, &hat_areas());
  return finish(std::move(sol));
}

}  // namespace organbem
