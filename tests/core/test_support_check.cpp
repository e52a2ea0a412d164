// Support of every body by its fixed vertices (plugin/core/support_check.cpp) and the conditioning check of
// build_organ_model (plugin/core/organ_model.cpp). Origin of the expectations: the traction problem of linear
// elastostatics determines the displacement up to the six rigid motions u = a + w x (x - p) (Love, "A treatise on
// the mathematical theory of elasticity", 4th ed. 1927, art. 118); such a motion vanishes at three non-collinear
// points only for a = w = 0, at the points of one line for any w along the line, at one point for any w.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "organbem/error.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/support_check.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

std::string error_of(const OrganModelSpec& spec) {
  try {
    build_organ_model(spec);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Index of the mesh vertex at p (exactly), -1 if none.
int vertex_at(const SurfaceMesh& mesh, const Eigen::Vector3d& p) {
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    if ((mesh.vertices.row(v).transpose() - p).norm() < 1e-12) return static_cast<int>(v);
  return -1;
}

// The 4 x 4 x 2 box patch spec (66 vertices) fixed only at the bottom edge y = -0.05 (5 vertices on the x axis line).
OrganModelSpec edge_fixed_box(const ModelOptions& options = ModelOptions{}) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, options);
  for (size_t v = 0; v < spec.bc.fixed.size(); ++v)
    spec.bc.fixed[v] = spec.bc.fixed[v] && std::abs(spec.mesh.vertices(v, 1) + 0.05) < 1e-12;
  return spec;
}

// `spec` with `extra` appended as more shells (nothing fixed on them, no load on them).
OrganModelSpec with_shells(OrganModelSpec spec, const SurfaceMesh& extra) {
  const Eigen::Index nv = spec.mesh.vertices.rows(), nf = spec.mesh.triangles.rows();
  spec.mesh.vertices.conservativeResize(nv + extra.vertices.rows(), 3);
  spec.mesh.vertices.bottomRows(extra.vertices.rows()) = extra.vertices;
  spec.mesh.triangles.conservativeResize(nf + extra.triangles.rows(), 3);
  spec.mesh.triangles.bottomRows(extra.triangles.rows()) = extra.triangles.array() + static_cast<int>(nv);
  spec.bc.fixed.resize(spec.mesh.vertices.rows(), 0);
  for (SurfaceLoad& l : spec.loads) {
    l.traction.conservativeResize(spec.mesh.triangles.rows(), 3);
    l.traction.bottomRows(extra.triangles.rows()).setZero();
  }
  return spec;
}

TEST(SupportCheck, FaceSupportedBoxIsHeld) {
  const OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  const SupportReport r = analyse_support(spec.mesh, spec.bc.fixed);
  EXPECT_EQ(r.shells, 1);
  ASSERT_EQ(r.bodies.size(), 1u);
  EXPECT_EQ(r.bodies[0].vertices, 66);
  EXPECT_EQ(r.bodies[0].fixed, 25);  // the 5 x 5 bottom face
  EXPECT_EQ(r.bodies[0].free, FreeMotion::none);
  EXPECT_DOUBLE_EQ(r.bodies[0].size, 0.1);
}

TEST(SupportCheck, OneFixedVertexLeavesTheThreeRotations) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  const int corner = vertex_at(spec.mesh, {-0.05, -0.05, 0.0});
  ASSERT_GE(corner, 0);
  std::fill(spec.bc.fixed.begin(), spec.bc.fixed.end(), 0);
  spec.bc.fixed[corner] = 1;
  const SupportReport r = analyse_support(spec.mesh, spec.bc.fixed);
  EXPECT_EQ(r.bodies[0].free, FreeMotion::three_rotations);
  EXPECT_EQ(error_of(spec),
            "organ.fixed: shell 1 of 1 (66 vertices from vertex 0) is held only at the point (-0.05, -0.05, 0) (1 "
            "fixed vertex): the three rotations about it are free; fix at least three non-collinear vertices of it");
}

