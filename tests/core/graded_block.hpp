#pragma once
// Test helper (not part of the library): a box whose top centre has square cells of h0 growing geometrically to the
// sides, for sphere-on-block contact tests (test_hertz.cpp, test_friction.cpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "organbem/mesh_generate.hpp"

namespace organbem::testing_support {

/// Monotone map of [0, length] on `cells` cells: `core` cells of h0, then cells growing geometrically by the ratio q
/// with h0 (q + q^2 + ...) = length - core h0; applied to a uniform box grid it gives a conforming graded mesh.
inline std::vector<double> core_graded_nodes(double length, int cells, int core, double h0) {
  const int rest = cells - core;
  const double need = length - core * h0;
  double lo = 1.0, hi = 10.0;
  for (int it = 0; it < 200; ++it) {
    const double q = 0.5 * (lo + hi);
    double s = 0.0, c = h0;
    for (int i = 0; i < rest; ++i) s += (c *= q);
    (s > need ? hi : lo) = q;
  }
  std::vector<double> x(cells + 1, 0.0);
  double c = h0;
  for (int i = 1; i <= cells; ++i) {
    if (i > core) c *= lo;
    x[i] = x[i - 1] + c;
  }
  x[cells] = length;
  return x;
}

/// Replaces each coordinate equal to from[i] by to[i] (vertices of a tensor grid sit exactly on its node values).
inline void remap_axis(SurfaceMesh& m, int axis, const std::vector<double>& to) {
  std::vector<double> from(m.vertices.col(axis).data(), m.vertices.col(axis).data() + m.vertices.rows());
  std::sort(from.begin(), from.end());
  from.erase(std::unique(from.begin(), from.end()), from.end());
  ASSERT_EQ(from.size(), to.size());
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v) {
    const size_t i = std::lower_bound(from.begin(), from.end(), m.vertices(v, axis)) - from.begin();
    m.vertices(v, axis) = to[i];
  }
}

/// A mesh and how it was made.
struct GradedBlock {
  SurfaceMesh mesh;         ///< The surface.
  std::string description;  ///< One line for the test log.
};

/// Box width x width x depth (x, y centred, z in [0, depth]) from the box generator, 2 half x 2 half x nz cells (z
/// graded by gz toward the top), its x and y grid lines then moved to 2 core square cells of h0 across the centre
/// that grow geometrically to the sides.
inline GradedBlock graded_block(double width, double depth, int half, int core, double h0, int nz, double gz) {
  GradedBlock out;
  out.mesh = generate_mesh({"box",
                            {{"size", {width, width, depth}},
                             {"divisions", {2.0 * half, 2.0 * half, double(nz)}},
                             {"grade_toward", {0, 0, depth}},
                             {"grading", {gz}}}});
  const std::vector<double> right = core_graded_nodes(width / 2, half, core, h0);
  std::vector<double> to;
  for (int i = half; i > 0; --i) to.push_back(-right[i]);
  for (int i = 0; i <= half; ++i) to.push_back(right[i]);
  remap_axis(out.mesh, 0, to);
  remap_axis(out.mesh, 1, to);
  char buf[300];
  std::snprintf(buf, sizeof(buf),
                "box generator %dx%dx%d (grading %g toward the top centre), x and y grid lines moved to %d square "
                "cells of %.2f mm across the centre growing by %.2f per cell to the sides",
                2 * half, 2 * half, nz, gz, 2 * core, h0 * 1e3,
                (right[core + 2] - right[core + 1]) / (right[core + 1] - right[core]));
  out.description = buf;
  return out;
}

}  // namespace organbem::testing_support
