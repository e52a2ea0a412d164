// Deterministic surface-mesh generators (Eigen + std only).
#include "organbem/mesh_generate.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/error.hpp"

#include "organbem/detail/format.hpp"

namespace organbem {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;

std::string num(double v) { return detail::format_g(v, 10); }

struct Kind {
  const char* name;
  std::vector<const char*> params;
  const char* help;
};

const std::vector<Kind>& kinds() {
  static const std::vector<Kind> k = {
      {"box",
       {"size", "divisions", "grade_toward", "grading"},
       "box: surface grid of a box spanning x, y in [-size/2, size/2] and z in [0, sz]; size [sx,sy,sz] (m, default "
       "0.1,0.1,0.05), divisions [nx,ny,nz] (default 8,8,4), optional grade_toward [x,y,z] with grading g >= 1 "
       "(about the ratio of largest to smallest cell along each axis; cells shrink toward the point)"},
      {"icosphere",
       {"radius", "center", "frequency", "subdivisions"},
       "icosphere: subdivided icosahedron projected to a sphere; radius (m, default 1), center [x,y,z] (default 0), "
       "frequency n (edge split into n segments, 10n^2+2 vertices, default 8) or subdivisions s (frequency 2^s)"},
      {"shell",
       {"outer_radius", "inner_radius", "center", "frequency", "outer_frequency", "inner_frequency"},
       "shell: thick spherical shell (outer sphere facing outward, inner sphere facing into the cavity); outer_radius "
       "(m, default 1), inner_radius (default 0.5), center [x,y,z] (default 0), frequency (default 8) or "
       "outer_frequency and inner_frequency"},
      {"capsule",
       {"radius", "length", "segments", "rings", "cylinder_rings"},
       "capsule: cylinder along z centred at the origin with hemispherical caps; radius (m, default 0.02), length of "
       "the cylindrical part (default 0.06), segments around (default 24), rings per cap (default 6), cylinder_rings "
       "(default: about square cells)"},
      {"tissue",
       {"scale", "center"},
       "tissue: flattened tissue slab with rounded rim, 0.06 x 0.04 x 0.015 m, 230 vertices, 456 triangles; scale "
       "(default 1), center [x,y,z] (default 0)"},
      {"tumor",
       {"scale", "center"},
       "tumor: slightly irregular lumpy round mass about 0.03 m across, 482 vertices, 960 triangles; scale (default "
       "1), center [x,y,z] (default 0)"},
      {"kidney",
       {"scale", "center"},
       "kidney: bean shape with a hilum indentation on its concave (-y) side, 0.11 x 0.06 x 0.05 m, 1294 vertices, "
       "2584 triangles; scale (default 1), center [x,y,z] (default 0)"},
  };
  return k;
}

const Kind* find_kind(const std::string& name) {
  for (const Kind& k : kinds())
    if (name == k.name) return &k;
  return nullptr;
}

std::string kind_list() {
  std::string s;
  for (const Kind& k : kinds()) s += (s.empty() ? "" : ", ") + std::string(k.name);
  return s;
}

/// Reads and validates named parameters of one recipe.
class Params {
 public:
  Params(const Kind& kind, const MeshRecipe& r) : kind_(kind), r_(r) {
    for (const auto& [name, values] : r.params) {
      if (std::find_if(kind.params.begin(), kind.params.end(), [&name = name](const char* p) { return name == p; }) ==
          kind.params.end()) {
        std::string expected;
        for (const char* p : kind.params) expected += (expected.empty() ? "" : ", ") + std::string(p);
        fail("unknown parameter '" + name + "' (expected " + expected + ")");
      }
      for (double v : values)
        if (!std::isfinite(v)) fail("parameter '" + name + "' must be finite (got " + num(v) + ")");
    }
  }
  bool has(const std::string& name) const { return r_.params.count(name) > 0; }
  [[noreturn]] void fail(const std::string& what) const { throw Error(std::string(kind_.name) + ": " + what); }

