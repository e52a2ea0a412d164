// H-LU: the block LU of a hierarchical matrix in truncated H-arithmetic (Hackbusch, "Hierarchical Matrices:
// Algorithms and Analysis", 2015, ch. 7; Bebendorf, "Hierarchical Matrices", 2008, ch. 2). Every block lives in
// the tree order of one cluster tree (rows and columns), so a block's scalar rows and columns are contiguous.
//
//   factor(A):  A11 = L11 U11 (recursively; a dense leaf by partial pivoting, P A = L U)
//               U12 = L11^-1 A12,  L21 = A21 U11^-1,  A22 <- A22 - L21 U12 (truncated),  A22 = L22 U22
//
// The row pivoting of a dense leaf stays inside that leaf (L11 stands for P^T L there), which is what the solves
// below apply: lower(x) = L^-1 P x leaf by leaf. Products and sums that land in a low-rank block are recompressed
// (QR of both factors, SVD of the core) to eps of that block's norm.
#include "organbem/detail/hlu.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <new>
#include <string>

#include <Eigen/LU>
#include <Eigen/QR>

#include "bem_assembly.hpp"
#include "organbem/error.hpp"

namespace organbem {

struct HluNode {
  enum class Kind { dense, low_rank, split };
  Kind kind = Kind::dense;
  int row_begin = 0, rows = 0, col_begin = 0, cols = 0;  // scalars, tree order (absolute)
  int row_cluster = 0, col_cluster = 0;
  Eigen::MatrixXd d;     // dense: rows x cols (freed after a diagonal leaf is factored)
  Eigen::MatrixXd u, v;  // low rank: u (rows x r) v^T (v: cols x r)
  std::unique_ptr<Eigen::PartialPivLU<Eigen::MatrixXd>> lu;  // a factored diagonal leaf
  std::unique_ptr<HluNode> c[4];  // split: c[2 i + j] = (row child i, column child j)
};

namespace {

using Mat = Eigen::MatrixXd;
using Ref = Eigen::Ref<Mat>;
using CRef = Eigen::Ref<const Mat>;
using Kind = HluNode::Kind;

// Offsets of a child's rows and columns inside its parent's.
int row_off(const HluNode& parent, const HluNode& child) { return child.row_begin - parent.row_begin; }
int col_off(const HluNode& parent, const HluNode& child) { return child.col_begin - parent.col_begin; }

// y += alpha A x (x: A.cols x k, y: A.rows x k).
void gemv(const HluNode& a, const CRef& x, Ref y, double alpha) {
  switch (a.kind) {
    case Kind::dense:
      y.noalias() += alpha * a.d * x;
      return;
    case Kind::low_rank:
      if (a.u.cols() > 0) {
        const Mat t = a.v.transpose() * x;
        y.noalias() += alpha * a.u * t;
      }
      return;
    case Kind::split:
      for (const auto& ch : a.c)
        gemv(*ch, x.middleRows(col_off(a, *ch), ch->cols), y.middleRows(row_off(a, *ch), ch->rows), alpha);
      return;
  }
}

// y += alpha A^T x (x: A.rows x k, y: A.cols x k).
void gemv_t(const HluNode& a, const CRef& x, Ref y, double alpha) {
  switch (a.kind) {
    case Kind::dense:
      y.noalias() += alpha * a.d.transpose() * x;
      return;
    case Kind::low_rank:
      if (a.u.cols() > 0) {
        const Mat t = a.u.transpose() * x;
        y.noalias() += alpha * a.v * t;
      }
      return;
    case Kind::split:
      for (const auto& ch : a.c)
        gemv_t(*ch, x.middleRows(row_off(a, *ch), ch->rows), y.middleRows(col_off(a, *ch), ch->cols), alpha);
      return;
  }
}

// x <- L^-1 x for a factored diagonal block (x: rows x k).
void lower(const HluNode& l, Ref x) {
  if (l.kind == Kind::split) {
    const int n1 = l.c[0]->rows;
    lower(*l.c[0], x.topRows(n1));
    gemv(*l.c[2], x.topRows(n1), x.bottomRows(x.rows() - n1), -1.0);
    lower(*l.c[3], x.bottomRows(x.rows() - n1));
    return;
  }
  const Mat px = l.lu->permutationP() * x;
  x = px;
  l.lu->matrixLU().triangularView<Eigen::UnitLower>().solveInPlace(x);
}

// x <- U^-1 x.
void upper(const HluNode& u, Ref x) {
  if (u.kind == Kind::split) {
    const int n1 = u.c[0]->rows;
    upper(*u.c[3], x.bottomRows(x.rows() - n1));
    gemv(*u.c[1], x.bottomRows(x.rows() - n1), x.topRows(n1), -1.0);
    upper(*u.c[0], x.topRows(n1));
    return;
  }
  u.lu->matrixLU().triangularView<Eigen::Upper>().solveInPlace(x);
}

// x <- U^-T x.
void upper_t(const HluNode& u, Ref x) {
  if (u.kind == Kind::split) {
    const int n1 = u.c[0]->rows;
    upper_t(*u.c[0], x.topRows(n1));
    gemv_t(*u.c[1], x.topRows(n1), x.bottomRows(x.rows() - n1), -1.0);
    upper_t(*u.c[3], x.bottomRows(x.rows() - n1));
    return;
  }
  u.lu->matrixLU().triangularView<Eigen::Upper>().transpose().solveInPlace(x);
}

// The block as a dense matrix.
Mat to_dense(const HluNode& a) {
  switch (a.kind) {
    case Kind::dense:
      return a.d;
    case Kind::low_rank:
      return a.u.cols() > 0 ? Mat(a.u * a.v.transpose()) : Mat(Mat::Zero(a.rows, a.cols));
    case Kind::split: {
      Mat out(a.rows, a.cols);
      for (const auto& ch : a.c) out.block(row_off(a, *ch), col_off(a, *ch), ch->rows, ch->cols) = to_dense(*ch);
      return out;
    }
  }
  return {};
}

// Replaces a split block by its dense form.
void make_dense(HluNode& a) {
  if (a.kind == Kind::dense) return;
  a.d = to_dense(a);
  a.kind = Kind::dense;
  a.u.resize(0, 0);
  a.v.resize(0, 0);
  for (auto& ch : a.c) ch.reset();
}

// c += alpha x y^T (x: c.rows x r, y: c.cols x r), truncated to eps in low-rank blocks.
void add_low_rank(HluNode& c, const CRef& x, const CRef& y, double alpha, double eps) {
  if (x.cols() == 0) return;
  switch (c.kind) {
    case Kind::dense:
      c.d.noalias() += alpha * x * y.transpose();
      return;
    case Kind::low_rank: {
      const Eigen::Index k = c.u.cols(), r = x.cols();
      Mat u(c.rows, k + r), v(c.cols, k + r);
      u << c.u, alpha * x;
      v << c.v, y;
      recompress(u, v, eps);
      c.u = std::move(u);
      c.v = std::move(v);
      return;
    }
    case Kind::split:
      for (auto& ch : c.c)
        add_low_rank(*ch, x.middleRows(row_off(c, *ch), ch->rows), y.middleRows(col_off(c, *ch), ch->cols), alpha, eps);
      return;
  }
}

// p ~ u v^T to eps |p|_F by an adaptive randomized range finder (Halko, Martinsson & Tropp, SIAM Rev. 53 (2011),
// alg. 4.2 with a doubling sample), then recompressed to the smallest rank: O(m n r) instead of the O(m n min(m, n))
// of a full SVD, for the products that land in low-rank blocks (their rank is small).
void low_rank_of_dense(const CRef& p, double eps, Mat& u, Mat& v) {
  const Eigen::Index m = p.rows(), n = p.cols(), full = std::min(m, n);
  const double norm = p.norm();
  if (norm == 0.0) {
    u.resize(m, 0);
    v.resize(n, 0);
    return;
  }
  if (!std::isfinite(norm)) {  // kept as it is, for hlu_factor's finiteness check to find
    u = p;
    v = Mat::Identity(n, n);
    return;
  }
  unsigned state = 2463534242u;  // deterministic test matrix (xorshift)
  for (Eigen::Index k = std::min<Eigen::Index>(16, full);; k = std::min(2 * k, full)) {
    if (2 * k >= full) {  // no saving left: the exact factors
      if (n <= m) {
        u = p;
        v = Mat::Identity(n, n);
      } else {
        u = Mat::Identity(m, m);
        v = p.transpose();
      }
      break;
    }
    Mat omega(n, k);
    for (Eigen::Index j = 0; j < omega.size(); ++j) {
      state ^= state << 13;
      state ^= state >> 17;
      state ^= state << 5;
      omega.data()[j] = static_cast<double>(state) / 2147483648.0 - 1.0;
    }
    const Mat y = p * omega;
    const Eigen::HouseholderQR<Mat> qr(y);
    Mat q = qr.householderQ() * Mat::Identity(m, k);
    Mat w = p.transpose() * q;  // n x k: p ~ q w^T
    if ((p - q * w.transpose()).norm() <= 0.5 * eps * norm) {
      u = std::move(q);
      v = std::move(w);
      break;
    }
  }
  recompress(u, v, 0.5 * eps);
}

// c += alpha p (p: c.rows x c.cols).
void add_dense(HluNode& c, const CRef& p, double alpha, double eps) {
  switch (c.kind) {
    case Kind::dense:
      c.d += alpha * p;
      return;
    case Kind::low_rank: {
      Mat u, v;
      low_rank_of_dense(p, eps, u, v);
      add_low_rank(c, u, v, alpha, eps);
      return;
    }
    case Kind::split:
      for (auto& ch : c.c) add_dense(*ch, p.block(row_off(c, *ch), col_off(c, *ch), ch->rows, ch->cols), alpha, eps);
      return;
  }
}

// a b as a dense matrix (a.rows x b.cols) for operands that are dense or split (a low-rank operand makes a
// low-rank product: low_rank_product).
Mat dense_product(const HluNode& a, const HluNode& b) {
  Mat p = Mat::Zero(a.rows, b.cols);
  if (b.kind == Kind::dense) {
    gemv(a, b.d, p, 1.0);
  } else if (a.kind == Kind::dense) {
    Mat pt = Mat::Zero(b.cols, a.rows);
    const Mat at = a.d.transpose();
    gemv_t(b, at, pt, 1.0);
    p = pt.transpose();
  } else {
    gemv(a, to_dense(b), p, 1.0);
  }
  return p;
}

// The truncation of one factorisation: eps, and how large a product into a low-rank block may be to be formed dense
// and truncated once (larger ones go by quadrants).
struct Trunc {
  double eps;
  double dense_entries;
  std::exception_ptr* failure;  // the first exception a task caught (an exception may not leave a task); read only
                                // after the parallel region (the work goes on after a failure, its result unused)
};

// Runs f, keeping what it throws in *failure (the first one): the body of every task and parallel loop.
template <class F>
void guarded(std::exception_ptr* failure, F&& f) {
  try {
    f();
  } catch (...) {
#pragma omp critical(hlu_task_failure)
    if (!*failure) *failure = std::current_exception();
  }
}

// a b ~ u v^T, truncated to eps.
void low_rank_product(const HluNode& a, const HluNode& b, const Trunc& tr, Mat& u, Mat& v) {
  const double eps = tr.eps;
  if (a.kind == Kind::low_rank) {
    u = a.u;
    v = Mat::Zero(b.cols, a.u.cols());
    if (a.u.cols() > 0) gemv_t(b, a.v, v, 1.0);
    return;
  }
  if (b.kind == Kind::low_rank) {
    u = Mat::Zero(a.rows, b.u.cols());
    v = b.v;
    if (b.u.cols() > 0) gemv(a, b.u, u, 1.0);
    return;
  }
  if (a.kind == Kind::split && b.kind == Kind::split && static_cast<double>(a.rows) * b.cols > tr.dense_entries) {
    // The four quadrants' products (each a sum over the inner children), stacked with zero padding, recompressed.
    std::vector<Mat> us, vs;
    std::vector<int> ri, cj;
    Eigen::Index total = 0;
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j)
        for (int k = 0; k < 2; ++k) {
          Mat pu, pv;
          low_rank_product(*a.c[2 * i + k], *b.c[2 * k + j], tr, pu, pv);
          if (pu.cols() == 0) continue;
          total += pu.cols();
          us.push_back(std::move(pu));
          vs.push_back(std::move(pv));
          ri.push_back(i);
          cj.push_back(j);
        }
    u = Mat::Zero(a.rows, total);
    v = Mat::Zero(b.cols, total);
    Eigen::Index at = 0;
    for (size_t q = 0; q < us.size(); ++q) {
      const HluNode& ra = *a.c[2 * ri[q]];      // a row child
      const HluNode& cb = *b.c[cj[q]];          // b column child
      u.block(row_off(a, ra), at, ra.rows, us[q].cols()) = us[q];
      v.block(col_off(b, cb), at, cb.cols, vs[q].cols()) = vs[q];
      at += us[q].cols();
    }
    recompress(u, v, eps);
    return;
  }
  low_rank_of_dense(dense_product(a, b), eps, u, v);
}

// Nested task parallelism only for blocks worth it.
constexpr int kTaskScalars = 600;

// c -= a b.
void multiply_subtract(HluNode& c, const HluNode& a, const HluNode& b, const Trunc& tr) {
  const double eps = tr.eps;
  // A low-rank operand or target: the product as u v^T (exact for a low-rank operand), then added.
  if (a.kind == Kind::low_rank || b.kind == Kind::low_rank || c.kind == Kind::low_rank) {
    Mat u, v;
    low_rank_product(a, b, tr, u, v);
    add_low_rank(c, u, v, -1.0, eps);
    return;
  }
  if (c.kind == Kind::split && a.kind == Kind::split && b.kind == Kind::split) {
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) {
#pragma omp task default(shared) firstprivate(i, j) if (c.rows > kTaskScalars)
        guarded(tr.failure, [&, i, j] {
          for (int k = 0; k < 2; ++k) multiply_subtract(*c.c[2 * i + j], *a.c[2 * i + k], *b.c[2 * k + j], tr);
        });
      }
#pragma omp taskwait
    return;
  }
  add_dense(c, dense_product(a, b), -1.0, eps);
}

