#include "organbem/detail/hmatrix.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/QR>
#include <Eigen/SVD>

#include "bem_assembly.hpp"
#include "organbem/error.hpp"

namespace organbem {

namespace {

// Items of a cluster in tree order.
std::vector<int> cluster_items(const ClusterTree& tree, int node) {
  const Cluster& c = tree.nodes[node];
  return std::vector<int>(tree.order.begin() + c.begin, tree.order.begin() + c.end);
}

// Appends the columns of b to a.
void append_columns(Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const Eigen::Index k = a.cols();
  a.conservativeResize(b.rows(), k + b.cols());
  a.rightCols(b.cols()) = b;
}

}  // namespace

bool aca_block(const BlockGenerator& gen, const std::vector<int>& rows, const std::vector<int>& cols, int d,
               double eps, int max_rank, Eigen::MatrixXd& u, Eigen::MatrixXd& v, double absolute) {
  const int nr = static_cast<int>(rows.size()), nc = static_cast<int>(cols.size());
  const int m = d * nr, n = d * nc;
  u.resize(m, 0);
  v.resize(n, 0);
  std::vector<char> row_used(nr, 0), col_used(nc, 0);
  double norm2 = 0.0;  // ||u v^T||_F^2
  Eigen::MatrixXd r, c, block;
  int i = nr / 2;      // first pivot row item: the middle of the cluster
  unsigned sample = 12345u;
  int rows_left = nr;
  bool checking = false;  // i is a safeguard sample (not chosen by the pivot rule)
  int checks_passed = 0;
  constexpr int kChecks = 2;
  while (rows_left > 0) {
    gen(&rows[i], 1, cols.data(), nc, block);
    r = block;  // d x n
    if (u.cols() > 0) r.noalias() -= u.middleRows(d * i, d) * v.transpose();
    row_used[i] = 1;
    --rows_left;
    if (!r.allFinite()) throw Error("hierarchical matrix: a generated entry is not finite");
    int j = -1;
    double best = 0.0;
    for (int q = 0; q < nc; ++q) {
      if (col_used[q]) continue;
      const double s = r.middleCols(d * q, d).squaredNorm();
      if (s > best) best = s, j = q;
    }
    const double bound = std::max(eps * std::sqrt(norm2), absolute);
    if (checking) {
      // Safeguard: a sampled row whose residual is below the tolerance confirms convergence.
      if (std::sqrt(r.squaredNorm() * nr) <= bound || j < 0) {
        if (++checks_passed >= kChecks) break;
      } else {
        checking = false;  // the residual is not small: take this row as a pivot
      }
    }
    if (!checking && j >= 0 && best > 0.0) {
      Eigen::MatrixXd p = r.middleCols(d * j, d);
      const Eigen::JacobiSVD<Eigen::MatrixXd> svd(p, Eigen::ComputeFullU | Eigen::ComputeFullV);
      const Eigen::VectorXd s = svd.singularValues();
      int q = 0;
      while (q < d && s[q] > 1e-12 * s[0]) ++q;
      gen(rows.data(), nr, &cols[j], 1, block);
      c = block;  // m x d
      if (u.cols() > 0) c.noalias() -= u * v.middleRows(d * j, d).transpose();
      col_used[j] = 1;
      const Eigen::MatrixXd un = c * svd.matrixV().leftCols(q) * s.head(q).cwiseInverse().asDiagonal();
      const Eigen::MatrixXd vn = r.transpose() * svd.matrixU().leftCols(q);
      const double step2 = ((un.transpose() * un).cwiseProduct(vn.transpose() * vn)).sum();
      if (u.cols() > 0) norm2 += 2.0 * ((u.transpose() * un).cwiseProduct(v.transpose() * vn)).sum();
      norm2 += step2;
      append_columns(u, un);
      append_columns(v, vn);
      if (u.cols() > max_rank) return false;
      if (std::sqrt(step2) <= std::max(eps * std::sqrt(norm2), absolute)) {
        checking = true;
        checks_passed = 0;
      } else {
        // Next pivot: the unused row item where the new term is largest.
        int next = -1;
        double big = -1.0;
        for (int t = 0; t < nr; ++t) {
          if (row_used[t]) continue;
          const double w = un.middleRows(d * t, d).squaredNorm();
          if (w > big) big = w, next = t;
        }
        if (next < 0) break;
        i = next;
        continue;
      }
    } else if (!checking) {
      // A zero residual row: confirm with samples as after convergence.
      checking = true;
      checks_passed = 0;
    }
    // Sample an unused row item (deterministic linear congruential choice).
    if (rows_left == 0) break;
    sample = sample * 1103515245u + 12345u;
    int t = static_cast<int>((sample >> 8) % static_cast<unsigned>(nr));
    while (row_used[t]) t = (t + 1) % nr;
    i = t;
  }
  return true;
}

void recompress(Eigen::MatrixXd& u, Eigen::MatrixXd& v, double eps, double absolute) {
  const Eigen::Index k = u.cols();
  if (k == 0) return;
  const Eigen::HouseholderQR<Eigen::MatrixXd> qu(u), qv(v);
  const Eigen::Index ku = std::min(k, u.rows()), kv = std::min(k, v.rows());
  const Eigen::MatrixXd ru = qu.matrixQR().topRows(ku).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd rv = qv.matrixQR().topRows(kv).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd core = ru * rv.transpose();  // ku x kv
  const double norm2 = core.squaredNorm();
  if (!std::isfinite(norm2)) return;  // left to the callers' finiteness checks
  if (norm2 == 0.0) {                 // rank 0 (the SVD of a zero matrix is not finite in Eigen 3.4's BDCSVD)
    u.resize(u.rows(), 0);
    v.resize(v.rows(), 0);
    return;
  }
  // Divide and conquer (it runs one-sided Jacobi below 16 columns itself; 1.7x faster on the H-LU's cores of tens to
  // hundreds); one-sided Jacobi where it is not finite.
  Eigen::MatrixXd su, sv;
  Eigen::VectorXd s;
  {
    const Eigen::BDCSVD<Eigen::MatrixXd> svd(core, Eigen::ComputeThinU | Eigen::ComputeThinV);
    s = svd.singularValues();
    su = svd.matrixU();
    sv = svd.matrixV();
  }
  if (!s.allFinite() || !su.allFinite() || !sv.allFinite()) {
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(core, Eigen::ComputeThinU | Eigen::ComputeThinV);
    s = svd.singularValues();
    su = svd.matrixU();
    sv = svd.matrixV();
  }
  const double allowed = std::max(eps * eps * s.squaredNorm(), absolute * absolute);
  Eigen::Index rank = s.size();
  double tail = 0.0;
  while (rank > 0 && tail + s[rank - 1] * s[rank - 1] <= allowed) {
    tail += s[rank - 1] * s[rank - 1];
    --rank;
  }
  const Eigen::MatrixXd qum = qu.householderQ() * Eigen::MatrixXd::Identity(u.rows(), ku);
  const Eigen::MatrixXd qvm = qv.householderQ() * Eigen::MatrixXd::Identity(v.rows(), kv);
  u = qum * (su.leftCols(rank) * s.head(rank).asDiagonal());
  v = qvm * sv.leftCols(rank);
}

HMatrix build_hmatrix(const std::vector<Eigen::AlignedBox3d>& row_items, const std::vector<Eigen::AlignedBox3d>& col_items,
                      const BlockGenerator& gen, const HMatrixOptions& o) {
  if (!(o.tolerance > 0.0 && o.tolerance < 1.0))
    throw Error("hierarchical matrix: tolerance must be in (0, 1), got " + error_number(o.tolerance));
  if (o.components < 1) throw Error("hierarchical matrix: components must be at least 1");
  HMatrix h;
  h.components = o.components;
  const int d = o.components;
  h.row_tree = build_cluster_tree(row_items, o.leaf_size);
  h.col_tree = build_cluster_tree(col_items, o.leaf_size);
  h.rows = d * static_cast<int>(row_items.size());
  h.cols = d * static_cast<int>(col_items.size());
  const std::vector<BlockPair> pairs = build_block_partition(h.row_tree, h.col_tree, o.eta);
  h.blocks.resize(pairs.size());
  // Admissible blocks first (larger, slower), so that dynamic scheduling balances the tail with small dense ones.
  std::vector<int> order(pairs.size());
  for (size_t b = 0; b < pairs.size(); ++b) order[b] = static_cast<int>(b);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const auto size = [&](int k) {
      return static_cast<long>(h.row_tree.nodes[pairs[k].row].size()) * h.col_tree.nodes[pairs[k].col].size();
    };
    return size(a) > size(b);
  });
  bool failed = false;
  std::string message;
  // Pass 0: the dense near field, whose Frobenius norm stands for |M|_F; pass 1: the admissible blocks, each
  // truncated to eps times its own norm or to eps |M|_F sqrt(its share of the entries), whichever is looser, so
  // that the whole error stays below about eps |M|_F without resolving small far blocks to their own eps.
  double near2 = 0.0;
  const double entries = static_cast<double>(h.rows) * static_cast<double>(h.cols);
  for (int pass = 0; pass < 2; ++pass) {
    const double absolute = o.tolerance * std::sqrt(near2 / entries);
#pragma omp parallel for schedule(dynamic, 1) num_threads(thread_count(o.threads)) reduction(+ : near2)
    for (size_t k = 0; k < order.size(); ++k) {
      const BlockPair& p = pairs[order[k]];
      if (p.admissible != (pass == 1)) continue;
      HBlock& blk = h.blocks[order[k]];
      const Cluster& rc = h.row_tree.nodes[p.row];
      const Cluster& cc = h.col_tree.nodes[p.col];
      blk.row_begin = d * rc.begin;
      blk.rows = d * rc.size();
      blk.col_begin = d * cc.begin;
      blk.cols = d * cc.size();
      try {
        const std::vector<int> ri = cluster_items(h.row_tree, p.row), ci = cluster_items(h.col_tree, p.col);
        bool done = false;
        if (p.admissible) {
          // Low rank pays while rank (m + n) < m n: beyond that, dense (the product of the factors) is smaller.
          const int max_rank = static_cast<int>(static_cast<long long>(blk.rows) * blk.cols / (blk.rows + blk.cols));
          const double abs_b = absolute * std::sqrt(static_cast<double>(blk.rows) * blk.cols);
          if (aca_block(gen, ri, ci, d, o.tolerance, max_rank, blk.u, blk.v, abs_b)) {
            recompress(blk.u, blk.v, o.tolerance, abs_b);
            if (blk.u.cols() * (blk.rows + blk.cols) < static_cast<Eigen::Index>(blk.rows) * blk.cols) {
              blk.low_rank = true;
            } else {
              blk.dense = blk.u * blk.v.transpose();
            }
            done = true;
          }
        }
        if (!done) {
          blk.u.resize(0, 0);
          blk.v.resize(0, 0);
          gen(ri.data(), static_cast<int>(ri.size()), ci.data(), static_cast<int>(ci.size()), blk.dense);
          if (!blk.dense.allFinite()) throw Error("hierarchical matrix: a generated entry is not finite");
          if (!p.admissible) near2 += blk.dense.squaredNorm();
        }
      } catch (const std::exception& e) {
#pragma omp critical(hmatrix_error)
        {
          failed = true;
          message = e.what();
        }
      }
    }
    if (failed) break;
  }
  if (failed) throw Error(message);
  return h;
}