  /// A scalar; lo_open: value must be > lo (else >= lo).
  double scalar(const std::string& name, double def, double lo, bool lo_open = true,
                double hi = std::numeric_limits<double>::infinity()) const {
    auto it = r_.params.find(name);
    if (it == r_.params.end()) return def;
    if (it->second.size() != 1)
      fail("parameter '" + name + "' must have 1 value (got " + std::to_string(it->second.size()) + ")");
    const double v = it->second[0];
    if (lo_open ? !(v > lo) : !(v >= lo)) fail("parameter '" + name + "' must be " + (lo_open ? "> " : ">= ") + num(lo) + " (got " + num(v) + ")");
    if (v > hi) fail("parameter '" + name + "' must be <= " + num(hi) + " (got " + num(v) + ")");
    return v;
  }
  int integer(const std::string& name, int def, int lo, int hi) const {
    auto it = r_.params.find(name);
    if (it == r_.params.end()) return def;
    if (it->second.size() != 1)
      fail("parameter '" + name + "' must have 1 value (got " + std::to_string(it->second.size()) + ")");
    return check_int(name, it->second[0], lo, hi);
  }
  int check_int(const std::string& name, double v, int lo, int hi) const {
    if (v != std::floor(v) || v < lo || v > hi)
      fail("parameter '" + name + "' must be a whole number in [" + std::to_string(lo) + ", " + std::to_string(hi) +
           "] (got " + num(v) + ")");
    return static_cast<int>(v);
  }
  /// Three values (one value is broadcast when allow_one).
  Vec3 vec3(const std::string& name, const Vec3& def, bool allow_one) const {
    auto it = r_.params.find(name);
    if (it == r_.params.end()) return def;
    const auto& v = it->second;
    if (v.size() == 3) return Vec3(v[0], v[1], v[2]);
    if (allow_one && v.size() == 1) return Vec3::Constant(v[0]);
    fail("parameter '" + name + "' must have " + (allow_one ? "1 or 3 values" : "3 values") + " (got " +
         std::to_string(v.size()) + ")");
  }

 private:
  const Kind& kind_;
  const MeshRecipe& r_;
};

SurfaceMesh to_mesh(const std::vector<Vec3>& v, const std::vector<std::array<int, 3>>& f) {
  SurfaceMesh m;
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  m.triangles.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  for (size_t i = 0; i < f.size(); ++i)
    for (int c = 0; c < 3; ++c) m.triangles(static_cast<Eigen::Index>(i), c) = f[i][c];
  return m;
}

// ---- box ---------------------------------------------------------------------------------------

/// n+1 node coordinates on [a, b]; with g > 1 cell sizes grow linearly with the distance from t (ratio about g).
std::vector<double> graded_nodes(double a, double b, int n, double t, double g) {
  std::vector<double> x(n + 1);
  t = std::clamp(t, a, b);
  const double dmax = std::max(t - a, b - t);
  const double k = (g > 1.0 && dmax > 0) ? (g - 1.0) / dmax : 0.0;
  auto phi = [&](double xx) {  // integral of 1 / (1 + k |x - t|) from t
    const double d = xx - t;
    if (k == 0.0) return d;
    return std::copysign(std::log1p(k * std::abs(d)) / k, d);
  };
  auto phi_inv = [&](double s) {
    if (k == 0.0) return t + s;
    return t + std::copysign(std::expm1(k * std::abs(s)) / k, s);
  };
  const double pa = phi(a), pb = phi(b);
  x[0] = a;
  x[n] = b;
  for (int i = 1; i < n; ++i) x[i] = phi_inv(pa + (pb - pa) * i / n);
  return x;
}

SurfaceMesh make_box(const Params& p) {
  const Vec3 size = p.vec3("size", Vec3(0.1, 0.1, 0.05), true);
  for (int k = 0; k < 3; ++k)
    if (!(size[k] > 0)) p.fail("parameter 'size' must be > 0 (got " + num(size[k]) + ")");
  const Vec3 divd = p.vec3("divisions", Vec3(8, 8, 4), true);
  std::array<int, 3> n{};
  for (int k = 0; k < 3; ++k) n[k] = p.check_int("divisions", divd[k], 1, 10000);
  const double grading = p.scalar("grading", 1.0, 1.0, false, 1e6);
  if (grading > 1.0 && !p.has("grade_toward")) p.fail("parameter 'grading' needs 'grade_toward' [x,y,z]");
  const Vec3 toward = p.vec3("grade_toward", Vec3(0, 0, 0), false);
  const Vec3 lo(-size[0] / 2, -size[1] / 2, 0.0), hi(size[0] / 2, size[1] / 2, size[2]);
  std::array<std::vector<double>, 3> x;
  for (int k = 0; k < 3; ++k) x[k] = graded_nodes(lo[k], hi[k], n[k], toward[k], grading);

  const int nx = n[0], ny = n[1], nz = n[2];
  std::vector<int> id(static_cast<size_t>(nx + 1) * (ny + 1) * (nz + 1), -1);
  auto at = [&](int i, int j, int k) -> int& { return id[(static_cast<size_t>(k) * (ny + 1) + j) * (nx + 1) + i]; };
  std::vector<Vec3> verts;
  for (int k = 0; k <= nz; ++k)
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i)
        if (i == 0 || i == nx || j == 0 || j == ny || k == 0 || k == nz) {
          at(i, j, k) = static_cast<int>(verts.size());
          verts.emplace_back(x[0][i], x[1][j], x[2][k]);
        }
  std::vector<std::array<int, 3>> tris;
  // For fixed axis a, in-plane axes (u, v) with e_u x e_v = e_a.
  const int U[3] = {1, 2, 0}, Vv[3] = {2, 0, 1};
  for (int a = 0; a < 3; ++a) {
    const int u = U[a], v = Vv[a];
    for (int side = 0; side < 2; ++side) {
      const int fixed = side ? n[a] : 0;
      for (int iv = 0; iv < n[v]; ++iv)
        for (int iu = 0; iu < n[u]; ++iu) {
          auto node = [&](int du, int dv) {
            int ijk[3];
            ijk[a] = fixed, ijk[u] = iu + du, ijk[v] = iv + dv;
            return at(ijk[0], ijk[1], ijk[2]);
          };
          const int c00 = node(0, 0), c10 = node(1, 0), c11 = node(1, 1), c01 = node(0, 1);
          if (side) {
            tris.push_back({c00, c10, c11});
            tris.push_back({c00, c11, c01});
          } else {
            tris.push_back({c00, c11, c10});
            tris.push_back({c00, c01, c11});
          }
        }
    }
  }
  return to_mesh(verts, tris);
}