// b <- L^-1 b (b's rows are l's).
void solve_lower_block(const HluNode& l, HluNode& b, const Trunc& tr) {
  switch (b.kind) {
    case Kind::low_rank:
      if (b.u.cols() > 0) lower(l, b.u);
      return;
    case Kind::dense:
      lower(l, b.d);
      return;
    case Kind::split:
      if (l.kind != Kind::split) {
        make_dense(b);
        lower(l, b.d);
        return;
      }
      for (int j = 0; j < 2; ++j) {
#pragma omp task default(shared) firstprivate(j) if (b.rows > kTaskScalars)
        guarded(tr.failure, [&, j] {
          solve_lower_block(*l.c[0], *b.c[j], tr);
          multiply_subtract(*b.c[2 + j], *l.c[2], *b.c[j], tr);
          solve_lower_block(*l.c[3], *b.c[2 + j], tr);
        });
      }
#pragma omp taskwait
      return;
  }
}

// b <- b U^-1 (b's columns are u's).
void solve_upper_block(const HluNode& u, HluNode& b, const Trunc& tr) {
  switch (b.kind) {
    case Kind::low_rank:
      if (b.u.cols() > 0) upper_t(u, b.v);
      return;
    case Kind::dense: {
      Mat t = b.d.transpose();
      upper_t(u, t);
      b.d = t.transpose();
      return;
    }
    case Kind::split:
      if (u.kind != Kind::split) {
        make_dense(b);
        solve_upper_block(u, b, tr);
        return;
      }
      for (int i = 0; i < 2; ++i) {
#pragma omp task default(shared) firstprivate(i) if (b.cols > kTaskScalars)
        guarded(tr.failure, [&, i] {
          solve_upper_block(*u.c[0], *b.c[2 * i], tr);
          multiply_subtract(*b.c[2 * i + 1], *b.c[2 * i], *u.c[1], tr);
          solve_upper_block(*u.c[3], *b.c[2 * i + 1], tr);
        });
      }
#pragma omp taskwait
      return;
  }
}

