// Hierarchical-matrix BEM (plugin/core/hmatrix.cpp, hlu.cpp, bem_blocks.cpp, bem_compressed.cpp) against the dense
// path.
// References: Hackbusch, "Hierarchical Matrices" (2015), ch. 5 (cluster trees, admissibility), Bebendorf,
// "Approximation of boundary element matrices", Numer. Math. 86 (2000) (adaptive cross approximation).
#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>

#include <Eigen/LU>

#include "../../plugin/core/bem_assembly.hpp"
#include "../../plugin/core/bem_blocks.hpp"
#include "../../plugin/core/bem_compressed.hpp"
#include "../../plugin/core/mesh_topology.hpp"
#include "organbem/detail/cluster_tree.hpp"
#include "organbem/error.hpp"
#include "organbem/detail/gmres.hpp"
#include "organbem/detail/hlu.hpp"
#include "organbem/detail/hmatrix.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

// A BEM problem in scaled units with its dense system.
struct Problem {
  SurfaceMesh mesh;
  BemLayout layout;
  IntegrationRules rules;
  ScaledGeometry geo;
  Eigen::Matrix<double, Eigen::Dynamic, 3> ubar;  // scaled
  AssembledSystem dense;
  double length = 1.0;
};

Problem make_problem(const SurfaceMesh& mesh, const std::vector<char>& fixed, const Eigen::MatrixX3d& displacement,
                     double nu = 0.3) {
  Problem p;
  p.mesh = mesh;
  BoundaryConditions bc;
  bc.fixed = fixed;
  p.layout = make_bem_layout(mesh, bc, 40.0);
  p.length = (mesh.vertices.colwise().maxCoeff() - mesh.vertices.colwise().minCoeff()).maxCoeff();
  p.rules = make_integration_rules(QuadratureOptions{}, nu);
  p.geo = make_scaled_geometry(mesh, p.length, p.rules);
  p.ubar = displacement / p.length;
  p.dense = assemble_system(p.geo, p.layout, p.ubar, p.rules, nullptr, 0, 0);
  return p;
}

Eigen::VectorXd random_vector(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd x(n);
  for (int i = 0; i < n; ++i) x[i] = u(rng);
  return x;
}

// Vertices below z = -0.5 r fixed, displaced by a shear (m).
Problem clamped_sphere(int frequency) {
  const SurfaceMesh mesh = generate_mesh({"icosphere", {{"radius", {0.05}}, {"frequency", {double(frequency)}}}});
  const int nv = static_cast<int>(mesh.vertices.rows());
  std::vector<char> fixed(nv, 0);
  Eigen::MatrixX3d u = Eigen::MatrixX3d::Zero(nv, 3);
  for (int v = 0; v < nv; ++v)
    if (mesh.vertices(v, 2) < -0.025) {
      fixed[v] = 1;
      u.row(v) << 1e-3 * mesh.vertices(v, 2), 0.0, 2e-4;
    }
  return make_problem(mesh, fixed, u);
}

HMatrixOptions options(double eps, int leaf = 32) {
  HMatrixOptions o;
  o.tolerance = eps;
  o.leaf_size = leaf;
  return o;
}