TEST(SupportCheck, CollinearFixedVerticesLeaveTheRotationAboutTheirLine) {
  const OrganModelSpec spec = edge_fixed_box();
  const SupportReport r = analyse_support(spec.mesh, spec.bc.fixed);
  ASSERT_EQ(r.bodies[0].free, FreeMotion::axis_rotation);
  EXPECT_NEAR(std::abs(r.bodies[0].axis.x()), 1.0, 1e-15);
  EXPECT_GT(r.bodies[0].axis.x(), 0.0);  // sign convention: largest component positive
  const std::string expected =
      "organ.fixed: shell 1 of 1 (66 vertices from vertex 0) is held at 5 collinear fixed vertices: the rotation "
      "about the axis through (0, -0.05, 0) along (1, 0, 0) is free; fix a vertex off that line";
  EXPECT_EQ(error_of(spec), expected);
  // Units do not matter (the tolerance is relative to the body): the same box in millimetres.
  OrganModelSpec mm = spec;
  mm.mesh.vertices *= 1000.0;
  EXPECT_EQ(error_of(mm), "organ.fixed: shell 1 of 1 (66 vertices from vertex 0) is held at 5 collinear fixed "
                          "vertices: the rotation about the axis through (0, -50, 0) along (1, 0, 0) is free; fix a "
                          "vertex off that line");
  // At the coarsest quadrature the matrix is far from singular (rcond ~ 2e-5, as well-posed ones), yet it is refused.
  ModelOptions coarse;
  coarse.quadrature.near_order = 1;
  coarse.quadrature.far_order = 1;
  coarse.quadrature.singular_order = 2;
  coarse.quadrature.max_depth = 0;
  EXPECT_EQ(error_of(edge_fixed_box(coarse)), expected);
}

TEST(SupportCheck, ASecondShellWithNothingFixedLeavesAllSixMotions) {
  const SurfaceMesh ball = generate_mesh({"icosphere", {{"radius", {0.02}}, {"center", {0.2, 0.0, 0.0}},
                                                        {"frequency", {2}}}});
  const OrganModelSpec spec = with_shells(box_patch_spec(4, 1.0e4, 0.45, ModelOptions{}), ball);
  const SupportReport r = analyse_support(spec.mesh, spec.bc.fixed);
  EXPECT_EQ(r.shells, 2);
  ASSERT_EQ(r.bodies.size(), 2u);
  EXPECT_EQ(r.bodies[0].free, FreeMotion::none);
  EXPECT_EQ(r.bodies[1].free, FreeMotion::all_six);
  EXPECT_EQ(error_of(spec),
            "organ.fixed: shell 2 of 2 (42 vertices from vertex 66) has no fixed vertex: all six rigid motions (three "
            "translations, three rotations) are free; fix at least three non-collinear vertices of it");
}

TEST(SupportCheck, ACavityMovesWithItsBodyButAnIslandInsideItDoesNot) {
  // Thick sphere: outer wall fixed, cavity free (the Lame verification problem): one body with one cavity.
  SurfaceMesh shell = generate_mesh({"shell", {{"outer_radius", {0.05}}, {"inner_radius", {0.02}}, {"frequency", {3}}}});
  std::vector<char> fixed(shell.vertices.rows(), 0);
  for (Eigen::Index v = 0; v < shell.vertices.rows(); ++v) fixed[v] = shell.vertices.row(v).norm() > 0.035;
  SupportReport r = analyse_support(shell, fixed);
  EXPECT_EQ(r.shells, 2);
  ASSERT_EQ(r.bodies.size(), 1u);
  EXPECT_EQ(r.bodies[0].cavities, 1);
  EXPECT_EQ(r.bodies[0].vertices, 184);  // 2 x (10 * 3^2 + 2)
  EXPECT_EQ(r.bodies[0].free, FreeMotion::none);
  // Held at the cavity wall only: still one supported body.
  for (char& f : fixed) f = !f;
  EXPECT_EQ(analyse_support(shell, fixed).bodies[0].free, FreeMotion::none);
  // A ball floating in the cavity is a body of its own.
  OrganModelSpec spec;
  spec.mesh = shell;
  spec.bc.fixed = fixed;
  spec = with_shells(spec, generate_mesh({"icosphere", {{"radius", {0.01}}, {"frequency", {1}}}}));
  r = analyse_support(spec.mesh, spec.bc.fixed);
  EXPECT_EQ(r.shells, 3);
  ASSERT_EQ(r.bodies.size(), 2u);
  EXPECT_EQ(r.bodies[1].shell, 2);
  EXPECT_EQ(r.bodies[1].free, FreeMotion::all_six);
  EXPECT_EQ(error_of(spec),
            "organ.fixed: shell 3 of 3 (12 vertices from vertex 184) has no fixed vertex: all six rigid motions (three "
            "translations, three rotations) are free; fix at least three non-collinear vertices of it");
  // With nothing fixed on the outer body either, the message names the first unsupported body and its cavity.
  spec.bc.fixed.assign(spec.mesh.vertices.rows(), 0);
  spec.bc.fixed[184] = 1;
  EXPECT_EQ(error_of(spec),
            "organ.fixed: shell 1 of 3 (184 vertices from vertex 0, with 1 cavity) has no fixed vertex: all six rigid "
            "motions (three translations, three rotations) are free; fix at least three non-collinear vertices of it");
}

