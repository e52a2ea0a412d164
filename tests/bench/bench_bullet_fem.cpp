// Hertz indentation: OrganBEM against Bullet's own FEM (btDeformableMultiBodyDynamicsWorld with linear-elastic tets,
// Bullet 3.24 as packaged by Debian), in one binary. Built with the project, run by hand (not a ctest test):
//   ./build/tests/bench/organbem_bench_fem [--benchmark_min_time=2] [--benchmark_filter=OrganBem]
// One benchmark iteration is ONE time step, stepSimulation(dt, 0) (a single substep), with the sphere held at full
// depth; a side-by-side table (force errors against Hertz, median step times) is printed after the benchmarks.
// ORGANBEM_BENCH_VERBOSE=1 prints the Bullet FEM forces along the ramp.
//
// Problem (scenes/hertz_indentation.yaml): a rigid frictionless sphere, R = 10 mm, pressed into the top of a block
// x, y in +-100 mm, z 100 mm deep, bottom face fixed, G = 10 kPa, nu = 0.45 (E = 29 kPa), no gravity on the block.
// The sphere starts touching the top at the centre, goes down at 1 mm/s for 1 s (d = t mm) and is then held at
// d = 1 mm (0.2 s before the timed steps, then during them). Both methods step with the scene's dt = 5 ms.
// Hertz: F = (4/3) E / (1 - nu^2) sqrt(R) d^1.5 = 0.15332 N at d = 1 mm (contact radius sqrt(R d) = 3.16 mm).
//
// BM_OrganBemHertz: the shipped scene through organbem::load_scene (graded surface mesh scenes/meshes/hertz_block.obj,
// 2018 vertices, 0.4 mm cells over the contact; basis over the vertices within 6 mm of the contact point; the scene's
// restoring settings), its sphere as a kinematic btRigidBody in a btDiscreteDynamicsWorld coupled by a BulletOrgan
// (what run_scene does), posed with BulletOrgan::set_pose before each step. Force: BulletOrgan::force(0).z. The model
// (dense LU + basis) is built once, outside the timing, and cached in the build folder (hertz_block.obemcache).
//
// BM_BulletFemHertz/n/h_um/L: the same block as a graded, conforming tet mesh made here (an "O-grid"):
//  - a core box [-s0, s0]^2 x [-s0, 0] under the contact point, n x n x n/2 cubes of edge h (s0 = n h / 2);
//  - L shells around it, each the core's outer surface (bottom + 4 sides) scaled about the contact point by
//    r = (100 mm / s0)^(1/L) per shell, so cells grow geometrically with the distance rho from the contact (tangential
//    size h rho / s0, radial (r - 1) rho); the last shell is the block's boundary;
//  - every hexahedron cut into 6 tets (Kuhn split along the +x, +y, +z / outward edge orientation, so shared faces
//    get the same diagonal); the build checks conformity (unshared triangles lie on the boundary) and the volume.
//  Cases: n = 6, h = 0.75 mm with L = 10 (1406 nodes, 7128 tets, r = 1.46) and L = 24 (3100 nodes, 16200 tets,
//  r = 1.17): same contact resolution, coarse and fine radial grading.
//  Bullet settings: lumped masses (rho = 1000 kg/m^3), bottom nodes mass 0 (fixed); btDeformableLinearElasticityForce
//  with Lamé parameters mu = G = 10 kPa, lambda = 2 G nu / (1 - 2 nu) = 90 kPa and its default Rayleigh damping
//  (alpha = 0.01 1/s, beta = 0.01 s); setImplicit(true) (backward Euler, Bullet's single Newton step, CG with
//  mass preconditioner, at most 300 iterations, relative tolerance float epsilon) with setUseProjection(true)
//  (3.24 does not build its KKT preconditioner in implicit mode: with Lagrange-multiplier contacts nothing moves).
//  Contact: nodes against the sphere through Bullet's sparse SDF (fCollision::SDF_RD | SDF_RDN), SDF voxel 0.1 mm
//  instead of the world's default 5 mm (a 0.3 mm error on this sphere), soft-body collision margin 2 um, friction 0,
//  split-impulse penetration correction with deformable erp 0.3 (Bullet's VolumetricDeformable example), sleeping off.
//  The Bullet world is translated so that the contact point is its origin: Bullet computes each tet's corotation from
//  absolute float coordinates, which cancel catastrophically for 0.75 mm tets 0.1 m from the origin (the body then
//  explodes in a few steps). Bullet's "linear elasticity" is corotated (P = 2 mu eps + lambda tr(eps) I with
//  eps = sym(R^T F) - I).
//  Force: Bullet keeps no contact force for kinematic bodies, so the force is the support reaction: Bullet's own
//  elastic nodal forces (addScaledElasticForce at the current positions) summed over the fixed bottom nodes; the
//  reported value is the median over all held steps (hold + timed), with the range in the notes. "equil" is
//  |sum of f_z over the free nodes not within 20 um of the sphere| / support, median over the held steps (inertia,
//  damping and unbalanced forces; 0 in a static state).
//  Reference on the same mesh: static small-strain linear FE in double precision with an exact frictionless
//  active set (static_fe_hertz): it separates the mesh's error from Bullet's (dynamics, solver, contact handling).
//
// Counters: nodes/tets (Bullet) or surface_vertices/basis_columns (OrganBEM), force_N (held, 1 mm), hertz_N,
// force_rel_error = force_N / hertz_N - 1, static_fe_rel_error, equilibrium; Time = mean wall time per step.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <benchmark/benchmark.h>