TEST(ClusterTree, LeavesPartitionTheItemsAndBlocksTileTheMatrixOnce) {
  const SurfaceMesh mesh = generate_mesh({"icosphere", {{"frequency", {6}}}});
  std::vector<Eigen::AlignedBox3d> items;
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) items.emplace_back(mesh.vertices.row(v).transpose(), mesh.vertices.row(v).transpose());
  const ClusterTree tree = build_cluster_tree(items, 20);
  std::vector<int> seen(items.size(), 0);
  for (const int i : tree.order) ++seen[i];
  for (const int s : seen) EXPECT_EQ(s, 1);
  for (const Cluster& c : tree.nodes) {
    if (c.leaf()) {
      EXPECT_LE(c.size(), 20);
    } else {
      EXPECT_EQ(tree.nodes[c.child[0]].begin, c.begin);
      EXPECT_EQ(tree.nodes[c.child[0]].end, tree.nodes[c.child[1]].begin);
      EXPECT_EQ(tree.nodes[c.child[1]].end, c.end);
      EXPECT_LE(std::abs(tree.nodes[c.child[0]].size() - tree.nodes[c.child[1]].size()), 1);
    }
    for (int p = c.begin; p < c.end; ++p) EXPECT_TRUE(c.box.contains(items[tree.order[p]]));
  }
  const std::vector<BlockPair> blocks = build_block_partition(tree, tree, 2.0);
  const int n = static_cast<int>(items.size());
  std::vector<int> cover(static_cast<size_t>(n) * n, 0);
  int low = 0;
  for (const BlockPair& b : blocks) {
    const Cluster& r = tree.nodes[b.row];
    const Cluster& c = tree.nodes[b.col];
    if (b.admissible) {
      ++low;
      EXPECT_TRUE(admissible(r.box, c.box, 2.0));
    } else {
      EXPECT_TRUE(r.leaf() && c.leaf());
    }
    for (int i = r.begin; i < r.end; ++i)
      for (int j = c.begin; j < c.end; ++j) ++cover[static_cast<size_t>(i) * n + j];
  }
  for (const int k : cover) ASSERT_EQ(k, 1);
  EXPECT_GT(low, 0);
  EXPECT_THROW(build_cluster_tree(items, 0), Error);
  EXPECT_THROW(build_block_partition(tree, tree, 0.0), Error);
}

TEST(CompressedBem, BlockEvaluationReproducesTheDenseSystem) {
  // Box: fixed bottom with sharp corners (shifted collocation points, several traction nodes per vertex).
  const SurfaceMesh mesh = generate_mesh({"box", {{"divisions", {4, 4, 2}}}});
  const int nv = static_cast<int>(mesh.vertices.rows());
  const double zmin = mesh.vertices.col(2).minCoeff();
  std::vector<char> fixed(nv, 0);
  Eigen::MatrixX3d u = Eigen::MatrixX3d::Zero(nv, 3);
  for (int v = 0; v < nv; ++v)
    if (mesh.vertices(v, 2) < zmin + 1e-9) fixed[v] = 1, u.row(v) << 1e-3, -2e-3, 5e-4 * mesh.vertices(v, 0);
  const Problem p = make_problem(mesh, fixed, u);
  // eta tiny: nothing admissible, every block dense, so only rounding separates it from assemble_system.
  HMatrixOptions o = options(1e-8, 16);
  o.eta = 1e-12;
  const CompressedSystem s = compress_system(p.geo, p.layout, p.ubar, p.rules, o);
  EXPECT_EQ(s.m.max_rank(), 0);
  const Eigen::MatrixXd a = p.dense.at.transpose();
  const Eigen::VectorXd x = random_vector(s.size(), 1);
  Eigen::VectorXd y;
  s.apply(x, y);
  const Eigen::VectorXd yd = a * x;
  EXPECT_LT((y - yd).norm(), 1e-12 * yd.norm());
  EXPECT_LT((s.prescribed_rhs - p.dense.prescribed_rhs).norm(), 1e-12 * p.dense.prescribed_rhs.norm());
}

TEST(CompressedBem, MatrixVectorProductMatchesDenseWithinTenEps) {
  const Problem p = clamped_sphere(9);  // 812 vertices
  const Eigen::MatrixXd a = p.dense.at.transpose();
  const Eigen::VectorXd x = random_vector(static_cast<int>(a.cols()), 2);
  const Eigen::VectorXd yd = a * x;
  for (const double eps : {1e-4, 1e-6, 1e-8}) {
    const CompressedSystem s = compress_system(p.geo, p.layout, p.ubar, p.rules, options(eps));
    Eigen::VectorXd y;
    s.apply(x, y);
    const double err = (y - yd).norm() / yd.norm();
    const double rhs_err = (s.prescribed_rhs - p.dense.prescribed_rhs).norm() / p.dense.prescribed_rhs.norm();
    std::printf("  V %d, eps %.0e: |Hx - Ax| / |Ax| = %.2e, prescribed rhs %.2e, storage %.1f %% of dense, max rank %d\n",
                static_cast<int>(p.mesh.vertices.rows()), eps, err, rhs_err, 100.0 * s.m.storage_ratio(), s.m.max_rank());
    EXPECT_LT(err, 10.0 * eps);
    EXPECT_LT(rhs_err, 10.0 * eps);
    EXPECT_LT(s.m.storage_ratio(), 1.0);
  }
}

