// Tests of mesh loading (OBJ, STL ASCII/binary, PLY ASCII/binary, OFF, glTF), welding, vertex order, scale,
// orientation repair, error texts and saving.
#include <cstdio>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <Eigen/Geometry>

#include "organbem/error.hpp"
#include "organbem/mesh_check.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_io.hpp"
#include "../test_support.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

/// Unit cube corners v(i) = (i&1, i>>1&1, i>>2&1) and 12 outward triangles.
const int kCubeTris[12][3] = {{0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}, {0, 1, 5}, {0, 5, 4},
                              {2, 6, 7}, {2, 7, 3}, {0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}};
/// File order: file vertex k is cube corner kPerm[k].
const int kPerm[8] = {5, 2, 7, 0, 3, 6, 1, 4};

Eigen::RowVector3d corner(int i, double size) { return size * Eigen::RowVector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1); }

/// The cube in file order (vertex k = corner kPerm[k]).
SurfaceMesh cube_in_file_order(double size) {
  SurfaceMesh m;
  m.vertices.resize(8, 3);
  int inv[8];
  for (int k = 0; k < 8; ++k) {
    m.vertices.row(k) = corner(kPerm[k], size);
    inv[kPerm[k]] = k;
  }
  m.triangles.resize(12, 3);
  for (int f = 0; f < 12; ++f)
    for (int c = 0; c < 3; ++c) m.triangles(f, c) = inv[kCubeTris[f][c]];
  return m;
}

/// Triangles as a sorted list, each rotated to start at its smallest index (orientation kept).
std::vector<std::array<int, 3>> canonical(const Triangles& t) {
  std::vector<std::array<int, 3>> out;
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    std::array<int, 3> a{t(f, 0), t(f, 1), t(f, 2)};
    std::rotate(a.begin(), std::min_element(a.begin(), a.end()), a.end());
    out.push_back(a);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string base64(const std::string& in) {
  static const char* tab = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (unsigned char)in[i] << 16 | (unsigned char)in[i + 1] << 8 | (unsigned char)in[i + 2];
    for (int k = 3; k >= 0; --k) out += tab[(v >> (6 * k)) & 63];
  }
  if (i + 1 == in.size()) {
    const unsigned v = (unsigned char)in[i] << 16;
    out += tab[v >> 18 & 63];
    out += tab[v >> 12 & 63];
    out += "==";
  } else if (i + 2 == in.size()) {
    const unsigned v = (unsigned char)in[i] << 16 | (unsigned char)in[i + 1] << 8;
    out += tab[v >> 18 & 63];
    out += tab[v >> 12 & 63];
    out += tab[v >> 6 & 63];
    out += '=';
  }
  return out;
}

template <class T>
void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s.append(b, sizeof(T));
}

class MeshIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("organbem_mesh_io_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path write(const std::string& name, const std::string& content) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << content;
    return p;
  }
  /// OBJ of the cube (file order), faces split into two groups, optionally with normals and texture coordinates.
  std::string cube_obj(double size, bool extras, bool inside_out = false, int drop_face = -1) {
    const SurfaceMesh m = cube_in_file_order(size);
    std::ostringstream s;
    s.precision(17);
    s << "# cube\nmtllib none.mtl\n";
    for (int k = 0; k < 8; ++k) s << "v " << m.vertices(k, 0) << " " << m.vertices(k, 1) << " " << m.vertices(k, 2) << "\n";
    if (extras) s << "vn 0 0 1\nvt 0 0\n";
    for (int f = 0; f < 12; ++f) {
      if (f == drop_face) continue;
      if (f == 0) s << "g first\n";
      if (f == 6) s << "g second\n";
      int t[3] = {m.triangles(f, 0), m.triangles(f, 1), m.triangles(f, 2)};
      if (inside_out) std::swap(t[1], t[2]);
      s << "f";
      for (int c = 0; c < 3; ++c) s << " " << t[c] + 1 << (extras ? "/1/1" : "");
      s << "\n";
    }
    return s.str();
  }
  fs::path dir_;
};

TEST_F(MeshIo, ObjKeepsFileVertexOrderAndWeldsGroups) {
  for (bool extras : {false, true}) {
    const fs::path p = write("cube.obj", cube_obj(1.0, extras));
    const SurfaceMesh m = read_mesh_raw(p);
    const SurfaceMesh e = cube_in_file_order(1.0);
    ASSERT_EQ(m.vertices.rows(), 8);
    EXPECT_EQ(m.vertices, e.vertices);
    EXPECT_EQ(canonical(m.triangles), canonical(e.triangles));
  }
}

