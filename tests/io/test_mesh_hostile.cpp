// Hostile and malformed mesh files (issue 11, classes 3 and 8): each must give a clear organbem::Error quickly,
// without a crash, a hang or memory out of proportion to the file; plus the polygon handling of the own PLY/OFF
// readers checked against assimp's (through OBJ).
#include <gtest/gtest.h>

#include "../test_support.hpp"

#include <array>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <sstream>
#include <string>
#include <vector>

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "organbem/error.hpp"
#include "organbem/mesh_check.hpp"
#include "organbem/mesh_io.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

/// Unit cube corners v(i) = (i&1, i>>1&1, i>>2&1) and 12 outward triangles.
const int kCubeTris[12][3] = {{0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}, {0, 1, 5}, {0, 5, 4},
                              {2, 6, 7}, {2, 7, 3}, {0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}};

std::array<double, 3> corner(int i) { return {double(i & 1), double((i >> 1) & 1), double((i >> 2) & 1)}; }

template <class T>
void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s.append(b, sizeof(T));
}

template <class T>
void put_big(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  for (int i = sizeof(T) - 1; i >= 0; --i) s += b[i];
}

/// 11 header lines; vertices have float x y z and uchar red, faces a uchar/int list.
std::string ply_header(const std::string& format, long vertices = 8, long faces = 12) {
  return "ply\nformat " + format + " 1.0\ncomment cube\nelement vertex " + std::to_string(vertices) +
         "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face " +
         std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n";
}

std::string ply_ascii_cube() {
  std::ostringstream s;
  s << ply_header("ascii");
  for (int k = 0; k < 8; ++k) s << corner(k)[0] << " " << corner(k)[1] << " " << corner(k)[2] << " 7\n";
  for (const auto& t : kCubeTris) s << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  return s.str();
}

std::string ply_binary_cube(bool big = false) {
  std::string b = ply_header(big ? "binary_big_endian" : "binary_little_endian");
  for (int k = 0; k < 8; ++k) {
    for (int c = 0; c < 3; ++c) big ? put_big<float>(b, float(corner(k)[c])) : put<float>(b, float(corner(k)[c]));
    put<std::uint8_t>(b, 7);
  }
  for (const auto& t : kCubeTris) {
    put<std::uint8_t>(b, 3);
    for (int c = 0; c < 3; ++c) big ? put_big<std::int32_t>(b, t[c]) : put<std::int32_t>(b, t[c]);
  }
  return b;
}

/// 2 header lines, vertices on lines 3..10, faces from line 11.
std::string off_cube() {
  std::ostringstream s;
  s << "OFF\n8 12 0\n";
  for (int k = 0; k < 8; ++k) s << corner(k)[0] << " " << corner(k)[1] << " " << corner(k)[2] << "\n";
  for (const auto& t : kCubeTris) s << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  return s.str();
}

std::string stl_binary_cube(const std::string& header_text, std::uint32_t declared) {
  std::string s(80, ' ');
  s.replace(0, header_text.size(), header_text);
  put<std::uint32_t>(s, declared);
  for (const auto& t : kCubeTris) {
    for (int k = 0; k < 3; ++k) put<float>(s, 0.f);  // normal
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) put<float>(s, float(corner(t[c])[k]));
    put<std::uint16_t>(s, 0);
  }
  return s;
}

long peak_rss_kib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

class MeshHostile : public organbem::testing_support::FolderTest {  // dir_, write()
 protected:
  /// The Error text of reading `p` (load_mesh if `load`), checked to come within 5 s (a watchdog writes to a
  /// FIFO that blocks the reader, so a regression fails instead of hanging) and to raise peak memory by < 64 MiB.
  std::string error_of(const fs::path& p, bool load = false) {
    const long rss0 = peak_rss_kib();
    const auto t0 = std::chrono::steady_clock::now();
    auto job = std::async(std::launch::async, [&]() -> std::string {
      try {
        if (load)
          load_mesh(p);
        else
          read_mesh_raw(p);
      } catch (const Error& e) {
        return e.what();
      } catch (const std::exception& e) {
        return std::string("unexpected exception: ") + e.what();
      }
      return "no error";
    });
    if (job.wait_for(std::chrono::seconds(5)) != std::future_status::ready) {
      ADD_FAILURE() << p << ": reading did not finish within 5 s";
      const int fd = ::open(p.c_str(), O_WRONLY | O_NONBLOCK);  // unblocks a reader stuck on a FIFO
      if (fd >= 0) ::close(fd);
    }
    const std::string what = job.get();
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0) << p;
    EXPECT_LT(peak_rss_kib() - rss0, 64 * 1024) << p << " raised peak memory too much";
    return what;
  }
};

