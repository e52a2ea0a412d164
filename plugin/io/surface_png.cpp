// Shaded surface pictures through gnuplot (include/organbem/surface_png.hpp).
#include "organbem/surface_png.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <system_error>

#include "organbem/subprocess.hpp"

namespace organbem {

namespace fs = std::filesystem;

Eigen::Vector2d picture_view(const Eigen::Vector3d& normal, double tilt) {
  const double n = normal.norm();
  if (!(n > 0.0) || !normal.allFinite()) return {60.0, 30.0};
  const Eigen::Vector3d d = normal / n;
  const double deg = 180.0 / M_PI;
  double a = std::acos(std::clamp(d.z(), -1.0, 1.0)) * deg;  // camera polar angle from +z
  double b = std::atan2(d.x(), -d.y()) * deg;                  // and its azimuth
  if (std::hypot(d.x(), d.y()) < 1e-12) b = 30.0;              // looking straight down or up: any azimuth
  a = a <= 90.0 ? std::min(a + tilt, 180.0) : std::max(a - tilt, 0.0);  // towards the horizon
  if (b < 0.0) b += 360.0;
  return {a, b};
}

std::string write_surface_png(const fs::path& png, const SurfaceMesh& mesh, const Eigen::Matrix<double, Eigen::Dynamic, 3>& u,
                              const std::string& title, const std::vector<PictureMarker>& markers) {
  const fs::path dir = png.parent_path().empty() ? fs::path(".") : png.parent_path();
  const std::string name = png.filename().string();
  if (!plain_file_name(name)) return "picture name '" + name + "' is not plain";
  const Eigen::Index nv = mesh.vertices.rows(), nf = mesh.triangles.rows();
  if (u.rows() != nv) return "displacement has " + std::to_string(u.rows()) + " rows for " + std::to_string(nv) + " vertices";
  double umax = 0.0;
  for (Eigen::Index v = 0; v < nv; ++v)
    if (u.row(v).allFinite()) umax = std::max(umax, u.row(v).norm());
  // The camera: along the normal of the dent (triangles moved more than half the largest |u|), else of everything.
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(), lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.triangles(f, 0)), b = mesh.vertices.row(mesh.triangles(f, 1)),
                          c = mesh.vertices.row(mesh.triangles(f, 2));
    const Eigen::Vector3d an = 0.5 * (b - a).cross(c - a);
    double moved = 0.0;
    for (int k = 0; k < 3; ++k) moved = std::max(moved, u.row(mesh.triangles(f, k)).norm());
    if (umax > 0.0 && moved > 0.5 * umax) {
      normal += an;
      lo = lo.cwiseMin(a.cwiseMin(b).cwiseMin(c));
      hi = hi.cwiseMax(a.cwiseMax(b).cwiseMax(c));
    }
  }
  if (!(normal.norm() > 0.0)) normal = Eigen::Vector3d(0.5, -1.0, 1.0);  // nothing moved: gnuplot-like oblique view
  const Eigen::Vector2d view = picture_view(normal);
  // Framing: a cube about the dent, 4 dent sizes across but at least 60 % of the organ (whole triangles inside it).
  const Eigen::Vector3d mlo = nv ? Eigen::Vector3d(mesh.vertices.colwise().minCoeff().transpose()) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d mhi = nv ? Eigen::Vector3d(mesh.vertices.colwise().maxCoeff().transpose()) : Eigen::Vector3d::Zero();
  const bool dent = (hi.array() >= lo.array()).all();
  const Eigen::Vector3d centre = dent ? Eigen::Vector3d(0.5 * (lo + hi)) : Eigen::Vector3d(0.5 * (mlo + mhi));
  const double half = std::max(dent ? 2.0 * (hi - lo).maxCoeff() : 0.0, 0.3 * (mhi - mlo).maxCoeff());
  const std::string stem = png.stem().string(), data = stem + ".tri", script = stem + ".gp";
  std::error_code ec;
  {
    // One degenerate pm3d quad per triangle: scans (p0, p1) and (p2, p2), blocks separated by two blank lines.
    std::ofstream d(dir / data);
    if (!d) return "cannot write " + (dir / data).string();
    char line[160];
    for (Eigen::Index f = 0; f < nf; ++f) {
      int corner[4] = {mesh.triangles(f, 0), mesh.triangles(f, 1), mesh.triangles(f, 2), mesh.triangles(f, 2)};
      for (int k = 0; k < 4; ++k) {
        const Eigen::RowVector3d p = mesh.vertices.row(corner[k]) + u.row(corner[k]);
        std::snprintf(line, sizeof line, "%.9g %.9g %.9g %.6g\n", p.x(), p.y(), p.z(), 1000.0 * u.row(corner[k]).norm());
        d << line << (k == 1 ? "\n" : "");
      }
      d << "\n\n";
    }
    std::ofstream g(dir / script);
    g << "set terminal pngcairo size 1000,800 enhanced font ',11'\n"
      << "set output '" << name << "'\n";
    std::string t = title;
    std::replace(t.begin(), t.end(), '\'', ' ');
    g << "set title '" << t << "'\n"
      << "set view equal xyz\n"
      << "set view " << view.x() << ", " << view.y() << ", 0.8\n";
    for (int k = 0; k < 3; ++k) {  // never cut the organ where it is smaller than the frame
      const double a = std::max(centre[k] - half, mlo[k] - 1e-9 * half), b = std::min(centre[k] + half, mhi[k] + 1e-9 * half);
      std::snprintf(line, sizeof line, "set %crange [%.9g:%.9g]\n", "xyz"[k], a - 0.02 * half, b + 0.02 * half);
      g << line;
    }
    g
      << "unset key\nset border 0\nunset xtics\nunset ytics\nunset ztics\n"
      << "set pm3d depthorder noborder corners2color mean\n"
      << "set pm3d lighting primary 0.55 specular 0.25\n"
      << "set palette defined (0 '#30123b', 0.25 '#4686fb', 0.5 '#1ae4b6', 0.75 '#fabb3a', 1 '#7a0403')\n"
      << "set cbrange [0:" << std::max(1000.0 * umax, 1e-9) << "]\n"
      << "set cblabel '|u| (mm)'\nset colorbox vertical user origin 0.88, 0.2 size 0.03, 0.6\n";
    // The instruments as labelled points in front of the surface (pm3d draws over other plot elements).
    int tag = 1;
    for (const PictureMarker& k : markers) {
      if (!k.position.allFinite()) continue;
      std::string label = k.name;
      std::replace(label.begin(), label.end(), '"', '\'');
      std::replace(label.begin(), label.end(), '\\', '/');
      std::snprintf(line, sizeof line, "%.9g, %.9g, %.9g", k.position.x(), k.position.y(), k.position.z());
      g << "set label " << tag++ << " \"" << label << "\" at " << line
        << " point pointtype 7 pointsize 2 lc rgb 'black' offset 1.2, 1.2 front\n";
    }
    g << "splot '" << data << "' using 1:2:3:4 with pm3d\n";
    if (!d || !g) return "cannot write the picture's data in " + dir.string();
  }
  std::string why = run_gnuplot(dir, script);
  if (why.empty() && (!fs::exists(png, ec) || fs::file_size(png, ec) == 0)) why = "gnuplot wrote no PNG";
  if (!why.empty()) fs::remove(png, ec);
  for (const std::string& f : {data, script, script + ".log"}) fs::remove(dir / f, ec);
  return why;
}

}  // namespace organbem