#include <btBulletDynamicsCommon.h>
#include <BulletSoftBody/btDeformableBodySolver.h>
#include <BulletSoftBody/btDeformableLinearElasticityForce.h>
#include <BulletSoftBody/btDeformableMultiBodyConstraintSolver.h>
#include <BulletSoftBody/btDeformableMultiBodyDynamicsWorld.h>
#include <BulletSoftBody/btSoftBody.h>
#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>

#include "organbem/bullet_organ.hpp"
#include "organbem/scene.hpp"

namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

// --- the problem ------------------------------------------------------------------------------------------------
constexpr double kRadius = 0.01;      // sphere (m)
constexpr double kDepth = 1.0e-3;     // final indentation (m)
constexpr double kHalf = 0.1;         // block half-width = depth (m)
constexpr double kTop = 0.1;          // top face z in the scene (m)
constexpr double kFemTop = 0.0;       // top face z in the Bullet FEM world (see BulletFem)
constexpr double kG = 1.0e4;          // shear modulus (Pa)
constexpr double kNu = 0.45;
constexpr double kDt = 0.005;         // time step (s)
constexpr int kRampSteps = 200;       // d = t mm for t in [0, 1] s
constexpr int kHoldSteps = 40;        // then held (0.2 s) before the timed steps
constexpr double kDensity = 1000.0;   // kg/m^3

double hertz_force(double d) {
  const double e_star = 2.0 * kG * (1.0 + kNu) / (1.0 - kNu * kNu);
  return 4.0 / 3.0 * e_star * std::sqrt(kRadius) * std::pow(d, 1.5);
}
double depth_at(double t) { return kDepth * std::clamp(t, 0.0, 1.0); }
constexpr std::array<int, 4> kSampleSteps = {50, 100, 150, 200};  // d = 0.25, 0.5, 0.75, 1 mm

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// One line of the final table.
struct Row {
  std::string method, mesh;
  long nodes = 0, elements = 0;
  std::array<double, 4> ramp_force{};  // at kSampleSteps
  double force = 0, force_min = 0, force_max = 0, equilibrium = 0, median_step_ms = 0;
  long steps_timed = 0;
  std::string note;
  double static_force = 0;   // Bullet rows: the static linear FE solution on the same mesh
  char static_note[96] = "";
};
std::map<std::string, Row>& table() {
  static std::map<std::string, Row> rows;
  return rows;
}

double seconds_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// --- graded O-grid tet mesh of the block -------------------------------------------------------------------------
struct TetMesh {
  std::vector<Vector3d> x;                 // rest positions (world, m)
  std::vector<std::array<int, 4>> tets;    // positively oriented
  std::vector<char> fixed;                 // bottom face
  double ratio = 1.0;                      // shell growth factor
};