// ---- not regular files ---------------------------------------------------------------------------------------

TEST_F(MeshHostile, MissingDirectoryFifoAndDeviceEachSayWhatTheyAre) {
  const fs::path missing = dir_ / "missing.ply";
  EXPECT_EQ(error_of(missing), missing.string() + ": file not found");
  const fs::path dangling = dir_ / "dangling.obj";
  fs::create_symlink(dir_ / "nowhere.obj", dangling);
  EXPECT_EQ(error_of(dangling), dangling.string() + ": file not found");
  const fs::path under_file = write("plain.txt", "x") / "mesh.obj";
  EXPECT_EQ(error_of(under_file), under_file.string() + ": file not found");

  const fs::path dir = dir_ / "folder.ply";
  fs::create_directory(dir);
  EXPECT_EQ(error_of(dir), dir.string() + ": is a directory, not a mesh file");
  EXPECT_EQ(error_of(dir, true), dir.string() + ": is a directory, not a mesh file");

  for (const char* name : {"pipe.stl", "pipe.obj", "pipe.ply"}) {
    const fs::path fifo = dir_ / name;
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    EXPECT_EQ(error_of(fifo), fifo.string() + ": is a named pipe (FIFO), not a mesh file");
    EXPECT_EQ(error_of(fifo, true), fifo.string() + ": is a named pipe (FIFO), not a mesh file");
  }
  const fs::path link_to_fifo = dir_ / "link.obj";
  fs::create_symlink(dir_ / "pipe.obj", link_to_fifo);
  EXPECT_EQ(error_of(link_to_fifo), link_to_fifo.string() + ": is a named pipe (FIFO), not a mesh file");

  EXPECT_EQ(error_of("/dev/null"), "/dev/null: is a character device, not a mesh file");
  if (fs::exists("/dev/zero")) EXPECT_EQ(error_of("/dev/zero"), "/dev/zero: is a character device, not a mesh file");

  const fs::path empty = write("empty.obj", "");
  EXPECT_EQ(error_of(empty), empty.string() + ": the file is empty");
}

TEST_F(MeshHostile, ObjMaterialLibraryThatIsAFifoDoesNotBlock) {
  ASSERT_EQ(::mkfifo((dir_ / "cube.mtl").c_str(), 0600), 0);
  std::ostringstream s;
  s << "mtllib cube.mtl\n";
  for (int k = 0; k < 8; ++k) s << "v " << corner(k)[0] << " " << corner(k)[1] << " " << corner(k)[2] << "\n";
  for (const auto& t : kCubeTris) s << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  const fs::path p = write("cube.obj", s.str());
  EXPECT_EQ(error_of(p, true), "no error");
}

// ---- PLY ------------------------------------------------------------------------------------------------------