Eigen::MatrixXd HMatrix::apply(const Eigen::MatrixXd& x, int threads) const {
  if (x.rows() != cols)
    throw Error("hierarchical matrix: product with " + std::to_string(x.rows()) + " rows, expected " +
                std::to_string(cols));
  const int d = components;
  const Eigen::Index k = x.cols();
  Eigen::MatrixXd xp(cols, k);
  for (size_t p = 0; p < col_tree.order.size(); ++p) xp.middleRows(d * p, d) = x.middleRows(d * col_tree.order[p], d);
  const int nt = thread_count(threads);
  std::vector<Eigen::MatrixXd> part(nt, Eigen::MatrixXd::Zero(rows, k));
#pragma omp parallel num_threads(nt)
  {
    Eigen::MatrixXd& yp = part[omp_get_thread_num()];
    Eigen::MatrixXd tmp;
#pragma omp for schedule(dynamic, 8)
    for (size_t b = 0; b < blocks.size(); ++b) {
      const HBlock& blk = blocks[b];
      if (blk.low_rank) {
        tmp.noalias() = blk.v.transpose() * xp.middleRows(blk.col_begin, blk.cols);
        yp.middleRows(blk.row_begin, blk.rows).noalias() += blk.u * tmp;
      } else {
        yp.middleRows(blk.row_begin, blk.rows).noalias() += blk.dense * xp.middleRows(blk.col_begin, blk.cols);
      }
    }
  }
  for (int t = 1; t < nt; ++t) part[0] += part[t];
  Eigen::MatrixXd y(rows, k);
  for (size_t p = 0; p < row_tree.order.size(); ++p) y.middleRows(d * row_tree.order[p], d) = part[0].middleRows(d * p, d);
  return y;
}

std::size_t HMatrix::memory_bytes() const {
  std::size_t n = 0;
  for (const HBlock& b : blocks) n += b.dense.size() + b.u.size() + b.v.size();
  return n * sizeof(double);
}

double HMatrix::storage_ratio() const {
  return static_cast<double>(memory_bytes()) / (8.0 * static_cast<double>(rows) * static_cast<double>(cols));
}

int HMatrix::max_rank() const {
  int r = 0;
  for (const HBlock& b : blocks)
    if (b.low_rank) r = std::max(r, static_cast<int>(b.u.cols()));
  return r;
}

}  // namespace organbem