TetMesh graded_block(int n, double h, int layers) {
  if (n < 2 || n % 2 || layers < 1) throw std::invalid_argument("graded_block: n even >= 2, layers >= 1");
  const int nz = n / 2;
  const double s0 = 0.5 * n * h;
  TetMesh m;
  m.ratio = std::pow(kHalf / s0, 1.0 / layers);
  // Local frame: origin at the top centre, z up; the core is k = 0 (top) .. nz (bottom).
  auto core_id = [&](int i, int j, int k) { return (k * (n + 1) + j) * (n + 1) + i; };
  const int nc = (n + 1) * (n + 1) * (nz + 1);
  std::vector<Vector3d> local(static_cast<std::size_t>(nc));
  std::vector<int> surf(static_cast<std::size_t>(nc), -1);
  int ns = 0;
  for (int k = 0; k <= nz; ++k)
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        const int c = core_id(i, j, k);
        local[static_cast<std::size_t>(c)] = Vector3d(-s0 + i * h, -s0 + j * h, -k * h);
        if (i == 0 || i == n || j == 0 || j == n || k == nz) surf[static_cast<std::size_t>(c)] = ns++;
      }
  m.x = local;
  for (int l = 1; l <= layers; ++l) {
    const double scale = l == layers ? kHalf / s0 : std::pow(m.ratio, l);
    for (int c = 0; c < nc; ++c)
      if (surf[static_cast<std::size_t>(c)] >= 0) m.x.push_back(scale * local[static_cast<std::size_t>(c)]);
  }
  auto node = [&](int layer, int c) {
    return layer == 0 ? c : nc + (layer - 1) * ns + surf[static_cast<std::size_t>(c)];
  };
  // Kuhn split of a hexahedron given by corner(a, b, c), a, b, c in {0, 1}, whose edges all point from 0 to 1:
  // faces shared with a neighbour are cut along the same diagonal from both sides.
  auto add_hex = [&](const std::array<int, 8>& corner) {  // index a + 2 b + 4 c
    static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (const auto& p : perms) {
      std::array<int, 4> t{};
      int bits = 0;
      t[0] = corner[0];
      for (int s = 0; s < 3; ++s) {
        bits |= 1 << p[s];
        t[static_cast<std::size_t>(s + 1)] = corner[static_cast<std::size_t>(bits)];
      }
      const Vector3d &x0 = m.x[static_cast<std::size_t>(t[0])], &x1 = m.x[static_cast<std::size_t>(t[1])],
                     &x2 = m.x[static_cast<std::size_t>(t[2])], &x3 = m.x[static_cast<std::size_t>(t[3])];
      if ((x1 - x0).cross(x2 - x0).dot(x3 - x0) < 0) std::swap(t[2], t[3]);
      m.tets.push_back(t);
    }
  };
  // Core: axes +x, +y, +z (c = 0 is the lower layer k + 1).
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        std::array<int, 8> c{};
        for (int b = 0; b < 8; ++b) c[static_cast<std::size_t>(b)] = core_id(i + (b & 1), j + ((b >> 1) & 1), k + 1 - ((b >> 2) & 1));
        add_hex(c);
      }
  // Shells: every outer quad of the core (tangential axes along +x / +y / +z), swept outwards layer by layer.
  std::vector<std::array<int, 4>> quads;  // corner(a, b) at a + 2 b
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      quads.push_back({core_id(i, j, nz), core_id(i + 1, j, nz), core_id(i, j + 1, nz), core_id(i + 1, j + 1, nz)});
  for (int side : {0, n})
    for (int k = 0; k < nz; ++k)
      for (int t = 0; t < n; ++t) {
        quads.push_back({core_id(side, t, k + 1), core_id(side, t + 1, k + 1), core_id(side, t, k), core_id(side, t + 1, k)});
        quads.push_back({core_id(t, side, k + 1), core_id(t + 1, side, k + 1), core_id(t, side, k), core_id(t + 1, side, k)});
      }
  for (int l = 0; l < layers; ++l)
    for (const auto& q : quads) {
      std::array<int, 8> c{};
      for (int b = 0; b < 8; ++b) c[static_cast<std::size_t>(b)] = node(l + ((b >> 2) & 1), q[static_cast<std::size_t>(b & 3)]);
      add_hex(c);
    }
  // Checks: total volume, and every triangle used by one tet only lies on the block's boundary (conformity).
  double volume = 0;
  std::map<std::array<int, 3>, int> faces;
  for (const auto& t : m.tets) {
    const Vector3d &x0 = m.x[static_cast<std::size_t>(t[0])];
    volume += (m.x[static_cast<std::size_t>(t[1])] - x0).cross(m.x[static_cast<std::size_t>(t[2])] - x0)
                  .dot(m.x[static_cast<std::size_t>(t[3])] - x0) / 6.0;
    for (int f = 0; f < 4; ++f) {
      std::array<int, 3> key{t[static_cast<std::size_t>((f + 1) % 4)], t[static_cast<std::size_t>((f + 2) % 4)],
                             t[static_cast<std::size_t>((f + 3) % 4)]};
      std::sort(key.begin(), key.end());
      ++faces[key];
    }
  }
  const double tol = 1e-9;
  for (const auto& [key, count] : faces) {
    if (count > 2) throw std::logic_error("graded_block: a face shared by more than two tets");
    if (count == 2) continue;
    bool on_boundary = false;
    for (int axis = 0; axis < 3 && !on_boundary; ++axis)
      for (double plane : axis == 2 ? std::array<double, 2>{0.0, -kHalf} : std::array<double, 2>{-kHalf, kHalf}) {
        bool all = true;
        for (int v : key) all = all && std::abs(m.x[static_cast<std::size_t>(v)][axis] - plane) < tol;
        on_boundary = on_boundary || all;
      }
    if (!on_boundary) throw std::logic_error("graded_block: non-conforming (an interior face is used once)");
  }
  if (std::abs(volume - 4 * kHalf * kHalf * kHalf) > 1e-9) throw std::logic_error("graded_block: volume");
  m.fixed.resize(m.x.size());
  for (std::size_t v = 0; v < m.x.size(); ++v) {
    m.fixed[v] = std::abs(m.x[v].z() + kHalf) < tol;
    m.x[v].z() += kFemTop;
  }
  return m;
}