TEST_F(MeshHostile, TruncatedBinaryPly) {
  const std::string full = ply_binary_cube();
  const std::size_t body = ply_header("binary_little_endian").size();
  ASSERT_EQ(full.size(), body + 8 * 13 + 12 * 13);
  const fs::path at_face = write("a.ply", full.substr(0, body + 8 * 13 + 5 * 13));
  EXPECT_EQ(error_of(at_face), at_face.string() + ": PLY data: the file ends inside face 5 of 12");
  const fs::path in_list = write("b.ply", full.substr(0, body + 8 * 13 + 5 * 13 + 7));
  EXPECT_EQ(error_of(in_list),
            in_list.string() + ": PLY data: face 5 has a list of 3 values, which needs 12 bytes, but only 6 are left");
  const fs::path in_vertices = write("c.ply", full.substr(0, body + 50));
  EXPECT_EQ(error_of(in_vertices),
            in_vertices.string() + ": PLY header: vertex count 8 needs at least 104 bytes, the file has 50 after the header");
  const fs::path no_body = write("d.ply", full.substr(0, body));
  EXPECT_EQ(error_of(no_body),
            no_body.string() + ": PLY header: vertex count 8 needs at least 104 bytes, the file has 0 after the header");
  const std::string a = ply_ascii_cube();  // face lines are "3 i j k\n", 8 bytes
  const fs::path ascii = write("e.ply", a.substr(0, a.size() - 3 * 8));
  EXPECT_EQ(error_of(ascii), ascii.string() + ": PLY data: the file ends inside face 9 of 12");
  const fs::path mid_line = write("f.ply", a.substr(0, a.size() - 3 * 8 - 6));
  EXPECT_EQ(error_of(mid_line),
            mid_line.string() + ": PLY line 28: face 8 has a list of 3 values but only 0 values follow");
}

TEST_F(MeshHostile, PlyHeaderWithoutEndHeader) {
  std::string h = ply_header("binary_little_endian");
  h.resize(h.find("end_header"));
  const fs::path short_file = write("short.ply", h);
  EXPECT_EQ(error_of(short_file), short_file.string() + ": PLY header: no end_header line before the end of the file");
  const fs::path cut = write("cut.ply", h + "end_hea");
  EXPECT_EQ(error_of(cut), cut.string() + ": PLY header line 11: unknown keyword 'end_hea'");
  std::string big = h;
  while (big.size() < (1u << 20) + 1000) big += "comment a header that never ends .........................................\n";
  const fs::path long_file = write("long.ply", big + "end_header\n");
  EXPECT_EQ(error_of(long_file),
            long_file.string() + ": PLY header: no end_header line within the first 1048576 bytes");
}

TEST_F(MeshHostile, SmallPlyClaimingBillionsOfFaces) {
  for (const char* format : {"binary_little_endian", "binary_big_endian", "ascii"}) {
    SCOPED_TRACE(format);
    std::string s = ply_header(format, 8, 4000000000L);
    const std::size_t header = s.size();
    s.resize(1024, '\0');
    const fs::path p = write("huge.ply", s);
    const std::string need = std::string(format) == "ascii" ? "7999999999" : "4000000000";
    EXPECT_EQ(error_of(p), p.string() + ": PLY header: face count 4000000000 needs at least " + need +
                               " bytes, the file has " + std::to_string(1024 - header) + " after the header");
  }
  std::string s = ply_header("binary_little_endian", 4000000000L, 12);
  const std::size_t header = s.size();
  s.resize(1300, '\0');
  const fs::path p = write("vertices.ply", s);
  EXPECT_EQ(error_of(p), p.string() + ": PLY header: vertex count 4000000000 needs at least 52000000000 bytes, the file "
                                      "has " + std::to_string(1300 - header) + " after the header");
  // A count that does not fit 64 bits.
  const fs::path q = write("overflow.ply", ply_header("ascii", 8, 12).replace(ply_header("ascii").find("face 12"), 7,
                                                                                "face 99999999999999999999"));
  EXPECT_EQ(error_of(q), q.string() + ": PLY header line 9: element 'face' has count '99999999999999999999', which is "
                                      "not a non-negative integer");
}

