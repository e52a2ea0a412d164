#include "organbem/organ_model.hpp"

#include <omp.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <thread>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <system_error>

#include "bem_assembly.hpp"
#include "bem_blocks.hpp"
#include "bem_compressed.hpp"
#include "mesh_topology.hpp"
#include "progress_report.hpp"
#include "organbem/error.hpp"
#include "organbem/detail/range_error.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/detail/compressed_basis.hpp"
#include "organbem/detail/column_sum.hpp"
#include "organbem/detail/hash.hpp"
#include "organbem/support_check.hpp"

#include "organbem/detail/format.hpp"

namespace organbem {

namespace {

constexpr std::uint32_t kFormatVersion = 2;

// Input ranges that keep every scaled quantity (x / L, t / G, traction x area) many orders inside the doubles.
constexpr double kMinShearModulus = 1e-300, kMaxShearModulus = 1e300;  // Pa
constexpr double kMinOrganSize = 1e-30, kMaxOrganSize = 1e30;  // m: squared triangle areas (~L^4) stay normal
constexpr double kMaxScaledValue = 1e300;

// Smallest accepted reciprocal condition estimate of the scaled system matrix (dgecon, 1-norm). Measured at default
// quadrature: well-posed models 6e-6 (a 12 x 12 x 6 box held at three vertices) to 1.5e-3, 1e-5 or more for every
// face-supported box (66..1538 vertices), table-1 organ and shipped scene (up to 6402 unknowns); under-constrained
// ones (one fixed vertex, a fixed edge, an unsupported second shell) 3e-11 .. 2.7e-8; three fixed points 1e-4 L off
// a line 7.5e-9, 1e-3 L off 7e-8 (displacements of 140 m under 1 kPa). At the coarsest quadrature the two sets
// overlap (under-constrained up to 7e-5), which is why analyse_support decides first, geometrically; the equilibrium
// residual overlaps at any quadrature (well-posed up to 0.9 %, under-constrained from 0.03 %), so it is no criterion.
constexpr double kMinRcond = 1e-7;

// bem.tolerance range: below 1e-12 GMRES (to a tenth of it) would chase round-off, above 1e-2 the basis is no
// longer worth its name.
constexpr double kMinTolerance = 1e-12, kMaxTolerance = 1e-2;

// GMRES stops at this fraction of bem.tolerance (relative residual): a residual of 0.1 eps left errors of 4 eps in
// the mean and 11 eps in the worst column of a 900-vertex box's basis, 0.01 eps leaves 0.35 and 0.7 eps.
constexpr double kGmresFraction = 0.01;

// Block-Jacobi clusters (the fallback preconditioner) of up to this many collocation points (a few leaves): 27 GMRES
// iterations to 1e-9 on a 1002-vertex sphere against 34 with the 48-point leaves, for LUs of at most 480 x 480.
constexpr int kPreconditionerPoints = 160;
// The compressed solver's preconditioner: an H-LU of A at this relative accuracy (GMRES then takes 3-5 iterations
// per basis column instead of 35-45 with block-Jacobi; organbem_bench_hmatrix --benchmark_filter=Preconditioned).
constexpr double kHluTolerance = 1e-3;

std::string num(double v) { return detail::format_g(v, 6); }

// bem.threads as a count: the set value capped at the processors, or all of OpenMP's threads when unset.
int assembly_threads(const ModelOptions& options) { return thread_count(options.threads.value_or(0)); }

// dst = src^T in 64 x 64 tiles, in parallel over the destination's columns (Eigen's plain transpose assignment
// strides through dst one element per cache line: 0.1 s for the kidney's 3420 x 3882 basis, against 0.02 s here).
void transpose_into(const Eigen::MatrixXd& src, Eigen::MatrixXd& dst, int threads) {
  const Eigen::Index rows = src.cols(), cols = src.rows();
  dst.resize(rows, cols);
  constexpr Eigen::Index kTile = 64;
  const Eigen::Index tiles = (cols + kTile - 1) / kTile;
#pragma omp parallel for schedule(static) num_threads(threads)
  for (Eigen::Index tj = 0; tj < tiles; ++tj) {
    const Eigen::Index j0 = tj * kTile, j1 = std::min(cols, j0 + kTile);
    for (Eigen::Index i0 = 0; i0 < rows; i0 += kTile) {
      const Eigen::Index i1 = std::min(rows, i0 + kTile);
      for (Eigen::Index j = j0; j < j1; ++j)
        for (Eigen::Index i = i0; i < i1; ++i) dst(i, j) = src(j, i);
    }
  }
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double length_scale_of(const SurfaceMesh& mesh) {
  const Eigen::Vector3d ext = mesh.vertices.colwise().maxCoeff() - mesh.vertices.colwise().minCoeff();
  return ext.maxCoeff();
}

}  // namespace

void validate_model_options(const ModelOptions& options) {
  // RangeErrors: the scene parser reports the same rule at the value's line and column.
  validate_quadrature(options.quadrature);
  const double eps = options.tolerance;
  if (!(eps >= kMinTolerance && eps <= kMaxTolerance))
    throw RangeError::got("bem.tolerance", "must be in [1e-12, 0.01] (relative accuracy of the compressed solver)",
                          error_number(eps));
  const int solver = static_cast<int>(options.solver);
  if (solver < 0 || solver > static_cast<int>(BemSolver::automatic))
    throw Error("bem.solver: must be dense, compressed or auto, got " + std::to_string(solver));
  if (const std::optional<double> basis_eps = options.basis_tolerance;
      basis_eps && !(*basis_eps >= kMinTolerance && *basis_eps <= kMaxTolerance))
    throw RangeError::got("bem.basis_tolerance",
                          "must be in [1e-12, 0.01] (relative accuracy of the compressed basis; unset: bem.tolerance)",
                          error_number(*basis_eps));
  const int basis = static_cast<int>(options.basis);
  if (basis < 0 || basis > static_cast<int>(BasisStorage::automatic))
    throw Error("bem.basis: must be dense, compressed or auto, got " + std::to_string(basis));
  const int precision = static_cast<int>(options.surface_precision);
  if (precision < 0 || precision > static_cast<int>(SurfacePrecision::single_precision))
    throw Error("bem.surface_precision: must be double or single, got " + std::to_string(precision));
  const double angle = options.feature_angle_deg;
  if (!(angle > 0.0 && angle <= 180.0))
    throw RangeError::got("bem.feature_angle", "must be in (0, 180] degrees", error_number(angle));
  if (options.threads && *options.threads < 1)
    throw RangeError::got("bem.threads", "must be >= 1 (leave it unset for all cores)", std::to_string(*options.threads));
}

namespace {

void validate_spec(const OrganModelSpec& spec) {
  const auto nv = spec.mesh.vertices.rows();
  const auto nf = spec.mesh.triangles.rows();
  if (nv < 4 || nf < 4) throw Error("organ.mesh: needs a closed surface (at least 4 vertices and 4 triangles)");
  if (!spec.mesh.vertices.allFinite()) throw Error("organ.mesh: vertex coordinates contain NaN or infinity");
  if (spec.mesh.triangles.minCoeff() < 0 || spec.mesh.triangles.maxCoeff() >= nv)
    throw Error("organ.mesh: a triangle references a vertex index out of range");
  validate_material(spec.material);
  const double g = spec.material.shear_modulus;
  if (!(g >= kMinShearModulus && g <= kMaxShearModulus))
    throw Error("organ.material.shear_modulus: must be between 1e-300 and 1e300 Pa, so that tractions divided by it "
                "stay finite (got " + error_number(g) + ")");
  const double size = length_scale_of(spec.mesh);
  if (!(size >= kMinOrganSize && size <= kMaxOrganSize))
    throw Error("organ.mesh: the mesh spans " + num(size) +
                " m; it must span between 1e-30 and 1e30 m, so that its areas and forces stay finite");
  validate_model_options(spec.options);
  if (static_cast<Eigen::Index>(spec.bc.fixed.size()) != nv)
    throw Error("organ.fixed: " + std::to_string(spec.bc.fixed.size()) + " flags given for " + std::to_string(nv) +
                " vertices");
  if (spec.bc.displacement.rows() != 0 && spec.bc.displacement.rows() != nv)
    throw Error("organ.displaced: displacement has " + std::to_string(spec.bc.displacement.rows()) + " rows for " +
                std::to_string(nv) + " vertices");
  if (spec.bc.displacement.rows() != 0 && !spec.bc.displacement.allFinite())
    throw Error("organ.displaced: prescribed displacement contains NaN or infinity");
  if (spec.bc.displacement.rows() != 0) {
    const double largest = spec.bc.displacement.cwiseAbs().maxCoeff();
    if (!(largest / size <= kMaxScaledValue))
      throw Error("organ.displaced: a prescribed displacement of " + error_number(largest) +
                  " m is out of range for an organ spanning " + num(size) + " m (more than 1e300 times it)");
  }
  int fixed = 0;
  for (char f : spec.bc.fixed) fixed += f ? 1 : 0;
  if (fixed == 0)
    throw Error(
        "organ.fixed: no vertex has a prescribed displacement, so the body has 6 rigid-body modes and the problem "
        "has no unique solution: add a `fixed` region holding at least three non-collinear vertices");
  if (!spec.loadable.empty() && static_cast<Eigen::Index>(spec.loadable.size()) != nv)
    throw Error("organ.loadable: " + std::to_string(spec.loadable.size()) + " flags given for " + std::to_string(nv) +
                " vertices");
  for (const SurfaceLoad& l : spec.loads) {
    if (l.traction.rows() != 0 && l.traction.rows() != nf)
      throw Error("loads." + l.name + ".traction: has " + std::to_string(l.traction.rows()) + " rows for " +
                  std::to_string(nf) + " triangles");
    if (l.pressure.size() != 0 && l.pressure.size() != nf)
      throw Error("loads." + l.name + ".pressure: has " + std::to_string(l.pressure.size()) + " entries for " +
                  std::to_string(nf) + " triangles");
    if ((l.traction.rows() && !l.traction.allFinite()) || (l.pressure.size() && !l.pressure.allFinite()))
      throw Error("loads." + l.name + ": contains NaN or infinity");
  }
  if (!spec.loads.empty()) {
    const double area = triangle_areas(spec.mesh).sum();
    for (const SurfaceLoad& l : spec.loads) {
      if (!l.traction.rows() && !l.pressure.size()) continue;
      const Eigen::Matrix<double, Eigen::Dynamic, 3> t = load_traction(spec.mesh, l);
      double largest = 0.0;
      for (Eigen::Index f = 0; f < t.rows(); ++f) largest = std::max(largest, t.row(f).stableNorm());
      if (!(largest * area <= kMaxScaledValue))
        throw Error("loads." + l.name + ": a traction of " + num(largest) + " Pa on an organ of area " +
                    num(area) + " m^2 gives forces above 1e300 N (out of the range of doubles)");
      if (!(largest / g <= kMaxScaledValue))
        throw Error("loads." + l.name + ": a traction of " + num(largest) +
                    " Pa is more than 1e300 times the shear modulus (" + num(g) + " Pa)");
    }
  }
  // Geometric support check last: it is the costliest (shells, nesting, an SVD of the fixed points).
  check_support(spec.mesh, spec.bc.fixed);
}

// Per-triangle load signature value for case c: traction (3) and pressure.
void load_value(const SurfaceLoad& l, int t, double out[4]) {
  for (int k = 0; k < 3; ++k) out[k] = l.traction.rows() ? l.traction(t, k) : 0.0;
  out[3] = l.pressure.size() ? l.pressure[t] : 0.0;
}

bool same_signature(const OrganModelSpec& spec, int a, int b) {
  double va[4], vb[4];
  for (const SurfaceLoad& l : spec.loads) {
    load_value(l, a, va);
    load_value(l, b, vb);
    for (int k = 0; k < 4; ++k)
      if (va[k] != vb[k]) return false;
  }
  return true;
}

// Load nodes: one per loadable free vertex and group of incident triangles with equal static loads.
void make_load_nodes(const OrganModelSpec& spec, const BemLayout& layout, DeformationBasis& basis,
                     CornerColumns& cols) {
  const SurfaceMesh& mesh = spec.mesh;
  const int nv = static_cast<int>(mesh.vertices.rows());
  const int nf = static_cast<int>(mesh.triangles.rows());
  const VertexTriangles adj = vertex_triangles(mesh);
  basis.corner_node.assign(3 * static_cast<size_t>(nf), -1);
  basis.vertex_node_offset.assign(nv + 1, 0);
  basis.vertex_nodes.clear();
  basis.node_vertex.clear();
  basis.node_column.clear();
  basis.node_pressure_column.clear();
  int column = 0;
  std::vector<int> group;
  for (int v = 0; v < nv; ++v) {
    basis.vertex_node_offset[v] = static_cast<int>(basis.vertex_nodes.size());
    const bool loadable = spec.loadable.empty() ? !spec.bc.fixed[v] : (spec.loadable[v] && !spec.bc.fixed[v]);
    if (!loadable || layout.free_index[v] < 0) continue;
    const int begin = adj.offset[v], end = adj.offset[v + 1];
    group.assign(end - begin, -1);
    for (int a = 0; a < end - begin; ++a) {
      if (group[a] >= 0) continue;
      const int node = static_cast<int>(basis.node_vertex.size());
      basis.node_vertex.push_back(v);
      basis.vertex_nodes.push_back(node);
      basis.node_column.push_back(column);
      column += 3;
      bool pressure = false;
      for (int b = a; b < end - begin; ++b) {
        if (group[b] >= 0) continue;
        const int tb = adj.triangles[begin + b];
        if (b != a && !same_signature(spec, adj.triangles[begin + a], tb)) continue;
        group[b] = node;
        for (const SurfaceLoad& l : spec.loads) pressure |= l.pressure.size() && l.pressure[tb] != 0.0;
        for (int k = 0; k < 3; ++k)
          if (mesh.triangles(tb, k) == v) basis.corner_node[3 * tb + k] = node;
      }
      basis.node_pressure_column.push_back(pressure ? column++ : -1);
    }
  }
  basis.vertex_node_offset[nv] = static_cast<int>(basis.vertex_nodes.size());
  cols.offset.assign(3 * static_cast<size_t>(nf) + 1, 0);
  cols.column.clear();
  cols.kind.clear();
  for (int c = 0; c < 3 * nf; ++c) {
    const int node = basis.corner_node[c];
    if (node >= 0) {
      for (int k = 0; k < 3; ++k) {
        cols.column.push_back(basis.node_column[node] + k);
        cols.kind.push_back(k);
      }
      if (basis.node_pressure_column[node] >= 0) {
        cols.column.push_back(basis.node_pressure_column[node]);
        cols.kind.push_back(3);
      }
    }
    cols.offset[c + 1] = static_cast<int>(cols.column.size());
  }
  basis.columns.resize(0, column);
}

Eigen::Matrix<double, Eigen::Dynamic, 3> scaled_displacement(const OrganModelSpec& spec, double length_scale) {
  if (spec.bc.displacement.rows() == 0) return {};
  return spec.bc.displacement / length_scale;
}

void check_conditioning(const DenseLu& lu) {
  if (!(lu.rcond >= kMinRcond))
    throw Error("organ.fixed: the system matrix is nearly singular (reciprocal condition estimate " +
                num(lu.rcond) +
                ", below 1e-7; well-posed models have 5e-6 or more): the fixed vertices hardly stop a rigid motion, or "
                "the mesh is degenerate (see organbem check-mesh)");
}

/// "load 'NAME'", or "the solution" for an unnamed load (the contact states of a run).
std::string load_label(const SurfaceLoad& load) {
  return load.name.empty() ? std::string("the solution") : "load '" + load.name + "'";
}

/// Throws Error naming the load and the first non-finite nodal value or force of a solution.
void check_finite(const StaticSolution& s, const SurfaceLoad& load) {
  const char* what = nullptr;
  Eigen::Index at = -1;
  for (Eigen::Index v = 0; v < s.displacement.rows() && !what; ++v)
    if (!s.displacement.row(v).allFinite()) what = "displacement", at = v;
  for (Eigen::Index v = 0; v < s.traction.rows() && !what; ++v)
    if (!s.traction.row(v).allFinite()) what = "traction", at = v;
  if (what)
    throw Error(load_label(load) + ": the " + what + " at vertex " + std::to_string(at) +
                " is not finite (a double overflowed): the load is out of range for this organ and material");
  if (!s.applied_force.allFinite() || !s.reaction_force.allFinite() || !std::isfinite(s.applied_magnitude) ||
      !std::isfinite(s.reaction_magnitude))
    throw Error(load_label(load) +
                ": the applied or reaction force is not finite (a double overflowed): the load is out of range for "
                "this organ and material");
}

// ---- compressed solver ---------------------------------------------------------------------------------------

// Elements assemble_system integrates one by one: those with a pressure column at a corner (see CornerColumns).
std::vector<char> per_element_flags(const CornerColumns& cols, int nf) {
  std::vector<char> flags(nf, 0);
  for (int c = 0; c < 3 * nf; ++c)
    for (int j = cols.offset[c]; j < cols.offset[c + 1]; ++j) flags[c / 3] |= cols.kind[j] > 2 ? 1 : 0;
  return flags;
}

// A as a hierarchical matrix at bem.tolerance, preconditioned by its H-LU at kHluTolerance.
std::shared_ptr<const CompressedSystem> compress_model_system(const OrganModelSpec& spec, const BemLayout& layout,
                                                              double length_scale, const ScaledGeometry& geo,
                                                              const IntegrationRules& rules, const CornerColumns& cols) {
  HMatrixOptions h;
  h.tolerance = spec.options.tolerance;
  h.threads = assembly_threads(spec.options);
  return std::make_shared<CompressedSystem>(compress_system(geo, layout, scaled_displacement(spec, length_scale),
                                                            rules, h,
                                                            per_element_flags(cols, static_cast<int>(geo.elements.size())),
                                                            kPreconditionerPoints, kHluTolerance));
}

// B (n x m) of the basis from element integrals: one G slot per load node, or per corner for a node with a pressure
// column (its value depends on each element's normal); evaluated in row batches in parallel.
Eigen::MatrixXd basis_rhs(const ScaledGeometry& geo, const BemLayout& layout, const IntegrationRules& rules,
                          const DeformationBasis& basis, const std::vector<char>& per_element, int threads,
                          const ProgressCallback* progress) {
  const Triangles& tri = geo.mesh.triangles;
  const int nf = static_cast<int>(tri.rows());
  const int nodes = static_cast<int>(basis.node_vertex.size());
  std::vector<int> corner_slot(3 * static_cast<size_t>(nf), -1), node_slot(nodes, -1);
  std::vector<int> slot_node, slot_corner;  // per slot: its node, and its corner (-1 = every corner of the node)
  for (int c = 0; c < 3 * nf; ++c) {
    const int node = basis.corner_node[c];
    if (node < 0) continue;
    if (basis.node_pressure_column[node] >= 0) {
      corner_slot[c] = static_cast<int>(slot_node.size());
      slot_node.push_back(node);
      slot_corner.push_back(c);
      continue;
    }
    if (node_slot[node] < 0) {
      node_slot[node] = static_cast<int>(slot_node.size());
      slot_node.push_back(node);
      slot_corner.push_back(-1);
    }
    corner_slot[c] = node_slot[node];
  }
  const int slots = static_cast<int>(slot_node.size());
  const BemBlockEvaluator eval(geo, layout, rules, per_element, corner_slot, slots);
  std::vector<int> columns(slots);
  for (int s = 0; s < slots; ++s) columns[s] = eval.slot_column(s);
  const int npts = eval.row_count();
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(3 * static_cast<Eigen::Index>(npts), basis.column_count());
  if (slots == 0) return b;
  constexpr int kRows = 16;
  const int batches = (npts + kRows - 1) / kRows;
  detail::PhaseProgress report(progress, "right-hand sides", batches * double(kRows), "rows");
#pragma omp parallel for schedule(dynamic, 1) num_threads(thread_count(threads))
  for (int q = 0; q < batches; ++q) {
    const int r0 = q * kRows, nr = std::min(kRows, npts - r0);
    std::vector<int> rows(nr);
    for (int a = 0; a < nr; ++a) rows[a] = r0 + a;
    Eigen::MatrixXd out;  // -G per slot (3 x 3 per row and slot)
    eval.evaluate(rows.data(), nr, columns.data(), slots, out);
    auto dst = b.middleRows(3 * static_cast<Eigen::Index>(r0), 3 * nr);
    for (int s = 0; s < slots; ++s) {
      const int node = slot_node[s];
      dst.middleCols(basis.node_column[node], 3) -= out.middleCols(3 * s, 3);
      if (slot_corner[s] >= 0)  // pressure (along -n): -G n = out n
        dst.col(basis.node_pressure_column[node]) += out.middleCols(3 * s, 3) * geo.elements[slot_corner[s] / 3].n;
    }
    for (int a = 0; a < kRows; ++a) report.count_row();
  }
  report.finish();
  return b;
}

// The compressed path of build_organ_model: H-matrix of A, B from element integrals, GMRES for the columns; progress
// (may be empty) gets the phases "compression", "right-hand sides" and "basis".
void build_compressed_basis(const OrganModelSpec& spec, const ScaledGeometry& geo, const IntegrationRules& rules,
                            const CornerColumns& cols, const ProgressCallback* progress, OrganModel& model) {
  const std::vector<char> per_element = per_element_flags(cols, static_cast<int>(spec.mesh.triangles.rows()));
  detail::PhaseProgress compression(progress, "compression", 1.0, "steps");  // the H-matrix and the preconditioner
  std::shared_ptr<const CompressedSystem> sys = compress_model_system(spec, model.layout, model.length_scale, geo, rules, cols);
  compression.finish();
  model.timings.factor_seconds = sys->seconds_preconditioner;
  auto t0 = std::chrono::steady_clock::now();
  const Eigen::MatrixXd b =
      basis_rhs(geo, model.layout, rules, model.basis, per_element, assembly_threads(spec.options), progress);
  model.timings.assembly_seconds = sys->seconds_compress + seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const double tol = kGmresFraction * spec.options.tolerance;
  detail::PhaseProgress solves(progress, "basis", double(b.cols()) + 1.0, "columns");  // and the prescribed response
  model.basis.columns =
      sys->solve_many(b, tol, nullptr, 256e6, [&](Eigen::Index done) { solves.update(double(done)); });
  model.basis.prescribed_response = sys->solve(sys->prescribed_rhs, tol);
  solves.finish();
  if (!model.basis.prescribed_response.allFinite())
    throw Error("organ.displaced: the response to the prescribed displacement is not finite (a double overflowed)");
  if (!model.basis.columns.allFinite())
    throw Error("organ: the deformation basis is not finite (a double overflowed in the solve)");
  model.timings.basis_seconds = seconds_since(t0);
  model.lu.rcond = 1.0;  // no factorisation: GMRES convergence is the conditioning check
  model.compressed = std::move(sys);
}

// ---- hashing and cache IO ---------------------------------------------------------------------

struct Hasher : Fnv1a {
  template <class M>
  void matrix(const M& m) {
    pod(static_cast<std::int64_t>(m.rows()));
    pod(static_cast<std::int64_t>(m.cols()));
    bytes(m.data(), sizeof(typename M::Scalar) * m.size());
  }
  void string(const std::string& s) {
    pod(s.size());
    bytes(s.data(), s.size());
  }
};

template <class T>
void write_pod(std::ostream& o, const T& v) { o.write(reinterpret_cast<const char*>(&v), sizeof(v)); }
template <class T>
bool read_pod(std::istream& i, T& v) { return static_cast<bool>(i.read(reinterpret_cast<char*>(&v), sizeof(v))); }

constexpr char kMagic[8] = {'O', 'B', 'E', 'M', 'C', 'A', 'C', 'H'};

constexpr double kMaxCachedSeconds = 1e9;  // s: a precompute phase of 30 years is a corrupt field

/// FILE.tmp.<pid>.<counter>.<random>: unique per write across threads and processes.
std::filesystem::path temporary_path(const std::filesystem::path& file) {
  static std::atomic<unsigned long> counter{0};
  unsigned long long random =
      static_cast<unsigned long long>(std::chrono::steady_clock::now().time_since_epoch().count());
  try {
    std::random_device device;
    random ^= (static_cast<unsigned long long>(device()) << 32) ^ device();
  } catch (const std::exception&) {  // no entropy source: pid, counter and clock still make the name unique
  }
  char suffix[96];
  std::snprintf(suffix, sizeof suffix, ".tmp.%ld.%lu.%016llx", static_cast<long>(::getpid()), counter++, random);
  return file.string() + suffix;
}

}  // namespace

void apply_basis(const DeformationBasis& basis, double traction_scale, const BasisLoad& load, Eigen::VectorXd& x) {
  x = basis.prescribed_response;
  const double s = 1.0 / traction_scale;
  if (basis.compressed) {
    BasisTerms terms;
    for (size_t j = 0; j < load.columns.size(); ++j) terms.emplace_back(load.columns[j], load.values[j] * s);
    basis.compressed->add(terms, {}, x);
    return;
  }
  for (size_t j = 0; j < load.columns.size(); ++j) x.noalias() += (load.values[j] * s) * basis.columns.col(load.columns[j]);
}

const double* compressed_basis_rows(const DeformationBasis& basis, int column, int block, double* buf) {
  const Eigen::Vector3d e = basis.compressed->entries(column, block);
  buf[0] = e[0], buf[1] = e[1], buf[2] = e[2];
  return buf;
}

void add_vertex_load(const DeformationBasis& basis, int v, const Eigen::Vector3d& t, double f, BasisTerms& terms,
                     Eigen::VectorXd& x) {
  for (int q = basis.vertex_node_offset[v]; q < basis.vertex_node_offset[v + 1]; ++q) {
    const int c0 = basis.node_column[basis.vertex_nodes[q]];
    for (int d = 0; d < 3; ++d) {
      if (t[d] == 0.0) continue;
      if (basis.compressed) terms.emplace_back(c0 + d, t[d] * f);
      else x.noalias() += (t[d] * f) * basis.columns.col(c0 + d);
    }
  }
}

namespace {
using RowRanges = std::vector<std::pair<Eigen::Index, Eigen::Index>>;

// Dense: the eight-column kernel on `columns` (double or float), reading them by index (no pointer array per call).
template <typename Matrix>
inline __attribute__((always_inline)) void add_dense_columns(const Matrix& columns, const BasisTerms& terms,
                                                             const RowRanges& ranges, Eigen::VectorXd& x) {
  const auto term = [&](std::size_t j) { return std::pair(columns.col(terms[j].first).data(), terms[j].second); };
  if (ranges.empty()) {
    detail::add_scaled_columns_of(terms.size(), term, {{0, x.size()}}, x.data());
  } else {
    detail::add_scaled_columns_of(terms.size(), term, ranges, x.data());
  }
}

// The float copy's kernel compiled for AVX2 too, picked once by the CPU (no FMA: the same roundings, so the same
// bits): SSE2 widens two floats per instruction, which makes the update compute bound (BM_SurfaceUpdateSingle/1000
// 7.9 ms with SSE2, 5.6 ms with AVX2, double 10.1 ms).
__attribute__((target("avx2"))) void add_single_avx2(const Eigen::MatrixXf& columns, const BasisTerms& terms,
                                                     const RowRanges& ranges, Eigen::VectorXd& x) {
  add_dense_columns(columns, terms, ranges, x);
}
using AddSingleFn = void (*)(const Eigen::MatrixXf&, const BasisTerms&, const RowRanges&, Eigen::VectorXd&);
AddSingleFn add_single_kernel() {  // a function-local static: set on first use, whatever the initialisation order
  static const AddSingleFn kernel = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") ? &add_single_avx2 : &add_dense_columns<Eigen::MatrixXf>;
  }();
  return kernel;
}
}  // namespace

void add_basis_columns(const DeformationBasis& basis, const BasisTerms& terms, const RowRanges& ranges,
                       Eigen::VectorXd& x, bool full_surface) {
  if (basis.compressed) basis.compressed->add(terms, ranges, x);
  else if (full_surface && basis.single_columns.size()) add_single_kernel()(basis.single_columns, terms, ranges, x);
  else add_dense_columns(basis.columns, terms, ranges, x);
}

bool vertex_loadable(const OrganModel& model, int v) {
  if (v < 0 || v >= model.layout.vertex_count || model.layout.free_index[v] < 0) return false;
  const auto& off = model.basis.vertex_node_offset;
  return static_cast<int>(off.size()) == model.layout.vertex_count + 1 && off[v + 1] > off[v];
}

namespace {

// Row ranges [first, second) of the displacement unknowns of sorted vertices (consecutive unknowns merged).
std::vector<std::pair<int, int>> unknown_rows(const OrganModel& model, const std::vector<int>& vertices) {
  std::vector<int> starts;
  for (int v : vertices)
    if (model.layout.free_index[v] >= 0) starts.push_back(3 * model.layout.free_index[v]);
  std::sort(starts.begin(), starts.end());
  std::vector<std::pair<int, int>> rows;
  for (int r : starts) {
    if (!rows.empty() && rows.back().second == r) rows.back().second += 3;
    else rows.emplace_back(r, r + 3);
  }
  return rows;
}

// The triangles with a loadable corner, their vertices and the rest (needs the layout and the load nodes).
ReachableRegion make_reachable_region(const OrganModel& model) {
  ReachableRegion r;
  const Triangles& tri = model.spec.mesh.triangles;
  const int nv = model.layout.vertex_count;
  r.triangles.assign(static_cast<size_t>(tri.rows()), 0);
  std::vector<char> in(static_cast<size_t>(nv), 0);
  for (Eigen::Index f = 0; f < tri.rows(); ++f) {
    for (int k = 0; k < 3; ++k) r.triangles[f] |= vertex_loadable(model, tri(f, k)) ? 1 : 0;
    if (r.triangles[f])
      for (int k = 0; k < 3; ++k) in[tri(f, k)] = 1;
  }
  for (int v = 0; v < nv; ++v) (in[v] ? r.vertices : r.far_vertices).push_back(v);
  r.rows = unknown_rows(model, r.vertices);
  r.far_rows = unknown_rows(model, r.far_vertices);
  return r;
}

}  // namespace

std::uint64_t organ_model_key(const OrganModelSpec& spec) {
  Hasher h;
  h.pod(kFormatVersion);
  h.matrix(spec.mesh.vertices);
  h.matrix(spec.mesh.triangles);
  h.pod(spec.material.shear_modulus);
  h.pod(spec.material.poisson_ratio);
  h.pod(spec.bc.fixed.size());
  h.bytes(spec.bc.fixed.data(), spec.bc.fixed.size());
  h.matrix(spec.bc.displacement);
  h.pod(spec.loads.size());
  for (const SurfaceLoad& l : spec.loads) {
    h.string(l.name);
    h.matrix(l.traction);
    h.matrix(l.pressure);
  }
  h.pod(spec.loadable.size());
  h.bytes(spec.loadable.data(), spec.loadable.size());
  const QuadratureOptions& q = spec.options.quadrature;
  h.pod(q.near_order);
  h.pod(q.far_order);
  h.pod(q.far_ratio);
  h.pod(q.subdivide_ratio);
  h.pod(q.max_depth);
  h.pod(q.singular_order);
  h.pod(q.lump_ratio.value_or(0.0));  // unset hashes as the 0 that meant "never", so keys stay what they were
  h.pod(spec.options.feature_angle_deg);
  // Only a compressed model hashes its solver, so that dense keys (and their cache files) stay what they were.
  if (resolved_solver(spec.options, static_cast<int>(spec.mesh.vertices.rows())) == BemSolver::compressed) {
    h.string("compressed");
    h.pod(spec.options.tolerance);
  }
  // Likewise a compressed basis (its blocks are stored instead of the columns).
  if (resolved_basis(spec.options, static_cast<int>(spec.mesh.vertices.rows())) == BasisStorage::compressed) {
    h.string("compressed basis");
    h.pod(resolved_basis_tolerance(spec.options));
  }
  return h.h;
}

PrecomputeEstimate estimate_organ_model(const OrganModelSpec& spec) {
  validate_spec(spec);
  const BemLayout layout = make_bem_layout(spec.mesh, spec.bc, spec.options.feature_angle_deg);
  DeformationBasis basis;
  CornerColumns cols;
  make_load_nodes(spec, layout, basis, cols);
  return estimate_precompute(layout.size(), basis.column_count(), assembly_threads(spec.options));
}

BemSolver resolved_solver(const ModelOptions& options, int vertex_count) {
  if (options.solver != BemSolver::automatic) return options.solver;
  return vertex_count >= kCompressedCrossoverVertices ? BemSolver::compressed : BemSolver::dense;
}

double resolved_basis_tolerance(const ModelOptions& options) {
  return options.basis_tolerance.value_or(options.tolerance);
}

BasisStorage resolved_basis(const ModelOptions& options, int vertex_count) {
  if (options.basis != BasisStorage::automatic) return options.basis;
  return resolved_solver(options, vertex_count) == BemSolver::compressed || vertex_count >= kCompressedBasisVertices
             ? BasisStorage::compressed
             : BasisStorage::dense;
}

namespace {
// The point of each basis column: its load node's vertex (m).
std::vector<Eigen::Vector3d> column_points(const OrganModel& model) {
  const DeformationBasis& b = model.basis;
  std::vector<Eigen::Vector3d> out(static_cast<size_t>(b.column_count()), Eigen::Vector3d::Zero());
  for (size_t node = 0; node < b.node_vertex.size(); ++node) {
    const Eigen::Vector3d p = model.spec.mesh.vertices.row(b.node_vertex[node]).transpose();
    for (int k = 0; k < 3; ++k) out[b.node_column[node] + k] = p;
    if (b.node_pressure_column[node] >= 0) out[b.node_pressure_column[node]] = p;
  }
  return out;
}

// bem.basis resolved to compressed: the dense columns become a CompressedBasis at the basis tolerance and are freed (the
// phase "basis compression"; its time counts as basis time).
void compress_model_basis(OrganModel& model, const ProgressCallback* progress) {
  const OrganModelSpec& spec = model.spec;
  if (resolved_basis(spec.options, static_cast<int>(spec.mesh.vertices.rows())) != BasisStorage::compressed) return;
  const auto t0 = std::chrono::steady_clock::now();
  detail::PhaseProgress phase(progress, "basis compression", 1.0, "steps");
  std::vector<Eigen::Vector3d> rows;
  rows.reserve(model.layout.points.size());
  for (const CollocationPoint& p : model.layout.points) rows.push_back(p.position);
  CompressedBasisOptions o;
  o.tolerance = resolved_basis_tolerance(spec.options);
  o.threads = assembly_threads(spec.options);
  const Eigen::Index m = model.basis.columns.cols();
  model.basis.compressed =
      std::make_shared<const CompressedBasis>(compress_basis(model.basis.columns, rows, column_points(model), o));
  model.basis.columns.resize(0, m);
  phase.finish();
  model.timings.basis_seconds += seconds_since(t0);
}

// The float copy of a dense basis' columns when bem.surface_precision asks for it (built and cached models alike).
void make_single_columns(OrganModel& model) {
  if (model.spec.options.surface_precision == SurfacePrecision::single_precision && !model.basis.compressed)
    model.basis.single_columns = model.basis.columns.cast<float>();
}

// What a built and a cached model both derive from the spec alone (model.spec set): scales, layout, load nodes, the
// vertex areas and the reachable region; the one place they are made.
void fill_skeleton(OrganModel& model, CornerColumns& cols) {
  const OrganModelSpec& spec = model.spec;
  model.length_scale = length_scale_of(spec.mesh);
  model.traction_scale = spec.material.shear_modulus;
  model.layout = make_bem_layout(spec.mesh, spec.bc, spec.options.feature_angle_deg);
  make_load_nodes(spec, model.layout, model.basis, cols);
  model.vertex_areas = vertex_hat_areas(spec.mesh);
  model.reachable = make_reachable_region(model);
}
}  // namespace

std::shared_ptr<const OrganModel> build_organ_model(const OrganModelSpec& spec) {
  validate_spec(spec);
  auto model = std::make_shared<OrganModel>();
  model->spec = spec;
  model->spec.options.progress = nullptr;  // the caller's printer is not part of the model
  // The caller's callback for every phase, dropped after the first exception it throws.
  ProgressCallback guarded;
  if (spec.options.progress) {
    guarded = [&spec, failed = false](const Progress& p) mutable {
      if (failed) return;
      try {
        spec.options.progress(p);
      } catch (...) {
        failed = true;
      }
    };
  }
  model->key = organ_model_key(spec);
  CornerColumns cols;
  fill_skeleton(*model, cols);
  // A dense build refuses what the machine cannot hold instead of being killed half way (n^2 + 2 n columns doubles,
  // and n columns floats for bem.surface_precision: single).
  if (resolved_solver(spec.options, static_cast<int>(spec.mesh.vertices.rows())) == BemSolver::dense) {
    PrecomputeEstimate size;
    size.unknowns = model->layout.size();
    size.columns = model->basis.column_count();
    size.bytes = 8.0 * (double(size.unknowns) * size.unknowns + 2.0 * double(size.unknowns) * size.columns);
    if (spec.options.surface_precision == SurfacePrecision::single_precision)
      size.bytes += 4.0 * double(size.unknowns) * size.columns;  // the float copy of the columns
    if (const std::string why = precompute_memory_error(size, available_memory_bytes()); !why.empty())
      throw Error("organ: " + why);
  }

  auto t0 = std::chrono::steady_clock::now();
  const IntegrationRules rules = make_integration_rules(spec.options.quadrature, spec.material.poisson_ratio);
  const ScaledGeometry geo = make_scaled_geometry(spec.mesh, model->length_scale, rules);
  if (resolved_solver(spec.options, static_cast<int>(spec.mesh.vertices.rows())) == BemSolver::compressed) {
    build_compressed_basis(spec, geo, rules, cols, &guarded, *model);
    // Assembly: everything but the preconditioner and the solves (the geometry, the H-matrix, B).
    model->timings.assembly_seconds = seconds_since(t0) - model->timings.factor_seconds - model->timings.basis_seconds;
    compress_model_basis(*model, &guarded);
    make_single_columns(*model);
    return model;
  }
  const ProgressCallback* progress = &guarded;
  const int n = model->layout.size();
  detail::PhaseProgress assembly(progress, "assembly", double(model->layout.points.size()), "rows");
  AssembledSystem sys = assemble_system(geo, model->layout, scaled_displacement(spec, model->length_scale), rules, &cols,
                                        model->basis.column_count(), assembly_threads(spec.options), &assembly);
  assembly.finish();
  model->timings.assembly_seconds = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  // LAPACK reports nothing while it runs: the factorisation's and the basis solves' done part is the elapsed time at
  // the LU rate the estimate measured (the solves are level-3 BLAS too: 2 n^2 flops per column), held below 99 %.
  const double gflops = assembly.active() ? estimate_precompute(n, 0, assembly_threads(spec.options)).gflops : 0.0;
  {
    detail::PhaseProgress factor(progress, "factorisation", 2.0 / 3.0 * double(n) * n * n / 1e9, "GFLOP", true);
    factor.estimate_with_rate(gflops);
    model->lu = dense_lu_factor(std::move(sys.at), /*transposed=*/true);
    check_conditioning(model->lu);
    factor.finish();
  }
  model->timings.factor_seconds = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  transpose_into(sys.bt, model->basis.columns, assembly_threads(spec.options));
  sys.bt.resize(0, 0);
  detail::PhaseProgress solves(progress, "basis", double(model->basis.columns.cols()), "columns", true);
  solves.estimate_with_rate(gflops * 1e9 / (2.0 * double(n) * n));
  dense_lu_solve(model->lu, model->basis.columns);
  Eigen::MatrixXd pr = sys.prescribed_rhs;
  dense_lu_solve(model->lu, pr);
  solves.finish();
  model->basis.prescribed_response = pr.col(0);
  if (!model->basis.prescribed_response.allFinite())
    throw Error("organ.displaced: the response to the prescribed displacement is not finite (a double overflowed)");
  if (!model->basis.columns.allFinite())
    throw Error("organ: the deformation basis is not finite (a double overflowed in the solve)");
  model->timings.basis_seconds = seconds_since(t0);
  compress_model_basis(*model, progress);
  make_single_columns(*model);
  return model;
}

BasisLoad basis_load(const OrganModel& model, const SurfaceLoad& load) {
  const SurfaceMesh& mesh = model.spec.mesh;
  const int nf = static_cast<int>(mesh.triangles.rows());
  if ((load.traction.rows() && load.traction.rows() != nf) || (load.pressure.size() && load.pressure.size() != nf))
    throw Error("load '" + load.name + "': size does not match the model's " + std::to_string(nf) + " triangles");
  const DeformationBasis& b = model.basis;
  const int nodes = static_cast<int>(b.node_vertex.size());
  std::vector<double> value(4 * static_cast<size_t>(nodes), 0.0);
  std::vector<char> seen(nodes, 0);
  double v[4];
  for (int t = 0; t < nf; ++t) {
    load_value(load, t, v);
    const bool loaded = v[0] != 0.0 || v[1] != 0.0 || v[2] != 0.0 || v[3] != 0.0;
    for (int k = 0; k < 3; ++k) {
      const int c = 3 * t + k;
      if (model.layout.corner_node[c] >= 0) continue;  // fixed corner: traction unknown, load has no effect
      const int node = b.corner_node[c];
      if (node < 0) {
        if (loaded)
          throw Error("load '" + load.name + "': acts on vertex " + std::to_string(mesh.triangles(t, k)) +
                      ", which is not loadable in this model (add it to organ.loadable)");
        continue;
      }
      if (!seen[node]) {
        seen[node] = 1;
        std::memcpy(&value[4 * node], v, sizeof(v));
      } else if (std::memcmp(&value[4 * node], v, sizeof(v)) != 0) {
        throw Error("load '" + load.name + "': changes between the triangles around vertex " +
                    std::to_string(b.node_vertex[node]) +
                    "; build the model with this load case in its spec so that its border gets own load nodes");
      }
      if (v[3] != 0.0 && b.node_pressure_column[node] < 0)
        throw Error("load '" + load.name + "': pressure at vertex " + std::to_string(b.node_vertex[node]) +
                    " has no pressure column; build the model with this load case in its spec");
    }
  }
  BasisLoad out;
  for (int node = 0; node < nodes; ++node) {
    for (int k = 0; k < 3; ++k)
      if (value[4 * node + k] != 0.0) {
        out.columns.push_back(b.node_column[node] + k);
        out.values.push_back(value[4 * node + k]);
      }
    if (value[4 * node + 3] != 0.0) {
      out.columns.push_back(b.node_pressure_column[node]);
      out.values.push_back(value[4 * node + 3]);
    }
  }
  return out;
}

StaticSolution expand_solution(const OrganModel& model, const Eigen::VectorXd& x, const SurfaceLoad& load) {
  const SurfaceMesh& mesh = model.spec.mesh;
  const BemLayout& lay = model.layout;
  const int nv = static_cast<int>(mesh.vertices.rows());
  const int nf = static_cast<int>(mesh.triangles.rows());
  const double L = model.length_scale, G = model.traction_scale;
  StaticSolution s;
  s.name = load.name;
  s.displacement.setZero(nv, 3);
  for (int v = 0; v < nv; ++v) {
    const int fi = lay.free_index[v];
    if (fi >= 0) {
      s.displacement.row(v) = L * x.segment<3>(3 * fi).transpose();
    } else if (model.spec.bc.displacement.rows()) {
      s.displacement.row(v) = model.spec.bc.displacement.row(v);
    }
  }
  const Eigen::Matrix<double, Eigen::Dynamic, 3> known =
      (load.traction.rows() || load.pressure.size()) ? load_traction(mesh, load)
                                                     : Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(nf, 3);
  const Eigen::VectorXd area = triangle_areas(mesh);
  s.traction.setZero(nv, 3);
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(nv);
  for (int t = 0; t < nf; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles(t, k);
      const int node = lay.corner_node[3 * t + k];
      Eigen::Vector3d tc;
      if (node >= 0) {
        tc = G * x.segment<3>(3 * (lay.free_count + node));
        s.reaction_force += area[t] / 3.0 * tc;
        s.reaction_magnitude += area[t] / 3.0 * tc.norm();
      } else {
        tc = known.row(t).transpose();
        s.applied_force += area[t] / 3.0 * tc;
        s.applied_magnitude += area[t] / 3.0 * tc.norm();
      }
      s.traction.row(v) += area[t] * tc.transpose();
      weight[v] += area[t];
    }
  }
  for (int v = 0; v < nv; ++v)
    if (weight[v] > 0.0) s.traction.row(v) /= weight[v];
  check_finite(s, load);
  return s;
}

