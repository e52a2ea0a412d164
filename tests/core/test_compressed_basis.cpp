// The deformation basis in compressed form (bem.basis: compressed, plugin/core/compressed_basis.cpp): low-rank
// blocks between point clusters far from a column cluster, against the dense basis it was made from: sparse loads,
// the contact solves and steps, the model cache, and the options.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <numeric>
#include <random>
#include <string>

#include <unistd.h>

#include "organbem/contact_solve.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/detail/compressed_basis.hpp"
#include "organbem/detail/verification.hpp"
#include "organbem/error.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/organ_state.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

// |a - b|_F / |b|_F.
double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).norm() / b.norm(); }

// A 100 x 100 x 50 mm box (16 x 16 x 6 cells, 898 vertices), bottom fixed, the whole top face loadable (867
// columns), with the dense basis and with the compressed one at bem.basis_tolerance 1e-5 (at the default 1e-8 this
// small organ keeps almost every block dense, and the contact rows would be exact); built once.
struct Pair {
  std::shared_ptr<const OrganModel> dense, compressed;
};
const Pair& box_pair() {
  static const Pair p = [] {
    Pair out;
    for (int form = 0; form < 2; ++form) {
      OrganModelSpec spec = top_loadable_box_spec({0.1, 0.1, 0.05}, {16, 16, 6}, 1.0e4, 0.45);
      spec.options.basis = form ? BasisStorage::compressed : BasisStorage::dense;
      if (form) spec.options.basis_tolerance = 1e-5;
      (form ? out.compressed : out.dense) = build_organ_model(spec);
    }
    return out;
  }();
  return p;
}

std::vector<Eigen::Vector3d> row_points(const OrganModel& m) {
  std::vector<Eigen::Vector3d> out;
  for (const CollocationPoint& p : m.layout.points) out.push_back(p.position);
  return out;
}

std::vector<Eigen::Vector3d> column_points(const OrganModel& m) {
  const DeformationBasis& b = m.basis;
  std::vector<Eigen::Vector3d> out(b.column_count());
  for (size_t node = 0; node < b.node_vertex.size(); ++node)
    for (int k = 0; k < 3; ++k) out[b.node_column[node] + k] = m.spec.mesh.vertices.row(b.node_vertex[node]);
  return out;
}

// The columns of the `count` loadable vertices nearest to `point`, with factors in [-1, 1].
BasisTerms footprint(const OrganModel& m, const Eigen::Vector3d& point, int count, std::mt19937& rng) {
  std::vector<int> v;
  for (int i = 0; i < m.layout.vertex_count; ++i)
    if (vertex_loadable(m, i)) v.push_back(i);
  const Vertices& x = m.spec.mesh.vertices;
  std::sort(v.begin(), v.end(), [&](int a, int b) {
    return (x.row(a).transpose() - point).norm() < (x.row(b).transpose() - point).norm();
  });
  std::uniform_real_distribution<double> f(-1.0, 1.0);
  BasisTerms terms;
  for (int k = 0; k < std::min<int>(count, v.size()); ++k) {
    const DeformationBasis& b = m.basis;
    for (int q = b.vertex_node_offset[v[k]]; q < b.vertex_node_offset[v[k] + 1]; ++q)
      for (int d = 0; d < 3; ++d) terms.emplace_back(b.node_column[b.vertex_nodes[q]] + d, f(rng));
  }
  return terms;
}

Eigen::VectorXd dense_product(const Eigen::MatrixXd& columns, const BasisTerms& terms) {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(columns.rows());
  for (const auto& [c, f] : terms) x += f * columns.col(c);
  return x;
}