// --- the same tet mesh solved statically (reference for the Bullet FEM) --------------------------------------------
// Small-strain linear elasticity on the same tets in double precision (Eigen sparse LDLT), the sphere at depth d held
// by a frictionless Signorini active set: a top node within 6 mm of the axis is active when its linearised gap
// |X - c| - R + n.u (n = (X - c) / |X - c|) would be negative, and is released when its contact force pulls;
// the active constraints n.u = R - |X - c| are imposed by a penalty 1e8 times the largest stiffness diagonal.
// This is the converged answer of the Bullet model (without its corotation), so Bullet's error splits into the mesh
// error (this row) and the rest (time stepping, its Krylov solve, contact handling).
struct StaticFe {
  double force = 0;
  int contacts = 0, iterations = 0;
  double seconds = 0;
};

StaticFe static_fe_hertz(const TetMesh& m, double depth) {
  const auto start = std::chrono::steady_clock::now();
  const int nv = static_cast<int>(m.x.size());
  std::vector<int> dof(static_cast<std::size_t>(nv), -1);
  int ndof = 0;
  for (int v = 0; v < nv; ++v)
    if (!m.fixed[static_cast<std::size_t>(v)]) dof[static_cast<std::size_t>(v)] = 3 * ndof++;
  ndof *= 3;
  const double lambda = 2 * kG * kNu / (1 - 2 * kNu), mu = kG;
  std::vector<Eigen::Triplet<double>> trip;
  for (const auto& t : m.tets) {
    Eigen::Matrix3d dm;
    for (int c = 0; c < 3; ++c)
      dm.col(c) = m.x[static_cast<std::size_t>(t[static_cast<std::size_t>(c + 1)])] - m.x[static_cast<std::size_t>(t[0])];
    const double vol = dm.determinant() / 6.0;
    const Eigen::Matrix3d inv = dm.inverse();
    std::array<Vector3d, 4> g;
    for (int a = 0; a < 3; ++a) g[static_cast<std::size_t>(a + 1)] = inv.row(a).transpose();
    g[0] = -(g[1] + g[2] + g[3]);
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        const int da = dof[static_cast<std::size_t>(t[static_cast<std::size_t>(a)])],
                  db = dof[static_cast<std::size_t>(t[static_cast<std::size_t>(b)])];
        if (da < 0 || db < 0) continue;
        const Vector3d &ga = g[static_cast<std::size_t>(a)], &gb = g[static_cast<std::size_t>(b)];
        const Eigen::Matrix3d k = vol * (lambda * ga * gb.transpose() + mu * gb * ga.transpose() +
                                         mu * ga.dot(gb) * Eigen::Matrix3d::Identity());
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) trip.emplace_back(da + i, db + j, k(i, j));
      }
  }
  Eigen::SparseMatrix<double> K(ndof, ndof);
  K.setFromTriplets(trip.begin(), trip.end());
  const double penalty = 1e8 * K.diagonal().maxCoeff();
  const Vector3d centre(0, 0, kFemTop + kRadius - depth);
  std::vector<int> candidates;
  for (int v = 0; v < nv; ++v) {
    const Vector3d& x = m.x[static_cast<std::size_t>(v)];
    if (std::abs(x.z() - kFemTop) < 1e-12 && std::hypot(x.x(), x.y()) < 0.006) candidates.push_back(v);
  }
  std::vector<char> active(candidates.size(), 0);
  for (std::size_t c = 0; c < candidates.size(); ++c)
    active[c] = (m.x[static_cast<std::size_t>(candidates[c])] - centre).norm() < kRadius;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  Eigen::VectorXd u = Eigen::VectorXd::Zero(ndof);
  StaticFe out;
  for (out.iterations = 1; out.iterations <= 50; ++out.iterations) {
    Eigen::SparseMatrix<double> A = K;
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(ndof);
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      if (!active[c]) continue;
      const Vector3d r = m.x[static_cast<std::size_t>(candidates[c])] - centre;
      const Vector3d n = r.normalized();
      const int d = dof[static_cast<std::size_t>(candidates[c])];
      for (int i = 0; i < 3; ++i) {
        rhs(d + i) += penalty * (kRadius - r.norm()) * n(i);
        for (int j = 0; j < 3; ++j) A.coeffRef(d + i, d + j) += penalty * n(i) * n(j);
      }
    }
    if (out.iterations == 1) ldlt.analyzePattern(A);
    ldlt.factorize(A);
    u = ldlt.solve(rhs);
    bool changed = false;
    out.force = 0;
    out.contacts = 0;
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      const Vector3d r = m.x[static_cast<std::size_t>(candidates[c])] - centre;
      const Vector3d n = r.normalized();
      const int d = dof[static_cast<std::size_t>(candidates[c])];
      const double overlap = kRadius - r.norm() - n.dot(u.segment<3>(d));  // > 0: inside the sphere
      if (active[c]) {
        const double push = penalty * overlap;  // force on the node along n (>= 0 in compression)
        if (push < 0) {
          active[c] = 0;
          changed = true;
        } else {
          out.force -= push * n.z();
          ++out.contacts;
        }
      } else if (overlap > 1e-12) {
        active[c] = 1;
        changed = true;
      }
    }
    if (!changed) break;
  }
  out.seconds = seconds_between(start, std::chrono::steady_clock::now());
  return out;
}