StaticSolution solve_static_direct(const OrganModel& model, const SurfaceLoad& load) {
  const auto t0 = std::chrono::steady_clock::now();
  const SurfaceMesh& mesh = model.spec.mesh;
  const int nf = static_cast<int>(mesh.triangles.rows());
  if ((load.traction.rows() && load.traction.rows() != nf) || (load.pressure.size() && load.pressure.size() != nf))
    throw Error("load '" + load.name + "': size does not match the model's " + std::to_string(nf) + " triangles");
  const IntegrationRules rules =
      make_integration_rules(model.spec.options.quadrature, model.spec.material.poisson_ratio);
  const ScaledGeometry geo = make_scaled_geometry(mesh, model.length_scale, rules);
  Eigen::Matrix<double, Eigen::Dynamic, 3> t = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(nf, 3);
  if (load.traction.rows() || load.pressure.size()) t = load_traction(mesh, load) / model.traction_scale;
  Eigen::MatrixXd rhs = assemble_traction_rhs(geo, model.layout, t, rules, assembly_threads(model.spec.options));
  if (resolved_solver(model.spec.options, static_cast<int>(mesh.vertices.rows())) == BemSolver::compressed) {
    // A model from the cache holds no compressed system: it is compressed again (the basis is what the cache saves).
    std::shared_ptr<const CompressedSystem> sys = model.compressed;
    if (!sys) {
      CornerColumns cols;
      DeformationBasis nodes;
      make_load_nodes(model.spec, model.layout, nodes, cols);
      sys = compress_model_system(model.spec, model.layout, model.length_scale, geo, rules, cols);
    }
    rhs.col(0) = sys->solve(rhs.col(0), kGmresFraction * model.spec.options.tolerance);
  } else {
    dense_lu_solve(model.lu, rhs);
  }
  const Eigen::VectorXd x = rhs.col(0) + model.basis.prescribed_response;
  StaticSolution s = expand_solution(model, x, load);
  s.solve_seconds = seconds_since(t0);
  return s;
}