TEST_F(MeshHostile, PlyFaceIndexOutOfRange) {
  std::string a = ply_ascii_cube();
  // Face 3 is on line 11 + 8 + 4 = 23: "3 1 7 5" -> "3 1 7 99".
  const std::string face3 = "3 1 7 5\n";
  a.replace(a.find(face3), face3.size(), "3 1 7 99\n");
  const fs::path pa = write("a.ply", a);
  EXPECT_EQ(error_of(pa), pa.string() + ": PLY data: face 3 has vertex index 99 out of range (the file has 8 vertices)");
  std::string b = ply_binary_cube();
  const std::size_t face7 = ply_header("binary_little_endian").size() + 8 * 13 + 7 * 13;
  std::string minus_one;
  put<std::int32_t>(minus_one, -1);
  b.replace(face7 + 1 + 4, 4, minus_one);
  const fs::path pb = write("b.ply", b);
  EXPECT_EQ(error_of(pb), pb.string() + ": PLY data: face 7 has vertex index -1 out of range (the file has 8 vertices)");
  std::string c = ply_ascii_cube();
  c.replace(c.find(face3), face3.size(), "3 1 7 x\n");
  const fs::path pc = write("c.ply", c);
  EXPECT_EQ(error_of(pc), pc.string() + ": PLY line 23: face 3: vertex index 'x' is not an integer");
}

TEST_F(MeshHostile, PlyFaceListCount255) {
  std::string b = ply_binary_cube();
  b[ply_header("binary_little_endian").size() + 8 * 13] = '\xff';
  const fs::path pb = write("b.ply", b);
  EXPECT_EQ(error_of(pb),
            pb.string() + ": PLY data: face 0 has a list of 255 values, which needs 1020 bytes, but only 155 are left");
  std::string a = ply_ascii_cube();
  a.replace(a.find("3 0 4 6\n"), 8, "255 0 4 6\n");
  const fs::path pa = write("a.ply", a);
  EXPECT_EQ(error_of(pa), pa.string() + ": PLY line 20: face 0 has a list of 255 values but only 3 values follow");

  // 255 valid indices (a self-overlapping polygon): triangulated or rejected, quickly and without a crash.
  std::string g = ply_header("binary_little_endian", 8, 13);
  for (int k = 0; k < 8; ++k) {
    for (int c = 0; c < 3; ++c) put<float>(g, float(corner(k)[c]));
    put<std::uint8_t>(g, 7);
  }
  put<std::uint8_t>(g, 255);
  for (int i = 0; i < 255; ++i) put<std::int32_t>(g, (i * 5) % 8);
  for (const auto& t : kCubeTris) {
    put<std::uint8_t>(g, 3);
    for (int c = 0; c < 3; ++c) put<std::int32_t>(g, t[c]);
  }
  const fs::path pg = write("g.ply", g);
  const std::string what = error_of(pg, true);
  EXPECT_EQ(what.rfind(pg.string() + ": not a valid closed surface: ", 0), 0u) << what;
  EXPECT_EQ(error_of(pg, false), "no error");
}

TEST_F(MeshHostile, PlyHeaderErrors) {
  const std::string good = ply_header("ascii");
  const auto with = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    s.replace(s.find(from), from.size(), to);
    return s + "0 0 0 0\n";
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"plx" + good.substr(3), "PLY header: the file does not start with the line 'ply'"},
      {with("format ascii 1.0", "format binary_middle_endian 1.0"),
       "PLY header line 2: unknown format 'binary_middle_endian' (expected ascii, binary_little_endian or "
       "binary_big_endian)"},
      {with("format ascii 1.0\n", ""), "PLY header: no format line"},
      {with("property float x", "property flaot x"), "PLY header line 5: unknown property type 'flaot'"},
      {with("list uchar int", "list float int"), "PLY header line 10: a list count must have an integer type, not 'float'"},
      {with("list uchar int", "list uchar float"), "PLY header: face property 'vertex_indices' must have an integer item type"},
      {with("element face 12", "element face -1"),
       "PLY header line 9: element 'face' has count '-1', which is not a non-negative integer"},
      {with("element face 12\nproperty list uchar int vertex_indices\n", ""),
       "PLY header: no face element (point clouds and triangle strips are not supported)"},
      {with("property float z", "property float w"), "PLY header: the vertex element has no 'z' property"},
      {with("comment cube", "element vertex 8\nproperty float q"), "PLY header: more than one vertex element"},
      {with("comment cube", "elephant"), "PLY header line 3: unknown keyword 'elephant'"},
      {with("comment cube", "property float q"), "PLY header line 3: a property before any element"},
      {with("comment cube", "element edge 5"), "PLY header: element 'edge' has no properties"},
  };
  for (const auto& [content, message] : cases) {
    const fs::path p = write("h.ply", content);
    EXPECT_EQ(error_of(p), p.string() + ": " + message);
  }
}

