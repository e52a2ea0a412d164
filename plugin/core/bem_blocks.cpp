#include "bem_blocks.hpp"

#include <algorithm>

namespace organbem {

BemBlockEvaluator::BemBlockEvaluator(const ScaledGeometry& geo, const BemLayout& layout, const IntegrationRules& rules,
                                     const std::vector<char>& per_element, const std::vector<int>& corner_slot,
                                     int slot_count)
    : geo_(geo),
      layout_(layout),
      rules_(rules),
      nv_(static_cast<int>(geo.mesh.vertices.rows())),
      adj_(vertex_triangles(geo.mesh)),
      thresholds_(make_rule_thresholds(geo, rules)),
      kernels_(rules.poisson_ratio),
      per_element_(per_element),
      corner_slot_(corner_slot),
      slot_count_(corner_slot.empty() ? 0 : slot_count) {
  const Triangles& tri = geo.mesh.triangles;
  const int nf = static_cast<int>(tri.rows());
  if (per_element_.empty()) per_element_.assign(nf, 0);
  if (corner_slot_.empty()) corner_slot_.assign(3 * static_cast<size_t>(nf), -1);
  const int nodes = static_cast<int>(layout.node_vertex.size());
  col_offset_.assign(1, 0);
  for (int v = 0; v < nv_; ++v) {
    col_elements_.insert(col_elements_.end(), adj_.triangles.begin() + adj_.offset[v],
                         adj_.triangles.begin() + adj_.offset[v + 1]);
    col_offset_.push_back(static_cast<int>(col_elements_.size()));
  }
  for (int k = 0; k < nodes; ++k) {
    const int v = layout.node_vertex[k];
    for (int a = adj_.offset[v]; a < adj_.offset[v + 1]; ++a) {
      const int t = adj_.triangles[a];
      for (int c = 0; c < 3; ++c)
        if (tri(t, c) == v && layout.corner_node[3 * t + c] == k) col_elements_.push_back(t);
    }
    col_offset_.push_back(static_cast<int>(col_elements_.size()));
  }
  // Load slots: CSR of their corners' triangles (a triangle once per slot).
  std::vector<std::vector<int>> slot_elements(slot_count_);
  for (int t = 0; t < nf; ++t)
    for (int c = 0; c < 3; ++c) {
      const int s = corner_slot_[3 * t + c];
      if (s >= 0 && (slot_elements[s].empty() || slot_elements[s].back() != t)) slot_elements[s].push_back(t);
    }
  for (const std::vector<int>& e : slot_elements) {
    col_elements_.insert(col_elements_.end(), e.begin(), e.end());
    col_offset_.push_back(static_cast<int>(col_elements_.size()));
  }
}

void BemBlockEvaluator::evaluate(const int* rows, int nr, const int* cols, int nc, Eigen::MatrixXd& out) const {
  const Triangles& tri = geo_.mesh.triangles;
  const int nf = static_cast<int>(tri.rows());
  // Per-thread maps from global to local column (reset after use) and an element stamp.
  thread_local std::vector<int> hloc, gloc, stamp;
  thread_local int generation = 0;
  if (static_cast<int>(hloc.size()) != nv_) hloc.assign(nv_, -1);
  const int nodes = static_cast<int>(layout_.node_vertex.size());
  if (static_cast<int>(gloc.size()) != nodes + slot_count_) gloc.assign(nodes + slot_count_, -1);
  if (static_cast<int>(stamp.size()) != nf) stamp.assign(nf, -1), generation = 0;
  ++generation;
  std::vector<int> elements;
  for (int b = 0; b < nc; ++b) {
    const int c = cols[b];
    (c < nv_ ? hloc[c] : gloc[c - nv_]) = b;
    for (int a = col_offset_[c]; a < col_offset_[c + 1]; ++a) {
      const int t = col_elements_[a];
      if (stamp[t] != generation) stamp[t] = generation, elements.push_back(t);
    }
  }
  std::sort(elements.begin(), elements.end());
  // Local destinations per element corner: H column (nc = discard) and G column (-1 = none).
  const int ne = static_cast<int>(elements.size());
  std::vector<int> hv(3 * ne), gs(3 * ne);
  for (int k = 0; k < ne; ++k) {
    const int t = elements[k];
    for (int c = 0; c < 3; ++c) {
      const int h = hloc[tri(t, c)];
      hv[3 * k + c] = h >= 0 ? h : nc;
      const int node = layout_.corner_node[3 * t + c];
      const int slot = corner_slot_[3 * t + c];
      gs[3 * k + c] = node >= 0 ? gloc[node] : slot >= 0 ? gloc[nodes + slot] : -1;
    }
  }
  for (int b = 0; b < nc; ++b) (cols[b] < nv_ ? hloc[cols[b]] : gloc[cols[b] - nv_]) = -1;

  out.setZero(3 * nr, 3 * nc);
  FarMoments m;
  m.h.resize(12 * static_cast<size_t>(nc + 1));
  m.g.resize(8 * static_cast<size_t>(nc + 1));
  std::vector<double> nsum(3 * static_cast<size_t>(nc + 1));
  std::vector<char> lumped(nc + 1);
  ElementIntegrals ei;
  Eigen::Vector3d bx;
  for (int a = 0; a < nr; ++a) {
    const CollocationPoint& cp = layout_.points[rows[a]];
    const Eigen::Vector3d xs = scaled_position(geo_, cp);
    std::fill(m.h.begin(), m.h.end(), 0.0);
    std::fill(m.g.begin(), m.g.end(), 0.0);
    std::fill(nsum.begin(), nsum.end(), 0.0);
    std::fill(lumped.begin(), lumped.end(), 0);
    auto add = [&](int b, const double* blk, double scale) {
      for (int l = 0; l < 3; ++l)
        for (int k = 0; k < 3; ++k) out(3 * a + l, 3 * b + k) += scale * blk[3 * l + k];
    };
    for (int k = 0; k < ne; ++k) {
      const int t = elements[k];
      const ElementGeometry& e = geo_.elements[t];
      const int* v = &hv[3 * k];
      const int* s = &gs[3 * k];
      const bool singular = on_element(cp, tri, t, bx);
      switch (element_rule(thresholds_, e, t, xs, singular, per_element_[t] != 0)) {
        case ElementRule::lumped: {
          const double w = e.area / 3.0;
          for (int c = 0; c < 3; ++c) {
            if (v[c] < nc) {
              lumped[v[c]] = 1;
              for (int q = 0; q < 3; ++q) nsum[3 * v[c] + q] += w * e.n[q];
            }
            if (s[c] >= 0) {
              double g[9];
              kernels_.displacement(xs, geo_.mesh.vertices.row(tri(t, c)).transpose(), g);
              add(s[c], g, -w);
            }
          }
          break;
        }
        case ElementRule::far:
          accumulate_far_points(xs, e, e.far_points, v, s, m);
          break;
        case ElementRule::near:
          accumulate_far_points(xs, e, e.near_points, v, s, m);
          break;
        case ElementRule::subdivided:
          accumulate_subdivided_points(xs, e, rules_, v, s, m);
          break;
        case ElementRule::singular:
        case ElementRule::regular:
          if (singular) {
            integrate_singular(xs, bx, e, rules_, ei);
          } else {
            integrate_regular(xs, e, rules_, ei);
          }
          for (int c = 0; c < 3; ++c) {
            if (v[c] < nc) add(v[c], ei.h[c], 1.0);
            if (s[c] >= 0) add(s[c], ei.g[c], -1.0);
          }
          break;
      }
    }
    for (int b = 0; b < nc; ++b) {
      const bool vertex = cols[b] < nv_;
      double blk[9];
      if (vertex) {
        const double* mh = &m.h[12 * static_cast<size_t>(b)];
        if (!std::all_of(mh, mh + 12, [](double x) { return x == 0.0; })) {
          finalize_far_h(kernels_, mh, blk);
          add(b, blk, 1.0);
        }
        if (lumped[b]) {
          kernels_.traction(xs, geo_.mesh.vertices.row(cols[b]).transpose(),
                            Eigen::Vector3d(nsum[3 * b], nsum[3 * b + 1], nsum[3 * b + 2]), blk);
          add(b, blk, 1.0);
        }
      } else if (m.g[8 * static_cast<size_t>(b)] != 0.0) {
        finalize_far_g(kernels_, &m.g[8 * static_cast<size_t>(b)], blk);
        add(b, blk, -1.0);
      }
    }
  }
}

std::vector<double> BemBlockEvaluator::singular_h_sums() const {
  const Triangles& tri = geo_.mesh.triangles;
  const int npts = row_count();
  std::vector<double> out(9 * static_cast<size_t>(npts), 0.0);
#pragma omp parallel for schedule(dynamic, 16)
  for (int i = 0; i < npts; ++i) {
    const CollocationPoint& cp = layout_.points[i];
    const Eigen::Vector3d xs = scaled_position(geo_, cp);
    ElementIntegrals ei;
    Eigen::Vector3d bx;
    const int v = cp.vertex >= 0 ? cp.vertex : tri(cp.triangle, 0);
    for (int a = adj_.offset[v]; a < adj_.offset[v + 1]; ++a) {
      const int t = adj_.triangles[a];
      if (!on_element(cp, tri, t, bx)) continue;
      integrate_singular(xs, bx, geo_.elements[t], rules_, ei);
      for (int c = 0; c < 3; ++c)
        for (int q = 0; q < 9; ++q) out[9 * static_cast<size_t>(i) + q] += ei.h[c][q];
    }
  }
  return out;
}

std::vector<Eigen::AlignedBox3d> BemBlockEvaluator::row_boxes() const {
  std::vector<Eigen::AlignedBox3d> boxes;
  boxes.reserve(layout_.points.size());
  for (const CollocationPoint& cp : layout_.points) {
    const Eigen::Vector3d x = scaled_position(geo_, cp);
    boxes.emplace_back(x, x);
  }
  return boxes;
}

std::vector<Eigen::AlignedBox3d> BemBlockEvaluator::column_boxes() const {
  const Triangles& tri = geo_.mesh.triangles;
  std::vector<Eigen::AlignedBox3d> boxes(column_count());
  for (int c = 0; c < column_count(); ++c) {
    const int node = c - nv_;
    if (c < nv_ || node < static_cast<int>(layout_.node_vertex.size())) {
      const int v = c < nv_ ? c : layout_.node_vertex[node];
      boxes[c].extend(Eigen::Vector3d(geo_.mesh.vertices.row(v).transpose()));
    }
    for (int a = col_offset_[c]; a < col_offset_[c + 1]; ++a)
      for (int k = 0; k < 3; ++k) boxes[c].extend(Eigen::Vector3d(geo_.mesh.vertices.row(tri(col_elements_[a], k)).transpose()));
  }
  return boxes;
}

}  // namespace organbem
