#include "bem_assembly.hpp"

#include <omp.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <utility>

#include "progress_report.hpp"

namespace organbem {

ScaledGeometry make_scaled_geometry(const SurfaceMesh& mesh, double length_scale, const IntegrationRules& rules) {
  ScaledGeometry geo;
  geo.mesh.vertices = mesh.vertices / length_scale;
  geo.mesh.triangles = mesh.triangles;
  const auto& V = geo.mesh.vertices;
  geo.elements.reserve(mesh.triangles.rows());
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t)
    geo.elements.push_back(make_element(V.row(mesh.triangles(t, 0)).transpose(), V.row(mesh.triangles(t, 1)).transpose(),
                                        V.row(mesh.triangles(t, 2)).transpose()));
  for (ElementGeometry& e : geo.elements) prepare_element(e, rules);
  geo.far_blocks = make_far_blocks(geo.elements);
  return geo;
}

namespace {

// Adds scale * blk (3x3, row-major, rows = equation) to A(row.., col..) stored transposed.
inline void add_block(Eigen::MatrixXd& at, int row, int col, const double* blk, double scale) {
  for (int l = 0; l < 3; ++l) {
    double* column = at.col(row + l).data() + col;
    for (int k = 0; k < 3; ++k) column[k] += scale * blk[3 * l + k];
  }
}

}  // namespace

bool on_element(const CollocationPoint& p, const Triangles& tri, int t, Eigen::Vector3d& bx) {
  if (p.vertex >= 0) {
    for (int k = 0; k < 3; ++k)
      if (tri(t, k) == p.vertex) {
        bx.setZero();
        bx[k] = 1.0;
        return true;
      }
    return false;
  }
  if (p.triangle == t) {
    bx = p.barycentric;
    return true;
  }
  return false;
}

Eigen::Vector3d scaled_position(const ScaledGeometry& geo, const CollocationPoint& cp) {
  if (cp.vertex >= 0) return geo.mesh.vertices.row(cp.vertex).transpose();
  Eigen::Vector3d xs = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k)
    xs += cp.barycentric[k] * geo.mesh.vertices.row(geo.mesh.triangles(cp.triangle, k)).transpose();
  return xs;
}

// Never more threads than processors (100000 overflowed libgomp's thread stacks); results do not depend on it.
int thread_count(int threads) { return threads > 0 ? std::min(threads, std::max(1, omp_get_num_procs())) : omp_get_max_threads(); }

RuleThresholds make_rule_thresholds(const ScaledGeometry& geo, const IntegrationRules& rules) {
  RuleThresholds r;
  r.lump_ratio = rules.options.lump_ratio;
  r.max_depth = rules.options.max_depth;
  const size_t nf = geo.elements.size();
  r.far2.resize(nf);
  r.near2.resize(nf);
  for (size_t t = 0; t < nf; ++t) {
    const double s_far = rules.options.far_ratio * geo.elements[t].size / (1.0 + 1e-9);
    const double s_near = rules.options.subdivide_ratio * geo.elements[t].size / (1.0 + 1e-9);
    r.far2[t] = s_far * s_far;
    r.near2[t] = s_near * s_near;
  }
  return r;
}

ElementRule element_rule(const RuleThresholds& r, const ElementGeometry& e, int t, const Eigen::Vector3d& xs,
                         bool singular, bool per_element) {
  if (singular) return ElementRule::singular;
  if (r.lump_ratio && (xs - e.centroid).norm() >= *r.lump_ratio * e.size) return ElementRule::lumped;
  if (per_element || e.far_points.empty()) return ElementRule::regular;
  // ratio = |x - c| / size (1 + 1e-9) >= threshold, squared (thresholds precomputed per element).
  const double d2 = (xs - e.centroid).squaredNorm();
  if (d2 >= r.far2[t]) return ElementRule::far;
  if (d2 >= r.near2[t] || r.max_depth == 0) return ElementRule::near;
  return ElementRule::subdivided;
}