// ---- icosphere ---------------------------------------------------------------------------------

void append_icosphere(double radius, const Vec3& center, int n, bool inward, std::vector<Vec3>& verts,
                      std::vector<std::array<int, 3>>& tris) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  const std::array<Vec3, 12> ico = {Vec3(-1, t, 0), Vec3(1, t, 0),   Vec3(-1, -t, 0), Vec3(1, -t, 0),
                                    Vec3(0, -1, t), Vec3(0, 1, t),   Vec3(0, -1, -t), Vec3(0, 1, -t),
                                    Vec3(t, 0, -1), Vec3(t, 0, 1),   Vec3(-t, 0, -1), Vec3(-t, 0, 1)};
  const int faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9},  {5, 11, 4},
                            {11, 10, 2}, {10, 7, 6}, {7, 1, 8},   {3, 9, 4},  {3, 4, 2},   {3, 2, 6},  {3, 6, 8},
                            {3, 8, 9},   {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  const int base = static_cast<int>(verts.size());
  // Points are keyed by their integer barycentric weights on icosahedron vertices (canonical across faces).
  std::map<std::array<int, 6>, int> index;
  auto point = [&](int va, int wa, int vb, int wb, int vc, int wc) {
    std::array<std::pair<int, int>, 3> w = {{{va, wa}, {vb, wb}, {vc, wc}}};
    std::sort(w.begin(), w.end());
    std::array<int, 6> key{};
    int m = 0;
    for (const auto& [v, wt] : w)
      if (wt > 0) key[m++] = v, key[m++] = wt;
    for (; m < 6; ++m) key[m] = -1;
    auto [it, fresh] = index.try_emplace(key, 0);
    if (fresh) {
      Vec3 q = Vec3::Zero();
      for (const auto& [v, wt] : w)
        if (wt > 0) q += static_cast<double>(wt) * ico[v];
      it->second = static_cast<int>(verts.size());
      verts.push_back(center + radius * q.normalized());
    }
    return it->second;
  };
  for (const auto& f : faces) {
    const int a = f[0], b = f[1], c = f[2];
    auto P = [&](int i, int j) { return point(a, n - i - j, b, i, c, j); };
    for (int j = 0; j < n; ++j)
      for (int i = 0; i + j < n; ++i) {
        tris.push_back({P(i, j), P(i + 1, j), P(i, j + 1)});
        if (i + j + 1 < n) tris.push_back({P(i + 1, j), P(i + 1, j + 1), P(i, j + 1)});
      }
  }
  (void)base;
  if (inward)
    for (size_t k = tris.size() - static_cast<size_t>(20) * n * n; k < tris.size(); ++k) std::swap(tris[k][1], tris[k][2]);
}

