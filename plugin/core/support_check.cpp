/// @file Shells, bodies and the rigid motions their fixed vertices leave free.
#include "organbem/support_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "organbem/error.hpp"

#include "organbem/detail/format.hpp"

namespace organbem {
namespace {

constexpr double kPi = 3.14159265358979323846;

int find_root(std::vector<int>& parent, int v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

Eigen::Vector3d vertex(const SurfaceMesh& mesh, int v) { return mesh.vertices.row(v).transpose(); }

/// Signed solid angle of triangle (a, b, c) seen from p (Van Oosterom & Strackee 1983).
double solid_angle(const Eigen::Vector3d& p, const Eigen::Vector3d& a0, const Eigen::Vector3d& b0,
                   const Eigen::Vector3d& c0) {
  const Eigen::Vector3d a = a0 - p, b = b0 - p, c = c0 - p;
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = a.dot(b.cross(c));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return 2.0 * std::atan2(num, den);
}

std::string num(double v) { return detail::format_g(v, 6); }

/// (x, y, z) with components below `zero` printed as 0.
std::string triple(const Eigen::Vector3d& v, double zero) {
  auto c = [zero](double x) { return num(std::abs(x) <= zero ? 0.0 : x); };
  return "(" + c(v.x()) + ", " + c(v.y()) + ", " + c(v.z()) + ")";
}

std::string plural(int n, const char* one, const char* many) { return std::to_string(n) + " " + (n == 1 ? one : many); }

}  // namespace

SupportReport analyse_support(const SurfaceMesh& mesh, const std::vector<char>& fixed, double tolerance) {
  const int nv = static_cast<int>(mesh.vertices.rows());
  const int nf = static_cast<int>(mesh.triangles.rows());
  if (static_cast<int>(fixed.size()) != nv)
    throw Error("organ.fixed: " + std::to_string(fixed.size()) + " flags given for " + std::to_string(nv) +
                " vertices");
  // Shells: vertices connected through triangles, numbered in the order of their smallest vertex.
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> used(nv, 0);
  for (int f = 0; f < nf; ++f) {
    int a = find_root(parent, mesh.triangles(f, 0));
    for (int k = 0; k < 3; ++k) used[mesh.triangles(f, k)] = 1;
    for (int k = 1; k < 3; ++k) {
      const int b = find_root(parent, mesh.triangles(f, k));
      if (a == b) continue;
      parent[std::max(a, b)] = std::min(a, b);
      a = std::min(a, b);
    }
  }
  std::vector<int> shell_of(nv, -1), root_shell(nv, -1), first_vertex, shell_vertices;
  int shells = 0;
  for (int v = 0; v < nv; ++v) {
    if (!used[v]) continue;
    const int r = find_root(parent, v);
    if (root_shell[r] < 0) {
      root_shell[r] = shells++;
      first_vertex.push_back(v);
      shell_vertices.push_back(0);
    }
    shell_of[v] = root_shell[r];
    ++shell_vertices[shell_of[v]];
  }
  std::vector<std::vector<int>> tris_of(shells);
  std::vector<Eigen::AlignedBox3d> box(shells);
  for (int f = 0; f < nf; ++f) {
    const int s = shell_of[mesh.triangles(f, 0)];
    tris_of[s].push_back(f);
    for (int k = 0; k < 3; ++k) box[s].extend(vertex(mesh, mesh.triangles(f, k)));
  }
  // Nesting: shell a lies inside shell b if the centroid of a triangle of a has winding number +-1 about b.
  std::vector<std::vector<int>> containers(shells);
  if (shells > 1) {
    for (int a = 0; a < shells; ++a) {
      const int f0 = tris_of[a].front();
      const Eigen::Vector3d p = (vertex(mesh, mesh.triangles(f0, 0)) + vertex(mesh, mesh.triangles(f0, 1)) +
                                 vertex(mesh, mesh.triangles(f0, 2))) / 3.0;
      for (int b = 0; b < shells; ++b) {
        if (a == b || !box[b].contains(box[a])) continue;
        double omega = 0.0;
        for (int f : tris_of[b])
          omega += solid_angle(p, vertex(mesh, mesh.triangles(f, 0)), vertex(mesh, mesh.triangles(f, 1)),
                               vertex(mesh, mesh.triangles(f, 2)));
        if (std::abs(omega) > 2.0 * kPi) containers[a].push_back(b);
      }
    }
  }
  // Bodies: a shell at even depth with the shells of depth + 1 directly inside it (its cavities).
  std::vector<int> body_of_shell(shells, -1);
  SupportReport report;
  report.shells = shells;
  for (int s = 0; s < shells; ++s) {
    if (containers[s].size() % 2 != 0) continue;
    body_of_shell[s] = static_cast<int>(report.bodies.size());
    BodySupport b;
    b.shell = s;
    b.first_vertex = first_vertex[s];
    b.vertices = shell_vertices[s];
    b.size = (box[s].max() - box[s].min()).maxCoeff();
    report.bodies.push_back(b);
  }
  for (int s = 0; s < shells; ++s) {
    if (containers[s].size() % 2 == 0) continue;
    int outer = containers[s].front();  // the innermost container: the one with the most containers itself
    for (int c : containers[s])
      if (containers[c].size() > containers[outer].size()) outer = c;
    body_of_shell[s] = body_of_shell[outer];
    BodySupport& b = report.bodies[body_of_shell[s]];
    ++b.cavities;
    b.vertices += shell_vertices[s];
  }
  // Fixed points of each body: rank of their centred cloud decides which rigid motions remain.
  std::vector<std::vector<int>> fixed_of(report.bodies.size());
  for (int v = 0; v < nv; ++v)
    if (fixed[v] && shell_of[v] >= 0) fixed_of[body_of_shell[shell_of[v]]].push_back(v);
  for (size_t i = 0; i < report.bodies.size(); ++i) {
    BodySupport& b = report.bodies[i];
    const std::vector<int>& ids = fixed_of[i];
    b.fixed = static_cast<int>(ids.size());
    if (ids.empty()) {
      b.free = FreeMotion::all_six;
      continue;
    }
    Eigen::MatrixX3d q(ids.size(), 3);
    for (size_t k = 0; k < ids.size(); ++k) q.row(static_cast<Eigen::Index>(k)) = mesh.vertices.row(ids[k]);
    b.point = q.colwise().mean().transpose();
    q.rowwise() -= b.point.transpose();
    // At least three rows (zero rows add only zero singular values): the SVD of a one- or two-row matrix has one or
    // two singular values, and sigma below would read the others uninitialised (the ASan build's RelWithDebInfo
    // found a single fixed vertex classified as collinear).
    if (q.rows() < 3) q.conservativeResizeLike(Eigen::MatrixX3d::Zero(3, 3));
    const Eigen::JacobiSVD<Eigen::MatrixX3d> svd(q, Eigen::ComputeFullV);
    const Eigen::Vector3d sigma = svd.singularValues();
    const double zero = tolerance * b.size;
    const int rank = (sigma[0] > zero ? 1 : 0) + (sigma[1] > zero ? 1 : 0) + (sigma[2] > zero ? 1 : 0);
    if (rank == 0) {
      b.free = FreeMotion::three_rotations;
    } else if (rank == 1) {
      b.free = FreeMotion::axis_rotation;
      Eigen::Vector3d d = svd.matrixV().col(0).normalized();
      Eigen::Index largest = 0;
      d.cwiseAbs().maxCoeff(&largest);
      if (d[largest] < 0.0) d = -d;
      b.axis = d;
    }
  }
  return report;
}

std::string support_message(const BodySupport& b, int shells) {
  if (b.free == FreeMotion::none) return "";
  std::string who = "organ.fixed: shell " + std::to_string(b.shell + 1) + " of " + std::to_string(shells) + " (" +
                    plural(b.vertices, "vertex", "vertices") + " from vertex " + std::to_string(b.first_vertex);
  if (b.cavities > 0) who += ", with " + plural(b.cavities, "cavity", "cavities");
  who += ")";
  const double zero = 1e-12 * b.size;
  switch (b.free) {
    case FreeMotion::all_six:
      return who +
             " has no fixed vertex: all six rigid motions (three translations, three rotations) are free; fix at "
             "least three non-collinear vertices of it";
    case FreeMotion::three_rotations:
      return who + " is held only at the point " + triple(b.point, zero) + " (" +
             plural(b.fixed, "fixed vertex", "fixed vertices") +
             "): the three rotations about it are free; fix at least three non-collinear vertices of it";
    case FreeMotion::axis_rotation:
      return who + " is held at " + std::to_string(b.fixed) +
             " collinear fixed vertices: the rotation about the axis through " + triple(b.point, zero) + " along " +
             triple(b.axis, 1e-9) + " is free; fix a vertex off that line";
    case FreeMotion::none:
      break;
  }
  return "";
}

void check_support(const SurfaceMesh& mesh, const std::vector<char>& fixed) {
  const SupportReport report = analyse_support(mesh, fixed);
  for (const BodySupport& b : report.bodies)
    if (b.free != FreeMotion::none) throw Error(support_message(b, report.shells));
}

}  // namespace organbem