TEST_F(MeshIo, ObjScaleForMillimetreFile) {
  const fs::path p = write("cube_mm.obj", cube_obj(20.0, false));
  std::vector<std::string> warnings;
  const SurfaceMesh m = load_mesh(p, 0.001, &warnings);
  EXPECT_TRUE(warnings.empty());
  EXPECT_TRUE(m.vertices.isApprox(cube_in_file_order(0.02).vertices, 1e-15));
  EXPECT_NEAR(check_mesh(m).volume, 8e-6, 1e-18);
}

std::string stl_ascii() {
  std::ostringstream s;
  s << "solid cube\n";
  for (const auto& t : kCubeTris) {
    const Eigen::RowVector3d a = corner(t[0], 1), b = corner(t[1], 1), c = corner(t[2], 1);
    const Eigen::RowVector3d n = (b - a).cross(c - a).normalized();
    s << " facet normal " << n[0] << " " << n[1] << " " << n[2] << "\n  outer loop\n";
    for (const auto& v : {a, b, c}) s << "   vertex " << v[0] << " " << v[1] << " " << v[2] << "\n";
    s << "  endloop\n endfacet\n";
  }
  s << "endsolid cube\n";
  return s.str();
}

std::string stl_binary() {
  std::string s(80, ' ');
  s.replace(0, 10, "binary stl");
  put<std::uint32_t>(s, 12);
  for (const auto& t : kCubeTris) {
    const Eigen::RowVector3d a = corner(t[0], 1), b = corner(t[1], 1), c = corner(t[2], 1);
    const Eigen::RowVector3d n = (b - a).cross(c - a).normalized();
    for (const auto& v : {n, a, b, c})
      for (int k = 0; k < 3; ++k) put<float>(s, static_cast<float>(v[k]));
    put<std::uint16_t>(s, 0);
  }
  return s;
}

/// Expected STL/glTF result: corners in order of first use by the triangles.
std::vector<int> first_use_order() {
  std::vector<int> order;
  for (const auto& t : kCubeTris)
    for (int c = 0; c < 3; ++c)
      if (std::find(order.begin(), order.end(), t[c]) == order.end()) order.push_back(t[c]);
  return order;
}

void expect_cube_first_use(const SurfaceMesh& m) {
  ASSERT_EQ(m.vertices.rows(), 8);
  ASSERT_EQ(m.triangles.rows(), 12);
  const std::vector<int> order = first_use_order();
  for (int k = 0; k < 8; ++k) EXPECT_EQ(m.vertices.row(k), corner(order[k], 1)) << k;
  const MeshCheck c = check_mesh(m);
  EXPECT_TRUE(c.ok());
  EXPECT_NEAR(c.volume, 1.0, 1e-12);
}

TEST_F(MeshIo, StlAsciiAndBinaryWeldToEightVertices) {
  expect_cube_first_use(read_mesh_raw(write("ascii.stl", stl_ascii())));
  expect_cube_first_use(read_mesh_raw(write("binary.stl", stl_binary())));
  expect_cube_first_use(load_mesh(write("binary2.stl", stl_binary())));
}

std::string ply_header(const std::string& format) {
  return "ply\nformat " + format +
         " 1.0\ncomment cube\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
         "property uchar red\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n";
}

TEST_F(MeshIo, PlyAsciiAndBinaryKeepFileVertexOrder) {
  const SurfaceMesh e = cube_in_file_order(2.0);
  std::ostringstream a;
  a << ply_header("ascii");
  for (int k = 0; k < 8; ++k) a << e.vertices(k, 0) << " " << e.vertices(k, 1) << " " << e.vertices(k, 2) << " 7\n";
  for (int f = 0; f < 12; ++f) a << "3 " << e.triangles(f, 0) << " " << e.triangles(f, 1) << " " << e.triangles(f, 2) << "\n";
  std::string b = ply_header("binary_little_endian");
  for (int k = 0; k < 8; ++k) {
    for (int c = 0; c < 3; ++c) put<float>(b, static_cast<float>(e.vertices(k, c)));
    put<std::uint8_t>(b, 7);
  }
  for (int f = 0; f < 12; ++f) {
    put<std::uint8_t>(b, 3);
    for (int c = 0; c < 3; ++c) put<std::int32_t>(b, e.triangles(f, c));
  }
  for (const fs::path& p : {write("a.ply", a.str()), write("b.ply", b)}) {
    SCOPED_TRACE(p.string());
    const SurfaceMesh m = read_mesh_raw(p);
    ASSERT_EQ(m.vertices.rows(), 8);
    EXPECT_EQ(m.vertices, e.vertices);
    EXPECT_EQ(canonical(m.triangles), canonical(e.triangles));
  }
}

