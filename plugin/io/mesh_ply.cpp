// OrganBEM's own PLY reader (ASCII, binary little and big endian); see mesh_readers.hpp for why assimp is not used.
//
// Everything the header claims is checked against the file before it is used: the header must end (end_header)
// within 1 MiB, every element count times the smallest size of one element must fit in the bytes after the header
// (binary: exact sizes; ASCII: at least 2 bytes per value), every list must fit in what is left, and every vertex
// index must name a vertex of the file. Memory is then bounded by a small multiple of the file size.
#include <algorithm>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "mesh_readers.hpp"
#include "organbem/error.hpp"

namespace organbem::mesh_detail {
namespace {

enum class Type { kNone, kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

Type parse_type(std::string_view t) {
  if (t == "char" || t == "int8") return Type::kI8;
  if (t == "uchar" || t == "uint8") return Type::kU8;
  if (t == "short" || t == "int16") return Type::kI16;
  if (t == "ushort" || t == "uint16") return Type::kU16;
  if (t == "int" || t == "int32") return Type::kI32;
  if (t == "uint" || t == "uint32") return Type::kU32;
  if (t == "float" || t == "float32") return Type::kF32;
  if (t == "double" || t == "float64") return Type::kF64;
  return Type::kNone;
}

std::size_t type_size(Type t) {
  switch (t) {
    case Type::kI8: case Type::kU8: return 1;
    case Type::kI16: case Type::kU16: return 2;
    case Type::kI32: case Type::kU32: case Type::kF32: return 4;
    case Type::kF64: return 8;
    case Type::kNone: break;
  }
  return 0;
}

bool is_integer(Type t) { return t != Type::kNone && t != Type::kF32 && t != Type::kF64; }

struct Property {
  std::string name;
  Type type = Type::kNone;        // scalar type, or list item type
  Type count_type = Type::kNone;  // list count type; kNone for a scalar
  bool list() const { return count_type != Type::kNone; }
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
};

enum class Format { kAscii, kLittle, kBig };

constexpr std::size_t kMaxHeaderBytes = std::size_t{1} << 20;

[[noreturn]] void fail(const std::string& name, const std::string& what) { throw Error(name + ": " + what); }

// ---- binary values -------------------------------------------------------------------------------------------

template <class T>
T load(const unsigned char* p, bool big) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

std::int64_t load_int(const unsigned char* p, Type t, bool big) {
  switch (t) {
    case Type::kI8: return static_cast<signed char>(p[0]);
    case Type::kU8: return p[0];
    case Type::kI16: return load<std::int16_t>(p, big);
    case Type::kU16: return load<std::uint16_t>(p, big);
    case Type::kI32: return load<std::int32_t>(p, big);
    case Type::kU32: return load<std::uint32_t>(p, big);
    default: return 0;  // float types are rejected for counts and indices in the header
  }
}

double load_real(const unsigned char* p, Type t, bool big) {
  if (t == Type::kF32) return load<float>(p, big);
  if (t == Type::kF64) return load<double>(p, big);
  return static_cast<double>(load_int(p, t, big));
}

// ---- header --------------------------------------------------------------------------------------------------

struct Header {
  Format format = Format::kAscii;
  std::vector<Element> elements;
  std::size_t body = 0;   // offset of the first byte after the end_header line
  long lines = 0;         // header lines (for ASCII line numbers)
  int vertex = -1, face = -1;
  int x = -1, y = -1, z = -1, indices = -1;  // property positions in the vertex / face element
};

Header parse_header(const std::string& name, const std::string& data) {
  if (data.compare(0, 3, "ply") != 0 || (data.size() > 3 && data[3] != '\n' && data[3] != '\r'))
    fail(name, "PLY header: the file does not start with the line 'ply'");
  Header h;
  bool have_format = false, ended = false;
  std::vector<std::string_view> w;
  const std::size_t limit = std::min(data.size(), kMaxHeaderBytes);
  std::size_t pos = 0;
  while (pos < limit && !ended) {
    std::size_t eol = data.find('\n', pos);
    const bool last = eol == std::string::npos || eol >= limit;
    if (last && limit < data.size()) break;  // the header line would cross the 1 MiB limit
    if (last) eol = data.size();
    const std::string_view line(data.data() + pos, eol - pos);
    pos = std::min(eol + 1, data.size());
    ++h.lines;
    const std::string where = "PLY header line " + std::to_string(h.lines) + ": ";
    split_words(line, w);
    if (h.lines == 1 || w.empty()) continue;  // "ply" (checked above); blank lines are tolerated
    const std::string_view kw = w[0];
    if (kw == "end_header") {
      if (w.size() != 1) fail(name, where + "unexpected text after end_header");
      ended = true;
      h.body = pos;
    } else if (kw == "comment" || kw == "obj_info") {
      continue;
    } else if (kw == "format") {
      if (have_format) fail(name, where + "a second format line");
      if (w.size() != 3) fail(name, where + "expected 'format ascii|binary_little_endian|binary_big_endian 1.0'");
      if (w[1] == "ascii")
        h.format = Format::kAscii;
      else if (w[1] == "binary_little_endian")
        h.format = Format::kLittle;
      else if (w[1] == "binary_big_endian")
        h.format = Format::kBig;
      else
        fail(name, where + "unknown format " + quote_word(w[1]) +
                       " (expected ascii, binary_little_endian or binary_big_endian)");
      have_format = true;
    } else if (kw == "element") {
      Element e;
      if (w.size() != 3) fail(name, where + "expected 'element NAME COUNT'");
      e.name = std::string(w[1]);
      if (!parse_u64(w[2], e.count))
        fail(name, where + "element " + quote_word(w[1]) + " has count " + quote_word(w[2]) +
                       ", which is not a non-negative integer");
      h.elements.push_back(std::move(e));
    } else if (kw == "property") {
      if (h.elements.empty()) fail(name, where + "a property before any element");
      Property p;
      if (w.size() >= 2 && w[1] == "list") {
        if (w.size() != 5) fail(name, where + "expected 'property list COUNT_TYPE ITEM_TYPE NAME'");
        p.count_type = parse_type(w[2]);
        p.type = parse_type(w[3]);
        if (p.count_type == Type::kNone) fail(name, where + "unknown property type " + quote_word(w[2]));
        if (p.type == Type::kNone) fail(name, where + "unknown property type " + quote_word(w[3]));
        if (!is_integer(p.count_type))
          fail(name, where + "a list count must have an integer type, not " + quote_word(w[2]));
        p.name = std::string(w[4]);
      } else {
        if (w.size() != 3) fail(name, where + "expected 'property TYPE NAME'");
        p.type = parse_type(w[1]);
        if (p.type == Type::kNone) fail(name, where + "unknown property type " + quote_word(w[1]));
        p.name = std::string(w[2]);
      }
      h.elements.back().props.push_back(std::move(p));
    } else {
      fail(name, where + "unknown keyword " + quote_word(kw));
    }
  }
  if (!ended) {
    if (data.size() <= kMaxHeaderBytes) fail(name, "PLY header: no end_header line before the end of the file");
    fail(name, "PLY header: no end_header line within the first " + std::to_string(kMaxHeaderBytes) + " bytes");
  }
  if (!have_format) fail(name, "PLY header: no format line");

  for (std::size_t i = 0; i < h.elements.size(); ++i) {
    const Element& e = h.elements[i];
    if (e.count > 0 && e.props.empty()) fail(name, "PLY header: element " + quote_word(e.name) + " has no properties");
    int* slot = e.name == "vertex" ? &h.vertex : e.name == "face" ? &h.face : nullptr;
    if (!slot) continue;
    if (*slot >= 0) fail(name, "PLY header: more than one " + e.name + " element");
    *slot = static_cast<int>(i);
  }
  if (h.vertex < 0) fail(name, "PLY header: no vertex element");
  if (h.face < 0) fail(name, "PLY header: no face element (point clouds and triangle strips are not supported)");
  const Element& ve = h.elements[h.vertex];
  for (std::size_t k = 0; k < ve.props.size(); ++k) {
    int* c = ve.props[k].name == "x" ? &h.x : ve.props[k].name == "y" ? &h.y : ve.props[k].name == "z" ? &h.z : nullptr;
    if (!c) continue;
    if (ve.props[k].list()) fail(name, "PLY header: vertex property '" + ve.props[k].name + "' is a list");
    if (*c < 0) *c = static_cast<int>(k);
  }
  for (const char* c : {"x", "y", "z"}) {
    const int k = c[0] == 'x' ? h.x : c[0] == 'y' ? h.y : h.z;
    if (k < 0) fail(name, std::string("PLY header: the vertex element has no '") + c + "' property");
  }
  const Element& fe = h.elements[h.face];
  for (std::size_t k = 0; k < fe.props.size(); ++k) {
    if (fe.props[k].name != "vertex_indices" && fe.props[k].name != "vertex_index") continue;
    if (!fe.props[k].list()) fail(name, "PLY header: face property '" + fe.props[k].name + "' is not a list");
    if (!is_integer(fe.props[k].type))
      fail(name, "PLY header: face property '" + fe.props[k].name + "' must have an integer item type");
    h.indices = static_cast<int>(k);
    break;
  }
  if (h.indices < 0) fail(name, "PLY header: the face element has no vertex_indices list");

  // Element counts against the file size: the smallest encoding of each element must fit after the header.
  const std::uint64_t have = data.size() - h.body;
  unsigned __int128 total = 0;
  for (const Element& e : h.elements) {
    std::uint64_t min = 0;
    for (const Property& p : e.props)
      min += h.format == Format::kAscii ? 2 : type_size(p.list() ? p.count_type : p.type);
    // ASCII: "v v v\n" per element; the last value of the file needs no separator.
    unsigned __int128 need = static_cast<unsigned __int128>(e.count) * min;
    if (h.format == Format::kAscii && need > 0) need -= 1;
    if (need > have) {
      const std::string n = need > ~std::uint64_t{0} ? std::string("more than 2^64")
                                                      : std::to_string(static_cast<std::uint64_t>(need));
      fail(name, "PLY header: " + e.name + " count " + std::to_string(e.count) + " needs at least " + n +
                     " bytes, the file has " + std::to_string(have) + " after the header");
    }
    total += need;
  }
  if (total > have)
    fail(name, "PLY header: the element counts need at least " + std::to_string(static_cast<std::uint64_t>(total)) +
                   " bytes, the file has " + std::to_string(have) + " after the header");
  if (ve.count > 0x7fffffffu) fail(name, "PLY header: vertex count " + std::to_string(ve.count) + " is too large");
  return h;
}

std::string instance(const Element& e, std::uint64_t i) {
  return e.name + " " + std::to_string(i) + " of " + std::to_string(e.count);
}

void check_index(const std::string& name, std::uint64_t face, std::int64_t v, std::uint64_t nv) {
  if (v < 0 || static_cast<std::uint64_t>(v) >= nv)
    fail(name, "PLY data: face " + std::to_string(face) + " has vertex index " + std::to_string(v) +
                   " out of range (the file has " + std::to_string(nv) + " vertices)");
}

// ---- bodies --------------------------------------------------------------------------------------------------

void read_binary(const std::string& name, const std::string& data, const Header& h, PolygonMesh& m) {
  const bool big = h.format == Format::kBig;
  const auto* p = reinterpret_cast<const unsigned char*>(data.data()) + h.body;
  const auto* const end = reinterpret_cast<const unsigned char*>(data.data()) + data.size();
  const std::uint64_t nv = h.elements[h.vertex].count;
  for (std::size_t ei = 0; ei < h.elements.size(); ++ei) {
    const Element& e = h.elements[ei];
    const bool is_vertex = static_cast<int>(ei) == h.vertex, is_face = static_cast<int>(ei) == h.face;
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& pr = e.props[k];
        if (!pr.list()) {
          const std::size_t s = type_size(pr.type);
          if (static_cast<std::size_t>(end - p) < s) fail(name, "PLY data: the file ends inside " + instance(e, i));
          if (is_vertex && (static_cast<int>(k) == h.x || static_cast<int>(k) == h.y || static_cast<int>(k) == h.z)) {
            const int c = static_cast<int>(k) == h.x ? 0 : static_cast<int>(k) == h.y ? 1 : 2;
            m.vertices[i][c] = load_real(p, pr.type, big);
          }
          p += s;
          continue;
        }
        const std::size_t cs = type_size(pr.count_type), is = type_size(pr.type);
        if (static_cast<std::size_t>(end - p) < cs) fail(name, "PLY data: the file ends inside " + instance(e, i));
        const std::int64_t n = load_int(p, pr.count_type, big);
        p += cs;
        if (n < 0) fail(name, "PLY data: " + e.name + " " + std::to_string(i) + " has a list of " + std::to_string(n) +
                                  " values");
        const std::size_t left = static_cast<std::size_t>(end - p);
        if (static_cast<std::uint64_t>(n) > left / is)
          fail(name, "PLY data: " + e.name + " " + std::to_string(i) + " has a list of " + std::to_string(n) +
                         " values, which needs " + std::to_string(static_cast<std::uint64_t>(n) * is) + " bytes, but only " +
                         std::to_string(left) + " are left");
        if (is_face && static_cast<int>(k) == h.indices) {
          for (std::int64_t j = 0; j < n; ++j) {
            const std::int64_t v = load_int(p + j * is, pr.type, big);
            check_index(name, i, v, nv);
            m.indices.push_back(static_cast<std::uint32_t>(v));
          }
        }
        p += static_cast<std::size_t>(n) * is;
      }
      if (is_face) m.face_start.push_back(m.indices.size());
    }
  }
}

void read_ascii(const std::string& name, const std::string& data, const Header& h, PolygonMesh& m) {
  std::size_t pos = h.body;
  long line_no = h.lines;
  std::vector<std::string_view> w;
  const std::uint64_t nv = h.elements[h.vertex].count;
  const auto next_line = [&]() {
    while (pos < data.size()) {
      std::size_t eol = data.find('\n', pos);
      if (eol == std::string::npos) eol = data.size();
      const std::string_view line(data.data() + pos, eol - pos);
      pos = eol + 1;
      ++line_no;
      split_words(line, w);
      if (!w.empty()) return true;
    }
    return false;
  };
  for (std::size_t ei = 0; ei < h.elements.size(); ++ei) {
    const Element& e = h.elements[ei];
    const bool is_vertex = static_cast<int>(ei) == h.vertex, is_face = static_cast<int>(ei) == h.face;
    for (std::uint64_t i = 0; i < e.count; ++i) {
      if (!next_line()) fail(name, "PLY data: the file ends inside " + instance(e, i));
      const auto where = [&] { return "PLY line " + std::to_string(line_no) + ": " + e.name + " " + std::to_string(i); };
      std::size_t t = 0;
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& pr = e.props[k];
        if (t >= w.size()) fail(name, where() + " has too few values (" + std::to_string(w.size()) + ")");
        if (!pr.list()) {
          double v;
          if (!parse_f64(w[t], v)) fail(name, where() + ": " + quote_word(w[t]) + " is not a number");
          if (is_vertex && (static_cast<int>(k) == h.x || static_cast<int>(k) == h.y || static_cast<int>(k) == h.z))
            m.vertices[i][static_cast<int>(k) == h.x ? 0 : static_cast<int>(k) == h.y ? 1 : 2] = v;
          ++t;
          continue;
        }
        std::int64_t n;
        if (!parse_i64(w[t], n) || n < 0) fail(name, where() + ": list count " + quote_word(w[t]) + " is not a non-negative integer");
        ++t;
        if (static_cast<std::uint64_t>(n) > w.size() - t)
          fail(name, where() + " has a list of " + std::to_string(n) + " values but only " + std::to_string(w.size() - t) +
                         " values follow");
        for (std::int64_t j = 0; j < n; ++j, ++t) {
          if (is_face && static_cast<int>(k) == h.indices) {
            std::int64_t v;
            if (!parse_i64(w[t], v)) fail(name, where() + ": vertex index " + quote_word(w[t]) + " is not an integer");
            check_index(name, i, v, nv);
            m.indices.push_back(static_cast<std::uint32_t>(v));
          } else {
            double v;
            if (!parse_f64(w[t], v)) fail(name, where() + ": " + quote_word(w[t]) + " is not a number");
          }
        }
      }
      if (t != w.size())
        fail(name, where() + " has " + std::to_string(w.size()) + " values, expected " + std::to_string(t));
      if (is_face) m.face_start.push_back(m.indices.size());
    }
  }
}

}  // namespace

PolygonMesh read_ply(const std::string& name, const std::string& data) {
  const Header h = parse_header(name, data);
  PolygonMesh m;
  // Bounded: the header check guarantees count * (12 bytes binary / 6 bytes ASCII) <= the file size.
  m.vertices.assign(h.elements[h.vertex].count, Eigen::Vector3d::Zero());
  if (h.format == Format::kAscii)
    read_ascii(name, data, h, m);
  else
    read_binary(name, data, h, m);
  return m;
}

}  // namespace organbem::mesh_detail
