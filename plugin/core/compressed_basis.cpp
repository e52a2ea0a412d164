// The deformation basis as a hierarchical matrix (include/organbem/detail/compressed_basis.hpp).
#include "organbem/detail/compressed_basis.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include <Eigen/QR>
#include <Eigen/SVD>

#include "bem_assembly.hpp"
#include "organbem/detail/cluster_tree.hpp"
#include "organbem/detail/column_sum.hpp"
#include "organbem/error.hpp"

namespace organbem {

namespace {

// Columns added per round of the low-rank search: the residual's largest columns, orthonormalised together.
constexpr int kStep = 8;

// q vt ~ m, q orthonormal (rows x rank), vt = q^T m, with |m - q vt|_F <= eps |m|_F; false when the rank would pass
// max_rank. The residual e = (I - Q Q^T) m is kept explicitly: each round takes its kStep largest columns as new
// directions (orthogonalised twice against Q), deflates e by them and stops once |e|_F <= eps |m|_F / 2; an SVD of
// Q^T m then drops the directions that the other half of eps allows.
bool low_rank(const Eigen::MatrixXd& m, double eps, int max_rank, Eigen::MatrixXd& q, Eigen::MatrixXd& vt) {
  const Eigen::Index rows = m.rows(), cols = m.cols();
  const double norm = m.norm();
  q.resize(rows, 0);
  if (norm == 0.0) {
    vt.resize(0, cols);
    return true;
  }
  const double target = 0.5 * eps * norm;
  Eigen::MatrixXd e = m;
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
  const Eigen::MatrixXd core = q.transpose() * m;  // k x cols
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(core, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  Eigen::Index rank = sv.size();
  double tail = 0.0;
  while (rank > 0 && tail + sv[rank - 1] * sv[rank - 1] <= target * target) {
    tail += sv[rank - 1] * sv[rank - 1];
    --rank;
  }
  q = q * svd.matrixU().leftCols(rank);
  vt = sv.head(rank).asDiagonal() * svd.matrixV().leftCols(rank).transpose();
  return true;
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
  if (!b.low_rank()) return b.dense.block<3, 1>(i, j);
  return row_bases[b.basis].q.middleRows<3>(i) * b.vt.col(j);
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
  std::vector<char> touched(row_bases.size(), 0);
  for (int k : loaded_blocks(*this, load)) {
    const BasisBlock& b = blocks[k];
    const auto [lo, hi] = block_load(b, load);
    const double loaded = static_cast<double>(hi - lo);
    if (loaded == 0.0) continue;
    if (!b.low_rank()) {
      cost += b.rows * loaded;
      continue;
    }
    cost += static_cast<double>(b.vt.rows()) * loaded;
    if (!touched[b.basis]) cost += static_cast<double>(b.vt.rows()) * b.rows;
    touched[b.basis] = 1;
  }
  return cost;
}

void CompressedBasis::add(const Terms& terms, const Ranges& ranges, Eigen::VectorXd& x) const {
  if (terms.empty() || cols == 0) return;
  const std::vector<std::pair<int, double>> load = tree_load(*this, terms);
  // Rows wanted, counted along the row tree order (prefix sums), so that a block with none is skipped.
  const bool all_rows = ranges.empty() || (ranges.size() == 1 && ranges[0].first <= 0 && ranges[0].second >= rows);
  std::vector<char> want;
  std::vector<int> count;
  if (!all_rows) {
    want.assign(rows, 0);
    for (const auto& [b, e] : ranges)
      for (Eigen::Index r = std::max<Eigen::Index>(b, 0); r < std::min<Eigen::Index>(e, rows); ++r) want[r] = 1;
    count.assign(static_cast<size_t>(rows) + 1, 0);
    for (int t = 0; t < rows; ++t) count[t + 1] = count[t] + want[3 * row_order[t / 3] + t % 3];
  }
  // Per block, the load on the span of its loaded columns (zeros between): one matrix-vector product per block.
  Eigen::VectorXd span_all(load.back().first - load.front().first + 1);  // one allocation
  const auto gather = [&](size_t first, size_t last) {
    auto span = span_all.head(load[last - 1].first - load[first].first + 1);
    span.setZero();
    for (size_t q = first; q < last; ++q) span[load[q].first - load[first].first] = load[q].second;
    return span;
  };
  Eigen::VectorXd y = Eigen::VectorXd::Zero(rows);  // row tree order
  // Low-rank blocks add their load's image in the rank space of their row basis (zs), each basis then once.
  std::vector<int> z_at(row_bases.size(), -1), touched;
  const std::vector<int> used = loaded_blocks(*this, load);
  int z_size = 0;
  for (int k : used) {
    const BasisBlock& b = blocks[k];
    if (b.low_rank() && z_at[b.basis] < 0) {
      z_at[b.basis] = z_size;
      z_size += static_cast<int>(b.vt.rows());
      touched.push_back(b.basis);
    }
  }
  Eigen::VectorXd zs = Eigen::VectorXd::Zero(z_size);
  std::vector<std::pair<const double*, double>> scaled;  // columns of one block times their factors
  for (int k : used) {
    const BasisBlock& b = blocks[k];
    if (!all_rows && count[b.row_begin + b.rows] == count[b.row_begin]) continue;
    const auto [first, last] = block_load(b, load);
    if (first == last) continue;
    if (b.low_rank()) {  // short columns: z += vt(:, loaded) f
      auto out = zs.segment(z_at[b.basis], b.vt.rows());
      const Eigen::Index width = load[last - 1].first - load[first].first + 1;
      if (width <= 2 * static_cast<Eigen::Index>(last - first)) {  // dense enough: one product over the span
        out.noalias() += b.vt.middleCols(load[first].first - b.col_begin, width) * gather(first, last);
      } else {
        for (size_t q = first; q < last; ++q) out.noalias() += load[q].second * b.vt.col(load[q].first - b.col_begin);
      }
      continue;
    }
    scaled.clear();
    for (size_t q = first; q < last; ++q) scaled.emplace_back(b.dense.col(load[q].first - b.col_begin).data(), load[q].second);
    detail::add_scaled_columns(scaled.data(), scaled.size(), {{0, b.rows}}, y.data() + b.row_begin);
  }
  for (int g : touched) {  // tall: y += q z
    const RowBasis& rb = row_bases[g];
    if (!all_rows && count[rb.row_begin + rb.rows] == count[rb.row_begin]) continue;
    scaled.clear();
    for (Eigen::Index j = 0; j < rb.q.cols(); ++j) scaled.emplace_back(rb.q.col(j).data(), zs[z_at[g] + j]);
    detail::add_scaled_columns(scaled.data(), scaled.size(), {{0, rb.rows}}, y.data() + rb.row_begin);
  }
  for (int t = 0; t < rows / 3; ++t) {
    const int r = 3 * row_order[t];
    for (int c = 0; c < 3; ++c)
      if (all_rows || want[r + c]) x[r + c] += y[3 * t + c];
  }
}

Eigen::MatrixXd CompressedBasis::to_dense() const {
  Eigen::MatrixXd tree(rows, cols), out(rows, cols);
  for (const BasisBlock& b : blocks)
    tree.block(b.row_begin, b.col_begin, b.rows, b.cols) =
        b.low_rank() ? Eigen::MatrixXd(row_bases[b.basis].q * b.vt) : b.dense;
  for (int c = 0; c < cols; ++c)
    for (int t = 0; t < rows / 3; ++t) out.col(col_order[c]).segment<3>(3 * row_order[t]) = tree.col(c).segment<3>(3 * t);
  return out;
}

std::size_t CompressedBasis::memory_bytes() const {
  std::size_t n = 0;
  for (const BasisBlock& b : blocks) n += b.dense.size() + b.vt.size();
  for (const RowBasis& r : row_bases) n += r.q.size();
  return n * sizeof(double);
}

int CompressedBasis::max_rank() const {
  int r = 0;
  for (const RowBasis& b : row_bases) r = std::max(r, static_cast<int>(b.q.cols()));
  return r;
}

int CompressedBasis::low_rank_blocks() const {
  int k = 0;
  for (const BasisBlock& b : blocks) k += b.low_rank() ? 1 : 0;
  return k;
}

std::vector<std::int64_t> CompressedBasis::structure() const {
  std::vector<std::int64_t> s = {rows, cols, static_cast<std::int64_t>(row_bases.size()),
                                  static_cast<std::int64_t>(blocks.size())};
  s.insert(s.end(), row_order.begin(), row_order.end());
  s.insert(s.end(), col_order.begin(), col_order.end());
  for (const RowBasis& r : row_bases) s.insert(s.end(), {r.row_begin, r.rows, r.q.cols()});
  for (const BasisBlock& b : blocks) s.insert(s.end(), {b.row_begin, b.rows, b.col_begin, b.cols, b.basis});
  return s;
}

bool CompressedBasis::from_structure(const std::vector<std::int64_t>& s, int n, int m, CompressedBasis& out,
                                     std::string* why) {
  const auto fail = [&](const char* reason) {
    if (why) *why = reason;
    return false;
  };
  if (s.size() < 4 || s[0] != n || s[1] != m || n % 3 != 0) return fail("sizes do not match");
  const std::int64_t bases = s[2], count = s[3];
  if (bases < 0 || count < 0 || bases > static_cast<std::int64_t>(s.size()) || count > static_cast<std::int64_t>(s.size()) ||
      s.size() != 4 + static_cast<size_t>(n / 3) + static_cast<size_t>(m) + 3 * static_cast<size_t>(bases) +
                      5 * static_cast<size_t>(count))
    return fail("structure length");
  out = CompressedBasis{};
  out.rows = n;
  out.cols = m;
  size_t at = 4;
  const auto small = [](std::int64_t v) { return v >= -1 && v <= (std::int64_t{1} << 30); };
  for (int k = 0; k < n / 3; ++k, ++at) {
    if (!small(s[at])) return fail("bad row order");
    out.row_order.push_back(static_cast<int>(s[at]));
  }
  for (int k = 0; k < m; ++k, ++at) {
    if (!small(s[at])) return fail("bad column order");
    out.col_order.push_back(static_cast<int>(s[at]));
  }
  // Sizes first, storage after they are checked: a corrupt entry must be refused, not allocated (memory bounded by
  // the dense basis, n m doubles: the blocks tile the matrix, and a row basis' rank is at most the columns of the
  // blocks that share it).
  out.row_bases.resize(static_cast<size_t>(bases));
  std::vector<std::int64_t> rank_of(static_cast<size_t>(bases)), shared_columns(static_cast<size_t>(bases), 0);
  for (size_t k = 0; k < out.row_bases.size(); ++k) {
    RowBasis& r = out.row_bases[k];
    const std::int64_t begin = s[at], size = s[at + 1], rank = s[at + 2];
    at += 3;
    if (begin < 0 || size <= 0 || begin % 3 || size % 3 || begin + size > n || rank < 0 || rank > size)
      return fail("a row basis outside the matrix");
    r.row_begin = static_cast<int>(begin);
    r.rows = static_cast<int>(size);
    rank_of[k] = rank;
  }
  out.blocks.resize(static_cast<size_t>(count));
  double area = 0.0;
  for (BasisBlock& b : out.blocks) {
    for (int k = 0; k < 5; ++k)
      if (!small(s[at + k])) return fail("a block outside the matrix");
    b.row_begin = static_cast<int>(s[at]);
    b.rows = static_cast<int>(s[at + 1]);
    b.col_begin = static_cast<int>(s[at + 2]);
    b.cols = static_cast<int>(s[at + 3]);
    b.basis = static_cast<int>(s[at + 4]);
    at += 5;
    if (b.rows <= 0 || b.cols <= 0 || b.rows > n || b.cols > m) return fail("a block outside the matrix");
    if (b.basis >= bases) return fail("a block with no row basis");
    area += double(b.rows) * double(b.cols);
    if (b.low_rank()) {
      const RowBasis& r = out.row_bases[b.basis];
      if (r.row_begin != b.row_begin || r.rows != b.rows) return fail("a block with no row basis");
      shared_columns[b.basis] += b.cols;
    }
  }
  if (area != double(n) * double(m)) return fail("the blocks do not tile the matrix");
  for (size_t k = 0; k < out.row_bases.size(); ++k) {
    if (rank_of[k] > shared_columns[k]) return fail("a row basis of a rank above its blocks' columns");
    out.row_bases[k].q.resize(out.row_bases[k].rows, rank_of[k]);
  }
  for (BasisBlock& b : out.blocks) {
    if (b.low_rank()) b.vt.resize(out.row_bases[b.basis].q.cols(), b.cols);
    else b.dense.resize(b.rows, b.cols);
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
  const std::vector<BlockPair> pairs = build_block_partition(rt, ct, o.eta, BlockSplit::larger);
  h.blocks.resize(pairs.size());
  // Tasks: an inadmissible pair (a dense block), or a row cluster with all its admissible pairs (one row basis).
  std::vector<std::vector<int>> tasks;
  std::vector<int> group_of(rt.nodes.size(), -1);
  for (size_t k = 0; k < pairs.size(); ++k) {
    const BlockPair& p = pairs[k];
    BasisBlock& b = h.blocks[k];
    b.row_begin = 3 * rt.nodes[p.row].begin;
    b.rows = 3 * rt.nodes[p.row].size();
    b.col_begin = ct.nodes[p.col].begin;
    b.cols = ct.nodes[p.col].size();
    if (!p.admissible) {
      tasks.push_back({static_cast<int>(k)});
    } else {
      if (group_of[p.row] < 0) {
        group_of[p.row] = static_cast<int>(tasks.size());
        tasks.emplace_back();
      }
      tasks[group_of[p.row]].push_back(static_cast<int>(k));
    }
  }
  std::vector<RowBasis> bases(tasks.size());
  std::vector<long> work(tasks.size(), 0);
  for (size_t t = 0; t < tasks.size(); ++t)
    for (int k : tasks[t]) work[t] += static_cast<long>(h.blocks[k].rows) * h.blocks[k].cols;
  std::vector<int> order(tasks.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return work[a] > work[b]; });  // big ones first
#pragma omp parallel for schedule(dynamic, 1) num_threads(thread_count(o.threads))
  for (size_t q = 0; q < order.size(); ++q) {
    const std::vector<int>& task = tasks[order[q]];
    const BlockPair& first = pairs[task[0]];
    const Cluster& rc = rt.nodes[first.row];
    const int rows = 3 * rc.size();
    int cols = 0;
    for (int k : task) cols += h.blocks[k].cols;
    Eigen::MatrixXd m(rows, cols);  // the task's blocks side by side
    int at = 0;
    for (int k : task) {
      const BasisBlock& b = h.blocks[k];
      for (int j = 0; j < b.cols; ++j, ++at) {
        const double* src = columns.col(ct.order[b.col_begin + j]).data();
        double* dst = m.col(at).data();
        for (int a = 0; a < rc.size(); ++a) {
          const double* e = src + 3 * rt.order[rc.begin + a];
          dst[3 * a] = e[0];
          dst[3 * a + 1] = e[1];
          dst[3 * a + 2] = e[2];
        }
      }
    }
    // Low rank pays while rank (rows + cols) < rows cols.
    Eigen::MatrixXd basis, vt;
    const bool far = first.admissible &&
                     low_rank(m, o.tolerance, static_cast<int>(static_cast<long>(rows) * cols / (rows + cols)), basis, vt) &&
                     basis.cols() * (rows + cols) < static_cast<Eigen::Index>(rows) * cols;
    at = 0;
    for (int k : task) {
      BasisBlock& b = h.blocks[k];
      if (far) {
        b.basis = order[q];
        b.vt = vt.middleCols(at, b.cols);
      } else {
        b.dense = m.middleCols(at, b.cols);
      }
      at += b.cols;
    }
    if (far) bases[order[q]] = {3 * rc.begin, rows, std::move(basis)};
  }
  // The bases in task order, numbered without the tasks that stayed dense.
  std::vector<int> number(tasks.size(), -1);
  for (size_t t = 0; t < tasks.size(); ++t)
    if (bases[t].rows > 0) {
      number[t] = static_cast<int>(h.row_bases.size());
      h.row_bases.push_back(std::move(bases[t]));
    }
  for (BasisBlock& b : h.blocks)
    if (b.basis >= 0) b.basis = number[b.basis];
  h.index();
  return h;
}

}  // namespace organbem