TEST_F(MeshIo, OffKeepsFileVertexOrder) {
  const SurfaceMesh e = cube_in_file_order(1.0);
  std::ostringstream s;
  s << "OFF\n# a comment\n8 12 0\n";
  for (int k = 0; k < 8; ++k) s << e.vertices(k, 0) << " " << e.vertices(k, 1) << " " << e.vertices(k, 2) << "\n";
  for (int f = 0; f < 12; ++f) s << "3 " << e.triangles(f, 0) << " " << e.triangles(f, 1) << " " << e.triangles(f, 2) << "\n";
  const SurfaceMesh m = read_mesh_raw(write("cube.off", s.str()), 0.5);
  ASSERT_EQ(m.vertices.rows(), 8);
  EXPECT_EQ(m.vertices, 0.5 * e.vertices);
  EXPECT_EQ(canonical(m.triangles), canonical(e.triangles));
}

TEST_F(MeshIo, GltfEmbeddedBufferWeldsAndAppliesNodeTransform) {
  // 36 unshared vertices (one per triangle corner), uint16 indices 0..35, node translated by (1, 0, 0).
  std::string buf;
  for (const auto& t : kCubeTris)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) put<float>(buf, static_cast<float>(corner(t[c], 1)[k]));
  for (std::uint16_t i = 0; i < 36; ++i) put<std::uint16_t>(buf, i);
  std::ostringstream g;
  g << R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],)"
    << R"("nodes":[{"mesh":0,"translation":[1,0,0]}],)"
    << R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":4}]}],)"
    << R"("buffers":[{"byteLength":)" << buf.size() << R"(,"uri":"data:application/octet-stream;base64,)" << base64(buf)
    << R"("}],"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":432,"target":34962},)"
    << R"({"buffer":0,"byteOffset":432,"byteLength":72,"target":34963}],)"
    << R"("accessors":[{"bufferView":0,"componentType":5126,"count":36,"type":"VEC3","min":[0,0,0],"max":[1,1,1]},)"
    << R"({"bufferView":1,"componentType":5123,"count":36,"type":"SCALAR"}]})";
  const SurfaceMesh m = read_mesh_raw(write("cube.gltf", g.str()));
  ASSERT_EQ(m.vertices.rows(), 8);
  ASSERT_EQ(m.triangles.rows(), 12);
  const std::vector<int> order = first_use_order();
  for (int k = 0; k < 8; ++k) EXPECT_EQ(m.vertices.row(k), corner(order[k], 1) + Eigen::RowVector3d(1, 0, 0)) << k;
  EXPECT_TRUE(check_mesh(m).ok());
}

TEST_F(MeshIo, LoadRepairsInsideOutMesh) {
  const fs::path p = write("inverted.obj", cube_obj(1.0, false, true));
  std::vector<std::string> warnings;
  const SurfaceMesh m = load_mesh(p, 1.0, &warnings);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0], "flipped all 12 triangles of shell 0 to face outward");
  EXPECT_EQ(canonical(m.triangles), canonical(cube_in_file_order(1.0).triangles));
  EXPECT_TRUE(check_mesh(m).outward);
}

TEST_F(MeshIo, LoadRejectsOpenMeshWithPathInMessage) {
  const fs::path p = write("open.obj", cube_obj(1.0, false, false, 11));
  try {
    load_mesh(p);
    FAIL() << "no error";
  } catch (const Error& e) {
    // Triangle 11 of the cube (corners 4 7 6 = file vertices 7 2 5) is missing.
    EXPECT_EQ(std::string(e.what()),
              p.string() +
                  ": not a valid closed surface: edge 2-5 is a boundary edge (used only by triangle 6); "
                  "edge 2-7 is a boundary edge (used only by triangle 10); "
                  "edge 5-7 is a boundary edge (used only by triangle 0)");
  }
}

TEST_F(MeshIo, SelfIntersectingMeshIsAnErrorUnlessAllowed) {
  const fs::path p = write("crossed.obj", testing_support::kCrossedBoxesObj);
  try {
    load_mesh(p);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              p.string() +
                  ": the surface intersects itself: 20 pairs of triangles cross, e.g. triangle 4 (vertices 0 (-0.03, "
                  "-0.01, 0), 1 (0.03, -0.01, 0), 5 (0.03, -0.01, 0.02)) crosses triangle 12 (vertices 8 (-0.01, "
                  "-0.03, 0.005), 10 (-0.01, 0.03, 0.005), 11 (0.01, 0.03, 0.005)); repair the mesh (organbem "
                  "check-mesh lists the pairs) or set organ.allow_self_intersection: true to solve it anyway");
  }
  // The coordinates in the message are the scaled ones.
  try {
    load_mesh(p, 1000.0);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(", e.g. triangle 4 (vertices 0 (-30, -10, 0), 1 (30, -10, 0), 5 (30, -10, "
                                         "20)) crosses triangle 12"),
              std::string::npos)
        << e.what();
  }
  std::vector<std::string> warnings;
  const SurfaceMesh m = load_mesh(p, 1.0, &warnings, /*allow_self_intersection=*/true);
  EXPECT_EQ(m.vertices.rows(), 16);
  EXPECT_EQ(m.triangles.rows(), 24);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0], "20 pairs of triangles intersect each other (4/12, 4/13, 4/21, 4/22, 4/23, 5/14, 5/15, 5/20, "
                         "5/21, 5/23, ...)");
}