int frequency_of(const Params& p, const std::string& freq_name, const std::string& subdiv_name, int def) {
  if (p.has(freq_name) && !subdiv_name.empty() && p.has(subdiv_name))
    p.fail("give either '" + freq_name + "' or '" + subdiv_name + "', not both");
  if (!subdiv_name.empty() && p.has(subdiv_name)) return 1 << p.integer(subdiv_name, 0, 0, 9);
  return p.integer(freq_name, def, 1, 512);
}

SurfaceMesh make_icosphere(const Params& p) {
  const double r = p.scalar("radius", 1.0, 0.0);
  const Vec3 c = p.vec3("center", Vec3::Zero(), false);
  const int n = frequency_of(p, "frequency", "subdivisions", 8);
  std::vector<Vec3> v;
  std::vector<std::array<int, 3>> f;
  append_icosphere(r, c, n, false, v, f);
  return to_mesh(v, f);
}

SurfaceMesh make_shell(const Params& p) {
  const double ro = p.scalar("outer_radius", 1.0, 0.0);
  const double ri = p.scalar("inner_radius", 0.5, 0.0);
  if (!(ri < ro)) p.fail("parameter 'inner_radius' must be < outer_radius (got " + num(ri) + " >= " + num(ro) + ")");
  const Vec3 c = p.vec3("center", Vec3::Zero(), false);
  if (p.has("frequency") && (p.has("outer_frequency") || p.has("inner_frequency")))
    p.fail("give either 'frequency' or 'outer_frequency'/'inner_frequency', not both");
  const int f = p.integer("frequency", 8, 1, 512);
  const int fo = p.integer("outer_frequency", f, 1, 512);
  const int fi = p.integer("inner_frequency", f, 1, 512);
  std::vector<Vec3> v;
  std::vector<std::array<int, 3>> t;
  append_icosphere(ro, c, fo, false, v, t);
  append_icosphere(ri, c, fi, true, v, t);
  return to_mesh(v, t);
}

// ---- UV-sphere-like surfaces -------------------------------------------------------------------

/// Closed genus-0 surface from `rings` rings of `segments` points between two poles (V = rings*segments + 2,
/// F = 2V - 4). pos(k, phi) gives ring k (0 = next to the top pole); odd rings are rotated by half a segment.
/// The surface faces outward when the top pole is "up", phi increases counter-clockwise seen from above and rings
/// run from top to bottom.
SurfaceMesh uv_surface(int rings, int segments, const Vec3& top, const Vec3& bottom,
                       const std::function<Vec3(int, double)>& pos) {
  std::vector<Vec3> v;
  std::vector<std::array<int, 3>> f;
  v.push_back(top);
  auto offset = [](int k) { return (k % 2) ? 0.5 : 0.0; };
  for (int k = 0; k < rings; ++k)
    for (int s = 0; s < segments; ++s) v.push_back(pos(k, 2.0 * kPi * (s + offset(k)) / segments));
  v.push_back(bottom);
  const int S = segments;
  auto R = [&](int k, int s) { return 1 + k * S + ((s % S) + S) % S; };
  for (int s = 0; s < S; ++s) f.push_back({0, R(0, s), R(0, s + 1)});
  for (int k = 0; k + 1 < rings; ++k) {
    const double d = offset(k + 1) - offset(k);
    for (int s = 0; s < S; ++s) {
      const int a0 = R(k, s), a1 = R(k, s + 1), b0 = R(k + 1, s), b1 = R(k + 1, s + 1);
      if (d > 0) {  // b0 lies between a0 and a1
        f.push_back({a0, b0, a1});
        f.push_back({a1, b0, b1});
      } else {  // a0 lies between b0 and b1 (or aligned)
        f.push_back({a0, b0, b1});
        f.push_back({a0, b1, a1});
      }
    }
  }
  const int last = static_cast<int>(v.size()) - 1;
  for (int s = 0; s < S; ++s) f.push_back({R(rings - 1, s), last, R(rings - 1, s + 1)});
  return to_mesh(v, f);
}