TEST_F(MeshHostile, PlyBinaryBigEndianAndExtraElementsRead) {
  for (const std::string& content : {ply_binary_cube(true), ply_ascii_cube()}) {
    const SurfaceMesh m = read_mesh_raw(write("cube.ply", content));
    ASSERT_EQ(m.vertices.rows(), 8);
    ASSERT_EQ(m.triangles.rows(), 12);
    for (int k = 0; k < 8; ++k)
      for (int c = 0; c < 3; ++c) EXPECT_EQ(m.vertices(k, c), corner(k)[c]);
    EXPECT_TRUE(check_mesh(m).ok());
  }
  // Elements other than vertex and face, and extra face properties, are skipped.
  std::string s = ply_header("binary_little_endian");
  s.replace(s.find("end_header"), 0, "property uchar flags\nelement edge 2\nproperty int a\nproperty list uchar short b\n");
  std::string body = ply_binary_cube().substr(ply_header("binary_little_endian").size());
  std::string withflags = body.substr(0, 8 * 13);
  for (int f = 0; f < 12; ++f) withflags += body.substr(8 * 13 + f * 13, 13) + '\x01';
  put<std::int32_t>(withflags, 5);
  put<std::uint8_t>(withflags, 0);
  put<std::int32_t>(withflags, 6);
  put<std::uint8_t>(withflags, 2);
  put<std::int16_t>(withflags, 1);
  put<std::int16_t>(withflags, 2);
  const SurfaceMesh m = load_mesh(write("extra.ply", s + withflags));
  EXPECT_EQ(m.triangles.rows(), 12);
}

// ---- STL, OFF, glTF ------------------------------------------------------------------------------------------

TEST_F(MeshHostile, BinaryStlWhoseTriangleCountDoesNotMatchItsSize) {
  for (const std::string header : {"binary stl", "solid cube (binary, as many exporters write)"}) {
    SCOPED_TRACE(header);
    const fs::path big = write("big.stl", stl_binary_cube(header, 1000));
    EXPECT_EQ(error_of(big), big.string() + ": binary STL: the header says 1000 triangles, which need 84 + 50 * 1000 "
                                            "= 50084 bytes, but the file has 684");
    const fs::path huge = write("huge.stl", stl_binary_cube(header, 4000000000u));
    EXPECT_EQ(error_of(huge), huge.string() + ": binary STL: the header says 4000000000 triangles, which need 84 + 50 * "
                                              "4000000000 = 200000000084 bytes, but the file has 684");
    const std::string full = stl_binary_cube(header, 12);
    const fs::path cut = write("cut.stl", full.substr(0, full.size() - 10));
    EXPECT_EQ(error_of(cut), cut.string() + ": binary STL: the header says 12 triangles, which need 84 + 50 * 12 = "
                                            "684 bytes, but the file has 674");
    const SurfaceMesh m = load_mesh(write("good.stl", full));
    EXPECT_EQ(m.triangles.rows(), 12);
  }
}

