#include "bem_compressed.hpp"

#include <algorithm>
#include <chrono>
#include <string>

#include "bem_blocks.hpp"
#include "organbem/error.hpp"

namespace organbem {

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// y += D x_ext (columns of blocks).
void add_regularisation(const CompressedSystem& s, const Eigen::MatrixXd& x_ext, Eigen::MatrixXd& y) {
  const int npts = static_cast<int>(s.reg_offset.size()) - 1;
  const Eigen::Index k = x_ext.cols();
  Eigen::MatrixXd u(3, k);
  for (int i = 0; i < npts; ++i) {
    u.setZero();
    for (int a = s.reg_offset[i]; a < s.reg_offset[i + 1]; ++a) u += s.reg_weight[a] * x_ext.middleRows<3>(3 * s.reg_column[a]);
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> d(&s.regularisation[9 * static_cast<size_t>(i)]);
    y.middleRows<3>(3 * i) += d * u;
  }
}

// out = A on points r x unknowns c (M on their columns plus D); local: one -1 per extended column (left so).
void evaluate_unknowns(const CompressedSystem& s, const BemBlockEvaluator& eval, const int* r, int nr, const int* c,
                       int nc, std::vector<int>& local, Eigen::MatrixXd& out) {
  std::vector<int> cols(nc);
  struct Reset {  // local is left all -1 however this returns (a thread_local scratch outlives a throw)
    std::vector<int>& local;
    const std::vector<int>& cols;
    ~Reset() {
      for (const int col : cols) local[col] = -1;
    }
  } reset{local, cols};
  for (int a = 0; a < nc; ++a) local[cols[a] = s.unknown_column[c[a]]] = a;
  eval.evaluate(r, nr, cols.data(), nc, out);
  for (int a = 0; a < nr; ++a) {
    const int i = r[a];
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> d(&s.regularisation[9 * static_cast<size_t>(i)]);
    for (int q = s.reg_offset[i]; q < s.reg_offset[i + 1]; ++q) {
      const int b = local[s.reg_column[q]];
      if (b >= 0) out.block<3, 3>(3 * a, 3 * b) += s.reg_weight[q] * d;
    }
  }
}

}  // namespace

void CompressedSystem::apply(const Eigen::MatrixXd& x, Eigen::MatrixXd& y) const {
  if (x.rows() != size()) throw Error("compressed system: vector of size " + std::to_string(x.rows()) + ", expected " + std::to_string(size()));
  Eigen::MatrixXd x_ext = Eigen::MatrixXd::Zero(m.cols, x.cols());
  for (size_t u = 0; u < unknown_column.size(); ++u) x_ext.middleRows<3>(3 * unknown_column[u]) = x.middleRows<3>(3 * u);
  y = m.apply(x_ext);
  add_regularisation(*this, x_ext, y);
}

void CompressedSystem::apply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  Eigen::MatrixXd out;
  apply(Eigen::MatrixXd(x), out);
  y = out.col(0);
}

void CompressedSystem::precondition(const Eigen::MatrixXd& r, Eigen::MatrixXd& z) const {
  if (hlu) {
    z = r;
    hlu->solve(z, 0);
    return;
  }
  z.resize(r.rows(), r.cols());
#pragma omp parallel for schedule(dynamic, 4)
  for (size_t l = 0; l < leaf_unknowns.size(); ++l) {
    const std::vector<int>& u = leaf_unknowns[l];
    Eigen::MatrixXd rl(3 * u.size(), r.cols());
    for (size_t a = 0; a < u.size(); ++a) rl.middleRows<3>(3 * a) = r.middleRows<3>(3 * u[a]);
    const Eigen::MatrixXd zl = leaf_lu[l].solve(rl);
    for (size_t a = 0; a < u.size(); ++a) z.middleRows<3>(3 * u[a]) = zl.middleRows<3>(3 * a);
  }
}

void CompressedSystem::precondition(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
  Eigen::MatrixXd out;
  precondition(Eigen::MatrixXd(r), out);
  z = out.col(0);
}