// A = L U in place (a diagonal block).
void factor(HluNode& a, const Trunc& tr) {
  if (a.kind == Kind::split) {
    factor(*a.c[0], tr);
#pragma omp task default(shared) if (a.rows > kTaskScalars)
    guarded(tr.failure, [&] { solve_lower_block(*a.c[0], *a.c[1], tr); });
#pragma omp task default(shared) if (a.rows > kTaskScalars)
    guarded(tr.failure, [&] { solve_upper_block(*a.c[0], *a.c[2], tr); });
#pragma omp taskwait
    multiply_subtract(*a.c[3], *a.c[2], *a.c[1], tr);
    factor(*a.c[3], tr);
    return;
  }
  if (a.kind != Kind::dense) throw HluBreakdown("H-LU: a diagonal block is low rank");
  if (!a.d.allFinite()) throw HluBreakdown("H-LU: a diagonal block is not finite");
  a.lu = std::make_unique<Eigen::PartialPivLU<Mat>>(a.d);
  const Eigen::VectorXd diag = a.lu->matrixLU().diagonal().cwiseAbs();
  const double scale = a.d.cwiseAbs().maxCoeff();
  if (!diag.allFinite() || !(diag.minCoeff() > 1e-14 * scale))
    throw HluBreakdown("H-LU: a diagonal block of rows " + std::to_string(a.row_begin) + " to " +
                std::to_string(a.row_begin + a.rows) + " (tree order) is singular");
  a.d.resize(0, 0);
}