// --- Bullet FEM -----------------------------------------------------------------------------------------------------
// The deformable solver, with read access to its (protected) CG settings.
class FemSolver : public btDeformableBodySolver {
 public:
  int max_iterations() const { return m_cg.m_maxIterations; }
  btScalar tolerance() const { return m_cg.m_tolerance; }
};

// Forces of the Bullet FEM state (N): from Bullet's own elastic nodal forces f at the current positions.
struct FemForces {
  double support = 0;   // reaction of the fixed bottom nodes, -sum f_z (up)
  double contact = 0;   // sum of f_z over the free nodes touching the sphere (the force they push it with)
  double residual = 0;  // |sum of f_z over the other free nodes| / support (0 in a static state)
  int touching = 0;     // free nodes within 20 um of the sphere (or inside it)
};

struct BulletFem {
  TetMesh mesh;
  btSoftBodyRigidBodyCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  FemSolver fem_solver;
  btDeformableMultiBodyConstraintSolver solver;
  btDeformableMultiBodyDynamicsWorld world{&dispatcher, &broadphase, &solver, &config, &fem_solver};
  btDeformableLinearElasticityForce elasticity{btScalar(kG), btScalar(2 * kG * kNu / (1 - 2 * kNu)), btScalar(0.01),
                                               btScalar(0.01)};  // mu, lambda, damping alpha, beta (the defaults)
  btSphereShape sphere_shape{btScalar(kRadius)};
  std::unique_ptr<btRigidBody> sphere;
  btSoftBody* body = nullptr;  // owned here (deleted after removal from the world)
  long step_count = 0;
  std::vector<double> held_force, held_residual;  // support force and residual of every step at full depth