TEST(CompressedBasis, SparseLoadsEqualTheDenseProductWithinTenEps) {
  const OrganModel& d = *box_pair().dense;
  const Eigen::MatrixXd& b = d.basis.columns;
  std::mt19937 rng(7);
  for (const double eps : {1e-4, 1e-6, 1e-8}) {
    CompressedBasisOptions o;
    o.tolerance = eps;
    const CompressedBasis cb = compress_basis(b, row_points(d), column_points(d), o);
    const double whole = rel(cb.to_dense(), b);
    std::printf("  eps %.0e: %d blocks, %d low rank (max rank %d), %.1f %% of the dense memory, |C - B|_F / |B|_F "
                "%.2e\n", eps, static_cast<int>(cb.blocks.size()), cb.low_rank_blocks(), cb.max_rank(),
                100.0 * static_cast<double>(cb.memory_bytes()) / (8.0 * static_cast<double>(b.size())), whole);
    EXPECT_GT(cb.low_rank_blocks(), 0);
    EXPECT_LT(cb.memory_bytes(), 8 * b.size());
    EXPECT_LE(whole, eps);  // every low-rank block within eps of its own norm
    double worst = 0.0;
    for (int trial = 0; trial < 30; ++trial) {
      BasisTerms terms;
      if (trial % 2) {  // an instrument footprint: the loadable vertices nearest a point of the top
        std::uniform_real_distribution<double> at(-0.04, 0.04);
        terms = footprint(d, Eigen::Vector3d(at(rng), at(rng), 0.05), 1 + trial, rng);
      } else {  // random columns
        std::uniform_int_distribution<int> col(0, d.basis.column_count() - 1);
        std::uniform_real_distribution<double> f(-1.0, 1.0);
        for (int k = 0; k < 1 + 2 * trial; ++k) terms.emplace_back(col(rng), f(rng));
      }
      const Eigen::VectorXd xd = dense_product(b, terms);
      Eigen::VectorXd xc = Eigen::VectorXd::Zero(b.rows());
      cb.add(terms, {}, xc);
      worst = std::max(worst, rel(xc, xd));
      // On row ranges: those rows as the whole product has them, bit for bit; the others untouched.
      const CompressedBasis::Ranges ranges = {{0, 30}, {b.rows() / 2 + 1, b.rows() / 2 + 200}};
      Eigen::VectorXd xr = Eigen::VectorXd::Constant(b.rows(), 5.0);
      Eigen::VectorXd expected = xr;
      for (const auto& [lo, hi] : ranges) expected.segment(lo, hi - lo) += xc.segment(lo, hi - lo);
      cb.add(terms, ranges, xr);
      ASSERT_TRUE((xr.array() == expected.array()).all()) << "trial " << trial;
    }
    std::printf("           sparse loads: worst |x_C - x_D| / |x_D| = %.2e\n", worst);
    EXPECT_LT(worst, 10.0 * eps);
    // Single entries, as the contact solve reads its 3 x 3 blocks.
    const Eigen::MatrixXd full = cb.to_dense();
    for (int c = 0; c < b.cols(); c += 37)
      for (int p = 0; p < static_cast<int>(d.layout.points.size()); p += 53)
        ASSERT_LE((cb.entries(c, p) - full.col(c).segment<3>(3 * p)).norm(), 1e-14 * full.col(c).norm());
  }
}

TEST(CompressedBasis, TheModelKeepsNoDenseColumnsAndItsBasisIsWithinEps) {
  const Pair& p = box_pair();
  const double eps = resolved_basis_tolerance(p.compressed->spec.options);
  ASSERT_TRUE(p.compressed->basis.compressed != nullptr);
  EXPECT_TRUE(p.dense->basis.compressed == nullptr);
  EXPECT_EQ(p.compressed->basis.columns.size(), 0);
  EXPECT_EQ(p.compressed->basis.column_count(), p.dense->basis.column_count());
  EXPECT_EQ(p.compressed->lu.lu.rows(), p.dense->lu.lu.rows());  // the dense solver's LU stays (direct solves)
  EXPECT_LE(rel(p.compressed->basis.compressed->to_dense(), p.dense->basis.columns), eps);
  EXPECT_NE(p.compressed->key, p.dense->key);  // never one cache entry
  // A static load through the basis (apply_basis, as solve_static_by_basis): 30 top vertices, tractions in Pa.
  std::mt19937 rng(3);
  BasisLoad load;
  for (const auto& [column, f] : footprint(*p.dense, Eigen::Vector3d(0.01, 0.0, 0.05), 30, rng)) {
    load.columns.push_back(column);
    load.values.push_back(300.0 * f);
  }
  Eigen::VectorXd xd, xc;
  apply_basis(p.dense->basis, p.dense->traction_scale, load, xd);
  apply_basis(p.compressed->basis, p.compressed->traction_scale, load, xc);
  EXPECT_LT(rel(xc, xd), 10.0 * eps);
}