AssembledSystem assemble_system(const ScaledGeometry& geo, const BemLayout& layout,
                                const Eigen::Matrix<double, Eigen::Dynamic, 3>& ubar, const IntegrationRules& rules,
                                const CornerColumns* columns, int column_count, int threads,
                                detail::PhaseProgress* progress) {
  const int n = layout.size();
  const int npts = static_cast<int>(layout.points.size());
  const Triangles& tri = geo.mesh.triangles;
  const int nf = static_cast<int>(tri.rows());
  const bool has_ubar = ubar.rows() > 0 && ubar.cwiseAbs().maxCoeff() > 0.0;
  AssembledSystem sys;
  sys.at.resize(n, n);
  sys.bt.resize(column_count, n);
  sys.prescribed_rhs = Eigen::VectorXd::Zero(n);
  // Zeroed in parallel by plain stores: a zero-initialised allocation is mapped lazily, and its first
  // read-modify-write in the loop below faults twice per page (zero page, then copy on write with a TLB shootdown
  // to the other threads), which cost a third of the kidney's assembly time.
#pragma omp parallel for schedule(static) num_threads(thread_count(threads))
  for (int j = 0; j < n; ++j) {
    sys.at.col(j).setZero();
    sys.bt.col(j).setZero();
  }

  const int nv = static_cast<int>(geo.mesh.vertices.rows());
  const KernelPair kernels(rules.poisson_ratio);

  // G slots of the far field: corners whose g block lands in the same place share one. A traction node is a slot;
  // free corners share a slot when their load columns are the same list. Elements with a pressure column (its value
  // depends on the element normal) keep the per-element path.
  const int nodes = static_cast<int>(layout.points.size()) - layout.free_count;
  std::vector<int> gslot(3 * static_cast<size_t>(nf), -1);
  std::vector<char> per_element(nf, 0);
  std::vector<std::vector<std::pair<int, int>>> slot_columns;  // slot - nodes -> (column, kind)
  {
    std::map<std::vector<std::pair<int, int>>, int> groups;
    for (int t = 0; t < nf; ++t)
      for (int c = 0; c < 3; ++c) {
        const int node = layout.corner_node[3 * t + c];
        if (node >= 0) {
          gslot[3 * t + c] = node;
          continue;
        }
        if (!columns) continue;
        std::vector<std::pair<int, int>> list;
        for (int j = columns->offset[3 * t + c]; j < columns->offset[3 * t + c + 1]; ++j) {
          if (columns->kind[j] > 2) per_element[t] = 1;
          list.emplace_back(columns->column[j], columns->kind[j]);
        }
        if (list.empty()) continue;
        auto [it, inserted] = groups.try_emplace(list, static_cast<int>(slot_columns.size()));
        if (inserted) slot_columns.push_back(list);
        gslot[3 * t + c] = nodes + it->second;
      }
  }
  const int slots = nodes + static_cast<int>(slot_columns.size());
  // Per far block: the corner vertices and G slots of its four lanes (lane-major; missing lanes repeat the last
  // element, never scattered).
  std::vector<int> block_v(12 * static_cast<size_t>(geo.far_blocks.blocks)), block_s(block_v.size());
  for (size_t j = 0; j < block_v.size(); ++j) {
    const int t = std::min(static_cast<int>(j / 3), nf - 1), c = static_cast<int>(j % 3);
    block_v[j] = tri(t, c);
    block_s[j] = gslot[3 * t + c];
  }
  const RuleThresholds thresholds = make_rule_thresholds(geo, rules);

#pragma omp parallel num_threads(thread_count(threads))
  {
    // Per-thread scratch for lumped far elements: U at each vertex (computed once per row) and the area-weighted
    // normal sum of the lumped elements around it (the traction kernel is linear in the normal).
    std::vector<int> stamp(nv, -1);
    std::vector<double> ubuf(9 * static_cast<size_t>(nv));
    std::vector<double> nsum(3 * static_cast<size_t>(nv), 0.0);
    std::vector<int> touched;
    FarMoments far;
    std::vector<unsigned char> far_lanes(geo.far_blocks.blocks);  // per block: lanes that take the far rule
    far.h.resize(12 * static_cast<size_t>(nv));
    far.g.resize(8 * static_cast<size_t>(slots));
#pragma omp for schedule(dynamic, 4)
    for (int i = 0; i < npts; ++i) {
      const CollocationPoint& cp = layout.points[i];
      const Eigen::Vector3d xs = scaled_position(geo, cp);
      const int row = 3 * i;
      double hsum[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
      ElementIntegrals ei;
      Eigen::Vector3d bx;
      touched.clear();
      std::fill(far.h.begin(), far.h.end(), 0.0);
      std::fill(far.g.begin(), far.g.end(), 0.0);
      std::fill(far_lanes.begin(), far_lanes.end(), 0);
      // Adds an H block acting on vertex v's displacement.
      auto add_h = [&](int v, const double* blk, double scale) {
        const int fi = layout.free_index[v];
        if (fi >= 0) {
          add_block(sys.at, row, 3 * fi, blk, scale);
        } else if (has_ubar) {
          for (int l = 0; l < 3; ++l)
            for (int k = 0; k < 3; ++k) sys.prescribed_rhs[row + l] -= scale * blk[3 * l + k] * ubar(v, k);
        }
      };
      // Adds the G block of corner (t, c) to its traction node (A) or load columns (B).
      auto add_g = [&](int t, int c, const double* g, const Eigen::Vector3d& n) {
        const int node = layout.corner_node[3 * t + c];
        if (node >= 0) {
          add_block(sys.at, row, 3 * (layout.free_count + node), g, -1.0);
        } else if (columns) {
          for (int j = columns->offset[3 * t + c]; j < columns->offset[3 * t + c + 1]; ++j) {
            const int col = columns->column[j];
            const int kind = columns->kind[j];
            for (int l = 0; l < 3; ++l) {
              if (kind < 3) {
                sys.bt(col, row + l) += g[3 * l + kind];
              } else {
                double s = 0.0;
                for (int k = 0; k < 3; ++k) s -= g[3 * l + k] * n[k];
                sys.bt(col, row + l) += s;
              }
            }
          }
        }
      };
      for (int t = 0; t < nf; ++t) {
        const ElementGeometry& e = geo.elements[t];
        const bool singular = on_element(cp, tri, t, bx);
        const ElementRule rule = element_rule(thresholds, e, t, xs, singular, per_element[t]);
        if (rule == ElementRule::lumped) {
          // Lumped: the vertex rule (A/3 at each corner), shared by all lumped elements around a vertex.
          const double w = e.area / 3.0;
          for (int c = 0; c < 3; ++c) {
            const int v = tri(t, c);
            if (stamp[v] != i) {
              stamp[v] = i;
              kernels.displacement(xs, geo.mesh.vertices.row(v).transpose(), &ubuf[9 * v]);
              nsum[3 * v] = nsum[3 * v + 1] = nsum[3 * v + 2] = 0.0;
              touched.push_back(v);
            }
            for (int k = 0; k < 3; ++k) nsum[3 * v + k] += w * e.n[k];
            double g[9];
            for (int q = 0; q < 9; ++q) g[q] = w * ubuf[9 * v + q];
            add_g(t, c, g, e.n);
          }
          continue;
        }
        if (rule == ElementRule::far) {  // far rule: four elements at a time, after this loop
          far_lanes[t / 4] |= static_cast<unsigned char>(1u << (t % 4));
          continue;
        }
        if (rule == ElementRule::near || rule == ElementRule::subdivided) {
          // Regular elements: the same rules and subdivision as integrate_regular, summed per vertex / slot
          // (finalised once per row below) instead of per element.
          const int v[3] = {tri(t, 0), tri(t, 1), tri(t, 2)};
          const int sl[3] = {gslot[3 * t], gslot[3 * t + 1], gslot[3 * t + 2]};
          if (rule == ElementRule::near) {
            accumulate_far_points(xs, e, e.near_points, v, sl, far);
          } else {
            accumulate_subdivided_points(xs, e, rules, v, sl, far);
          }
          continue;
        }
        if (singular) {
          integrate_singular(xs, bx, e, rules, ei);
        } else {
          integrate_regular(xs, e, rules, ei);
          for (int c = 0; c < 3; ++c)
            for (int q = 0; q < 9; ++q) hsum[q] += ei.h[c][q];
        }
        for (int c = 0; c < 3; ++c) {
          add_h(tri(t, c), ei.h[c], 1.0);
          add_g(t, c, ei.g[c], e.n);
        }
      }
      for (int b = 0; b < geo.far_blocks.blocks; ++b)
        if (far_lanes[b])
          accumulate_far_block(xs, geo.far_blocks, b, far_lanes[b], &block_v[12 * b], &block_s[12 * b], far);
      for (int v = 0; v < nv; ++v) {
        const double* m = &far.h[12 * static_cast<size_t>(v)];
        if (std::all_of(m, m + 12, [](double x) { return x == 0.0; })) continue;  // no far element here
        double h[9];
        finalize_far_h(kernels, m, h);
        add_h(v, h, 1.0);
        for (int q = 0; q < 9; ++q) hsum[q] += h[q];
      }
      for (int slot = 0; slot < slots; ++slot) {
        const double* m = &far.g[8 * static_cast<size_t>(slot)];
        if (m[0] == 0.0) continue;
        double g[9];
        finalize_far_g(kernels, m, g);
        if (slot < nodes) {
          add_block(sys.at, row, 3 * (layout.free_count + slot), g, -1.0);
        } else {
          for (const auto& [col, kind] : slot_columns[slot - nodes])
            for (int l = 0; l < 3; ++l) sys.bt(col, row + l) += g[3 * l + kind];
        }
      }
      for (const int v : touched) {
        double h[9];
        kernels.traction(xs, geo.mesh.vertices.row(v).transpose(),
                         Eigen::Vector3d(nsum[3 * v], nsum[3 * v + 1], nsum[3 * v + 2]), h);
        add_h(v, h, 1.0);
        for (int q = 0; q < 9; ++q) hsum[q] += h[q];
      }
      // Rigid-translation regularisation: minus the summed H of the non-singular elements times u(x).
      if (cp.vertex >= 0) {
        add_h(cp.vertex, hsum, -1.0);
      } else {
        for (int k = 0; k < 3; ++k) add_h(tri(cp.triangle, k), hsum, -cp.barycentric[k]);
      }
      if (progress) progress->count_row();
    }
  }
  return sys;
}

Eigen::VectorXd assemble_traction_rhs(const ScaledGeometry& geo, const BemLayout& layout,
                                      const Eigen::Matrix<double, Eigen::Dynamic, 3>& traction,
                                      const IntegrationRules& rules, int threads) {
  const int n = layout.size();
  const int npts = static_cast<int>(layout.points.size());
  const Triangles& tri = geo.mesh.triangles;
  const int nf = static_cast<int>(tri.rows());
  // Loaded triangles with at least one free corner.
  std::vector<int> loaded;
  for (int t = 0; t < nf; ++t) {
    if (traction.row(t).cwiseAbs().maxCoeff() == 0.0) continue;
    bool any_free = false;
    for (int c = 0; c < 3; ++c) any_free |= layout.corner_node[3 * t + c] < 0;
    if (any_free) loaded.push_back(t);
  }
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  const KernelPair kernels(rules.poisson_ratio);
#pragma omp parallel for schedule(dynamic, 16) num_threads(thread_count(threads))
  for (int i = 0; i < npts; ++i) {
    const CollocationPoint& cp = layout.points[i];
    const Eigen::Vector3d xs = scaled_position(geo, cp);
    ElementIntegrals ei;
    Eigen::Vector3d bx;
    for (const int t : loaded) {
      const ElementGeometry& e = geo.elements[t];
      if (on_element(cp, tri, t, bx)) {
        integrate_singular(xs, bx, e, rules, ei);
      } else if (rules.options.lump_ratio && (xs - e.centroid).norm() >= *rules.options.lump_ratio * e.size) {
        for (int c = 0; c < 3; ++c) {  // the vertex rule, as in assemble_system
          kernels.displacement(xs, geo.mesh.vertices.row(tri(t, c)).transpose(), ei.g[c]);
          for (int q = 0; q < 9; ++q) ei.g[c][q] *= e.area / 3.0;
        }
      } else {
        integrate_regular_g(xs, e, rules, ei.g);
      }
      for (int c = 0; c < 3; ++c) {
        if (layout.corner_node[3 * t + c] >= 0) continue;
        for (int l = 0; l < 3; ++l)
          for (int k = 0; k < 3; ++k) rhs[3 * i + l] += ei.g[c][3 * l + k] * traction(t, k);
      }
    }
  }
  return rhs;
}

}  // namespace organbem
