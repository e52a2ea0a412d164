#include "organbem/detail/verification.hpp"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "mesh_topology.hpp"
#include "organbem/mesh_generate.hpp"

namespace organbem {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Eigen::Matrix3d strain_tensor() {
  Eigen::Matrix3d e;
  e << 1.0, 0.5, 0.2, 0.5, -0.3, 0.1, 0.2, 0.1, 0.4;
  return 1e-3 * e;
}

// Builds the model and fills the common fields: sizes, precompute timings and one cached-LU solve (returned).
StaticSolution build_and_solve(const OrganModelSpec& spec, const SurfaceLoad& load, VerificationResult& r,
                               std::shared_ptr<const OrganModel>& model) {
  r.vertices = static_cast<int>(spec.mesh.vertices.rows());
  model = build_organ_model(spec);
  r.unknowns = model->layout.size();
  r.timings = model->timings;
  const auto t0 = std::chrono::steady_clock::now();
  StaticSolution direct = solve_static_direct(*model, load);
  r.direct_seconds = seconds_since(t0);
  return direct;
}

double relative_difference(const StaticSolution& a, const StaticSolution& b) {
  const double du = (a.displacement - b.displacement).norm() / std::max(b.displacement.norm(), 1e-300);
  const double dt = (a.traction - b.traction).norm() / std::max(b.traction.norm(), 1e-300);
  return std::max(du, dt);
}

}  // namespace

VerificationResult verify_uniform_strain(const std::string& shape, int level, double G, double nu,
                                         const ModelOptions& options, double unit) {
  MeshRecipe recipe;
  if (shape == "box") {
    recipe = {"box", {{"size", {0.1, 0.1, 0.1}}, {"divisions", {double(level), double(level), double(level)}}}};
  } else {
    recipe = {"icosphere", {{"radius", {0.05}}, {"frequency", {double(level)}}}};
  }
  OrganModelSpec spec;
  spec.mesh = generate_mesh(recipe);
  spec.mesh.vertices *= unit;
  spec.material = {G, nu};
  spec.options = options;
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  spec.bc.fixed.assign(nv, 1);
  const Eigen::Matrix3d E = strain_tensor();
  spec.bc.displacement = spec.mesh.vertices * E.transpose();  // u = E x, row-wise
  const double lambda = 2.0 * G * nu / (1.0 - 2.0 * nu);
  const Eigen::Matrix3d sigma = 2.0 * G * E + lambda * E.trace() * Eigen::Matrix3d::Identity();

  VerificationResult r;
  r.problem = "uniform_strain_" + shape;
  r.level = level;
  std::shared_ptr<const OrganModel> model;
  const StaticSolution direct = build_and_solve(spec, SurfaceLoad{}, r, model);
  auto t0 = std::chrono::steady_clock::now();
  const StaticSolution basis = solve_static_by_basis(*model, SurfaceLoad{});
  r.basis_seconds = seconds_since(t0);
  r.basis_vs_direct = relative_difference(basis, direct);
  // Traction nodes against sigma n, n = the node's group normal (area-weighted over its triangles).
  const BemLayout& lay = model->layout;
  const Eigen::MatrixX3d normals = triangle_normals(spec.mesh);
  const Eigen::VectorXd area = triangle_areas(spec.mesh);
  const int nodes = static_cast<int>(lay.node_vertex.size());
  Eigen::MatrixX3d nref = Eigen::MatrixX3d::Zero(nodes, 3);
  for (Eigen::Index t = 0; t < spec.mesh.triangles.rows(); ++t)
    for (int k = 0; k < 3; ++k)
      if (lay.corner_node[3 * t + k] >= 0) nref.row(lay.corner_node[3 * t + k]) += area[t] * normals.row(t);
  // All vertices are fixed, so the unknowns are the traction nodes: x = A^-1 b_u.
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(lay.size(), 1);
  x.col(0) = model->basis.prescribed_response;
  double err2 = 0.0, ref2 = 0.0;
  for (int node = 0; node < nodes; ++node) {
    const Eigen::Vector3d n = nref.row(node).normalized();
    const Eigen::Vector3d exact = sigma * n;
    const Eigen::Vector3d got = G * x.col(0).segment<3>(3 * (lay.free_count + node));
    err2 += (got - exact).squaredNorm();
    ref2 += exact.squaredNorm();
  }
  r.error = std::sqrt(err2 / ref2);
  r.residual_ratio = direct.residual_ratio();
  return r;
}

