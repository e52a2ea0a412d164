// OrganBEM's own OFF reader; see mesh_readers.hpp for why assimp is not used.
//
// Accepted: the keyword [ST][C][N][4][n]OFF (homogeneous coordinates are divided by w; nOFF must have dimension
// 3), '#' comments, blank lines, the counts "NV NF [NE]" on the keyword line or the next line, one vertex per line
// (x y z [w], then ignored colour / normal / texture values) and one face per line (n i1 .. in, then an ignored
// colour). The counts are checked against the file size before anything is allocated (a vertex line takes at
// least 6 bytes, a face line 2), and every index against the vertex count.
#include <string>
#include <string_view>
#include <vector>

#include "mesh_readers.hpp"
#include "organbem/error.hpp"

namespace organbem::mesh_detail {
namespace {

[[noreturn]] void fail(const std::string& name, const std::string& what) { throw Error(name + ": " + what); }

/// Non-blank lines of an OFF file with comments removed, split into words.
class Lines {
 public:
  explicit Lines(const std::string& data) : data_(data) {}
  bool next() {
    while (pos_ < data_.size()) {
      std::size_t eol = data_.find('\n', pos_);
      if (eol == std::string::npos) eol = data_.size();
      std::string_view line(data_.data() + pos_, eol - pos_);
      pos_ = eol + 1;
      ++line_no_;
      const std::size_t hash = line.find('#');
      if (hash != std::string_view::npos) line = line.substr(0, hash);
      split_words(line, words);
      if (!words.empty()) return true;
    }
    return false;
  }
  std::size_t pos() const { return pos_ < data_.size() ? pos_ : data_.size(); }
  std::string where() const { return "OFF line " + std::to_string(line_no_) + ": "; }
  std::vector<std::string_view> words;

 private:
  const std::string& data_;
  std::size_t pos_ = 0;
  long line_no_ = 0;
};

}  // namespace

PolygonMesh read_off(const std::string& name, const std::string& data) {
  Lines in(data);
  if (!in.next()) fail(name, "OFF header: the file has no OFF keyword");
  std::string_view kw = in.words[0];
  bool homogeneous = false, dimension = false;
  {
    std::string_view k = kw;
    const auto eat = [&k](std::string_view prefix) {
      if (k.substr(0, prefix.size()) != prefix) return false;
      k.remove_prefix(prefix.size());
      return true;
    };
    eat("ST");
    eat("C");
    eat("N");
    homogeneous = eat("4");
    dimension = eat("n");
    if (k != "OFF") fail(name, "OFF header: the file does not start with OFF (first word " + quote_word(kw) + ")");
  }
  std::vector<std::string_view> rest(in.words.begin() + 1, in.words.end());
  const auto next_words = [&](const char* what) {
    if (!rest.empty()) return;
    if (!in.next()) fail(name, std::string("OFF header: the file ends before the ") + what);
    rest = in.words;
  };
  if (!rest.empty() && rest[0] == "BINARY") fail(name, "OFF header: binary OFF is not supported");
  if (dimension) {
    next_words("dimension");
    std::uint64_t d = 0;
    if (!parse_u64(rest[0], d) || d != 3)
      fail(name, in.where() + "only 3-dimensional vertices are supported (dimension " + quote_word(rest[0]) + ")");
    rest.erase(rest.begin());
  }
  next_words("vertex and face counts");
  if (rest.size() < 2 || rest.size() > 3)
    fail(name, in.where() + "expected the counts 'VERTICES FACES [EDGES]', got " + std::to_string(rest.size()) +
                   " values");
  std::uint64_t nv = 0, nf = 0, ne = 0;
  if (!parse_u64(rest[0], nv)) fail(name, in.where() + "vertex count " + quote_word(rest[0]) + " is not a non-negative integer");
  if (!parse_u64(rest[1], nf)) fail(name, in.where() + "face count " + quote_word(rest[1]) + " is not a non-negative integer");
  if (rest.size() == 3 && !parse_u64(rest[2], ne))
    fail(name, in.where() + "edge count " + quote_word(rest[2]) + " is not a non-negative integer");

  // Counts against the file size: "x y z\n" is at least 6 bytes (8 with w), "n\n" at least 2.
  const std::uint64_t have = data.size() - in.pos();
  unsigned __int128 need = static_cast<unsigned __int128>(nv) * (homogeneous ? 8 : 6) +
                           static_cast<unsigned __int128>(nf) * 2;
  if (need > 0) need -= 1;  // the last line needs no newline
  if (need > have || nv > 0x7fffffffu) {
    const std::string n = need > ~std::uint64_t{0} ? std::string("more than 2^64")
                                                    : std::to_string(static_cast<std::uint64_t>(need));
    fail(name, "OFF header: " + std::to_string(nv) + " vertices and " + std::to_string(nf) + " faces need at least " +
                   n + " bytes, the file has " + std::to_string(have) + " after the header");
  }

  PolygonMesh m;
  m.vertices.reserve(static_cast<std::size_t>(nv));
  for (std::uint64_t i = 0; i < nv; ++i) {
    if (!in.next())
      fail(name, "OFF data: the file ends after " + std::to_string(i) + " of its " + std::to_string(nv) + " vertices");
    const std::size_t need_words = homogeneous ? 4 : 3;
    if (in.words.size() < need_words)
      fail(name, in.where() + "vertex " + std::to_string(i) + " has " + std::to_string(in.words.size()) +
                     " values, expected at least " + std::to_string(need_words));
    double c[4];
    for (std::size_t k = 0; k < need_words; ++k)
      if (!parse_f64(in.words[k], c[k]))
        fail(name, in.where() + "vertex " + std::to_string(i) + ": " + quote_word(in.words[k]) + " is not a number");
    Eigen::Vector3d v(c[0], c[1], c[2]);
    if (homogeneous) v /= c[3];
    m.vertices.push_back(v);
  }
  for (std::uint64_t f = 0; f < nf; ++f) {
    if (!in.next())
      fail(name, "OFF data: the file ends after " + std::to_string(f) + " of its " + std::to_string(nf) + " faces");
    std::uint64_t n = 0;
    if (!parse_u64(in.words[0], n))
      fail(name, in.where() + "face " + std::to_string(f) + ": corner count " + quote_word(in.words[0]) +
                     " is not a non-negative integer");
    if (n > in.words.size() - 1)
      fail(name, in.where() + "face " + std::to_string(f) + " lists " + std::to_string(n) +
                     " vertices but the line has only " + std::to_string(in.words.size() - 1) + " more values");
    for (std::uint64_t k = 1; k <= n; ++k) {
      std::int64_t v = 0;
      if (!parse_i64(in.words[k], v))
        fail(name, in.where() + "face " + std::to_string(f) + ": vertex index " + quote_word(in.words[k]) +
                       " is not an integer");
      if (v < 0 || static_cast<std::uint64_t>(v) >= nv)
        fail(name, in.where() + "face " + std::to_string(f) + " has vertex index " + std::to_string(v) +
                       " out of range (the file has " + std::to_string(nv) + " vertices)");
      m.indices.push_back(static_cast<std::uint32_t>(v));
    }
    m.face_start.push_back(m.indices.size());
  }
  return m;
}

}  // namespace organbem::mesh_detail