TEST(SupportCheck, ToleranceIsRelativeToTheBody) {
  // The middle vertex of the fixed edge moved off the line within the face z = 0 by delta (L = 0.1 m).
  for (const double delta : {1e-9, 1e-8}) {  // below 1e-6 L: still a line
    OrganModelSpec spec = edge_fixed_box();
    spec.mesh.vertices(vertex_at(spec.mesh, {0.0, -0.05, 0.0}), 1) += delta;
    EXPECT_EQ(analyse_support(spec.mesh, spec.bc.fixed).bodies[0].free, FreeMotion::axis_rotation) << delta;
  }
  OrganModelSpec spec = edge_fixed_box();
  spec.mesh.vertices(vertex_at(spec.mesh, {0.0, -0.05, 0.0}), 1) += 1e-6;  // 1e-5 L: a plane
  EXPECT_EQ(analyse_support(spec.mesh, spec.bc.fixed).bodies[0].free, FreeMotion::none);
  EXPECT_THROW(analyse_support(spec.mesh, std::vector<char>(3, 0)), Error);
}

TEST(SupportCheck, NearlyCollinearSupportIsRefusedByItsConditioning) {
  // 1e-4 L off the line: geometrically held, but the rotation about the line is stopped by a 10 um lever only
  // (measured rcond 7.5e-9; 140 m displacements under the 1 kPa patch even at 1e-3 L): refused numerically.
  OrganModelSpec spec = edge_fixed_box();
  spec.mesh.vertices(vertex_at(spec.mesh, {0.0, -0.05, 0.0}), 1) += 1e-5;
  const std::string message = error_of(spec);
  const std::string head = "organ.fixed: the system matrix is nearly singular (reciprocal condition estimate ";
  const std::string tail =
      ", below 1e-7; well-posed models have 5e-6 or more): the fixed vertices hardly stop a rigid motion, or the "
      "mesh is degenerate (see organbem check-mesh)";
  ASSERT_GT(message.size(), head.size() + tail.size()) << message;
  EXPECT_EQ(message.substr(0, head.size()), head);
  EXPECT_EQ(message.substr(message.size() - tail.size()), tail);
  const double rcond = std::stod(message.substr(head.size(), message.size() - head.size() - tail.size()));
  EXPECT_GT(rcond, 1e-10);
  EXPECT_LT(rcond, 1e-7);
}

TEST(SupportCheck, WellPosedModelsAreFarAboveTheConditioningThreshold) {
  // Face support, three non-collinear vertices (two ends of an edge and the opposite bottom corner), a cavity.
  OrganModelSpec three = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  std::fill(three.bc.fixed.begin(), three.bc.fixed.end(), 0);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(-0.05, -0.05, 0), Eigen::Vector3d(0.05, -0.05, 0),
                                   Eigen::Vector3d(0.05, 0.05, 0)})
    three.bc.fixed[vertex_at(three.mesh, p)] = 1;
  for (const OrganModelSpec& spec : {box_patch_spec(4, 1.0e4, 0.45, ModelOptions{}), three, table1_spec("tissue")}) {
    const auto model = build_organ_model(spec);
    EXPECT_GT(model->lu.rcond, 1e-5);  // 100 x the threshold
  }
}

}  // namespace
}  // namespace organbem