double lame_inner_displacement(double a, double b, double p, double G, double nu) {
  // u(r) = A r + B / r^2, u(b) = 0, sigma_rr(a) = -p with sigma_rr = 3K A - 4G B / r^3, 3K = 2G(1+nu)/(1-2nu).
  // Written without 1/(1-2nu): B = p (1-2nu) / (2G(1+nu)/b^3 + 4G(1-2nu)/a^3).
  const double B = p * (1.0 - 2.0 * nu) / (2.0 * G * (1.0 + nu) / (b * b * b) + 4.0 * G * (1.0 - 2.0 * nu) / (a * a * a));
  return B * (1.0 / (a * a) - a / (b * b * b));
}

VerificationResult verify_lame_sphere(int level, double nu, const ModelOptions& options, bool measure_full) {
  constexpr double a = 0.02, b = 0.05, p = 1000.0, G = 1.0e4;
  OrganModelSpec spec;
  // The error lives at the curved, loaded cavity: refine it (frequency = level) and keep the fixed outer wall at
  // half that frequency.
  const double outer = std::max(3, level / 2);
  spec.mesh = generate_mesh({"shell",
                             {{"outer_radius", {b}},
                              {"inner_radius", {a}},
                              {"outer_frequency", {outer}},
                              {"inner_frequency", {double(level)}}}});
  spec.material = {G, nu};
  spec.options = options;
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  const int nf = static_cast<int>(spec.mesh.triangles.rows());
  spec.bc.fixed.assign(nv, 0);
  for (int v = 0; v < nv; ++v) spec.bc.fixed[v] = spec.mesh.vertices.row(v).norm() > 0.5 * (a + b);
  SurfaceLoad load;
  load.name = "inner_pressure";
  load.pressure = Eigen::VectorXd::Zero(nf);
  for (int t = 0; t < nf; ++t) {
    const Eigen::Vector3d c = (spec.mesh.vertices.row(spec.mesh.triangles(t, 0)) + spec.mesh.vertices.row(spec.mesh.triangles(t, 1)) +
                               spec.mesh.vertices.row(spec.mesh.triangles(t, 2))).transpose() / 3.0;
    if (c.norm() < 0.5 * (a + b)) load.pressure[t] = p;
  }
  spec.loads = {load};
  // The basis (4 columns per cavity vertex) costs more than the rest above level 8: compare paths up to there.
  const bool with_basis = level <= 8;
  if (!with_basis) spec.loadable.assign(nv, 0);

  VerificationResult r;
  r.problem = "lame_sphere_nu" + std::to_string(nu).substr(0, 4);
  r.level = level;
  std::shared_ptr<const OrganModel> model;
  const StaticSolution direct = build_and_solve(spec, load, r, model);
  auto t0 = std::chrono::steady_clock::now();
  if (with_basis) {
    t0 = std::chrono::steady_clock::now();
    const StaticSolution basis = solve_static_by_basis(*model, load);
    r.basis_seconds = seconds_since(t0);
    r.basis_vs_direct = relative_difference(basis, direct);
  } else {
    r.basis_seconds = r.basis_vs_direct = std::nan("");
  }
  if (measure_full) {
    t0 = std::chrono::steady_clock::now();
    solve_static_full(spec, load);
    r.full_seconds = seconds_since(t0);
  }
  const double exact = lame_inner_displacement(a, b, p, G, nu);
  double err2 = 0.0;
  int count = 0;
  for (int v = 0; v < nv; ++v) {
    if (spec.bc.fixed[v]) continue;
    const Eigen::Vector3d x = spec.mesh.vertices.row(v);
    const double ur = direct.displacement.row(v).dot(x.normalized());
    err2 += (ur - exact) * (ur - exact);
    ++count;
  }
  r.error = std::sqrt(err2 / count) / std::abs(exact);
  // Relative to the integral of |p| (the net applied force vanishes by symmetry).
  r.residual_ratio = direct.residual_ratio();
  return r;
}

OrganModelSpec top_loadable_box_spec(const Eigen::Vector3d& size, const Eigen::Vector3i& divisions, double G,
                                     double nu) {
  OrganModelSpec spec;
  spec.mesh = generate_mesh({"box", {{"size", {size.x(), size.y(), size.z()}},
                                     {"divisions", {double(divisions.x()), double(divisions.y()), double(divisions.z())}}}});
  spec.material = Material{G, nu};
  const Vertices& v = spec.mesh.vertices;
  spec.bc.fixed.assign(v.rows(), 0);
  spec.loadable.assign(v.rows(), 0);
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    spec.bc.fixed[i] = v(i, 2) < 1e-9 * size.z();
    spec.loadable[i] = v(i, 2) > size.z() * (1.0 - 1e-9);
  }
  return spec;
}