TEST_F(MeshHostile, OffWithHugeCountsAndBadFaces) {
  const fs::path huge = write("huge.off", "OFF\n4000000000 4000000000 0\n0 0 0\n");
  EXPECT_EQ(error_of(huge), huge.string() + ": OFF header: 4000000000 vertices and 4000000000 faces need at least "
                                            "31999999999 bytes, the file has 6 after the header");
  const fs::path faces = write("faces.off", "OFF 8 99999999 0\n0 0 0\n");
  EXPECT_EQ(error_of(faces), faces.string() + ": OFF header: 8 vertices and 99999999 faces need at least 200000045 "
                                              "bytes, the file has 6 after the header");
  std::string c = off_cube();
  c.replace(c.find("3 0 4 6\n"), 8, "3 0 4 8\n");
  const fs::path range = write("range.off", c);
  EXPECT_EQ(error_of(range),
            range.string() + ": OFF line 11: face 0 has vertex index 8 out of range (the file has 8 vertices)");
  c = off_cube();
  c.replace(c.find("3 0 4 6\n"), 8, "255 0 4 6\n");
  const fs::path list = write("list.off", c);
  EXPECT_EQ(error_of(list), list.string() + ": OFF line 11: face 0 lists 255 vertices but the line has only 3 more values");
  c = off_cube();
  // Five vertex lines, then only a comment (long enough to pass the size check).
  const fs::path cut = write("cut.off", c.substr(0, 11 + 5 * 6) + "# " + std::string(100, '-') + "\n");
  EXPECT_EQ(error_of(cut), cut.string() + ": OFF data: the file ends after 5 of its 8 vertices");
  const fs::path cutf = write("cutf.off", c.substr(0, c.find("3 4 5 7")));
  EXPECT_EQ(error_of(cutf), cutf.string() + ": OFF data: the file ends after 10 of its 12 faces");
  const fs::path nokw = write("nokw.off", c.substr(4));
  EXPECT_EQ(error_of(nokw), nokw.string() + ": OFF header: the file does not start with OFF (first word '8')");
  const fs::path bin = write("bin.off", "OFF BINARY\n" + c.substr(4));
  EXPECT_EQ(error_of(bin), bin.string() + ": OFF header: binary OFF is not supported");
}

TEST_F(MeshHostile, GltfAccessorCountBeyondTheFile) {
  const std::string g =
      R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":4}]}],)"
      R"("accessors":[{"componentType":5126,"count":4000000000,"type":"VEC3"}]})";
  const fs::path p = write("zeros.gltf", g);
  EXPECT_EQ(error_of(p), p.string() + ": glTF: an accessor count of 4000000000 is more than the " +
                             std::to_string(g.size()) + " bytes of the file and its buffers can hold");
}

TEST_F(MeshHostile, GltfExternalBufferIsReadButNotFromAFifo) {
  // 36 unshared corners and uint16 indices in cube.bin, referenced by a relative uri.
  std::string buf;
  for (const auto& t : kCubeTris)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) put<float>(buf, float(corner(t[c])[k]));
  for (std::uint16_t i = 0; i < 36; ++i) put<std::uint16_t>(buf, i);
  const auto gltf = [&](const std::string& uri) {
    return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
           R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":4}]}],)"
           R"("buffers":[{"byteLength":504,"uri":")" + uri + R"("}],)"
           R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":432},{"buffer":0,"byteOffset":432,"byteLength":72}],)"
           R"("accessors":[{"bufferView":0,"componentType":5126,"count":36,"type":"VEC3","min":[0,0,0],"max":[1,1,1]},)"
           R"({"bufferView":1,"componentType":5123,"count":36,"type":"SCALAR"}]})";
  };
  write("cube.bin", buf);
  const SurfaceMesh m = load_mesh(write("cube.gltf", gltf("cube.bin")));
  EXPECT_EQ(m.vertices.rows(), 8);
  EXPECT_EQ(m.triangles.rows(), 12);
  ASSERT_EQ(::mkfifo((dir_ / "pipe.bin").c_str(), 0600), 0);
  const fs::path p = write("pipe.gltf", gltf("pipe.bin"));
  const std::string what = error_of(p);
  EXPECT_EQ(what.rfind(p.string() + ": cannot read mesh: ", 0), 0u) << what;
}

// ---- coordinates and polygons ----------------------------------------------------------------------------------