/// Parameters t_1..t_n of n rings evenly spaced by arc length along a meridian c(t), t in [0,1] from pole to pole.
std::vector<double> arc_length_params(int n, const std::function<Eigen::Vector2d(double)>& c) {
  const int samples = 4000;
  std::vector<double> len(samples + 1, 0.0);
  Eigen::Vector2d prev = c(0.0);
  for (int i = 1; i <= samples; ++i) {
    const Eigen::Vector2d q = c(static_cast<double>(i) / samples);
    len[i] = len[i - 1] + (q - prev).norm();
    prev = q;
  }
  std::vector<double> t(n);
  int j = 0;
  for (int k = 1; k <= n; ++k) {
    const double target = len[samples] * k / (n + 1);
    while (j < samples && len[j + 1] < target) ++j;
    const double w = (target - len[j]) / std::max(len[j + 1] - len[j], 1e-300);
    t[k - 1] = (j + w) / samples;
  }
  return t;
}

/// Affinely maps the mesh's bounding box onto `extent` centred at `center`.
void fit_box(SurfaceMesh& m, const Vec3& extent, const Vec3& center) {
  const Vec3 lo = m.vertices.colwise().minCoeff().transpose(), hi = m.vertices.colwise().maxCoeff().transpose();
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i)
    for (int k = 0; k < 3; ++k)
      m.vertices(i, k) = center[k] + extent[k] * ((m.vertices(i, k) - lo[k]) / (hi[k] - lo[k]) - 0.5);
}

SurfaceMesh make_capsule(const Params& p) {
  const double r = p.scalar("radius", 0.02, 0.0);
  const double len = p.scalar("length", 0.06, 0.0, false);
  const int S = p.integer("segments", 24, 3, 100000);
  const int Rc = p.integer("rings", 6, 1, 100000);
  const int auto_cyl = len > 0 ? std::max(1, static_cast<int>(std::lround(len / (0.5 * kPi * r / Rc)))) : 0;
  const int C = p.integer("cylinder_rings", auto_cyl, len > 0 ? 1 : 0, 100000);
  if (len == 0.0 && C != 0) p.fail("parameter 'cylinder_rings' must be 0 when length is 0");
  // Ring (z, radius) list from top to bottom.
  std::vector<std::pair<double, double>> ring;
  for (int k = 1; k <= Rc; ++k) {
    const double th = 0.5 * kPi * k / Rc;
    ring.push_back({0.5 * len + r * std::cos(th), k == Rc ? r : r * std::sin(th)});
  }
  for (int m = 1; m < C; ++m) ring.push_back({0.5 * len - len * m / C, r});
  for (int k = Rc; k >= 1; --k) {
    if (k == Rc && C == 0) continue;  // sphere: the equator is shared
    const double th = 0.5 * kPi * k / Rc;
    ring.push_back({-0.5 * len - r * std::cos(th), k == Rc ? r : r * std::sin(th)});
  }
  return uv_surface(static_cast<int>(ring.size()), S, Vec3(0, 0, 0.5 * len + r), Vec3(0, 0, -0.5 * len - r),
                    [&](int k, double phi) {
                      return Vec3(ring[k].second * std::cos(phi), ring[k].second * std::sin(phi), ring[k].first);
                    });
}

// ---- organ-like shapes (paper Table 1 sizes) ---------------------------------------------------

double sgnpow(double x, double e) { return std::copysign(std::pow(std::abs(x), e), x); }

SurfaceMesh make_tissue(const Params& p) {
  const double scale = p.scalar("scale", 1.0, 0.0);
  const Vec3 c = p.vec3("center", Vec3::Zero(), false);
  // Rounded-rectangle profile (superellipse, exponent 4) of a 0.06 x 0.04 x 0.015 m slab; poles on the z axis.
  const double a = 0.03, b = 0.02, h = 0.0075, e = 0.5;
  const double rmean = 0.5 * (a + b);
  auto profile = [&](double t) {  // (radial fraction, z) for t in [0,1] from top to bottom
    const double psi = kPi * t;
    return Eigen::Vector2d(std::pow(std::abs(std::sin(psi)), e), h * sgnpow(std::cos(psi), e));
  };
  const int rings = 12, segments = 19;
  const std::vector<double> tk = arc_length_params(
      rings, [&](double t) { Eigen::Vector2d q = profile(t); return Eigen::Vector2d(q[1], rmean * q[0]); });
  SurfaceMesh m = uv_surface(rings, segments, Vec3(0, 0, h), Vec3(0, 0, -h), [&](int k, double phi) {
    const Eigen::Vector2d q = profile(tk[k]);
    return Vec3(a * q[0] * std::cos(phi), b * q[0] * std::sin(phi), q[1]);
  });
  fit_box(m, scale * Vec3(2 * a, 2 * b, 2 * h), c);
  return m;
}