TEST(CompressedBem, GmresSolutionMatchesDenseLu) {
  const Problem p = clamped_sphere(8);  // 642 vertices
  const Eigen::MatrixXd a = p.dense.at.transpose();
  const Eigen::VectorXd xd = a.partialPivLu().solve(p.dense.prescribed_rhs);
  for (const double eps : {1e-4, 1e-7}) {
    const CompressedSystem s = compress_system(p.geo, p.layout, p.ubar, p.rules, options(eps));
    GmresResult plain, pre;
    Eigen::VectorXd x0;
    plain = gmres([&](const Eigen::VectorXd& in, Eigen::VectorXd& out) { s.apply(in, out); }, {}, s.prescribed_rhs, x0,
                  {0.1 * eps, 60, 2000});
    const Eigen::VectorXd x = s.solve(s.prescribed_rhs, 0.1 * eps, &pre);
    const double err = (x - xd).norm() / xd.norm();
    std::printf("  eps %.0e: |x - x_dense| / |x_dense| = %.2e; GMRES iterations %d preconditioned (block-Jacobi), %d plain\n",
                eps, err, pre.iterations, plain.iterations);
    EXPECT_LT(err, 100.0 * eps);
    EXPECT_LE(pre.iterations, plain.iterations);
  }
}

// H-LU (Hackbusch 2015, ch. 7.6; Bebendorf 2008, ch. 2.9): the factors of A in truncated H-arithmetic at eps solve
// A x = b to about eps times the condition, and make a preconditioner whose GMRES needs far fewer iterations.
TEST(Hlu, FactorsTheBemSystemToItsToleranceAndPreconditionsGmres) {
  const Problem p = clamped_sphere(8);  // 642 vertices, 1926 unknowns
  const Eigen::MatrixXd a = p.dense.at.transpose();
  const Eigen::VectorXd xd = a.partialPivLu().solve(p.dense.prescribed_rhs);
  const double block_jacobi_iterations = [&] {
    const CompressedSystem s = compress_system(p.geo, p.layout, p.ubar, p.rules, options(1e-8));
    GmresResult r;
    s.solve(p.dense.prescribed_rhs, 1e-9, &r);
    return r.iterations;
  }();
  for (const double eps : {1e-2, 1e-4, 1e-8}) {
    const CompressedSystem s = compress_system(p.geo, p.layout, p.ubar, p.rules, options(1e-8), {}, 0, eps);
    ASSERT_TRUE(s.hlu);
    EXPECT_TRUE(s.leaf_lu.empty());
    EXPECT_FALSE(s.hlu_fallback);
    Eigen::MatrixXd x = p.dense.prescribed_rhs;
    s.hlu->solve(x);
    const double direct = (x.col(0) - xd).norm() / xd.norm();
    GmresResult r;
    const Eigen::VectorXd xg = s.solve(p.dense.prescribed_rhs, 1e-9, &r);
    const double iterated = (xg - xd).norm() / xd.norm();
    std::printf("  H-LU eps %.0e: direct |x - x_dense| / |x_dense| = %.2e, factors %.1f MB (max rank %d); GMRES to 1e-9: "
                "%d iterations (block-Jacobi %d), error %.2e\n",
                eps, direct, s.hlu->memory_bytes() / 1e6, s.hlu->max_rank(), r.iterations,
                static_cast<int>(block_jacobi_iterations), iterated);
    EXPECT_LT(direct, 2.0 * eps);
    EXPECT_LT(iterated, 1e-7);  // GMRES to 1e-9 on the eps = 1e-8 H-matrix
    EXPECT_LT(r.iterations, block_jacobi_iterations);
    if (eps <= 1e-4) EXPECT_LE(r.iterations, 4);
  }
}