Eigen::MatrixXd CompressedSystem::solve_many(const Eigen::MatrixXd& b, double tolerance, int* iterations,
                                             double krylov_bytes,
                                             const std::function<void(Eigen::Index)>& batch_done) const {
  GmresOptions o;
  o.tolerance = tolerance;
  const double per_column = 8.0 * static_cast<double>(size()) * (o.restart + 1);
  const Eigen::Index batch = std::max<Eigen::Index>(1, static_cast<Eigen::Index>(krylov_bytes / per_column));
  Eigen::MatrixXd x(b.rows(), b.cols());
  if (iterations) *iterations = 0;
  for (Eigen::Index c0 = 0; c0 < b.cols(); c0 += batch) {
    const Eigen::Index k = std::min(batch, b.cols() - c0);
    Eigen::MatrixXd xk;
    const std::vector<GmresResult> r =
        gmres_many([this](const Eigen::MatrixXd& in, Eigen::MatrixXd& out) { apply(in, out); },
                   [this](const Eigen::MatrixXd& in, Eigen::MatrixXd& out) { precondition(in, out); },
                   b.middleCols(c0, k), xk, o);
    for (Eigen::Index j = 0; j < k; ++j) {
      if (!r[j].converged)
        throw Error("compressed BEM solve: GMRES did not converge for right-hand side " + std::to_string(c0 + j) +
                    " in " + std::to_string(r[j].iterations) + " iterations (relative residual " +
                    error_number(r[j].relative_residual) + ", tolerance " + error_number(tolerance) + ")");
      if (iterations) *iterations = std::max(*iterations, r[j].iterations);
    }
    x.middleCols(c0, k) = xk;
    if (batch_done) batch_done(c0 + k);
  }
  return x;
}

Eigen::VectorXd CompressedSystem::solve(const Eigen::VectorXd& b, double tolerance, GmresResult* result) const {
  Eigen::VectorXd x;
  GmresOptions o;
  o.tolerance = tolerance;
  const GmresResult r = gmres([this](const Eigen::VectorXd& in, Eigen::VectorXd& out) { apply(in, out); },
                              [this](const Eigen::VectorXd& in, Eigen::VectorXd& out) { precondition(in, out); }, b, x, o);
  if (result) *result = r;
  if (!r.converged)
    throw Error("compressed BEM solve: GMRES did not converge in " + std::to_string(r.iterations) +
                " iterations (relative residual " + error_number(r.relative_residual) + ", tolerance " +
                error_number(tolerance) + ")");
  return x;
}