// The 15 mm sphere of test_compressed_model pressed into the top at c.
std::vector<ContactConstraint> sphere_contacts(const OrganModel& m, const Eigen::Vector3d& c, ContactKind kind) {
  std::vector<ContactConstraint> cons;
  const Vertices& x = m.spec.mesh.vertices;
  for (int v = 0; v < x.rows(); ++v) {
    const Eigen::Vector3d r = x.row(v).transpose() - c;
    if (r.norm() > 0.015 + 1e-3) continue;
    ContactConstraint k;
    k.vertex = v;
    k.kind = kind;
    k.mu = kind == ContactKind::kCoulomb ? 0.3 : 0.0;
    k.normal = r.normalized();
    k.target = -(r.norm() - 0.015) * k.normal;
    if (kind == ContactKind::kCoulomb) k.target += Eigen::Vector3d(2e-4, 0.0, 0.0);  // dragged sideways
    cons.push_back(k);
  }
  return cons;
}

TEST(CompressedBasis, ContactSolvesAndStepsEqualTheDenseOnesWithinTenEps) {
  const Pair& p = box_pair();
  const double eps = resolved_basis_tolerance(p.compressed->spec.options);
  const OrganModel& d = *p.dense;
  const OrganModel& c = *p.compressed;
  const Eigen::Vector3d at(0.004, -0.002, 0.05 + 0.015 - 0.003);
  for (const ContactKind kind : {ContactKind::kFrictionless, ContactKind::kStick, ContactKind::kCoulomb}) {
    const std::vector<ContactConstraint> cons = sphere_contacts(d, at, kind);
    // The reference solve (its compliance from the basis rows, its response through the blocks).
    const ContactSolution sd = solve_contact(d, cons);
    const ContactSolution sc = solve_contact(c, cons);
    ASSERT_EQ(sc.active, sd.active) << static_cast<int>(kind);
    int active = 0;
    for (char a : sd.active) active += a;
    EXPECT_GE(active, 3);
    EXPECT_LT(rel(sc.x, sd.x), 10.0 * eps) << static_cast<int>(kind);
    EXPECT_LT(rel(sc.traction, sd.traction), 10.0 * eps) << static_cast<int>(kind);
    // The incremental solver (its 3 x 3 blocks from the compressed form) and the full-surface update.
    ContactSolver vd, vc;
    ContactSolution id = vd.solve(d, cons, d.basis.prescribed_response, 50, true);
    ContactSolution ic = vc.solve(c, cons, c.basis.prescribed_response, 50, true);
    ASSERT_EQ(ic.active, id.active);
    EXPECT_LT(rel(ic.traction, id.traction), 10.0 * eps);
    EXPECT_LT(rel(ic.x, id.x), 10.0 * eps);
    std::printf("  kind %d, %d contacts: reference |x_C - x_D| / |x_D| %.2e, tractions %.2e; incremental %.2e\n",
                static_cast<int>(kind), active, rel(sc.x, sd.x), rel(sc.traction, sd.traction), rel(ic.x, id.x));
  }
  // Steps of the organ state, whole surface and region mode (the far part refreshed through contact_response_rows).
  for (const double interval : {0.0, 0.025}) {
    OrganStateOptions o;
    o.surface_interval = interval;
    OrganState sd = make_organ_state(d, o), sc = make_organ_state(c, o);
    for (int n = 1; n <= 6; ++n) {
      const Eigen::Vector3d moved = at + Eigen::Vector3d(0.001 * n, 0.0, -0.0002 * n);
      sd.contacts = sc.contacts = sphere_contacts(d, moved, ContactKind::kFrictionless);
      step(d, sd, 0.01);
      step(c, sc, 0.01);
      ASSERT_EQ(sc.active_contacts, sd.active_contacts) << "step " << n;
      ASSERT_EQ(sc.surface_current, sd.surface_current);
      EXPECT_LT(rel(sc.displacement, sd.displacement), 10.0 * eps) << "interval " << interval << " step " << n;
      EXPECT_LT(rel(sc.tool_force[0], sd.tool_force[0]), 10.0 * eps);
    }
    refresh_surface(d, sd);
    refresh_surface(c, sc);
    EXPECT_LT(rel(sc.displacement, sd.displacement), 10.0 * eps) << "interval " << interval;
  }
}