  BulletFem(int n, double h, int layers) : mesh(graded_block(n, h, layers)) {
    solver.setDeformableSolver(&fem_solver);
    world.setGravity(btVector3(0, 0, 0));
    btSoftBodyWorldInfo& info = world.getWorldInfo();
    info.m_gravity.setValue(0, 0, 0);
    info.m_sparsesdf.setDefaultVoxelsz(btScalar(1e-4));
    info.m_sparsesdf.Reset();
    btContactSolverInfo& si = world.getSolverInfo();  // as Bullet's VolumetricDeformable example, but erp cap 1 m/s
    si.m_deformable_erp = btScalar(0.3);
    si.m_deformable_maxErrorReduction = btScalar(1.0);
    si.m_splitImpulse = true;
    world.setImplicit(true);
    world.setLineSearch(false);
    world.setUseProjection(true);  // implicit needs it: 3.24's KKT preconditioner is not built in implicit mode

    const std::size_t nv = mesh.x.size();
    std::vector<double> mass(nv, 0.0);  // lumped
    for (const auto& t : mesh.tets) {
      const Vector3d& x0 = mesh.x[static_cast<std::size_t>(t[0])];
      Eigen::Matrix3d dm;
      for (int c = 0; c < 3; ++c) dm.col(c) = mesh.x[static_cast<std::size_t>(t[static_cast<std::size_t>(c + 1)])] - x0;
      for (int a : t) mass[static_cast<std::size_t>(a)] += kDensity * dm.determinant() / 24.0;
    }
    std::vector<btVector3> pos(nv);
    std::vector<btScalar> m(nv);
    for (std::size_t v = 0; v < nv; ++v) {
      pos[v] = btVector3(btScalar(mesh.x[v].x()), btScalar(mesh.x[v].y()), btScalar(mesh.x[v].z()));
      m[v] = mesh.fixed[v] ? btScalar(0) : btScalar(mass[v]);
    }
    body = new btSoftBody(&info, static_cast<int>(nv), pos.data(), m.data());
    // Tets, and their edges as links: Bullet builds its node BVH bottom-up from the link adjacency (and loops forever
    // without links); the elastic force does not use them.
    std::vector<std::pair<int, int>> edges;
    for (const auto& t : mesh.tets) {
      body->appendTetra(t[0], t[1], t[2], t[3]);
      for (std::size_t a = 0; a < 4; ++a)
        for (std::size_t b = a + 1; b < 4; ++b) edges.emplace_back(std::min(t[a], t[b]), std::max(t[a], t[b]));
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    for (const auto& [a, b] : edges) body->appendLink(a, b, nullptr, false);
    body->initializeDmInverse();
    body->m_tetraScratches.resize(body->m_tetras.size());
    body->m_tetraScratchesTn.resize(body->m_tetras.size());
    body->getCollisionShape()->setMargin(btScalar(2e-6));
    body->m_cfg.collisions = btSoftBody::fCollision::SDF_RD | btSoftBody::fCollision::SDF_RDN;
    body->m_cfg.kKHR = 1;
    body->m_cfg.kCHR = 1;
    body->m_cfg.kDF = 0;
    body->m_sleepingThreshold = 0;
    body->setActivationState(DISABLE_DEACTIVATION);
    world.addSoftBody(body);
    world.addForce(body, &elasticity);

    btRigidBody::btRigidBodyConstructionInfo ci(0, nullptr, &sphere_shape);
    ci.m_startWorldTransform.setIdentity();
    ci.m_startWorldTransform.setOrigin(btVector3(0, 0, btScalar(kFemTop + kRadius)));
    ci.m_friction = 0;
    sphere = std::make_unique<btRigidBody>(ci);
    sphere->setCollisionFlags(sphere->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
    sphere->setActivationState(DISABLE_DEACTIVATION);
    world.addRigidBody(sphere.get());
  }
  ~BulletFem() {
    world.removeRigidBody(sphere.get());
    world.removeSoftBody(body);
    delete body;
  }
  BulletFem(const BulletFem&) = delete;
  BulletFem& operator=(const BulletFem&) = delete;

  double sphere_z() const { return kFemTop + kRadius - depth_at(step_count * kDt); }

  // One step to t = (step_count + 1) dt with the sphere at its scripted depth (Bullet derives its velocity).
  void step() {
    ++step_count;
    btTransform tr;
    tr.setIdentity();
    tr.setOrigin(btVector3(0, 0, btScalar(sphere_z())));
    sphere->setWorldTransform(tr);
    world.stepSimulation(btScalar(kDt), 0);
  }

  FemForces forces() {
    const int nv = body->m_nodes.size();
    for (int v = 0; v < nv; ++v) body->m_nodes[v].m_q = body->m_nodes[v].m_x;  // as Bullet leaves them after a step
    body->updateDeformation();  // F and corotation at m_q (Bullet redoes this at the start of every step)
    btAlignedObjectArray<btVector3> f;
    f.resize(nv, btVector3(0, 0, 0));
    elasticity.addScaledElasticForce(1, f);
    const btVector3 centre(0, 0, btScalar(sphere_z()));
    FemForces out;
    double other = 0;
    for (int v = 0; v < nv; ++v) {
      if (mesh.fixed[static_cast<std::size_t>(v)]) {
        out.support -= f[v].z();
      } else if ((body->m_nodes[v].m_x - centre).length() < btScalar(kRadius + 2e-5)) {
        out.contact += f[v].z();
        ++out.touching;
      } else {
        other += f[v].z();
      }
    }
    out.residual = std::abs(other) / std::max(std::abs(out.support), 1e-30);
    return out;
  }
};

std::unique_ptr<BulletFem>& bullet_case(int n, int h_um, int layers) {
  static std::map<std::tuple<int, int, int>, std::unique_ptr<BulletFem>> cases;
  return cases[{n, h_um, layers}];
}

void BM_BulletFemHertz(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0)), h_um = static_cast<int>(state.range(1)),
            layers = static_cast<int>(state.range(2));
  auto& sim = bullet_case(n, h_um, layers);
  char mesh[64];
  std::snprintf(mesh, sizeof(mesh), "n=%d h=%.2fmm L=%d", n, 1e-3 * h_um, layers);
  Row& row = table()[std::string("Bullet FEM ") + mesh];
  if (!sim) {  // ramp and hold once, outside the timing; later calls go on from the held state
    sim = std::make_unique<BulletFem>(n, 1e-6 * h_um, layers);
    row.method = "Bullet FEM (tets)";
    row.mesh = mesh;
    row.nodes = static_cast<long>(sim->mesh.x.size());
    row.elements = static_cast<long>(sim->mesh.tets.size());
    const StaticFe ref = static_fe_hertz(sim->mesh, kDepth);
    row.static_force = ref.force;
    std::snprintf(row.static_note, sizeof(row.static_note), "%d contact nodes, %d active-set passes", ref.contacts,
                  ref.iterations);
    const bool verbose = std::getenv("ORGANBEM_BENCH_VERBOSE") != nullptr;
    for (int s = 1; s <= kRampSteps + kHoldSteps; ++s) {
      const auto t0 = std::chrono::steady_clock::now();
      sim->step();
      const double seconds = seconds_between(t0, std::chrono::steady_clock::now());
      const bool sample = std::find(kSampleSteps.begin(), kSampleSteps.end(), s) != kSampleSteps.end();
      if (!sample && s <= kRampSteps && !(verbose && s % 10 == 0)) continue;
      const FemForces f = sim->forces();
      for (std::size_t i = 0; i < kSampleSteps.size(); ++i)
        if (s == kSampleSteps[i]) row.ramp_force[i] = f.support;
      if (s > kRampSteps) {
        sim->held_force.push_back(f.support);
        sim->held_residual.push_back(f.residual);
      }
      if (verbose)
        std::fprintf(stderr, "  t=%.3f d=%.3f mm: support %.5f N, contact nodes %.5f N (%d), Hertz %.5f N, residual "
                     "%.3f, step %.0f ms\n", s * kDt, 1e3 * depth_at(s * kDt), f.support, f.contact, f.touching,
                     hertz_force(depth_at(s * kDt)), f.residual, 1e3 * seconds);
    }
  }
  std::vector<double> times;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    sim->step();
    times.push_back(seconds_between(t0, std::chrono::steady_clock::now()));
    state.PauseTiming();
    const FemForces f = sim->forces();
    sim->held_force.push_back(f.support);
    sim->held_residual.push_back(f.residual);
    state.ResumeTiming();
  }
  row.force = median(sim->held_force);
  row.force_min = *std::min_element(sim->held_force.begin(), sim->held_force.end());
  row.force_max = *std::max_element(sim->held_force.begin(), sim->held_force.end());
  row.equilibrium = median(sim->held_residual);
  row.median_step_ms = 1e3 * median(times);
  row.steps_timed = static_cast<long>(times.size());
  char note[200];
  std::snprintf(note, sizeof(note), "shell ratio r = %.3f; F over the %zu held steps %.5f..%.5f N; CG <= %d its, "
                "rel. tol %.1e", sim->mesh.ratio, sim->held_force.size(), row.force_min, row.force_max,
                sim->fem_solver.max_iterations(), double(sim->fem_solver.tolerance()));
  row.note = note;
  state.counters["nodes"] = static_cast<double>(row.nodes);
  state.counters["tets"] = static_cast<double>(row.elements);
  state.counters["force_N"] = row.force;
  state.counters["hertz_N"] = hertz_force(kDepth);
  state.counters["force_rel_error"] = row.force / hertz_force(kDepth) - 1;
  state.counters["static_fe_rel_error"] = row.static_force / hertz_force(kDepth) - 1;
  state.counters["equilibrium"] = row.equilibrium;
}

