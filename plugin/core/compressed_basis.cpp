// The deformation basis as a hierarchical matrix (include/organbem/detail/compressed_basis.hpp).
#include "organbem/detail/compressed_basis.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include <Eigen/QR>

#include "organbem/detail/cluster_tree.hpp"
#include "organbem/detail/hmatrix.hpp"
#include "organbem/error.hpp"

namespace organbem {

namespace {

// Columns added per round of the low-rank search: the residual's largest columns, orthonormalised together.
constexpr int kStep = 8;

// u vt ~ m with |m - u vt|_F <= eps |m|_F, or false when the rank would pass max_rank. The residual e = (I - Q Q^T) m
// is kept explicitly: each round takes its kStep largest columns as new directions (orthogonalised twice against Q),
// deflates e by them and stops once |e|_F <= eps |m|_F / 2; vt = Q^T m, then an SVD of the factors drops the
// directions that the other half of eps allows.
bool low_rank(const Eigen::MatrixXd& m, double eps, int max_rank, Eigen::MatrixXd& u, Eigen::MatrixXd& vt) {
  const Eigen::Index rows = m.rows(), cols = m.cols();
  const double norm = m.norm();
  if (norm == 0.0) {
    u.resize(rows, 0);
    vt.resize(0, cols);
    return true;
  }
  const double target = 0.5 * eps * norm;
  Eigen::MatrixXd e = m, q(rows, 0);
  Eigen::VectorXd col2 = e.colwise().squaredNorm().transpose();
  std::vector<int> idx(static_cast<size_t>(cols));
  while (std::sqrt(col2.sum()) > target) {
    const int step = static_cast<int>(std::min<Eigen::Index>(kStep, std::min(rows, cols) - q.cols()));
    if (step <= 0 || q.cols() + step > max_rank) return false;
    std::iota(idx.begin(), idx.end(), 0);
    std::partial_sort(idx.begin(), idx.begin() + step, idx.end(),
                      [&](int a, int b) { return col2[a] > col2[b] || (col2[a] == col2[b] && a < b); });
    Eigen::MatrixXd y(rows, step);
    for (int k = 0; k < step; ++k) y.col(k) = e.col(idx[k]);
    if (q.cols()) y.noalias() -= q * (q.transpose() * y);
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(y);
    Eigen::MatrixXd qn = qr.householderQ() * Eigen::MatrixXd::Identity(rows, step);
    if (q.cols()) qn.noalias() -= q * (q.transpose() * qn);  // second pass against the round-off of the first
    for (int k = 0; k < step; ++k) qn.col(k).normalize();
    e.noalias() -= qn * (qn.transpose() * e);
    const Eigen::Index k0 = q.cols();
    q.conservativeResize(rows, k0 + step);
    q.rightCols(step) = qn;
    col2 = e.colwise().squaredNorm().transpose();
  }
  Eigen::MatrixXd v = m.transpose() * q;  // cols x k: m ~ q v^T
  recompress(q, v, 0.0, target);
  u = std::move(q);
  vt = v.transpose();
  return true;
}

int basis_threads(int threads) {
  return threads > 0 ? std::min(threads, std::max(1, omp_get_num_procs())) : omp_get_max_threads();
}

// Leaves of the block tree of rows x cols under (r, c): an admissible pair is kept whole; an inadmissible one splits
// its larger cluster only (by box diagonal; the other when the larger is a leaf), so that a small row cluster next to
// the load meets the largest column cluster it is far from, and a row sees a footprint through few blocks.
void split_larger(const ClusterTree& rows, const ClusterTree& cols, int r, int c, double eta, std::vector<BlockPair>& out) {
  const Cluster& a = rows.nodes[r];
  const Cluster& b = cols.nodes[c];
  if (admissible(a.box, b.box, eta)) {
    out.push_back({r, c, true});
    return;
  }
  if (a.leaf() && b.leaf()) {
    out.push_back({r, c, false});
    return;
  }
  const bool split_rows = b.leaf() || (!a.leaf() && a.box.diagonal().norm() >= b.box.diagonal().norm());
  if (split_rows) {
    for (const int rc : a.child) split_larger(rows, cols, rc, c, eta, out);
  } else {
    for (const int cc : b.child) split_larger(rows, cols, r, cc, eta, out);
  }
}

bool is_permutation(const std::vector<int>& order, size_t n) {
  if (order.size() != n) return false;
  std::vector<char> seen(n, 0);
  for (int i : order) {
    if (i < 0 || static_cast<size_t>(i) >= n || seen[i]) return false;
    seen[i] = 1;
  }
  return true;
}

}  // namespace

void CompressedBasis::index() {
  if (rows < 0 || rows % 3 != 0 || cols < 0) throw Error("compressed basis: bad size");
  if (!is_permutation(row_order, static_cast<size_t>(rows / 3))) throw Error("compressed basis: bad row order");
  if (!is_permutation(col_order, static_cast<size_t>(cols))) throw Error("compressed basis: bad column order");
  row_position.assign(rows / 3, 0);
  for (size_t p = 0; p < row_order.size(); ++p) row_position[row_order[p]] = static_cast<int>(p);
  col_position.assign(cols, 0);
  for (size_t p = 0; p < col_order.size(); ++p) col_position[col_order[p]] = static_cast<int>(p);
  // Elementary intervals: between consecutive block column edges.
  std::vector<char> edge(static_cast<size_t>(cols) + 1, 0);
  edge[0] = edge[cols] = 1;
  for (const BasisBlock& b : blocks) {
    if (b.row_begin < 0 || b.rows <= 0 || b.row_begin % 3 || b.rows % 3 || b.row_begin + b.rows > rows ||
        b.col_begin < 0 || b.cols <= 0 || b.col_begin + b.cols > cols)
      throw Error("compressed basis: a block outside the matrix");
    edge[b.col_begin] = edge[b.col_begin + b.cols] = 1;
  }
  std::vector<int> start;  // first column of each interval
  col_interval.assign(cols, 0);
  for (int c = 0; c < cols; ++c) {
    if (edge[c]) start.push_back(c);
    col_interval[c] = static_cast<int>(start.size()) - 1;
  }
  const int intervals = static_cast<int>(start.size());
  std::vector<std::vector<int>> lists(intervals);
  for (size_t k = 0; k < blocks.size(); ++k) {
    const BasisBlock& b = blocks[k];
    for (int i = col_interval[b.col_begin]; i < intervals && start[i] < b.col_begin + b.cols; ++i)
      lists[i].push_back(static_cast<int>(k));
  }
  interval_offset.assign(1, 0);
  interval_blocks.clear();
  for (std::vector<int>& list : lists) {
    std::sort(list.begin(), list.end(), [&](int a, int b) { return blocks[a].row_begin < blocks[b].row_begin; });
    int next = 0;  // the blocks over an interval tile its rows
    for (int k : list) {
      if (blocks[k].row_begin != next) throw Error("compressed basis: the blocks do not tile the matrix");
      next += blocks[k].rows;
    }
    if (next != rows) throw Error("compressed basis: the blocks do not tile the matrix");
    interval_blocks.insert(interval_blocks.end(), list.begin(), list.end());
    interval_offset.push_back(static_cast<int>(interval_blocks.size()));
  }
}

Eigen::Vector3d CompressedBasis::entries(int column, int point) const {
  const int cp = col_position[column], iv = col_interval[cp], r = 3 * row_position[point];
  const int* first = interval_blocks.data() + interval_offset[iv];
  const int* last = interval_blocks.data() + interval_offset[iv + 1];
  const int* it = std::upper_bound(first, last, r, [&](int row, int b) { return row < blocks[b].row_begin; }) - 1;
  const BasisBlock& b = blocks[*it];
  const int i = r - b.row_begin, j = cp - b.col_begin;
  if (!b.low_rank) return b.dense.block<3, 1>(i, j);
  return b.u.middleRows<3>(i) * b.vt.col(j);
}

namespace {

// A load by column tree position, sorted, equal columns summed.
std::vector<std::pair<int, double>> tree_load(const CompressedBasis& h, const CompressedBasis::Terms& terms) {
  std::vector<std::pair<int, double>> load;
  load.reserve(terms.size());
  for (const auto& [c, f] : terms) load.emplace_back(h.col_position[c], f);
  std::sort(load.begin(), load.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  size_t w = 0;
  for (size_t k = 0; k < load.size(); ++k) {
    if (w > 0 && load[w - 1].first == load[k].first) load[w - 1].second += load[k].second;
    else load[w++] = load[k];
  }
  load.resize(w);
  return load;
}

// The blocks over the loaded intervals of a tree load, each once, in block order.
std::vector<int> loaded_blocks(const CompressedBasis& h, const std::vector<std::pair<int, double>>& load) {
  std::vector<int> used;
  int last_interval = -1;
  for (const auto& [p, f] : load) {
    const int iv = h.col_interval[p];
    if (iv == last_interval) continue;
    last_interval = iv;
    used.insert(used.end(), h.interval_blocks.begin() + h.interval_offset[iv],
                h.interval_blocks.begin() + h.interval_offset[iv + 1]);
  }
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  return used;
}

// The part [lo, hi) of a tree load inside a block's columns.
std::pair<size_t, size_t> block_load(const BasisBlock& b, const std::vector<std::pair<int, double>>& load) {
  const auto before = [](const std::pair<int, double>& a, int p) { return a.first < p; };
  const auto lo = std::lower_bound(load.begin(), load.end(), b.col_begin, before);
  const auto hi = std::lower_bound(lo, load.end(), b.col_begin + b.cols, before);
  return {static_cast<size_t>(lo - load.begin()), static_cast<size_t>(hi - load.begin())};
}

}  // namespace

double CompressedBasis::add_cost(const Terms& terms) const {
  if (terms.empty() || cols == 0) return 0.0;
  const std::vector<std::pair<int, double>> load = tree_load(*this, terms);
  double cost = 0.0;
  for (int k : loaded_blocks(*this, load)) {
    const BasisBlock& b = blocks[k];
    const auto [lo, hi] = block_load(b, load);
    const double loaded = static_cast<double>(hi - lo);
    cost += b.low_rank ? static_cast<double>(b.vt.rows()) * (b.rows + loaded) : b.rows * loaded;
  }
  return cost;
}

void CompressedBasis::add(const Terms& terms, const Ranges& ranges, Eigen::VectorXd& x) const {
  if (terms.empty() || cols == 0) return;
  const std::vector<std::pair<int, double>> load = tree_load(*this, terms);
  // Rows wanted, counted along the row tree order (prefix sums), so that a block with none is skipped.
  std::vector<char> want;
  std::vector<int> count;
  if (!ranges.empty()) {
    want.assign(rows, 0);
    for (const auto& [b, e] : ranges)
      for (Eigen::Index r = std::max<Eigen::Index>(b, 0); r < std::min<Eigen::Index>(e, rows); ++r) want[r] = 1;
    count.assign(static_cast<size_t>(rows) + 1, 0);
    for (int t = 0; t < rows; ++t) count[t + 1] = count[t] + want[3 * row_order[t / 3] + t % 3];
  }
  Eigen::VectorXd y = Eigen::VectorXd::Zero(rows);  // row tree order
  Eigen::VectorXd z_all(std::max(1, max_rank()));  // one allocation: the rank-space image of the load per block
  for (int k : loaded_blocks(*this, load)) {
    const BasisBlock& b = blocks[k];
    if (!count.empty() && count[b.row_begin + b.rows] == count[b.row_begin]) continue;
    const auto [first, last] = block_load(b, load);
    if (first == last) continue;
    const auto lo = load.begin() + static_cast<std::ptrdiff_t>(first), hi = load.begin() + static_cast<std::ptrdiff_t>(last);
    auto out = y.segment(b.row_begin, b.rows);
    if (b.low_rank) {
      auto z = z_all.head(b.vt.rows());
      z.setZero();
      for (auto it = lo; it != hi; ++it) z.noalias() += it->second * b.vt.col(it->first - b.col_begin);
      out.noalias() += b.u * z;
    } else {
      for (auto it = lo; it != hi; ++it) out.noalias() += it->second * b.dense.col(it->first - b.col_begin);
    }
  }
  for (int t = 0; t < rows / 3; ++t) {
    const int r = 3 * row_order[t];
    for (int c = 0; c < 3; ++c)
      if (want.empty() || want[r + c]) x[r + c] += y[3 * t + c];
  }
}

Eigen::MatrixXd CompressedBasis::to_dense() const {
  Eigen::MatrixXd tree(rows, cols), out(rows, cols);
  for (const BasisBlock& b : blocks)
    tree.block(b.row_begin, b.col_begin, b.rows, b.cols) = b.low_rank ? Eigen::MatrixXd(b.u * b.vt) : b.dense;
  for (int c = 0; c < cols; ++c)
    for (int t = 0; t < rows / 3; ++t) out.col(col_order[c]).segment<3>(3 * row_order[t]) = tree.col(c).segment<3>(3 * t);
  return out;
}

std::size_t CompressedBasis::memory_bytes() const {
  std::size_t n = 0;
  for (const BasisBlock& b : blocks) n += b.dense.size() + b.u.size() + b.vt.size();
  return n * sizeof(double);
}

int CompressedBasis::max_rank() const {
  int r = 0;
  for (const BasisBlock& b : blocks)
    if (b.low_rank) r = std::max(r, static_cast<int>(b.u.cols()));
  return r;
}

int CompressedBasis::low_rank_blocks() const {
  int k = 0;
  for (const BasisBlock& b : blocks) k += b.low_rank ? 1 : 0;
  return k;
}

std::vector<std::int64_t> CompressedBasis::structure() const {
  std::vector<std::int64_t> s = {rows, cols, static_cast<std::int64_t>(blocks.size())};
  s.insert(s.end(), row_order.begin(), row_order.end());
  s.insert(s.end(), col_order.begin(), col_order.end());
  for (const BasisBlock& b : blocks) {
    s.insert(s.end(), {b.row_begin, b.rows, b.col_begin, b.cols});
    s.push_back(b.low_rank ? b.u.cols() : -1);
  }
  return s;
}

bool CompressedBasis::from_structure(const std::vector<std::int64_t>& s, int n, int m, CompressedBasis& out,
                                     std::string* why) {
  const auto fail = [&](const char* reason) {
    if (why) *why = reason;
    return false;
  };
  if (s.size() < 3 || s[0] != n || s[1] != m || n % 3 != 0) return fail("sizes do not match");
  const std::int64_t count = s[2];
  if (count < 0 || s.size() != 3 + static_cast<size_t>(n / 3) + static_cast<size_t>(m) + 5 * static_cast<size_t>(count))
    return fail("structure length");
  out = CompressedBasis{};
  out.rows = n;
  out.cols = m;
  size_t at = 3;
  const auto small = [](std::int64_t v) { return v >= -1 && v <= (std::int64_t{1} << 30); };
  for (int k = 0; k < n / 3; ++k, ++at) {
    if (!small(s[at])) return fail("bad row order");
    out.row_order.push_back(static_cast<int>(s[at]));
  }
  for (int k = 0; k < m; ++k, ++at) {
    if (!small(s[at])) return fail("bad column order");
    out.col_order.push_back(static_cast<int>(s[at]));
  }
  out.blocks.resize(static_cast<size_t>(count));
  for (BasisBlock& b : out.blocks) {
    for (int k = 0; k < 5; ++k)
      if (!small(s[at + k])) return fail("a block outside the matrix");
    b.row_begin = static_cast<int>(s[at]);
    b.rows = static_cast<int>(s[at + 1]);
    b.col_begin = static_cast<int>(s[at + 2]);
    b.cols = static_cast<int>(s[at + 3]);
    const std::int64_t rank = s[at + 4];
    at += 5;
    if (b.rows <= 0 || b.cols <= 0 || b.rows > n || b.cols > m) return fail("a block outside the matrix");
    if (rank > std::min(b.rows, b.cols)) return fail("a rank above the block's size");
    b.low_rank = rank >= 0;
    if (b.low_rank) {
      b.u.resize(b.rows, rank);
      b.vt.resize(rank, b.cols);
    } else {
      b.dense.resize(b.rows, b.cols);
    }
  }
  try {
    out.index();
  } catch (const Error& e) {
    if (why) *why = std::string(e.what()).substr(std::string("compressed basis: ").size());
    return false;
  }
  return true;
}

CompressedBasis compress_basis(const Eigen::MatrixXd& columns, const std::vector<Eigen::Vector3d>& row_points,
                               const std::vector<Eigen::Vector3d>& col_points, const CompressedBasisOptions& o) {
  if (!(o.tolerance > 0.0 && o.tolerance < 1.0))
    throw Error("compressed basis: tolerance must be in (0, 1), got " + error_number(o.tolerance));
  if (o.row_leaf < 1 || o.col_leaf < 1) throw Error("compressed basis: leaf sizes must be at least 1");
  if (columns.rows() != 3 * static_cast<Eigen::Index>(row_points.size()) ||
      columns.cols() != static_cast<Eigen::Index>(col_points.size()))
    throw Error("compressed basis: " + std::to_string(columns.rows()) + " x " + std::to_string(columns.cols()) +
                " basis for " + std::to_string(row_points.size()) + " points and " + std::to_string(col_points.size()) +
                " column points");
  if (!columns.allFinite()) throw Error("compressed basis: an entry is not finite");
  CompressedBasis h;
  h.rows = static_cast<int>(columns.rows());
  h.cols = static_cast<int>(columns.cols());
  const auto boxes = [](const std::vector<Eigen::Vector3d>& points) {
    std::vector<Eigen::AlignedBox3d> out;
    out.reserve(points.size());
    for (const Eigen::Vector3d& p : points) out.emplace_back(p, p);
    return out;
  };
  if (h.cols == 0 || h.rows == 0) {
    h.row_order.resize(row_points.size());
    std::iota(h.row_order.begin(), h.row_order.end(), 0);
    h.col_order.resize(col_points.size());
    std::iota(h.col_order.begin(), h.col_order.end(), 0);
    if (h.rows && h.cols == 0) h.index();
    return h;
  }
  const ClusterTree rt = build_cluster_tree(boxes(row_points), o.row_leaf);
  const ClusterTree ct = build_cluster_tree(boxes(col_points), o.col_leaf);
  h.row_order = rt.order;
  h.col_order = ct.order;
  if (!(o.eta > 0.0 && std::isfinite(o.eta)))
    throw Error("compressed basis: admissibility eta must be positive and finite, got " + error_number(o.eta));
  std::vector<BlockPair> pairs;
  split_larger(rt, ct, 0, 0, o.eta, pairs);
  h.blocks.resize(pairs.size());
  std::vector<int> order(pairs.size());
  std::iota(order.begin(), order.end(), 0);
  const auto size = [&](int k) { return static_cast<long>(rt.nodes[pairs[k].row].size()) * ct.nodes[pairs[k].col].size(); };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return size(a) > size(b); });  // big ones first
#pragma omp parallel for schedule(dynamic, 1) num_threads(basis_threads(o.threads))
  for (size_t k = 0; k < order.size(); ++k) {
    const BlockPair& p = pairs[order[k]];
    BasisBlock& b = h.blocks[order[k]];
    const Cluster& rc = rt.nodes[p.row];
    const Cluster& cc = ct.nodes[p.col];
    b.row_begin = 3 * rc.begin;
    b.rows = 3 * rc.size();
    b.col_begin = cc.begin;
    b.cols = cc.size();
    Eigen::MatrixXd m(b.rows, b.cols);
    for (int j = 0; j < b.cols; ++j) {
      const double* src = columns.col(ct.order[cc.begin + j]).data();
      double* dst = m.col(j).data();
      for (int a = 0; a < rc.size(); ++a) {
        const double* s = src + 3 * rt.order[rc.begin + a];
        dst[3 * a] = s[0];
        dst[3 * a + 1] = s[1];
        dst[3 * a + 2] = s[2];
      }
    }
    // Low rank pays while rank (rows + cols) < rows cols.
    const int max_rank = b.rows * b.cols / (b.rows + b.cols);
    if (p.admissible && low_rank(m, o.tolerance, max_rank, b.u, b.vt) &&
        b.u.cols() * (b.rows + b.cols) < static_cast<Eigen::Index>(b.rows) * b.cols) {
      b.low_rank = true;
    } else {
      b.u.resize(0, 0);
      b.vt.resize(0, 0);
      b.dense = std::move(m);
    }
  }
  h.index();
  return h;
}

}  // namespace organbem