// The block tree of clusters (r, c); leaves go to `leaves`.
std::unique_ptr<HluNode> build_node(const ClusterTree& tree, const std::vector<Eigen::AlignedBox3d>& col_box, int r,
                                    int c, int d, double eta, std::vector<HluNode*>& leaves) {
  auto n = std::make_unique<HluNode>();
  const Cluster& rc = tree.nodes[r];
  const Cluster& cc = tree.nodes[c];
  n->row_begin = d * rc.begin;
  n->rows = d * rc.size();
  n->col_begin = d * cc.begin;
  n->cols = d * cc.size();
  n->row_cluster = r;
  n->col_cluster = c;
  if (r != c && admissible(rc.box, col_box[c], eta)) {
    n->kind = Kind::low_rank;
    leaves.push_back(n.get());
  } else if (rc.leaf() || cc.leaf()) {
    n->kind = Kind::dense;
    leaves.push_back(n.get());
  } else {
    n->kind = Kind::split;
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) n->c[2 * i + j] = build_node(tree, col_box, rc.child[i], cc.child[j], d, eta, leaves);
  }
  return n;
}

bool finite(const HluNode& a) {
  if (a.kind == Kind::split) {
    for (const auto& ch : a.c)
      if (!finite(*ch)) return false;
    return true;
  }
  return a.d.allFinite() && a.u.allFinite() && a.v.allFinite() && (!a.lu || a.lu->matrixLU().allFinite());
}