// The two ways a product lands in a low-rank block, formed dense and truncated once (the default up to 512^2 entries)
// or by quadrants recursively (dense_product_entries = 0: every such product), give factors of the same accuracy.
TEST(Hlu, ProductsByQuadrantsAndFormedDenseAgree) {
  const Problem p = clamped_sphere(8);
  const Eigen::MatrixXd a = p.dense.at.transpose();
  const Eigen::VectorXd xd = a.partialPivLu().solve(p.dense.prescribed_rhs);
  const BemBlockEvaluator eval(p.geo, p.layout, p.rules);
  const int npts = eval.row_count();
  std::vector<Eigen::AlignedBox3d> cols(npts);
  const std::vector<Eigen::AlignedBox3d> ext = eval.column_boxes();
  for (int u = 0; u < npts; ++u) cols[u] = ext[eval.unknown_column(u)];
  const BlockGenerator dense_a = [&](const int* r, int nr, const int* c, int nc, Eigen::MatrixXd& out) {
    out.resize(3 * nr, 3 * nc);
    for (int i = 0; i < nr; ++i)
      for (int j = 0; j < nc; ++j) out.block<3, 3>(3 * i, 3 * j) = a.block<3, 3>(3 * r[i], 3 * c[j]);
  };
  for (const double eps : {1e-3, 1e-6}) {
    double error[2];
    for (int way = 0; way < 2; ++way) {
      HluOptions o;
      o.tolerance = eps;
      o.dense_product_entries = way == 0 ? 512.0 * 512.0 : 0.0;
      const HluFactor f = hlu_factor(eval.row_boxes(), cols, dense_a, o);
      Eigen::MatrixXd x = p.dense.prescribed_rhs;
      f.solve(x, 2);
      error[way] = (x.col(0) - xd).norm() / xd.norm();
    }
    std::printf("  eps %.0e: direct H-LU error, products formed dense %.2e, by quadrants %.2e\n", eps, error[0], error[1]);
    EXPECT_LT(error[0], 2.0 * eps);
    EXPECT_LT(error[1], 2.0 * eps);
  }
}

TEST(Hlu, RejectsBadOptionsAndNonSquareItems) {
  const std::vector<Eigen::AlignedBox3d> two(2, Eigen::AlignedBox3d(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()));
  const std::vector<Eigen::AlignedBox3d> three(3, two[0]);
  const BlockGenerator identity = [](const int* r, int nr, const int* c, int nc, Eigen::MatrixXd& out) {
    out = Eigen::MatrixXd::Zero(nr, nc);
    for (int i = 0; i < nr; ++i)
      for (int j = 0; j < nc; ++j) out(i, j) = r[i] == c[j] ? 1.0 : 0.0;
  };
  HluOptions o;
  o.components = 1;
  o.tolerance = 1.5;
  try {
    hlu_factor(two, two, identity, o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "H-LU: tolerance must be in (0, 1), got 1.5");
  }
  o.tolerance = 1e-6;
  try {
    hlu_factor(two, three, identity, o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "H-LU: 2 row items but 3 column items (the matrix must be square)");
  }
  const BlockGenerator zero = [](const int*, int nr, const int*, int nc, Eigen::MatrixXd& out) {
    out = Eigen::MatrixXd::Zero(nr, nc);
  };
  try {
    hlu_factor(two, two, zero, o);
    FAIL() << "no error";
  } catch (const HluBreakdown& e) {
    EXPECT_STREQ(e.what(), "H-LU: a diagonal block of rows 0 to 2 (tree order) is singular");
  }
  o.eta = 0.0;
  try {
    hlu_factor(two, two, identity, o);
    FAIL() << "no error";
  } catch (const HluBreakdown&) {
    FAIL() << "a bad option is not a breakdown";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "H-LU: admissibility eta must be positive and finite, got 0");
  }
  o.eta = 2.0;
  HluFactor f = hlu_factor(three, three, identity, o);
  Eigen::MatrixXd x = Eigen::MatrixXd::Ones(3, 2);
  f.solve(x);
  EXPECT_EQ(x, Eigen::MatrixXd::Ones(3, 2));
  Eigen::MatrixXd wrong(2, 1);
  try {
    f.solve(wrong);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "H-LU: right-hand side of 2 rows, expected 3");
  }
}