// --- OrganBEM ------------------------------------------------------------------------------------------------------
struct BemCase {
  organbem::Scene scene;
  std::shared_ptr<const organbem::OrganModel> model;
  std::string cache_note;
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  btSphereShape sphere_shape{btScalar(kRadius)};
  std::unique_ptr<btRigidBody> sphere;
  std::unique_ptr<organbem::BulletOrgan> organ;
  long step_count = 0;

  BemCase() : scene(organbem::load_scene(fs::path(ORGANBEM_SOURCE_DIR) / "scenes" / "hertz_indentation.yaml")) {
    const organbem::InstrumentSpec& inst = scene.instruments.at(0);
    if (inst.shape.radius() != kRadius || scene.spec.material.shear_modulus != kG ||
        scene.spec.material.poisson_ratio != kNu || scene.simulation.dt != kDt)
      throw std::runtime_error("scenes/hertz_indentation.yaml no longer matches this benchmark's constants");
    model = organbem::load_or_build_organ_model(scene.spec, fs::path(ORGANBEM_BENCH_CACHE_DIR) / "hertz_block.obemcache",
                                                &cache_note);
    world.setGravity(btVector3(0, 0, 0));
    btRigidBody::btRigidBodyConstructionInfo ci(0, nullptr, &sphere_shape);
    ci.m_startWorldTransform.setIdentity();
    ci.m_startWorldTransform.setOrigin(btVector3(0, 0, btScalar(kTop + kRadius)));
    sphere = std::make_unique<btRigidBody>(ci);
    sphere->setCollisionFlags(sphere->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT |
                              btCollisionObject::CF_NO_CONTACT_RESPONSE);
    sphere->setActivationState(DISABLE_DEACTIVATION);
    world.addRigidBody(sphere.get());
    organbem::BulletOrganOptions options;
    options.state.restoring = scene.restoring;
    organ = std::make_unique<organbem::BulletOrgan>(&world, model, options);
    organ->add_instrument(sphere.get(), inst.shape, inst.contact);
    organ->set_pose(0, inst.script.pose(0.0));
  }
  ~BemCase() {
    organ.reset();
    world.removeRigidBody(sphere.get());
  }
  BemCase(const BemCase&) = delete;
  BemCase& operator=(const BemCase&) = delete;

