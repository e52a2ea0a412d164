#pragma once
/// @file Internal to mesh_io: hostile-input-safe file access and OrganBEM's own PLY and OFF readers.
///
/// Why PLY and OFF are read here and not by assimp 5.2 (Debian 12): assimp's PLY reader trusts the header (it
/// reserves memory for the declared element counts, loops on a truncated header, reads past the buffer in binary
/// lists) and its OFF reader allocates the declared counts up front, clamps out-of-range indices silently to the
/// last vertex, zero-fills missing vertices and drops faces with more than 9 corners. Validating the header alone
/// would not cover the data (list counts, indices, truncation), and both formats are small enough that a strict
/// reader is shorter and safer than a validator that must agree with assimp's parser byte for byte. The readers
/// check every count against the file size before allocating, so memory is bounded by a small multiple of it.
/// Polygons are triangulated exactly as assimp's TriangulateProcess did before (so a PLY or OFF file gives the same
/// mesh as with assimp), degenerate triangles are dropped as assimp's FindDegenerates did, and faces with fewer
/// than 3 corners are left out (counted, reported by load_mesh).
#include <array>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace Assimp {
class IOSystem;
}

namespace organbem::mesh_detail {

/// A polygon mesh in file order: face f has corners indices[face_start[f] .. face_start[f+1]), all < vertices.size().
struct PolygonMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::uint32_t> indices;
  std::vector<std::size_t> face_start{0};
  std::size_t faces() const { return face_start.size() - 1; }
};

/// Reads an ASCII or binary PLY file held in `data`; throws Error("<name>: PLY ...") on anything malformed.
PolygonMesh read_ply(const std::string& name, const std::string& data);

/// Reads an OFF file held in `data`; throws Error("<name>: OFF ...") on anything malformed.
PolygonMesh read_off(const std::string& name, const std::string& data);

/// Triangles of a polygon mesh as assimp 5.2's Triangulate + FindDegenerates(remove) + SortByPType(no points or
/// lines) would make them (float arithmetic, same corner order).
struct Triangulation {
  std::vector<std::array<int, 3>> triangles;  // file vertex indices
  long short_faces = 0;                       // faces with fewer than 3 corners, left out
};
Triangulation triangulate_like_assimp(const PolygonMesh& mesh);

/// Reads a mesh file after checking that it is a regular, non-empty file; never opens a FIFO or device.
/// Throws Error("<name>: file not found" / "is a directory, not a mesh file" / ...).
std::string read_mesh_file(const std::filesystem::path& file);

/// Checks a file that goes to assimp (STL: binary size; glTF: accessor counts) and returns the number of bytes
/// (file and, for glTF, its external buffers) that bounds the imported vertex and triangle counts.
std::uint64_t check_before_assimp(const std::filesystem::path& file, const std::string& ext, const std::string& data);

/// An assimp IO system that serves `main_name` from `main_data` and opens other files (OBJ materials, glTF
/// buffers) only if they are regular files, reading at most their size. The importer takes ownership.
Assimp::IOSystem* new_guarded_io_system(const std::string& main_name, const std::string& main_data);

// ---- text helpers shared by the readers (locale-independent) ----------------------------------------------------

/// Splits a line at spaces, tabs and carriage returns into `out` (cleared first).
inline void split_words(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t p = 0;
  while (p < line.size()) {
    while (p < line.size() && (line[p] == ' ' || line[p] == '\t' || line[p] == '\r' || line[p] == '\f' || line[p] == '\v')) ++p;
    std::size_t q = p;
    while (q < line.size() && !(line[q] == ' ' || line[q] == '\t' || line[q] == '\r' || line[q] == '\f' || line[q] == '\v')) ++q;
    if (q > p) out.push_back(line.substr(p, q - p));
    p = q;
  }
}

/// Whole-word number parsers: false unless all of `s` is the number (a leading '+' is allowed).
inline bool parse_u64(std::string_view s, std::uint64_t& v) {
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size();
}
inline bool parse_i64(std::string_view s, std::int64_t& v) {
  if (s.size() > 1 && s[0] == '+' && s[1] != '-') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size();
}
inline bool parse_f64(std::string_view s, double& v) {
  if (s.size() > 1 && s[0] == '+' && s[1] != '-') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  // Out-of-range values (1e999 or 1e-999): strtod gives +-HUGE_VAL (the coordinate check reports it) or ~0.
  if (r.ec == std::errc::result_out_of_range && r.ptr == s.data() + s.size()) {
    v = std::strtod(std::string(s).c_str(), nullptr);
    return true;
  }
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size();
}

/// Quoted for messages, cut to 40 characters.
inline std::string quote_word(std::string_view s) {
  std::string q(s.substr(0, 40));
  for (char& c : q)
    if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) c = '?';
  return "'" + q + (s.size() > 40 ? "...'" : "'");
}

}  // namespace organbem::mesh_detail