void collect(const HluNode& a, std::size_t& entries, int& rank) {
  entries += static_cast<std::size_t>(a.d.size() + a.u.size() + a.v.size());
  if (a.lu) entries += static_cast<std::size_t>(a.lu->matrixLU().size());
  if (a.kind == Kind::low_rank) rank = std::max(rank, static_cast<int>(a.u.cols()));
  if (a.kind == Kind::split)
    for (const auto& ch : a.c) collect(*ch, entries, rank);
}

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

HluFactor::HluFactor() = default;
HluFactor::~HluFactor() = default;
HluFactor::HluFactor(HluFactor&&) noexcept = default;
HluFactor& HluFactor::operator=(HluFactor&&) noexcept = default;

void HluFactor::solve(Eigen::MatrixXd& x, int threads) const {
  if (!root_) throw Error("H-LU: solve before factorisation");
  if (x.rows() != size_)
    throw Error("H-LU: right-hand side of " + std::to_string(x.rows()) + " rows, expected " + std::to_string(size_));
  const int d = components_;
  const Eigen::Index k = x.cols();
  Mat xp(size_, k);
  for (size_t p = 0; p < tree_.order.size(); ++p) xp.middleRows(d * p, d) = x.middleRows(d * tree_.order[p], d);
  const int nt = static_cast<int>(std::max<Eigen::Index>(1, std::min<Eigen::Index>(thread_count(threads), k)));
  const Eigen::Index chunk = (k + nt - 1) / nt;
  std::exception_ptr failure;  // (bad_alloc) may not leave the parallel region
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int t = 0; t < nt; ++t) {
    const Eigen::Index c0 = t * chunk, kc = std::min(chunk, k - c0);
    if (kc <= 0) continue;
    guarded(&failure, [&] {
      lower(*root_, xp.middleCols(c0, kc));
      upper(*root_, xp.middleCols(c0, kc));
    });
  }
  if (failure) std::rethrow_exception(failure);
  for (size_t p = 0; p < tree_.order.size(); ++p) x.middleRows(d * tree_.order[p], d) = xp.middleRows(d * p, d);
}

std::size_t HluFactor::memory_bytes() const {
  std::size_t entries = 0;
  int rank = 0;
  if (root_) collect(*root_, entries, rank);
  return entries * sizeof(double);
}

int HluFactor::max_rank() const {
  std::size_t entries = 0;
  int rank = 0;
  if (root_) collect(*root_, entries, rank);
  return rank;
}