  void step() {  // as run_scene: the scripted pose at t_new, then one Bullet step = one organ step
    ++step_count;
    organ->set_pose(0, organbem::make_pose(Vector3d(0, 0, kTop + kRadius - depth_at(step_count * kDt))));
    world.stepSimulation(btScalar(kDt), 0);
  }
};

void BM_OrganBemHertz(benchmark::State& state) {
  static std::unique_ptr<BemCase> sim;
  Row& row = table()["OrganBEM"];
  if (!sim) {
    sim = std::make_unique<BemCase>();
    row.method = "OrganBEM (BEM)";
    row.mesh = "hertz_block.obj";
    row.nodes = static_cast<long>(sim->model->spec.mesh.vertices.rows());
    row.elements = static_cast<long>(sim->model->basis.column_count());
    for (int s = 1; s <= kRampSteps + kHoldSteps; ++s) {
      sim->step();
      for (std::size_t i = 0; i < kSampleSteps.size(); ++i)
        if (s == kSampleSteps[i]) row.ramp_force[i] = sim->organ->force(0).z();
    }
  }
  std::vector<double> times, collision, solve, held;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    sim->step();
    times.push_back(seconds_between(t0, std::chrono::steady_clock::now()));
    collision.push_back(sim->organ->stats().last.collision);
    solve.push_back(sim->organ->stats().last.constraint_solve);
    held.push_back(sim->organ->force(0).z());  // the organ's force on the tool (N, up)
  }
  row.force = median(held);
  row.force_min = *std::min_element(held.begin(), held.end());
  row.force_max = *std::max_element(held.begin(), held.end());
  row.equilibrium = 0;  // quasi-static: every step is an exact contact solve
  row.median_step_ms = 1e3 * median(times);
  row.steps_timed = static_cast<long>(times.size());
  char note[300];
  std::snprintf(note, sizeof(note), "%d contact vertices; per step: collision %.3f ms, contact solve %.3f ms (medians); "
                "model %s", sim->organ->contact_vertices(0), 1e3 * median(collision), 1e3 * median(solve),
                sim->cache_note.c_str());
  row.note = note;
  state.counters["surface_vertices"] = static_cast<double>(row.nodes);
  state.counters["basis_columns"] = static_cast<double>(row.elements);
  state.counters["contact_vertices"] = sim->organ->contact_vertices(0);
  state.counters["force_N"] = row.force;
  state.counters["hertz_N"] = hertz_force(kDepth);
  state.counters["force_rel_error"] = row.force / hertz_force(kDepth) - 1;
}

BENCHMARK(BM_OrganBemHertz)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BulletFemHertz)->Args({6, 750, 10})->Args({6, 750, 24})->UseRealTime()->Unit(benchmark::kMillisecond);

void print_table() {
  if (table().empty()) return;
  std::printf("\nHertz indentation, R = 10 mm, G = 10 kPa, nu = 0.45, dt = 5 ms, d = t mm, held at 1 mm from t = 1 s\n");
  std::printf("%-18s %-22s %6s %6s | force / Hertz - 1 at d (mm)                | %9s %7s %8s %6s\n", "method",
              "mesh", "nodes", "elems", "F(1mm) N", "equil.", "step ms", "steps");
  std::printf("%-18s %-22s %6s %6s | %9s %9s %9s %9s %s |\n", "", "", "", "", "0.25", "0.5", "0.75", "1 (ramp)",
              "1 (held)");
  for (const auto& [key, r] : table()) {
    std::printf("%-18s %-22s %6ld %6ld |", r.method.c_str(), r.mesh.c_str(), r.nodes, r.elements);
    for (std::size_t i = 0; i < kSampleSteps.size(); ++i)
      std::printf(" %+9.4f", r.ramp_force[i] / hertz_force(depth_at(kSampleSteps[i] * kDt)) - 1);
    std::printf(" %+8.4f | %9.5f %7.1e %8.3f %6ld\n", r.force / hertz_force(kDepth) - 1, r.force, r.equilibrium,
                r.median_step_ms, r.steps_timed);
  }
  std::printf("Hertz F(1 mm) = %.5f N. elems: tets (Bullet), basis columns (OrganBEM). step ms: median wall time of one "
              "stepSimulation (one substep) with the sphere held at 1 mm.\n", hertz_force(kDepth));
  for (const auto& [key, r] : table()) {
    std::printf("  %s: %s\n", key.c_str(), r.note.c_str());
    if (r.static_force > 0)
      std::printf("    same mesh, static linear FE (double, exact contact set): F(1 mm) = %.5f N, %+.4f vs Hertz (%s)\n",
                  r.static_force, r.static_force / hertz_force(kDepth) - 1, r.static_note);
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  print_table();
  return 0;
}