OrganModelSpec pole_loadable_sphere_spec(int frequency, int loadable, double G, double nu) {
  OrganModelSpec spec;
  spec.mesh = generate_mesh({"icosphere", {{"radius", {0.05}}, {"frequency", {double(frequency)}}}});
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  spec.material = Material{G, nu};
  spec.bc.fixed.assign(nv, 0);
  for (int v = 0; v < nv; ++v) spec.bc.fixed[v] = spec.mesh.vertices(v, 2) < -0.025 ? 1 : 0;
  std::vector<int> order(nv);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return spec.mesh.vertices(a, 2) > spec.mesh.vertices(b, 2); });
  spec.loadable.assign(nv, 0);
  for (int k = 0; k < std::min(std::max(loadable, 0), nv); ++k) spec.loadable[order[k]] = 1;
  return spec;
}

OrganModelSpec box_patch_spec(int divisions, double G, double nu, const ModelOptions& options) {
  OrganModelSpec spec;
  const int nz = std::max(1, divisions / 2);
  spec.mesh = generate_mesh({"box", {{"size", {0.1, 0.1, 0.05}}, {"divisions", {double(divisions), double(divisions), double(nz)}}}});
  spec.material = {G, nu};
  spec.options = options;
  const int nv = static_cast<int>(spec.mesh.vertices.rows());
  const int nf = static_cast<int>(spec.mesh.triangles.rows());
  spec.bc.fixed.assign(nv, 0);
  for (int v = 0; v < nv; ++v) spec.bc.fixed[v] = spec.mesh.vertices(v, 2) <= 0.0005;
  SurfaceLoad patch;
  patch.name = "patch";
  patch.traction = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(nf, 3);
  for (int t = 0; t < nf; ++t) {
    const Eigen::Vector3d c = (spec.mesh.vertices.row(spec.mesh.triangles(t, 0)) + spec.mesh.vertices.row(spec.mesh.triangles(t, 1)) +
                               spec.mesh.vertices.row(spec.mesh.triangles(t, 2))).transpose() / 3.0;
    if (std::abs(c.x()) <= 0.01 && std::abs(c.y()) <= 0.01 && c.z() >= 0.0495) patch.traction.row(t) << 0, 0, -1000;
  }
  spec.loads = {patch};
  return spec;
}

SurfaceLoad top_patch_load(const SurfaceMesh& mesh, int max_vertices, double traction, int* loaded_vertices) {
  const auto& v = mesh.vertices;
  const auto& f = mesh.triangles;
  int top = 0;
  v.col(2).maxCoeff(&top);
  std::vector<double> dist(f.rows());
  for (Eigen::Index t = 0; t < f.rows(); ++t)
    dist[t] = ((v.row(f(t, 0)) + v.row(f(t, 1)) + v.row(f(t, 2))) / 3.0 - v.row(top)).norm();
  std::vector<int> order(f.rows());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return dist[a] < dist[b]; });
  SurfaceLoad load;
  load.name = "top_patch";
  load.traction.setZero(f.rows(), 3);
  std::vector<char> used(v.rows(), 0);
  int count = 0;
  for (const int t : order) {
    int extra = 0;
    for (int k = 0; k < 3; ++k) extra += !used[f(t, k)];
    if (count + extra > max_vertices) break;
    for (int k = 0; k < 3; ++k) used[f(t, k)] = 1;
    count += extra;
    load.traction(t, 2) = -traction;
  }
  if (loaded_vertices) *loaded_vertices = count;
  return load;
}

OrganModelSpec table1_spec(const std::string& organ, int* loaded_vertices) {
  OrganModelSpec spec;
  spec.mesh = generate_mesh({organ, {}});
  spec.material = {1.0e4, 0.45};
  const auto z = spec.mesh.vertices.col(2);
  const double z_fix = z.minCoeff() + 0.15 * (z.maxCoeff() - z.minCoeff());
  spec.bc.fixed.assign(z.size(), 0);
  for (Eigen::Index i = 0; i < z.size(); ++i) spec.bc.fixed[i] = z(i) <= z_fix;
  spec.loads.push_back(top_patch_load(spec.mesh, 10, 1000.0, loaded_vertices));
  return spec;
}

double observed_order(const VerificationResult& coarse, const VerificationResult& fine) {
  const double h_ratio = std::sqrt(static_cast<double>(fine.vertices) / coarse.vertices);
  return std::log(coarse.error / fine.error) / std::log(h_ratio);
}

}  // namespace organbem