SurfaceMesh make_tumor(const Params& p) {
  const double scale = p.scalar("scale", 1.0, 0.0);
  const Vec3 c = p.vec3("center", Vec3::Zero(), false);
  const double r0 = 0.015;
  // Star-shaped: a sphere with a smooth, fixed radial perturbation (lumps of about +-8 %).
  auto radius = [&](const Vec3& d) {
    return r0 * (1.0 + 0.06 * std::sin(3.0 * d.x() + 0.7) * std::cos(2.0 * d.y() - 0.3) +
                 0.05 * std::cos(4.0 * d.z() + 1.1 * d.x() + 0.4) + 0.04 * std::sin(5.0 * d.y() + 2.0 * d.z() + 1.3) -
                 0.07 * d.z() * d.z());
  };
  const int rings = 20, segments = 24;
  auto dir = [&](double th, double phi) {
    return Vec3(std::sin(th) * std::cos(phi), std::sin(th) * std::sin(phi), std::cos(th));
  };
  const Vec3 top = dir(0, 0), bottom = dir(kPi, 0);
  SurfaceMesh m = uv_surface(rings, segments, c + scale * radius(top) * top, c + scale * radius(bottom) * bottom,
                             [&](int k, double phi) {
                               const Vec3 d = dir(kPi * (k + 1) / (rings + 1), phi);
                               return Vec3(c + scale * radius(d) * d);
                             });
  return m;
}

SurfaceMesh make_kidney(const Params& p) {
  const double scale = p.scalar("scale", 1.0, 0.0);
  const Vec3 c = p.vec3("center", Vec3::Zero(), false);
  // Poles on the long x axis; elliptic cross-sections in y-z whose centres are shifted toward +y in the middle
  // (bean bend, concave side -y) and dented on the -y side near the middle (hilum).
  const double a = 0.055, b = 0.03, cz = 0.025;
  const double bend = 0.22, dent = 0.4, sigma_u = 0.28, sigma_phi = 0.75;
  const int rings = 38, segments = 34;
  auto width = [](double u) { return std::sqrt(std::max(0.0, 1.0 - u * u)); };
  const std::vector<double> tk = arc_length_params(rings, [&](double t) {
    const double u = std::cos(kPi * t);
    return Eigen::Vector2d(a * u, 0.5 * (b + cz) * width(u));
  });
  auto center_y = [&](double u) { return bend * b * (1.0 - u * u); };
  SurfaceMesh m = uv_surface(rings, segments, Vec3(a, center_y(1.0), 0), Vec3(-a, center_y(-1.0), 0),
                             [&](int k, double phi) {
                               const double u = std::cos(kPi * tk[k]);
                               const double w = width(u);
                               // angular distance of phi from the -y direction (phi = pi)
                               const double dphi = std::remainder(phi - kPi, 2.0 * kPi);
                               const double s = 1.0 - dent * std::exp(-(u / sigma_u) * (u / sigma_u)) *
                                                          std::exp(-(dphi / sigma_phi) * (dphi / sigma_phi));
                               return Vec3(a * u, center_y(u) + b * w * s * std::cos(phi), cz * w * s * std::sin(phi));
                             });
  fit_box(m, scale * Vec3(0.11, 0.06, 0.05), c);
  return m;
}

}  // namespace

SurfaceMesh generate_mesh(const MeshRecipe& recipe) {
  const Kind* k = find_kind(recipe.kind);
  if (!k) throw Error("unknown mesh generator '" + recipe.kind + "' (expected " + kind_list() + ")");
  const Params p(*k, recipe);
  const std::string& n = recipe.kind;
  if (n == "box") return make_box(p);
  if (n == "icosphere") return make_icosphere(p);
  if (n == "shell") return make_shell(p);
  if (n == "capsule") return make_capsule(p);
  if (n == "tissue") return make_tissue(p);
  if (n == "tumor") return make_tumor(p);
  return make_kidney(p);
}

std::vector<std::string> mesh_generator_kinds() {
  std::vector<std::string> out;
  for (const Kind& k : kinds()) out.emplace_back(k.name);
  return out;
}

std::string mesh_generator_help(const std::string& kind) {
  const Kind* k = find_kind(kind);
  if (!k) throw Error("unknown mesh generator '" + kind + "' (expected " + kind_list() + ")");
  return k->help;
}

}  // namespace organbem