TEST_F(MeshHostile, NonFiniteCoordinates) {
  int first_use = 0;  // the first triangle using corner 0 (nan) / corner 7 (inf)
  while (kCubeTris[first_use][0] != 0 && kCubeTris[first_use][1] != 0 && kCubeTris[first_use][2] != 0) ++first_use;
  std::string a = ply_ascii_cube();
  a.replace(a.find("0 0 0 7\n"), 8, "nan 0 0 7\n");
  const fs::path pa = write("nan.ply", a);
  EXPECT_EQ(error_of(pa), pa.string() + ": vertex with a non-finite coordinate in triangle " + std::to_string(first_use));
  std::string o = off_cube();
  o.replace(o.find("1 1 1\n"), 6, "1 1e999 1\n");
  int first7 = 0;
  while (kCubeTris[first7][0] != 7 && kCubeTris[first7][1] != 7 && kCubeTris[first7][2] != 7) ++first7;
  const fs::path po = write("inf.off", o);
  EXPECT_EQ(error_of(po), po.string() + ": vertex with a non-finite coordinate in triangle " + std::to_string(first7));
  // 1e39 is a finite double but not a float: the mesh is welded in float, so it is rejected the same way.
  o = off_cube();
  o.replace(o.find("1 1 1\n"), 6, "1 1e39 1\n");
  const fs::path pf = write("float.off", o);
  EXPECT_EQ(error_of(pf), pf.string() + ": vertex with a non-finite coordinate in triangle " + std::to_string(first7));
}

/// An L-shaped prism: two non-convex hexagon caps and six quad sides, outward.
struct Polys {
  std::vector<std::array<double, 3>> v;
  std::vector<std::vector<int>> f;
};
Polys l_prism() {
  const double xy[6][2] = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  Polys p;
  for (double z : {0.0, 1.0})
    for (const auto& q : xy) p.v.push_back({q[0], q[1], z});
  p.f.push_back({5, 4, 3, 2, 1, 0});     // bottom, facing -z
  p.f.push_back({6, 7, 8, 9, 10, 11});   // top, facing +z
  for (int i = 0; i < 6; ++i) p.f.push_back({i, (i + 1) % 6, (i + 1) % 6 + 6, i + 6});
  p.f.push_back({0, 0, 1});  // degenerate: dropped as assimp's FindDegenerates does
  return p;
}

TEST_F(MeshHostile, PolygonsAreTriangulatedAsAssimpDoes) {
  const Polys p = l_prism();
  std::ostringstream obj, off, ply;
  off << "OFF\n" << p.v.size() << " " << p.f.size() << " 0\n";
  ply << "ply\nformat ascii 1.0\nelement vertex " << p.v.size()
      << "\nproperty double x\nproperty double y\nproperty double z\nelement face " << p.f.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& q : p.v) {
    obj << "v " << q[0] << " " << q[1] << " " << q[2] << "\n";
    off << q[0] << " " << q[1] << " " << q[2] << "\n";
    ply << q[0] << " " << q[1] << " " << q[2] << "\n";
  }
  for (const auto& f : p.f) {
    obj << "f";
    off << f.size();
    ply << f.size();
    for (int i : f) {
      obj << " " << i + 1;
      off << " " << i;
      ply << " " << i;
    }
    obj << "\n";
    off << "\n";
    ply << "\n";
  }
  const SurfaceMesh ref = read_mesh_raw(write("l.obj", obj.str()));  // assimp's triangulation
  ASSERT_EQ(ref.triangles.rows(), 2 * 4 + 6 * 2);
  EXPECT_TRUE(check_mesh(ref).ok());
  for (const fs::path& f : {write("l.off", off.str()), write("l.ply", ply.str())}) {
    SCOPED_TRACE(f.string());
    const SurfaceMesh m = read_mesh_raw(f);
    EXPECT_EQ(m.vertices, ref.vertices);
    EXPECT_EQ(m.triangles, ref.triangles);  // same triangles, order and corner rotation
  }
}

TEST_F(MeshHostile, FacesWithFewerThanThreeCornersAreLeftOutWithAWarning) {
  std::string a = ply_ascii_cube();
  a.replace(a.find("element face 12"), 15, "element face 14");
  a += "2 0 1\n0\n";
  std::vector<std::string> warnings;
  const SurfaceMesh m = load_mesh(write("short.ply", a), 1.0, &warnings);
  EXPECT_EQ(m.triangles.rows(), 12);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0], "left out 2 faces with fewer than 3 vertices");
}

}  // namespace
}  // namespace organbem