StaticSolution solve_static_by_basis(const OrganModel& model, const SurfaceLoad& load) {
  const auto t0 = std::chrono::steady_clock::now();
  const BasisLoad bl = basis_load(model, load);
  Eigen::VectorXd x;
  apply_basis(model.basis, model.traction_scale, bl, x);
  StaticSolution s = expand_solution(model, x, load);
  s.solve_seconds = seconds_since(t0);
  return s;
}

StaticSolution solve_static_full(const OrganModelSpec& spec, const SurfaceLoad& load) {
  const auto t0 = std::chrono::steady_clock::now();
  OrganModelSpec bare = spec;
  bare.loads.clear();
  bare.loadable.assign(spec.mesh.vertices.rows(), 0);  // no basis columns
  const auto model = build_organ_model(bare);
  StaticSolution s = solve_static_direct(*model, load);
  s.solve_seconds = seconds_since(t0);
  return s;
}

void save_organ_model(const OrganModel& model, const std::filesystem::path& file) {
  namespace fs = std::filesystem;
  // A temporary name of its own per write (pid, counter, random), so that concurrent writers never share one; the
  // rename replaces the cache atomically, and any failure removes the temporary.
  const fs::path tmp = temporary_path(file);
  struct RemoveOnFailure {
    const fs::path& path;
    bool armed = true;
    ~RemoveOnFailure() {
      std::error_code ignored;
      if (armed) fs::remove(path, ignored);
    }
  } cleanup{tmp};
  {
    errno = 0;
    std::ofstream o(tmp, std::ios::binary | std::ios::trunc);
    if (!o)
      throw Error(file.string() + ": cannot write the model cache: cannot create a temporary file next to it (" +
                  std::string(errno ? std::strerror(errno) : "unknown error") + ")");
    Hasher check;
    o.write(kMagic, sizeof(kMagic));
    write_pod(o, kFormatVersion);
    write_pod(o, model.key);
    // A compressed model stores its basis only (lu_n = 0): its factors are not an n x n matrix.
    const std::int64_t n = model.layout.size(), m = model.basis.column_count(), lu_n = model.lu.lu.rows();
    write_pod(o, n);
    write_pod(o, m);
    write_pod(o, model.lu.rcond);
    write_pod(o, model.timings.assembly_seconds);
    write_pod(o, model.timings.factor_seconds);
    write_pod(o, model.timings.basis_seconds);
    auto payload = [&](const void* p, size_t bytes) {
      o.write(static_cast<const char*>(p), static_cast<std::streamsize>(bytes));
      check.bytes(p, bytes);
    };
    payload(model.lu.lu.data(), sizeof(double) * lu_n * lu_n);
    payload(model.lu.pivots.data(), sizeof(int) * lu_n);
    if (const CompressedBasis* cb = model.basis.compressed.get()) {
      // A compressed basis: its structure (count, then the integers of CompressedBasis::structure), then each
      // block's entries (dense, or u then vt).
      const std::vector<std::int64_t> st = cb->structure();
      const std::int64_t count = static_cast<std::int64_t>(st.size());
      payload(&count, sizeof(count));
      payload(st.data(), sizeof(std::int64_t) * st.size());
      for (const BasisBlock& b : cb->blocks) {
        payload(b.dense.data(), sizeof(double) * b.dense.size());
        payload(b.vt.data(), sizeof(double) * b.vt.size());
      }
      for (const RowBasis& r : cb->row_bases) payload(r.q.data(), sizeof(double) * r.q.size());
    } else {
      payload(model.basis.columns.data(), sizeof(double) * n * m);
    }
    payload(model.basis.prescribed_response.data(), sizeof(double) * n);
    write_pod(o, check.h);
    o.close();
    if (!o) throw Error(file.string() + ": cannot write the model cache: writing the temporary file failed (disk full?)");
  }
  std::error_code ec;
  fs::rename(tmp, file, ec);  // onto a directory: fails (EISDIR) after the write, and the temporary is removed
  if (ec)
    throw Error(file.string() + ": cannot write the model cache: cannot move the temporary file into place (" +
                ec.message() + ")");
  cleanup.armed = false;
}