// Rms relative error of the inner radial displacement of the thick sphere (as verify_lame_sphere), dense or compressed.
void lame_errors(double eps, double& dense_error, double& compressed_error) {
  constexpr double a = 0.02, b = 0.05, pressure = 1000.0, G = 1.0e4, nu = 0.3;
  const SurfaceMesh mesh = generate_mesh({"shell", {{"outer_radius", {b}}, {"inner_radius", {a}}, {"outer_frequency", {3}},
                                                    {"inner_frequency", {6}}}});
  const int nv = static_cast<int>(mesh.vertices.rows()), nf = static_cast<int>(mesh.triangles.rows());
  std::vector<char> fixed(nv, 0);
  for (int v = 0; v < nv; ++v) fixed[v] = mesh.vertices.row(v).norm() > 0.5 * (a + b);
  const Problem p = make_problem(mesh, fixed, Eigen::MatrixX3d::Zero(nv, 3), nu);
  const Eigen::MatrixX3d normals = triangle_normals(mesh);
  Eigen::Matrix<double, Eigen::Dynamic, 3> t = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(nf, 3);
  for (int f = 0; f < nf; ++f) {
    const Eigen::Vector3d c = (mesh.vertices.row(mesh.triangles(f, 0)) + mesh.vertices.row(mesh.triangles(f, 1)) +
                               mesh.vertices.row(mesh.triangles(f, 2))).transpose() / 3.0;
    if (c.norm() < 0.5 * (a + b)) t.row(f) = -pressure / G * normals.row(f);
  }
  const Eigen::VectorXd rhs = assemble_traction_rhs(p.geo, p.layout, t, p.rules, 0) + p.dense.prescribed_rhs;
  const Eigen::VectorXd xd = Eigen::MatrixXd(p.dense.at.transpose()).partialPivLu().solve(rhs);
  const CompressedSystem s = compress_system(p.geo, p.layout, p.ubar, p.rules, options(eps, 24));
  const Eigen::VectorXd xc = s.solve(assemble_traction_rhs(p.geo, p.layout, t, p.rules, 0) + s.prescribed_rhs, 0.1 * eps);
  const double exact = lame_inner_displacement(a, b, pressure, G, nu);
  auto error = [&](const Eigen::VectorXd& x) {
    double e2 = 0.0;
    int count = 0;
    for (int v = 0; v < nv; ++v) {
      if (fixed[v]) continue;
      const Eigen::Vector3d r = mesh.vertices.row(v).transpose();
      const double ur = p.length * x.segment<3>(3 * p.layout.free_index[v]).dot(r.normalized());
      e2 += (ur - exact) * (ur - exact);
      ++count;
    }
    return std::sqrt(e2 / count) / std::abs(exact);
  };
  dense_error = error(xd);
  compressed_error = error(xc);
}

TEST(CompressedBem, LameSphereErrorUnchangedAtPrintedDigits) {
  double dense = 0.0, compressed = 0.0;
  lame_errors(1e-8, dense, compressed);
  char d[32], c[32];
  std::snprintf(d, sizeof d, "%.3e", dense);
  std::snprintf(c, sizeof c, "%.3e", compressed);
  std::printf("  Lame sphere radial error: dense %s, compressed (eps 1e-8) %s\n", d, c);
  EXPECT_STREQ(d, c);
}

TEST(Gmres, SolvesASmallNonsymmetricSystemAndRejectsBadOptions) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Identity(40, 40) * 4.0;
  for (int i = 0; i < 40; ++i) a(i, (i + 1) % 40) = 1.0, a(i, (i + 7) % 40) = -0.5;
  const Eigen::VectorXd b = random_vector(40, 3);
  Eigen::VectorXd x;
  const auto op = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) { out = a * in; };
  const GmresResult r = gmres(op, {}, b, x, {1e-12, 10, 500});
  EXPECT_TRUE(r.converged);
  EXPECT_LT((a * x - b).norm(), 1e-11 * b.norm());
  EXPECT_THROW(gmres(op, {}, b, x, {0.0, 10, 10}), Error);
  EXPECT_THROW(gmres(op, {}, b, x, {1e-6, 0, 10}), Error);
}

}  // namespace
}  // namespace organbem