HluFactor hlu_factor(const std::vector<Eigen::AlignedBox3d>& row_items, const std::vector<Eigen::AlignedBox3d>& col_items,
                     const BlockGenerator& gen, const HluOptions& o) {
  if (!(o.tolerance > 0.0 && o.tolerance < 1.0))
    throw Error("H-LU: tolerance must be in (0, 1), got " + error_number(o.tolerance));
  if (o.components < 1) throw Error("H-LU: components must be at least 1");
  if (!(o.eta > 0.0 && std::isfinite(o.eta)))
    throw Error("H-LU: admissibility eta must be positive and finite, got " + error_number(o.eta));
  if (o.leaf_size < 1) throw Error("H-LU: leaf size must be at least 1, got " + std::to_string(o.leaf_size));
  if (!(o.dense_product_entries >= 0.0))
    throw Error("H-LU: dense_product_entries must be at least 0, got " + error_number(o.dense_product_entries));
  if (row_items.size() != col_items.size())
    throw Error("H-LU: " + std::to_string(row_items.size()) + " row items but " + std::to_string(col_items.size()) +
                " column items (the matrix must be square)");
  const auto t0 = std::chrono::steady_clock::now();
  HluFactor f;
  const int d = o.components;
  f.components_ = d;
  f.size_ = d * static_cast<int>(row_items.size());
  f.tree_ = build_cluster_tree(row_items, o.leaf_size);
  const ClusterTree& tree = f.tree_;
  // Column boxes per cluster: the union of its items' column boxes (children come after their parent).
  std::vector<Eigen::AlignedBox3d> col_box(tree.nodes.size());
  for (size_t k = tree.nodes.size(); k-- > 0;) {
    const Cluster& c = tree.nodes[k];
    Eigen::AlignedBox3d box;
    if (c.leaf()) {
      for (int p = c.begin; p < c.end; ++p) box.extend(col_items[tree.order[p]]);
    } else {
      box.extend(col_box[c.child[0]]);
      box.extend(col_box[c.child[1]]);
    }
    col_box[k] = box;
  }
  std::vector<HluNode*> leaves;
  f.root_ = build_node(tree, col_box, 0, 0, d, o.eta, leaves);
  std::stable_sort(leaves.begin(), leaves.end(), [](const HluNode* a, const HluNode* b) {
    return static_cast<long>(a->rows) * a->cols > static_cast<long>(b->rows) * b->cols;
  });
  bool failed = false;
  std::string message;
  const int nt = thread_count(o.threads);
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
  for (size_t k = 0; k < leaves.size(); ++k) {
    HluNode& n = *leaves[k];
    try {
      const Cluster& rc = tree.nodes[n.row_cluster];
      const Cluster& cc = tree.nodes[n.col_cluster];
      const std::vector<int> ri(tree.order.begin() + rc.begin, tree.order.begin() + rc.end);
      const std::vector<int> ci(tree.order.begin() + cc.begin, tree.order.begin() + cc.end);
      bool done = false;
      if (n.kind == Kind::low_rank) {
        const int max_rank = static_cast<int>(static_cast<long long>(n.rows) * n.cols / (n.rows + n.cols));
        if (aca_block(gen, ri, ci, d, o.tolerance, max_rank, n.u, n.v)) {
          recompress(n.u, n.v, o.tolerance);
          done = true;
        }
      }
      if (!done) {
        n.kind = Kind::dense;
        n.u.resize(0, 0);
        n.v.resize(0, 0);
        gen(ri.data(), static_cast<int>(ri.size()), ci.data(), static_cast<int>(ci.size()), n.d);
        if (!n.d.allFinite()) throw Error("H-LU: a generated entry is not finite");
      }
    } catch (const std::exception& e) {
#pragma omp critical(hlu_error)
      {
        failed = true;
        message = e.what();
      }
    }
  }
  if (failed) throw Error(message);
  f.seconds_build = since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  std::exception_ptr failure;
  const Trunc tr{o.tolerance, o.dense_product_entries, &failure};
#pragma omp parallel num_threads(nt)
#pragma omp single
  guarded(tr.failure, [&] { factor(*f.root_, tr); });
  if (failure) {
    try {
      std::rethrow_exception(failure);
    } catch (const std::bad_alloc&) {
      throw HluBreakdown("H-LU: out of memory while factoring");
    } catch (const HluBreakdown&) {
      throw;
    } catch (const std::exception& e) {
      throw HluBreakdown(e.what());
    }
  }
  if (!finite(*f.root_)) throw HluBreakdown("H-LU: the factors are not finite");
  f.seconds_factor = since(t1);
  return f;
}

}  // namespace organbem