std::shared_ptr<const OrganModel> load_organ_model(const OrganModelSpec& spec, const std::filesystem::path& file,
                                                   std::string* why) {
  auto fail = [&](const std::string& reason) -> std::shared_ptr<const OrganModel> {
    if (why) *why = reason;
    return nullptr;
  };
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) return fail("the cache path is a directory");
  std::ifstream in(file, std::ios::binary);
  if (!in) return fail("no cache file");
  char magic[8];
  if (!in.read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0) return fail("not an OrganBEM cache file");
  std::uint32_t version = 0;
  std::uint64_t key = 0;
  if (!read_pod(in, version) || version != kFormatVersion) return fail("cache format version differs");
  validate_spec(spec);
  if (!read_pod(in, key) || key != organ_model_key(spec)) return fail("stale cache (the scene or mesh changed)");
  auto model = std::make_shared<OrganModel>();
  model->spec = spec;
  model->key = key;
  CornerColumns cols;
  fill_skeleton(*model, cols);
  std::int64_t n = 0, m = 0;
  if (!read_pod(in, n) || !read_pod(in, m) || n != model->layout.size() || m != model->basis.column_count())
    return fail("corrupt cache (sizes do not match)");
  model->lu.transposed = true;  // build_organ_model always factors A^T
  // Header fields are outside the checksum: each must be what build_organ_model could have written.
  const struct {
    const char* name;
    double* value;
    double lo, hi;
  } header[] = {{"rcond", &model->lu.rcond, kMinRcond, 1.0},
                {"assembly_seconds", &model->timings.assembly_seconds, 0.0, kMaxCachedSeconds},
                {"factor_seconds", &model->timings.factor_seconds, 0.0, kMaxCachedSeconds},
                {"basis_seconds", &model->timings.basis_seconds, 0.0, kMaxCachedSeconds}};
  for (const auto& field : header) {
    if (!read_pod(in, *field.value)) return fail("corrupt cache (checksum mismatch or truncated)");
    if (!(*field.value >= field.lo && *field.value <= field.hi))
      return fail(std::string("corrupt cache (header field ") + field.name + " is " + num(*field.value) +
                  ", out of range)");
  }
  const bool compressed =
      resolved_solver(spec.options, static_cast<int>(spec.mesh.vertices.rows())) == BemSolver::compressed;
  const std::int64_t lu_n = compressed ? 0 : n;
  const bool compressed_basis =
      resolved_basis(spec.options, static_cast<int>(spec.mesh.vertices.rows())) == BasisStorage::compressed;
  model->lu.lu.resize(lu_n, lu_n);
  model->lu.pivots.resize(lu_n);
  model->basis.columns.resize(compressed_basis ? 0 : n, m);
  model->basis.prescribed_response.resize(n);
  Hasher check;
  auto payload = [&](void* p, size_t bytes) {
    in.read(static_cast<char*>(p), static_cast<std::streamsize>(bytes));
    check.bytes(p, bytes);
  };
  payload(model->lu.lu.data(), sizeof(double) * lu_n * lu_n);
  payload(model->lu.pivots.data(), sizeof(int) * lu_n);
  std::shared_ptr<CompressedBasis> cb;
  if (compressed_basis) {
    std::int64_t count = 0;
    payload(&count, sizeof(count));
    // The structure must fit in what is left of the file before anything is allocated for it.
    std::error_code size_error;
    const std::uintmax_t file_bytes = std::filesystem::file_size(file, size_error);
    const std::streamoff at = in.tellg();
    if (!in || size_error || at < 0 || count < 3 ||
        static_cast<std::uintmax_t>(count) > (file_bytes - static_cast<std::uintmax_t>(at)) / sizeof(std::int64_t))
      return fail("corrupt cache (checksum mismatch or truncated)");
    std::vector<std::int64_t> st(static_cast<size_t>(count));
    payload(st.data(), sizeof(std::int64_t) * st.size());
    cb = std::make_shared<CompressedBasis>();
    std::string bad;
    if (!in || !CompressedBasis::from_structure(st, static_cast<int>(n), static_cast<int>(m), *cb, &bad))
      return fail("corrupt cache (compressed basis: " + (in ? bad : std::string("truncated")) + ")");
    for (BasisBlock& b : cb->blocks) {
      payload(b.dense.data(), sizeof(double) * b.dense.size());
      payload(b.vt.data(), sizeof(double) * b.vt.size());
      if (!in) break;
    }
    for (RowBasis& r : cb->row_bases)
      if (in) payload(r.q.data(), sizeof(double) * r.q.size());
  } else {
    payload(model->basis.columns.data(), sizeof(double) * n * m);
  }
  payload(model->basis.prescribed_response.data(), sizeof(double) * n);
  std::uint64_t stored = 0;
  if (!in || !read_pod(in, stored) || stored != check.h) return fail("corrupt cache (checksum mismatch or truncated)");
  if (in.peek() != std::char_traits<char>::eof()) return fail("corrupt cache (trailing bytes)");
  for (int p : model->lu.pivots)
    if (p < 1 || p > n) return fail("corrupt cache (pivot out of range)");
  bool finite = model->lu.lu.allFinite() && model->basis.columns.allFinite() &&
                model->basis.prescribed_response.allFinite();
  if (cb) {
    for (const BasisBlock& blk : cb->blocks) finite = finite && blk.dense.allFinite() && blk.vt.allFinite();
    for (const RowBasis& r : cb->row_bases) finite = finite && r.q.allFinite();
  }
  if (!finite) return fail("corrupt cache (NaN or infinity in the factors or the basis)");
  model->basis.compressed = std::move(cb);
  make_single_columns(*model);
  model->timings.from_cache = true;
  return model;
}

std::shared_ptr<const OrganModel> load_or_build_organ_model(const OrganModelSpec& spec,
                                                            const std::filesystem::path& file, std::string* note,
                                                            std::string* warning) {
  std::string why;
  if (auto model = load_organ_model(spec, file, &why)) {
    if (note) *note = "loaded from cache " + file.string();
    return model;
  }
  auto model = build_organ_model(spec);
  try {
    save_organ_model(*model, file);
    if (note) *note = "built (" + why + "), cache written to " + file.string();
  } catch (const Error& e) {  // a cache is an optimisation: the model is good without it
    if (note) *note = "built (" + why + "), cache not written: " + e.what();
    if (warning) *warning = e.what();
  }
  return model;
}

}  // namespace organbem