CompressedSystem compress_system(const ScaledGeometry& geo, const BemLayout& layout,
                                 const Eigen::Matrix<double, Eigen::Dynamic, 3>& ubar, const IntegrationRules& rules,
                                 const HMatrixOptions& options, const std::vector<char>& per_element,
                                 int preconditioner_points, double hlu_tolerance) {
  const BemBlockEvaluator eval(geo, layout, rules, per_element);
  const int npts = eval.row_count(), next = eval.column_count();
  const int nv = static_cast<int>(geo.mesh.vertices.rows());
  const Triangles& tri = geo.mesh.triangles;
  CompressedSystem s;
  auto t0 = std::chrono::steady_clock::now();
  s.m = build_hmatrix(eval.row_boxes(), eval.column_boxes(),
                      [&eval](const int* r, int nr, const int* c, int nc, Eigen::MatrixXd& out) { eval.evaluate(r, nr, c, nc, out); },
                      options);
  s.unknown_column.resize(npts);
  for (int u = 0; u < npts; ++u) s.unknown_column[u] = eval.unknown_column(u);
  // D = -(M T - S): T holds the identity at every vertex column (rigid translations), S the singular elements' sums.
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(3 * next, 3);
  for (int v = 0; v < nv; ++v) t.middleRows<3>(3 * v).setIdentity();
  const Eigen::MatrixXd mt = s.m.apply(t, options.threads);
  const std::vector<double> sing = eval.singular_h_sums();
  s.regularisation.resize(9 * static_cast<size_t>(npts));
  s.reg_offset.assign(1, 0);
  for (int i = 0; i < npts; ++i) {
    for (int l = 0; l < 3; ++l)
      for (int k = 0; k < 3; ++k)
        s.regularisation[9 * static_cast<size_t>(i) + 3 * l + k] = -(mt(3 * i + l, k) - sing[9 * static_cast<size_t>(i) + 3 * l + k]);
    const CollocationPoint& cp = layout.points[i];
    if (cp.vertex >= 0) {
      s.reg_column.push_back(cp.vertex);
      s.reg_weight.push_back(1.0);
    } else {
      for (int k = 0; k < 3; ++k) {
        s.reg_column.push_back(tri(cp.triangle, k));
        s.reg_weight.push_back(cp.barycentric[k]);
      }
    }
    s.reg_offset.push_back(static_cast<int>(s.reg_column.size()));
  }
  // Prescribed right-hand side: -(M + D) u_bar on the fixed vertex columns.
  s.prescribed_rhs = Eigen::VectorXd::Zero(3 * npts);
  if (ubar.rows() > 0 && ubar.cwiseAbs().maxCoeff() > 0.0) {
    Eigen::VectorXd u_ext = Eigen::VectorXd::Zero(3 * next);
    for (int v = 0; v < nv; ++v)
      if (layout.free_index[v] < 0) u_ext.segment<3>(3 * v) = ubar.row(v).transpose();
    Eigen::MatrixXd du = Eigen::MatrixXd::Zero(3 * npts, 1);
    add_regularisation(s, u_ext, du);
    s.prescribed_rhs = -s.m.apply(u_ext, options.threads).col(0) - du.col(0);
  }
  s.seconds_compress = since(t0);
  t0 = std::chrono::steady_clock::now();
  if (hlu_tolerance > 0.0) {
    // H-LU of A over the unknowns (point i is unknown block i): M on their columns plus D, compressed once more at
    // the preconditioner's accuracy.
    std::vector<Eigen::AlignedBox3d> col_boxes(npts);
    const std::vector<Eigen::AlignedBox3d>& ext_boxes = eval.column_boxes();
    for (int u = 0; u < npts; ++u) col_boxes[u] = ext_boxes[s.unknown_column[u]];
    const auto generator = [&s, &eval, next](const int* r, int nr, const int* c, int nc, Eigen::MatrixXd& out) {
      thread_local std::vector<int> local;
      if (static_cast<int>(local.size()) < next) local.assign(next, -1);
      evaluate_unknowns(s, eval, r, nr, c, nc, local, out);
    };
    HluOptions ho;
    ho.tolerance = hlu_tolerance;
    ho.eta = options.eta;
    ho.leaf_size = options.leaf_size;
    ho.threads = options.threads;
    try {
      s.hlu = std::make_shared<const HluFactor>(hlu_factor(eval.row_boxes(), col_boxes, generator, ho));
      s.seconds_preconditioner = since(t0);
      return s;
    } catch (const HluBreakdown&) {
      // A diagonal block the truncation left singular: block-Jacobi instead (GMRES still reaches its tolerance).
      s.hlu.reset();
      s.hlu_fallback = true;
    }
  }
  // Block-Jacobi preconditioner: A on each row leaf's own unknowns (point i is unknown block i), from the evaluator.
  // The largest clusters of at most preconditioner_points points (leaves when that is below the leaf size).
  std::vector<int> stack = {0};
  while (!stack.empty()) {
    const Cluster& c = s.m.row_tree.nodes[stack.back()];
    stack.pop_back();
    if (c.leaf() || c.size() <= preconditioner_points) {
      s.leaf_unknowns.emplace_back(s.m.row_tree.order.begin() + c.begin, s.m.row_tree.order.begin() + c.end);
    } else {
      stack.push_back(c.child[1]);
      stack.push_back(c.child[0]);
    }
  }
  s.leaf_lu.resize(s.leaf_unknowns.size());
  std::vector<int> local(next, -1);
#pragma omp parallel for schedule(dynamic, 1) firstprivate(local)
  for (size_t l = 0; l < s.leaf_unknowns.size(); ++l) {
    const std::vector<int>& u = s.leaf_unknowns[l];
    const int k = static_cast<int>(u.size());
    Eigen::MatrixXd blk;
    evaluate_unknowns(s, eval, u.data(), k, u.data(), k, local, blk);
    s.leaf_lu[l].compute(blk);
  }
  s.seconds_preconditioner = since(t0);
  return s;
}

}  // namespace organbem
