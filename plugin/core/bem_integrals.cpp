#include "bem_integrals.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

namespace organbem {

IntegrationRules make_integration_rules(const QuadratureOptions& options, double poisson_ratio) {
  validate_quadrature(options);
  IntegrationRules r;
  r.options = options;
  r.near_rule = triangle_rule(options.near_order);
  r.far_rule = triangle_rule(options.far_order);
  r.singular_rule = duffy_rule(options.singular_order);
  r.poisson_ratio = poisson_ratio;
  return r;
}

ElementGeometry make_element(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  ElementGeometry e;
  e.p = {a, b, c};
  const Eigen::Vector3d cr = (b - a).cross(c - a);
  e.area = 0.5 * cr.norm();
  e.n = cr.normalized();
  e.size = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
  e.centroid = (a + b + c) / 3.0;
  return e;
}

KernelPair::KernelPair(double nu)
    : cu(1.0 / (16.0 * std::numbers::pi * (1.0 - nu))),
      cp(-1.0 / (8.0 * std::numbers::pi * (1.0 - nu))),
      a(1.0 - 2.0 * nu),
      b(3.0 - 4.0 * nu) {}

void KernelPair::displacement(const Eigen::Vector3d& x, const Eigen::Vector3d& y, double* out) const {
  const Eigen::Vector3d d = y - x;
  const double ir = 1.0 / d.norm();
  const Eigen::Vector3d r = d * ir;
  for (int l = 0; l < 3; ++l)
    for (int k = 0; k < 3; ++k) out[3 * l + k] = cu * ir * ((l == k ? b : 0.0) + r[l] * r[k]);
}

void KernelPair::traction(const Eigen::Vector3d& x, const Eigen::Vector3d& y, const Eigen::Vector3d& n,
                          double* out) const {
  const Eigen::Vector3d d = y - x;
  const double ir = 1.0 / d.norm();
  const Eigen::Vector3d r = d * ir;
  const double drdn = r.dot(n);
  for (int l = 0; l < 3; ++l)
    for (int k = 0; k < 3; ++k)
      out[3 * l + k] = cp * ir * ir * (drdn * ((l == k ? a : 0.0) + 3.0 * r[l] * r[k]) - a * (r[l] * n[k] - r[k] * n[l]));
}

void prepare_element(ElementGeometry& e, const IntegrationRules& rules) {
  auto map = [&](const TriangleRule& rule, std::vector<QuadPoint>& pts) {
    pts.clear();
    for (size_t q = 0; q < rule.points.size(); ++q) {
      const double l1 = rule.points[q][0], l2 = rule.points[q][1], l0 = 1.0 - l1 - l2;
      const Eigen::Vector3d y = l0 * e.p[0] + l1 * e.p[1] + l2 * e.p[2];
      const double w = rule.weights[q] * 2.0 * e.area;
      pts.push_back({{y[0], y[1], y[2]}, {w * l0, w * l1, w * l2, 0.0}});
    }
  };
  map(rules.far_rule, e.far_points);
  map(rules.near_rule, e.near_points);
}

namespace {

// True if this CPU runs the AVX2 + FMA builds of the kernels (checked once per kernel, at load time).
bool cpu_has_avx2_fma() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

constexpr int kChunk = 64;  // points mapped per batch

// Maps points [start, start + count) of `rule` onto the sub-triangle with parent barycentric corners B0, B1, B2
// (physical area `area`); with `shift`, wnh gets the weights of the shape functions minus N_c(x).
void map_points(const ElementGeometry& e, const TriangleRule& rule, const Eigen::Vector3d& B0,
                const Eigen::Vector3d& B1, const Eigen::Vector3d& B2, double area, int start, int count,
                QuadPoint* pts, const double* shift, double (*wnh)[4]) {
  const double scale = 2.0 * area;
  for (int i = 0; i < count; ++i) {
    const int q = start + i;
    const double l1 = rule.points[q][0], l2 = rule.points[q][1], l0 = 1.0 - l1 - l2;
    const Eigen::Vector3d beta = l0 * B0 + l1 * B1 + l2 * B2;
    const Eigen::Vector3d y = beta[0] * e.p[0] + beta[1] * e.p[1] + beta[2] * e.p[2];
    const double w = rule.weights[q] * scale;
    pts[i] = {{y[0], y[1], y[2]}, {w * beta[0], w * beta[1], w * beta[2], 0.0}};
    if (shift) {
      for (int c = 0; c < 3; ++c) wnh[i][c] = w * (beta[c] - shift[c]);
      wnh[i][3] = 0.0;
    }
  }
}

// Splits the sub-triangle B0, B1, B2 in four while x is closer than subdivide_ratio sizes (up to max_depth) and
// hands every leaf to leaf(far, B0, B1, B2, area); far = the leaf is beyond far_ratio sizes.
template <class Leaf>
void subdivide(const Eigen::Vector3d& x, const ElementGeometry& e, const QuadratureOptions& o,
               const Eigen::Vector3d& B0, const Eigen::Vector3d& B1, const Eigen::Vector3d& B2, double area,
               int depth, Leaf& leaf) {
  const Eigen::Vector3d q0 = B0[0] * e.p[0] + B0[1] * e.p[1] + B0[2] * e.p[2];
  const Eigen::Vector3d q1 = B1[0] * e.p[0] + B1[1] * e.p[1] + B1[2] * e.p[2];
  const Eigen::Vector3d q2 = B2[0] * e.p[0] + B2[1] * e.p[1] + B2[2] * e.p[2];
  const double size = std::max({(q1 - q0).norm(), (q2 - q1).norm(), (q0 - q2).norm()});
  const double ratio = (x - (q0 + q1 + q2) / 3.0).norm() / size * (1.0 + 1e-9);
  if (ratio < o.subdivide_ratio && depth < o.max_depth) {
    const Eigen::Vector3d m01 = 0.5 * (B0 + B1), m12 = 0.5 * (B1 + B2), m20 = 0.5 * (B2 + B0);
    const double a4 = 0.25 * area;
    subdivide(x, e, o, B0, m01, m20, a4, depth + 1, leaf);
    subdivide(x, e, o, m01, B1, m12, a4, depth + 1, leaf);
    subdivide(x, e, o, m20, m12, B2, a4, depth + 1, leaf);
    subdivide(x, e, o, m01, m12, m20, a4, depth + 1, leaf);
    return;
  }
  leaf(ratio >= o.far_ratio, B0, B1, B2, area);
}

const Eigen::Vector3d kE0(1, 0, 0), kE1(0, 1, 0), kE2(0, 0, 1);

// Per point: g moments (ir, ir r r^T: 7 + pad) and h moments (b = r.n / r^2, b r r^T, (r x n) / r^2: 10 + 2 pad),
// each added to the corner's vertex (h) and G slot (g) with the corner's weight. Written with 4-lane vectors (GCC
// vector extensions: one AVX2 FMA per lane group in the AVX2 build, two SSE2 operations in the baseline one).
typedef double Lane4 __attribute__((vector_size(32), aligned(8), may_alias));

// Per lane: 1 / r, the unit direction r / |r|, 1 / r^2 and b = (r . n) / r^2 for the separations (dx, dy, dz) and
// the normal n (N: one normal, or one per lane).
struct LaneKernel {
  Lane4 ir, r0, r1, r2, ir2, bn;
};

template <class N>
inline __attribute__((always_inline)) LaneKernel lane_kernel(Lane4 dx, Lane4 dy, Lane4 dz, N n0, N n1, N n2) {
  const Lane4 rr = dx * dx + dy * dy + dz * dz;
  Lane4 root;
  for (int i = 0; i < 4; ++i) root[i] = std::sqrt(rr[i]);
  LaneKernel k;
  k.ir = 1.0 / root;
  k.r0 = dx * k.ir, k.r1 = dy * k.ir, k.r2 = dz * k.ir;
  k.ir2 = k.ir * k.ir;
  k.bn = k.ir2 * (k.r0 * n0 + k.r1 * n1 + k.r2 * n2);
  return k;
}

// With r = y - x and rr = r^ r^T the element integrals are
//   g_c = cu sum wN_c / r ((3-4nu) I + rr),
//   h_c = cp sum wNh_c / r^2 [drdn ((1-2nu) I + 3 rr) - (1-2nu)(r^ n^T - n r^T)],
// so 17 scalar moments per corner suffice (finalize_far_h / finalize_far_g make the 3x3 blocks). wh (or null: the
// points' own weights) holds the h part's weights wNh, which differ on a singular element (N_c - N_c(x)).
// Compiled twice (AVX2 + FMA and baseline x86-64) and picked once by the CPU's features (cpuid): the same binary
// runs everywhere; the choice changes only rounding, never the quadrature. (GCC's target_clones("arch=haswell") is
// not used: it dispatches on the CPU *model*, so AMD CPUs with AVX2 got the baseline clone.)
inline __attribute__((always_inline)) void far_body(const double* xp, const ElementGeometry& e,
                                                    const QuadPoint* pts, const double (*wh)[4], std::size_t np,
                                                    const int v[3], const int slot[3], double* __restrict acc_h,
                                                    double* __restrict acc_g) {
  const double x0 = xp[0], x1 = xp[1], x2 = xp[2];
  const double n0 = e.n[0], n1 = e.n[1], n2 = e.n[2];
  // Sums over this element's points stay in registers (15 four-lane accumulators, named so that none lives in
  // memory); the vertex / slot rows are touched once per element. Points go in groups of four so that the square
  // roots and divisions are vector operations.
  Lane4 a00 = {}, a01 = {}, a02 = {}, a10 = {}, a11 = {}, a12 = {}, a20 = {}, a21 = {}, a22 = {};
  Lane4 b00 = {}, b01 = {}, b10 = {}, b11 = {}, b20 = {}, b21 = {};
  for (std::size_t start = 0; start < np; start += 4) {
    const std::size_t count = std::min<std::size_t>(4, np - start);
    Lane4 dx = {}, dy = {}, dz = {}, w0 = {}, w1 = {}, w2 = {}, v0 = {}, v1 = {}, v2 = {};
    for (std::size_t i = 0; i < count; ++i) {
      const QuadPoint& p = pts[start + i];
      dx[i] = p.y[0] - x0;
      dy[i] = p.y[1] - x1;
      dz[i] = p.y[2] - x2;
      w0[i] = p.wn[0];
      w1[i] = p.wn[1];
      w2[i] = p.wn[2];
      const double* hw = wh ? wh[start + i] : p.wn;
      v0[i] = hw[0];
      v1[i] = hw[1];
      v2[i] = hw[2];
    }
    for (std::size_t i = count; i < 4; ++i) dx[i] = 1.0;  // padding lanes: r = 1, zero weights
    const LaneKernel k = lane_kernel(dx, dy, dz, n0, n1, n2);
    const Lane4 ir = k.ir, r0 = k.r0, r1 = k.r1, r2u = k.r2, ir2 = k.ir2, bn = k.bn;
    const Lane4 c0 = ir2 * (r1 * n2 - r2u * n1), c1 = ir2 * (r2u * n0 - r0 * n2), c2 = ir2 * (r0 * n1 - r1 * n0);
    for (std::size_t i = 0; i < count; ++i) {
      const double q0 = r0[i], q1 = r1[i], q2 = r2u[i], iri = ir[i], bi = bn[i];
      const Lane4 rr0 = {1.0, q0 * q0, q1 * q1, q2 * q2};
      const Lane4 rr1 = {q0 * q1, q0 * q2, q1 * q2, 0.0};
      const Lane4 g0 = iri * rr0, g1 = iri * rr1;
      const Lane4 h0 = bi * rr0, h1 = bi * rr1;
      const Lane4 h2 = {c0[i], c1[i], c2[i], 0.0};
      const double u0 = w0[i], u1 = w1[i], u2 = w2[i], t0 = v0[i], t1 = v1[i], t2 = v2[i];
      a00 += h0 * t0, a01 += h1 * t0, a02 += h2 * t0, b00 += g0 * u0, b01 += g1 * u0;
      a10 += h0 * t1, a11 += h1 * t1, a12 += h2 * t1, b10 += g0 * u1, b11 += g1 * u1;
      a20 += h0 * t2, a21 += h1 * t2, a22 += h2 * t2, b20 += g0 * u2, b21 += g1 * u2;
    }
  }
  const Lane4 ha[3][3] = {{a00, a01, a02}, {a10, a11, a12}, {a20, a21, a22}};
  const Lane4 ga[3][2] = {{b00, b01}, {b10, b11}, {b20, b21}};
  for (int c = 0; c < 3; ++c) {
    Lane4* h = reinterpret_cast<Lane4*>(acc_h + 12 * static_cast<std::size_t>(v[c]));
    h[0] += ha[c][0];
    h[1] += ha[c][1];
    h[2] += ha[c][2];
    if (slot[c] >= 0) {
      Lane4* g = reinterpret_cast<Lane4*>(acc_g + 8 * static_cast<std::size_t>(slot[c]));
      g[0] += ga[c][0];
      g[1] += ga[c][1];
    }
  }
}

using FarFn = void (*)(const double*, const ElementGeometry&, const QuadPoint*, const double (*)[4], std::size_t,
                       const int*, const int*, double*, double*);

__attribute__((target("avx2,fma"))) void far_avx2(const double* xp, const ElementGeometry& e, const QuadPoint* pts,
                                                   const double (*wh)[4], std::size_t np, const int* v,
                                                   const int* slot, double* acc_h, double* acc_g) {
  far_body(xp, e, pts, wh, np, v, slot, acc_h, acc_g);
}

void far_baseline(const double* xp, const ElementGeometry& e, const QuadPoint* pts, const double (*wh)[4],
                  std::size_t np, const int* v, const int* slot, double* acc_h, double* acc_g) {
  far_body(xp, e, pts, wh, np, v, slot, acc_h, acc_g);
}

const FarFn kFar = cpu_has_avx2_fma() ? &far_avx2 : &far_baseline;

// Adds the moments of `rule` mapped onto the sub-triangle B0, B1, B2 (area `area`); `shift` (or null) holds N_c(x),
// subtracted from the shape functions of the h part.
void rule_moments(const Eigen::Vector3d& x, const ElementGeometry& e, const TriangleRule& rule,
                  const Eigen::Vector3d& B0, const Eigen::Vector3d& B1, const Eigen::Vector3d& B2, double area,
                  const double* shift, const int* v, const int* s, double* acc_h, double* acc_g) {
  QuadPoint pts[kChunk];
  double wnh[kChunk][4];
  const int total = static_cast<int>(rule.points.size());
  for (int start = 0; start < total; start += kChunk) {
    const int count = std::min(kChunk, total - start);
    map_points(e, rule, B0, B1, B2, area, start, count, pts, shift, wnh);
    kFar(x.data(), e, pts, shift ? wnh : nullptr, static_cast<std::size_t>(count), v, s, acc_h, acc_g);
  }
}

// Adds the moments of element e split adaptively around x (x near it, not on it).
void subdivided_moments(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                        const int* v, const int* s, double* acc_h, double* acc_g) {
  auto leaf = [&](bool far, const Eigen::Vector3d& B0, const Eigen::Vector3d& B1, const Eigen::Vector3d& B2,
                  double area) {
    rule_moments(x, e, far ? rules.far_rule : rules.near_rule, B0, B1, B2, area, nullptr, v, s, acc_h, acc_g);
  };
  subdivide(x, e, rules.options, kE0, kE1, kE2, e.area, 0, leaf);
}

constexpr int kCorners[3] = {0, 1, 2};  // per-element moments: corner c in row c

// One element's per-corner moments turned into its 3x3 blocks.
void finalize_corners(const KernelPair& kc, const double* hm, const double* gm, ElementIntegrals& out) {
  for (int c = 0; c < 3; ++c) {
    finalize_far_h(kc, hm + 12 * c, out.h[c]);
    finalize_far_g(kc, gm + 8 * c, out.g[c]);
  }
}

// out[i] = {a[i], b[i], c[i], d[i]}. __builtin_shufflevector (constant indices: 0-3 pick from the first vector, 4-7
// from the second) exists in gcc >= 12 and clang; the values are only moved, never computed.
inline __attribute__((always_inline)) void transpose4(Lane4 a, Lane4 b, Lane4 c, Lane4 d, Lane4 out[4]) {
  const Lane4 t0 = __builtin_shufflevector(a, b, 0, 4, 2, 6), t1 = __builtin_shufflevector(a, b, 1, 5, 3, 7);
  const Lane4 t2 = __builtin_shufflevector(c, d, 0, 4, 2, 6), t3 = __builtin_shufflevector(c, d, 1, 5, 3, 7);
  out[0] = __builtin_shufflevector(t0, t2, 0, 1, 4, 5);
  out[1] = __builtin_shufflevector(t1, t3, 0, 1, 4, 5);
  out[2] = __builtin_shufflevector(t0, t2, 2, 3, 6, 7);
  out[3] = __builtin_shufflevector(t1, t3, 2, 3, 6, 7);
}

// Four elements at once, one per lane: no shuffles while integrating, one 4 x 4 transpose per group of four moments
// and corner at the end. Moment j of point q is s[q][j] (h: b, b rr (6), pad, (r x n) / r^2 (3), pad; g: 1/r,
// rr / r (6), pad), summed over the points with the corner weights.
template <int FixedPoints>
inline __attribute__((always_inline)) void far_block_body(const double* xp, const double* d, int points,
                                                          unsigned lanes, const int* v, const int* slot,
                                                          double* __restrict acc_h, double* __restrict acc_g) {
  if (FixedPoints > 0) points = FixedPoints;
  // Far rules up to order 4 in one pass (larger ones in passes of 16 points); the default 3-point rule compiled
  // with its point count known so that the weights stay in registers.
  constexpr int kMaxPoints = FixedPoints > 0 ? FixedPoints : 16;
  const Lane4 n0 = *reinterpret_cast<const Lane4*>(d), n1 = *reinterpret_cast<const Lane4*>(d + 4),
              n2 = *reinterpret_cast<const Lane4*>(d + 8);
  alignas(32) Lane4 acc[3][20] = {};
  for (int q0 = 0; q0 < points; q0 += kMaxPoints) {
    const int count = FixedPoints > 0 ? FixedPoints : std::min(kMaxPoints, points - q0);
    alignas(32) Lane4 s[kMaxPoints][20];
    for (int q = 0; q < count; ++q) {
      const double* p = d + 12 + 24 * (q0 + q);
      const Lane4 dx = *reinterpret_cast<const Lane4*>(p) - xp[0];
      const Lane4 dy = *reinterpret_cast<const Lane4*>(p + 4) - xp[1];
      const Lane4 dz = *reinterpret_cast<const Lane4*>(p + 8) - xp[2];
      const LaneKernel k = lane_kernel(dx, dy, dz, n0, n1, n2);
      const Lane4 ir = k.ir, r0 = k.r0, r1 = k.r1, r2u = k.r2, ir2 = k.ir2, bn = k.bn;
      const Lane4 q00 = r0 * r0, q11 = r1 * r1, q22 = r2u * r2u, q01 = r0 * r1, q02 = r0 * r2u, q12 = r1 * r2u;
      Lane4* o = s[q];
      o[0] = bn, o[1] = bn * q00, o[2] = bn * q11, o[3] = bn * q22;
      o[4] = bn * q01, o[5] = bn * q02, o[6] = bn * q12, o[7] = Lane4{};
      o[8] = ir2 * (r1 * n2 - r2u * n1), o[9] = ir2 * (r2u * n0 - r0 * n2), o[10] = ir2 * (r0 * n1 - r1 * n0);
      o[11] = Lane4{};
      o[12] = ir, o[13] = ir * q00, o[14] = ir * q11, o[15] = ir * q22;
      o[16] = ir * q01, o[17] = ir * q02, o[18] = ir * q12, o[19] = Lane4{};
    }
    for (int c = 0; c < 3; ++c) {
      Lane4 w[kMaxPoints];
      for (int q = 0; q < count; ++q) w[q] = *reinterpret_cast<const Lane4*>(d + 12 + 24 * (q0 + q) + 12 + 4 * c);
      for (int j = 0; j < 20; ++j) {
        if (j == 7 || j == 11 || j == 19) continue;
        Lane4 sum = acc[c][j];
        for (int q = 0; q < count; ++q) sum += s[q][j] * w[q];
        acc[c][j] = sum;
      }
    }
  }
  for (int c = 0; c < 3; ++c) {
    Lane4 t[5][4];
    for (int grp = 0; grp < 5; ++grp)
      transpose4(acc[c][4 * grp], acc[c][4 * grp + 1], acc[c][4 * grp + 2], acc[c][4 * grp + 3], t[grp]);
    for (int l = 0; l < 4; ++l) {
      if (!(lanes >> l & 1u)) continue;
      Lane4* h = reinterpret_cast<Lane4*>(acc_h + 12 * static_cast<std::size_t>(v[3 * l + c]));
      h[0] += t[0][l];
      h[1] += t[1][l];
      h[2] += t[2][l];
      const int sl = slot[3 * l + c];
      if (sl >= 0) {
        Lane4* g = reinterpret_cast<Lane4*>(acc_g + 8 * static_cast<std::size_t>(sl));
        g[0] += t[3][l];
        g[1] += t[4][l];
      }
    }
  }
}

using FarBlockFn = void (*)(const double*, const double*, int, unsigned, const int*, const int*, double*, double*);

__attribute__((target("avx2,fma"))) void far_block_avx2(const double* xp, const double* d, int points,
                                                         unsigned lanes, const int* v, const int* slot, double* acc_h,
                                                         double* acc_g) {
  if (points == 3) return far_block_body<3>(xp, d, points, lanes, v, slot, acc_h, acc_g);
  far_block_body<0>(xp, d, points, lanes, v, slot, acc_h, acc_g);
}

void far_block_baseline(const double* xp, const double* d, int points, unsigned lanes, const int* v,
                        const int* slot, double* acc_h, double* acc_g) {
  if (points == 3) return far_block_body<3>(xp, d, points, lanes, v, slot, acc_h, acc_g);
  far_block_body<0>(xp, d, points, lanes, v, slot, acc_h, acc_g);
}

const FarBlockFn kFarBlock = cpu_has_avx2_fma() ? &far_block_avx2 : &far_block_baseline;

constexpr int kSymmetric[9] = {0, 3, 4, 3, 1, 5, 4, 5, 2};

}  // namespace

void accumulate_subdivided_points(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                                  const int v[3], const int s[3], FarMoments& m) {
  subdivided_moments(x, e, rules, v, s, m.h.data(), m.g.data());
}

void accumulate_far_points(const Eigen::Vector3d& x, const ElementGeometry& e, const std::vector<QuadPoint>& pts,
                           const int v[3], const int s[3], FarMoments& m) {
  kFar(x.data(), e, pts.data(), nullptr, pts.size(), v, s, m.h.data(), m.g.data());
}

FarBlocks make_far_blocks(const std::vector<ElementGeometry>& elements) {
  FarBlocks fb;
  const int nf = static_cast<int>(elements.size());
  fb.points = nf > 0 ? static_cast<int>(elements.front().far_points.size()) : 0;
  fb.blocks = (nf + 3) / 4;
  fb.data.assign(static_cast<std::size_t>(fb.blocks) * fb.stride(), 0.0);
  for (int t = 0; t < 4 * fb.blocks; ++t) {
    const ElementGeometry& e = elements[std::min(t, nf - 1)];
    double* d = fb.data.data() + static_cast<std::size_t>(t / 4) * fb.stride();
    const int l = t % 4;
    for (int k = 0; k < 3; ++k) d[4 * k + l] = e.n[k];
    for (int q = 0; q < fb.points; ++q) {
      const QuadPoint& p = e.far_points[q];
      for (int k = 0; k < 3; ++k) {
        d[12 + 24 * q + 4 * k + l] = p.y[k];
        d[12 + 24 * q + 12 + 4 * k + l] = p.wn[k];
      }
    }
  }
  return fb;
}

void accumulate_far_block(const Eigen::Vector3d& x, const FarBlocks& blocks, int b, unsigned lanes, const int* v,
                          const int* s, FarMoments& m) {
  kFarBlock(x.data(), blocks.data.data() + static_cast<std::size_t>(b) * blocks.stride(), blocks.points, lanes, v, s,
            m.h.data(), m.g.data());
}

void finalize_far_h(const KernelPair& kc, const double* m, double h[9]) {
  // Layout: m[0] b, m[1..6] b r r^T (xx, yy, zz, xy, xz, yz), m[7] pad, m[8..10] C = sum w (r x n) / r^2, m[11] pad.
  // Antisymmetric part: sum w (r_l n_k - r_k n_l) / r^2 = eps_lkm C_m.
  const double anti[9] = {0.0, m[10], -m[9], -m[10], 0.0, m[8], m[9], -m[8], 0.0};
  for (int l = 0; l < 3; ++l)
    for (int k = 0; k < 3; ++k)
      h[3 * l + k] = kc.cp * ((l == k ? kc.a * m[0] : 0.0) + 3.0 * m[1 + kSymmetric[3 * l + k]] - kc.a * anti[3 * l + k]);
}

void finalize_far_g(const KernelPair& kc, const double* m, double g[9]) {
  for (int l = 0; l < 3; ++l)
    for (int k = 0; k < 3; ++k) g[3 * l + k] = kc.cu * ((l == k ? kc.b * m[0] : 0.0) + m[1 + kSymmetric[3 * l + k]]);
}

void integrate_regular(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                       ElementIntegrals& out) {
  alignas(32) double hm[36] = {}, gm[24] = {};
  const QuadratureOptions& o = rules.options;
  // Whole element on the rules mapped once by prepare_element, unless near. Thresholds are lowered by 1e-9 relative
  // so that ratios that hit them exactly on structured meshes take the same branch whatever the rounding of the
  // scaled coordinates (results must not depend on units).
  const double ratio = (x - e.centroid).norm() / e.size * (1.0 + 1e-9);
  if (!e.far_points.empty() && (ratio >= o.subdivide_ratio || o.max_depth == 0)) {
    const std::vector<QuadPoint>& pts = ratio >= o.far_ratio ? e.far_points : e.near_points;
    kFar(x.data(), e, pts.data(), nullptr, pts.size(), kCorners, kCorners, hm, gm);
  } else {
    subdivided_moments(x, e, rules, kCorners, kCorners, hm, gm);
  }
  finalize_corners(KernelPair(rules.poisson_ratio), hm, gm, out);
}

void integrate_regular_g(const Eigen::Vector3d& x, const ElementGeometry& e, const IntegrationRules& rules,
                         double g[3][9]) {
  ElementIntegrals tmp;
  integrate_regular(x, e, rules, tmp);
  std::memcpy(g, tmp.g, sizeof(tmp.g));
}

void integrate_singular(const Eigen::Vector3d& x, const Eigen::Vector3d& bx, const ElementGeometry& e,
                        const IntegrationRules& rules, ElementIntegrals& out) {
  const double shift[3] = {bx[0], bx[1], bx[2]};
  const Eigen::Vector3d B[3] = {kE0, kE1, kE2};
  // Sub-triangles with apex x (degenerate ones skipped when x is a corner); the Duffy rule's apex is its vertex 0.
  // Each wedge (x, y1, y2) is cut into sub-wedges of at most 22.5 degrees seen from x, uniform in angle: in the
  // Duffy variables the radial direction is then polynomial and the angular integrand smooth on every piece, so the
  // rule converges fast even for slivers and shifted collocation points.
  constexpr double kMaxWedge = std::numbers::pi / 8.0;
  // Kernel moments per corner (the far field's layout, corner c in row c), turned into 3x3 blocks at the end.
  alignas(32) double hm[36] = {}, gm[24] = {};
  for (int s = 0; s < 3; ++s) {
    const Eigen::Vector3d y1 = e.p[s], y2 = e.p[(s + 1) % 3];
    const double area = 0.5 * (y1 - x).cross(y2 - x).norm();
    if (area <= 1e-14 * e.area) continue;
    const Eigen::Vector3d edge = y2 - y1;
    const double len2 = edge.squaredNorm();
    const double foot = (x - y1).dot(edge) / len2;  // parameter of the perpendicular foot on the edge line
    const double d = (y1 + foot * edge - x).norm();
    const double len = std::sqrt(len2);
    const double t1 = std::atan2(-foot * len, d), t2 = std::atan2((1.0 - foot) * len, d);
    const int pieces = std::max(1, static_cast<int>(std::ceil((t2 - t1) / kMaxWedge)));
    double prev = 0.0;
    for (int j = 1; j <= pieces; ++j) {
      const double next = j == pieces ? 1.0 : foot + d * std::tan(t1 + (t2 - t1) * j / pieces) / len;
      const Eigen::Vector3d b1 = (1.0 - prev) * B[s] + prev * B[(s + 1) % 3];
      const Eigen::Vector3d b2 = (1.0 - next) * B[s] + next * B[(s + 1) % 3];
      rule_moments(x, e, rules.singular_rule, bx, b1, b2, (next - prev) * area, shift, kCorners, kCorners, hm, gm);
      prev = next;
    }
  }
  finalize_corners(KernelPair(rules.poisson_ratio), hm, gm, out);
}

}  // namespace organbem
