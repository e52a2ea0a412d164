// Tests of prepare_mesh (mesh_prepare.hpp): welding a triangle soup, dropping degenerate and duplicate triangles,
// orientation, non-manifold vertices, largest shell, decimation within the Hausdorff bound, refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "organbem/error.hpp"
#include "organbem/mesh_check.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_prepare.hpp"

namespace organbem {
namespace {

SurfaceMesh icosphere(double radius, int frequency) {
  MeshRecipe r;
  r.kind = "icosphere";
  r.params["radius"] = {radius};
  r.params["frequency"] = {static_cast<double>(frequency)};
  return generate_mesh(r);
}

/// Every triangle its own three vertices, moved by up to `jitter` (deterministic); every `flip_every`-th reversed.
SurfaceMesh soup(const SurfaceMesh& m, double jitter, int flip_every) {
  SurfaceMesh s;
  const Eigen::Index nf = m.triangles.rows();
  s.vertices.resize(3 * nf, 3);
  s.triangles.resize(nf, 3);
  for (Eigen::Index f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) {
      const Eigen::Index k = 3 * f + c;
      for (int d = 0; d < 3; ++d) s.vertices(k, d) = m.vertices(m.triangles(f, c), d) + jitter * std::sin(1.7 * k + d);
      s.triangles(f, c) = static_cast<int>(k);
    }
    if (flip_every > 0 && f % flip_every == 0) std::swap(s.triangles(f, 1), s.triangles(f, 2));
  }
  return s;
}

std::string refusal(const SurfaceMesh& m, const PrepareOptions& o = {}) {
  try {
    prepare_mesh(m, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(PrepareMesh, WeldsATriangleSoupBackToAClosedOutwardMesh) {
  const SurfaceMesh sphere = icosphere(0.05, 8);  // 642 V, 1280 F
  SurfaceMesh s = soup(sphere, 1e-12, 7);         // 3840 corners, 183 triangles reversed
  // Two degenerate triangles (a repeated corner; three collinear corners) and one repeated triangle.
  const Eigen::Index nf = s.triangles.rows(), nv = s.vertices.rows();
  s.vertices.conservativeResize(nv + 3, 3);
  s.vertices.row(nv) << 0.0, 0.0, 0.1;
  s.vertices.row(nv + 1) << 0.0, 0.0, 0.2;
  s.vertices.row(nv + 2) << 0.0, 0.0, 0.3;
  s.triangles.conservativeResize(nf + 3, 3);
  s.triangles.row(nf) << nv, nv, nv + 1;
  s.triangles.row(nf + 1) << nv, nv + 1, nv + 2;
  s.triangles.row(nf + 2) << s.triangles.row(5);

  const PreparedMesh p = prepare_mesh(s, PrepareOptions{});
  const PrepareReport& r = p.report;
  EXPECT_EQ(r.input.vertices, 3843);
  EXPECT_EQ(r.input.triangles, 1283);
  EXPECT_EQ(r.welded_vertices, 3840 - 642);
  EXPECT_EQ(r.degenerate_triangles, 2);
  EXPECT_EQ(r.duplicate_triangles, 1);
  EXPECT_EQ(r.unused_vertices, 3);
  EXPECT_EQ(r.flipped_triangles, 183);
  EXPECT_EQ(r.shells, 1);
  EXPECT_EQ(p.mesh.vertices.rows(), 642);
  EXPECT_EQ(p.mesh.triangles.rows(), 1280);
  const MeshCheck c = check_mesh(p.mesh);
  EXPECT_TRUE(c.ok() && c.closed && c.consistently_oriented && c.outward) << (c.errors.empty() ? "" : c.errors[0]);
  EXPECT_NEAR(c.volume, check_mesh(sphere).volume, 1e-12);
  EXPECT_EQ(r.hausdorff, 0.0);  // nothing decimated
  EXPECT_FALSE(r.target_vertices || r.hausdorff_bound || r.edge_length);  // no target: no bound, no remeshing

  // Without welding the soup is open: refused.
  PrepareOptions no_weld;
  no_weld.weld_tolerance = 0;
  const std::string e = refusal(soup(sphere, 1e-12, 0), no_weld);
  EXPECT_EQ(e.rfind("cannot prepare the mesh: the surface is open: the hole of 3 boundary edges at the edge between "
                    "vertices 0 (", 0), 0u) << e;
  EXPECT_NE(e.find(" of triangle 0 bounds a piece of only 1 triangle, not a surface with a small hole (an unwelded "
                   "triangle soup? raise --weld-tolerance)"), std::string::npos) << e;
}

TEST(PrepareMesh, DecimatesASphereWithinTheHausdorffBoundAndOnePercentOfItsVolume) {
  const SurfaceMesh sphere = icosphere(0.05, 32);  // 10242 V, 20480 F
  ASSERT_EQ(sphere.triangles.rows(), 20480);
  const double diagonal = 0.1 * std::sqrt(3.0);
  for (const int passes : {0, 5}) {
    SCOPED_TRACE(passes);
    PrepareOptions o;
    o.target_vertices = 1000;
    o.remesh_iterations = passes;
    const PreparedMesh p = prepare_mesh(sphere, o);
    const PrepareReport& r = p.report;
    EXPECT_EQ(r.decimated_vertices, 1000);
    EXPECT_TRUE(r.target_reached);
    EXPECT_EQ(r.remeshed, passes > 0);
    if (passes == 0) {
      EXPECT_EQ(p.mesh.vertices.rows(), 1000);
    } else {  // the edge length for about 1000 vertices
      EXPECT_NEAR(static_cast<double>(p.mesh.vertices.rows()), 1000.0, 50.0);
      ASSERT_TRUE(r.edge_length);
      EXPECT_NEAR(*r.edge_length, std::sqrt(2 * r.input.area / (std::sqrt(3.0) * 1000)), 2e-3 * *r.edge_length);
    }
    EXPECT_NEAR(r.diagonal, diagonal, 1e-3 * diagonal);
    ASSERT_TRUE(r.hausdorff_bound);  // unset in the options: 1 % of the diagonal
    EXPECT_NEAR(*r.hausdorff_bound, 0.01 * r.diagonal, 1e-15);
    EXPECT_GT(r.hausdorff, 0.0);
    EXPECT_LE(r.hausdorff, *r.hausdorff_bound);
    const double volume_change = (r.output.volume - r.input.volume) / r.input.volume;
    const double area_change = (r.output.area - r.input.area) / r.input.area;
    EXPECT_LT(std::abs(volume_change), 0.01);
    const MeshCheck c = check_mesh(p.mesh);
    EXPECT_TRUE(c.ok() && c.closed && c.outward && c.self_intersecting_pairs == 0);
    EXPECT_NEAR(r.output.min_angle_deg, c.smallest_angle_deg, 1e-9);
    EXPECT_NEAR(r.output.worst_aspect_ratio, c.worst_aspect_ratio, 1e-9);
    EXPECT_GT(r.output.min_angle_deg, passes > 0 ? 25.0 : 10.0);
    std::printf("sphere 20480 F -> %d V (%d remeshing passes): hausdorff %.4g m (bound %.4g m; in->out %.4g, out->in "
                "%.4g), volume %+.3f %%, area %+.3f %%, min angle %.2f deg, worst aspect %.3g, decimation %.3f s, "
                "remeshing %.3f s\n",
                r.output.vertices, passes, r.hausdorff, *r.hausdorff_bound, r.hausdorff_repaired_to_output,
                r.hausdorff_output_to_repaired, 100 * volume_change, 100 * area_change, r.output.min_angle_deg,
                r.output.worst_aspect_ratio, r.decimate_seconds, r.remesh_seconds);
  }

  // A tight bound stops the decimation above the target; the remeshing (coarser) exceeds it and is not kept.
  PrepareOptions o;
  o.target_vertices = 1000;
  o.hausdorff = 1e-5;
  const PreparedMesh tight = prepare_mesh(sphere, o);
  EXPECT_FALSE(tight.report.target_reached);
  EXPECT_FALSE(tight.report.remeshed);
  EXPECT_TRUE(tight.report.remesh_valid);
  EXPECT_GT(tight.report.remesh_hausdorff, 1e-5);
  EXPECT_GT(tight.mesh.vertices.rows(), 1000);
  EXPECT_EQ(tight.mesh.vertices.rows(), tight.report.decimated_vertices);
  EXPECT_LE(tight.report.hausdorff_repaired_to_output, 1e-5);
}

TEST(PrepareMesh, AnEdgeLengthRefinesACoarseSphere) {
  const SurfaceMesh sphere = icosphere(0.05, 8);  // 642 V, edges about 1.2 cm
  PrepareOptions o;
  o.edge_length = 0.004;
  const PreparedMesh p = prepare_mesh(sphere, o);
  const PrepareReport& r = p.report;
  const double expected = r.input.area / (std::sqrt(3.0) / 2 * 0.004 * 0.004);  // about 2270
  EXPECT_EQ(r.target_vertices, static_cast<int>(std::lround(expected)));
  EXPECT_EQ(r.decimated_vertices, 642);  // nothing to decimate
  EXPECT_EQ(r.edge_length, 0.004);
  EXPECT_TRUE(r.remeshed);
  EXPECT_NEAR(static_cast<double>(p.mesh.vertices.rows()), expected, 0.1 * expected);
  EXPECT_GT(r.output.min_angle_deg, 25.0);
  ASSERT_TRUE(r.hausdorff_bound);
  EXPECT_LE(r.hausdorff, *r.hausdorff_bound);
  EXPECT_TRUE(check_mesh(p.mesh).ok());
  o.target_vertices = 100;
  EXPECT_EQ(refusal(sphere, o), "cannot prepare the mesh: give a target vertex count or an edge length, not both");
}

TEST(PrepareMesh, RemeshingKeepsTheCreasesOfABox) {
  MeshRecipe box;
  box.kind = "box";
  box.params["size"] = {0.1, 0.1, 0.1};
  box.params["divisions"] = {20, 20, 20};
  PrepareOptions o;
  o.target_vertices = 500;
  const PreparedMesh p = prepare_mesh(generate_mesh(box), o);
  EXPECT_TRUE(p.report.remeshed);
  EXPECT_LT(p.report.hausdorff, 1e-9);  // corners and edges stay, faces stay flat
  EXPECT_NEAR(p.report.output.volume, 1e-3, 1e-12);
  EXPECT_TRUE(check_mesh(p.mesh).ok());
  EXPECT_GT(p.report.output.min_angle_deg, 10.0);
}

TEST(PrepareMesh, SampledDistanceOfASphereToItsScaledCopy) {
  const SurfaceMesh a = icosphere(1.0, 4);
  SurfaceMesh b = a;
  b.vertices *= 1.5;
  // a's vertices are 0.5 from b's vertices; b's faces lean towards them. b's vertices are outside a's sphere by 0.5.
  EXPECT_LE(sampled_distance(a, b, false), 0.5 + 1e-12);
  EXPECT_GT(sampled_distance(a, b, false), 0.45);
  EXPECT_GE(sampled_distance(b, a, false), 0.5 - 1e-12);
  EXPECT_GT(sampled_distance(b, a, true), sampled_distance(b, a, false) - 1e-12);
  EXPECT_LT(sampled_distance(a, a, true), 1e-12);  // vertices and centroids on the surface itself
}

/// The unit tetrahedron (0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1) and a second one: `shared_edge` the first turned
/// by 180 degrees about z (sharing the edge 0-3), else the first mirrored through the origin (sharing vertex 0).
SurfaceMesh two_tetrahedra(bool shared_edge) {
  SurfaceMesh m;
  m.vertices.resize(shared_edge ? 6 : 7, 3);
  m.vertices.topRows(4) << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.triangles.resize(8, 3);
  m.triangles.topRows(4) << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  if (shared_edge) {
    m.vertices.bottomRows(2) << -1, 0, 0, 0, -1, 0;
    m.triangles.bottomRows(4) << 0, 5, 4, 0, 4, 3, 0, 3, 5, 4, 5, 3;
  } else {
    m.vertices.bottomRows(3) << -1, 0, 0, 0, -1, 0, 0, 0, -1;
    m.triangles.bottomRows(4) << 0, 4, 5, 0, 6, 4, 0, 5, 6, 4, 6, 5;
  }
  return m;
}

TEST(PrepareMesh, RefusesANonManifoldEdgeNamingItsVertices) {
  EXPECT_EQ(refusal(two_tetrahedra(true)),
            "cannot prepare the mesh: 1 non-manifold edge (more than two triangles at one edge), e.g. edge between "
            "vertices 0 (0, 0, 0) and 3 (0, 0, 1) is shared by 4 triangles (1, 2, 5, 6); a non-manifold edge is not "
            "repaired: separate the surfaces in the modelling tool");
}

TEST(PrepareMesh, SplitsAVertexWhereTwoShellsTouchAndKeepsTheLargestOnRequest) {
  SurfaceMesh m = two_tetrahedra(false);
  m.vertices.bottomRows(3) *= 0.5;  // the second tetrahedron smaller (vertex 0 at the origin stays)
  const PreparedMesh p = prepare_mesh(m, PrepareOptions{});
  EXPECT_EQ(p.report.split_vertices, 1);
  EXPECT_EQ(p.report.shells, 2);
  EXPECT_EQ(p.mesh.vertices.rows(), 8);
  ASSERT_EQ(p.report.repairs.size(), 1u);
  EXPECT_EQ(p.report.repairs[0], "split 1 non-manifold vertex (several fans of triangles meeting at one point) into "
                                 "one vertex per fan, e.g. vertex 0 (0, 0, 0)");
  EXPECT_TRUE(check_mesh(p.mesh).ok());

  PrepareOptions largest;
  largest.largest_shell = true;
  const PreparedMesh q = prepare_mesh(m, largest);
  EXPECT_EQ(q.report.dropped_shells, 1);
  EXPECT_EQ(q.report.dropped_shell_triangles, 4);
  EXPECT_EQ(q.mesh.vertices.rows(), 4);
  EXPECT_NEAR(q.report.output.volume, 1.0 / 6.0, 1e-12);
}

TEST(PrepareMesh, ClosesSmallHolesRefusesLargeOnesAndFlipsAnInwardSphere) {
  const SurfaceMesh sphere = icosphere(1.0, 4);  // 162 V, 320 F
  SurfaceMesh one = sphere;                      // one triangle missing: a hole of 3 edges
  one.triangles.conservativeResize(one.triangles.rows() - 1, 3);
  PreparedMesh p = prepare_mesh(one, PrepareOptions{});
  EXPECT_EQ(p.report.filled_holes, 1);
  EXPECT_EQ(p.report.hole_triangles, 1);
  EXPECT_EQ(p.mesh.triangles.rows(), 320);
  EXPECT_TRUE(check_mesh(p.mesh).ok());

  // The 6 triangles around vertex 0 (a hole of 6 edges): closed by a fan of 6 around the centroid.
  SurfaceMesh cap;
  cap.vertices = sphere.vertices;
  std::vector<int> kept;
  for (int f = 0; f < sphere.triangles.rows(); ++f)
    if ((sphere.triangles.row(f).array() != 0).all()) kept.push_back(f);
  cap.triangles.resize(static_cast<Eigen::Index>(kept.size()), 3);
  for (std::size_t k = 0; k < kept.size(); ++k) cap.triangles.row(static_cast<Eigen::Index>(k)) = sphere.triangles.row(kept[k]);
  ASSERT_EQ(cap.triangles.rows(), 315);  // vertex 0 of the icosahedron has valence 5
  p = prepare_mesh(cap, PrepareOptions{});
  EXPECT_EQ(p.report.filled_holes, 1);
  EXPECT_EQ(p.report.hole_triangles, 5);
  EXPECT_EQ(p.report.unused_vertices, 1);
  EXPECT_EQ(p.mesh.vertices.rows(), 162);
  EXPECT_TRUE(check_mesh(p.mesh).ok() && check_mesh(p.mesh).outward);
  PrepareOptions none;
  none.max_hole_edges = 4;
  const std::string e = refusal(cap, none);
  EXPECT_EQ(e.rfind("cannot prepare the mesh: the surface has a hole of 5 boundary edges, more than the 4 closed "
                    "automatically (--max-hole-edges), e.g. edge between vertices ", 0), 0u) << e;
  EXPECT_NE(e.find("; close it in the modelling tool or raise the limit"), std::string::npos) << e;

  SurfaceMesh inward = sphere;
  inward.triangles.col(1).swap(inward.triangles.col(2));
  p = prepare_mesh(inward, PrepareOptions{});
  EXPECT_EQ(p.report.flipped_triangles, 320);
  EXPECT_GT(p.report.output.volume, 0.0);
  EXPECT_LT(p.report.input.volume, 0.0);
}

// Issue 12 §1 "any size (test with >= 500k triangles)": a 512000-triangle sphere to 3000 vertices, a valid surface
// of BEM quality within the Hausdorff bound (its speed is BM_PrepareMesh500kTo3000's: 12.3 s here).
TEST(PrepareMesh, HalfAMillionTrianglesToThreeThousandVertices) {
  const SurfaceMesh big = icosphere(0.05, 160);  // 256002 V, 512000 F
  ASSERT_EQ(big.triangles.rows(), 512000);
  PrepareOptions o;
  o.target_vertices = 3000;
  const PreparedMesh p = prepare_mesh(big, o);
  const PrepareReport& r = p.report;
  EXPECT_TRUE(r.remeshed);
  EXPECT_NEAR(double(r.output.vertices), 3000.0, 150.0);
  const MeshCheck c = check_mesh(p.mesh);
  EXPECT_TRUE(c.ok() && c.closed && c.outward && c.self_intersecting_pairs == 0);
  EXPECT_GE(c.smallest_angle_deg, 25.0);
  ASSERT_TRUE(r.hausdorff_bound);
  EXPECT_LE(r.hausdorff, *r.hausdorff_bound);
  EXPECT_LT(std::abs(r.output.volume / r.input.volume - 1.0), 0.01);
}

// Graded remeshing (issue 12 §1: --refine REGION --edge-length-in H2): edges about H2 inside the region and the
// outer length away from it, on the same valid, well-shaped surface.
TEST(PrepareMesh, RefinedRegionGetsItsEdgeLength) {
  const SurfaceMesh sphere = icosphere(0.05, 16);  // 2562 V
  PrepareOptions o;
  o.edge_length = 0.006;
  PrepareRefinement f;
  f.center = Eigen::Vector3d(0.0, 0.0, 0.05);  // the top pole
  f.radius = 0.02;
  f.edge_length = 0.003;
  o.refine = f;
  const PreparedMesh p = prepare_mesh(sphere, o);
  ASSERT_TRUE(p.report.remeshed);
  const MeshCheck c = check_mesh(p.mesh);
  EXPECT_TRUE(c.ok() && c.closed && c.outward && c.self_intersecting_pairs == 0);
  EXPECT_GT(c.smallest_angle_deg, 20.0);
  double in = 0.0, out = 0.0;
  int n_in = 0, n_out = 0;
  for (Eigen::Index t = 0; t < p.mesh.triangles.rows(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d a = p.mesh.vertices.row(p.mesh.triangles(t, k)).transpose();
      const Eigen::Vector3d b = p.mesh.vertices.row(p.mesh.triangles(t, (k + 1) % 3)).transpose();
      const double ra = (a - f.center).norm(), rb = (b - f.center).norm();
      if (ra < 0.012 && rb < 0.012) in += (b - a).norm(), ++n_in;  // well inside the ball
      if (ra > 0.035 && rb > 0.035) out += (b - a).norm(), ++n_out;  // well away from it
    }
  ASSERT_GT(n_in, 20);
  ASSERT_GT(n_out, 200);
  in /= n_in, out /= n_out;
  std::printf("refined: mean edge %.3g mm inside, %.3g mm outside, %d vertices, min angle %.1f deg\n", 1e3 * in,
              1e3 * out, int(p.mesh.vertices.rows()), c.smallest_angle_deg);
  EXPECT_NEAR(in, 0.003, 0.25 * 0.003);
  EXPECT_NEAR(out, 0.006, 0.25 * 0.006);
}

TEST(PrepareMesh, RefusesBadOptions) {
  const SurfaceMesh m = icosphere(1.0, 2);
  PrepareOptions o;
  o.target_vertices = 3;
  EXPECT_EQ(refusal(m, o), "cannot prepare the mesh: the target vertex count must be at least 4 (got 3)");
  o = {};
  o.hausdorff = 0.0;  // set means set: 0 is no longer "the default bound"
  EXPECT_EQ(refusal(m, o), "cannot prepare the mesh: the Hausdorff bound must be > 0 (got 0)");
  o = {};
  o.edge_length = -1e-3;
  EXPECT_EQ(refusal(m, o), "cannot prepare the mesh: the edge length must be > 0 (got -0.001)");
  o = {};
  o.refine = PrepareRefinement{};
  o.refine->radius = 0.1;
  o.refine->edge_length = 0.01;
  EXPECT_EQ(refusal(m, o), "cannot prepare the mesh: a refined region needs a remeshing target (a target vertex count or "
                           "an edge length)");
  o.edge_length = 0.005;
  EXPECT_EQ(refusal(m, o), "cannot prepare the mesh: the edge length inside the refined region (0.01 m) must be below the "
                           "edge length (0.005 m)");
  o = {};
  o.weld_tolerance = -1;
  EXPECT_EQ(refusal(m, o), "cannot prepare the mesh: the weld tolerance must be between 0 and 0.01 of the diagonal (got -1)");
}

}  // namespace
}  // namespace organbem