TEST_F(MeshIo, ErrorTexts) {
  const fs::path missing = dir_ / "missing.obj";
  try {
    read_mesh_raw(missing);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), missing.string() + ": file not found");
  }
  const fs::path junk = write("junk.stl", "this is not a mesh");
  try {
    load_mesh(junk);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(junk.string() + ": cannot read mesh: ", 0), 0u) << e.what();
  }
  const fs::path bad = dir_ / "mesh.xyz";
  try {
    save_mesh(cube_in_file_order(1.0), bad);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              bad.string() + ": cannot write mesh: unsupported extension '.xyz' (expected .obj, .stl, .ply or .off)");
  }
  const fs::path good = write("cube.obj", cube_obj(1.0, false));
  try {
    load_mesh(good, -2.0);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), good.string() + ": scale must be a positive finite number (got -2.000000)");
  }
}

TEST_F(MeshIo, SaveAndReloadRoundTrips) {
  const SurfaceMesh kidney = generate_mesh({"kidney", {}});
  for (const char* ext : {".obj", ".ply", ".off"}) {
    SCOPED_TRACE(ext);
    const fs::path p = dir_ / (std::string("kidney") + ext);
    save_mesh(kidney, p);
    std::vector<std::string> warnings;
    const SurfaceMesh m = load_mesh(p, 1.0, &warnings);
    EXPECT_TRUE(warnings.empty());
    EXPECT_EQ(m.vertices, kidney.vertices);  // file order and full precision
    EXPECT_EQ(canonical(m.triangles), canonical(kidney.triangles));
  }
  const fs::path stl = dir_ / "kidney.stl";
  save_mesh(kidney, stl);
  const SurfaceMesh m = load_mesh(stl);
  EXPECT_EQ(m.vertices.rows(), kidney.vertices.rows());
  EXPECT_EQ(m.triangles.rows(), kidney.triangles.rows());
  EXPECT_NEAR(check_mesh(m).volume, check_mesh(kidney).volume, 1e-6 * check_mesh(kidney).volume);
}

TEST_F(MeshIo, SharedLiverMeshes) {
  const fs::path smooth = fs::path(ORGANBEM_SHARED_DIR) / "meshes" / "liver-smooth.obj";
  const fs::path coarse = fs::path(ORGANBEM_SHARED_DIR) / "meshes" / "liver.obj";
  if (!fs::exists(smooth) || !fs::exists(coarse)) GTEST_SKIP() << "no shared meshes";
  // Its five crossing pairs make it an error unless allowed (issue 11, class 8).
  try {
    load_mesh(smooth, 0.01);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(smooth.string() + ": the surface intersects itself: 5 pairs of triangles "
                                          "cross, e.g. triangle 811 (vertices ",
                                          0),
              0u)
        << e.what();
  }
  std::vector<std::string> warnings;
  const auto t0 = std::chrono::steady_clock::now();
  const SurfaceMesh m = load_mesh(smooth, 0.01, &warnings, /*allow_self_intersection=*/true);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("  %.3f s (speed: a benchmark matter, not asserted here)\n", seconds);
  ASSERT_EQ(m.vertices.rows(), 2194);
  EXPECT_EQ(m.triangles.rows(), 4384);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].rfind("5 pairs of triangles intersect each other", 0), 0u) << warnings[0];
  // File order: compare with the file's own "v" lines.
  std::ifstream in(smooth);
  std::string line;
  Eigen::Index k = 0;
  while (std::getline(in, line) && k < m.vertices.rows()) {
    if (line.rfind("v ", 0) != 0) continue;
    std::istringstream s(line.substr(2));
    Eigen::RowVector3d v;
    s >> v[0] >> v[1] >> v[2];
    ASSERT_EQ(m.vertices.row(k), 0.01 * v) << "vertex " << k;
    ++k;
  }
  EXPECT_EQ(k, 2194);

  warnings.clear();
  const SurfaceMesh c = load_mesh(coarse, 0.01, &warnings);
  EXPECT_EQ(c.vertices.rows(), 139);
  EXPECT_EQ(c.triangles.rows(), 274);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0],
            "left out 42 of the file's 181 vertices (unused by any triangle or duplicate positions); the others keep "
            "the file's order");
}

}  // namespace
}  // namespace organbem