TEST(CompressedBasis, TheCacheStoresTheCompressedForm) {
  const Pair& p = box_pair();
  const OrganModelSpec& spec = p.compressed->spec;
  const fs::path dir = fs::temp_directory_path() / ("organbem_hbasis_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / "compressed.obemcache", dense_file = dir / "dense.obemcache";
  save_organ_model(*p.compressed, file);
  save_organ_model(*p.dense, dense_file);
  std::string why;
  const auto loaded = load_organ_model(spec, file, &why);
  ASSERT_NE(loaded, nullptr) << why;
  ASSERT_TRUE(loaded->basis.compressed != nullptr);
  EXPECT_EQ(loaded->basis.columns.size(), 0);
  const CompressedBasis& a = *p.compressed->basis.compressed;
  const CompressedBasis& b = *loaded->basis.compressed;
  EXPECT_EQ(b.structure(), a.structure());
  EXPECT_TRUE((b.to_dense().array() == a.to_dense().array()).all());
  EXPECT_TRUE((loaded->lu.lu.array() == p.compressed->lu.lu.array()).all());
  const std::uintmax_t cbytes = fs::file_size(file), dbytes = fs::file_size(dense_file);
  std::printf("  cache: compressed basis %ju bytes, dense %ju bytes\n", cbytes, dbytes);
  EXPECT_LT(cbytes, dbytes);
  // The same contact solve from the loaded model, bit for bit.
  const auto cons = sphere_contacts(*loaded, Eigen::Vector3d(0.0, 0.0, 0.062), ContactKind::kFrictionless);
  EXPECT_TRUE((solve_contact(*loaded, cons).x.array() == solve_contact(*p.compressed, cons).x.array()).all());
  // Each form reads only its own entry.
  EXPECT_EQ(load_organ_model(p.dense->spec, file, &why), nullptr);
  EXPECT_EQ(why, "stale cache (the scene or mesh changed)");
  EXPECT_EQ(load_organ_model(spec, dense_file, &why), nullptr);
  EXPECT_EQ(why, "stale cache (the scene or mesh changed)");
  // A truncated file is refused.
  fs::resize_file(file, cbytes - 1000);
  EXPECT_EQ(load_organ_model(spec, file, &why), nullptr);
  EXPECT_EQ(why, "corrupt cache (checksum mismatch or truncated)");
  fs::remove_all(dir);
}

TEST(CompressedBasis, AStructureThatDoesNotTileIsRefused) {
  const CompressedBasis& a = *box_pair().compressed->basis.compressed;
  std::vector<std::int64_t> s = a.structure();
  CompressedBasis out;
  std::string why;
  ASSERT_TRUE(CompressedBasis::from_structure(s, a.rows, a.cols, out, &why)) << why;
  EXPECT_EQ(out.blocks.size(), a.blocks.size());
  const size_t first_block = 4 + a.row_order.size() + a.col_order.size() + 3 * a.row_bases.size();
  size_t dense = 0;
  while (a.blocks[dense].low_rank()) ++dense;
  std::vector<std::int64_t> t = s;
  t[first_block + 5 * dense] += 3;  // a dense block moved down one point: a gap and an overlap
  EXPECT_FALSE(CompressedBasis::from_structure(t, a.rows, a.cols, out, &why));
  EXPECT_EQ(why, "the blocks do not tile the matrix");
  t = s;
  t[first_block + 5 * dense + 3] = a.cols;  // a block as wide as the matrix: refused before anything is allocated
  EXPECT_FALSE(CompressedBasis::from_structure(t, a.rows, a.cols, out, &why));
  EXPECT_EQ(why, "the blocks do not tile the matrix");
  t = s;
  t[4] = t[5];  // the row order is no permutation
  EXPECT_FALSE(CompressedBasis::from_structure(t, a.rows, a.cols, out, &why));
  EXPECT_EQ(why, "bad row order");
  t = s;
  size_t low = 0;
  while (!a.blocks[low].low_rank()) ++low;
  t[first_block + 5 * low + 1] -= 3;  // a low-rank block shorter than its row basis
  EXPECT_FALSE(CompressedBasis::from_structure(t, a.rows, a.cols, out, &why));
  EXPECT_EQ(why, "a block with no row basis");
  EXPECT_FALSE(CompressedBasis::from_structure(s, a.rows + 3, a.cols, out, &why));
  EXPECT_EQ(why, "sizes do not match");
}

TEST(CompressedBasis, OptionsKeysAndErrors) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  const std::uint64_t dense_key = organ_model_key(spec);
  EXPECT_EQ(resolved_basis(spec.options, nv), BasisStorage::dense);  // the default: dense
  spec.options.basis = BasisStorage::automatic;  // a small dense model: dense, the same key
  EXPECT_EQ(resolved_basis(spec.options, nv), BasisStorage::dense);
  EXPECT_EQ(organ_model_key(spec), dense_key);
  EXPECT_EQ(resolved_basis(spec.options, kCompressedBasisVertices), BasisStorage::compressed);
  spec.options.solver = BemSolver::compressed;  // auto follows a compressed solver
  EXPECT_EQ(resolved_basis(spec.options, nv), BasisStorage::compressed);
  spec.options = ModelOptions{};
  spec.options.basis = BasisStorage::compressed;
  const std::uint64_t key = organ_model_key(spec);
  EXPECT_NE(key, dense_key);
  spec.options.tolerance = 1e-6;  // the basis tolerance, unless bem.basis_tolerance is set
  EXPECT_NE(organ_model_key(spec), key);
  EXPECT_EQ(resolved_basis_tolerance(spec.options), 1e-6);
  spec.options.basis_tolerance = 1e-8;
  EXPECT_EQ(organ_model_key(spec), key);  // the same basis as bem.tolerance 1e-8
  EXPECT_EQ(resolved_basis_tolerance(spec.options), 1e-8);
  spec.options.basis_tolerance = 0.1;
  try {
    build_organ_model(spec);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "bem.basis_tolerance: must be in [1e-12, 0.01] (relative accuracy of the "
                                     "compressed basis; unset: bem.tolerance), got 0.10000000000000001");
  }
  spec.options.basis_tolerance.reset();

  spec.options.basis = static_cast<BasisStorage>(7);
  try {
    build_organ_model(spec);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "bem.basis: must be dense, compressed or auto, got 7");
  }
  CompressedBasisOptions o;
  o.tolerance = 0.0;
  try {
    compress_basis(Eigen::MatrixXd::Zero(3, 1), {Eigen::Vector3d::Zero()}, {Eigen::Vector3d::Zero()}, o);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "compressed basis: tolerance must be in (0, 1), got 0");
  }
  o.tolerance = 1e-8;
  try {
    compress_basis(Eigen::MatrixXd::Zero(6, 1), {Eigen::Vector3d::Zero()}, {Eigen::Vector3d::Zero()}, o);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "compressed basis: 6 x 1 basis for 1 points and 1 column points");
  }
}

}  // namespace
}  // namespace organbem
