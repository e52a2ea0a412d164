/// @file The scene parser's YAML reader: checked mappings, typed values and "FILE:LINE:COLUMN: FIELD: what" errors.
#include "scene_reader.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>

namespace organbem::scene_io {
namespace fs = std::filesystem;
namespace {

/// Parses a YAML plain scalar as a double (locale independent, whole text); accepts .inf / .nan spellings.
bool parse_double(const std::string& text, double& value) {
  static const std::set<std::string> kNan = {".nan", ".NaN", ".NAN"};
  static const std::set<std::string> kInf = {".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF"};
  static const std::set<std::string> kNegInf = {"-.inf", "-.Inf", "-.INF"};
  if (kNan.count(text)) {
    value = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (kInf.count(text)) {
    value = std::numeric_limits<double>::infinity();
    return true;
  }
  if (kNegInf.count(text)) {
    value = -std::numeric_limits<double>::infinity();
    return true;
  }
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (begin != end && *begin == '+') ++begin;
  if (begin == end) return false;
  const auto result = std::from_chars(begin, end, value, std::chars_format::general);
  return result.ec == std::errc() && result.ptr == end;
}

}  // namespace

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i) out += ", ";
    out += names[i];
  }
  return out;
}

std::string child_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

std::string index_path(const std::string& parent, std::size_t index) {
  return parent + "[" + std::to_string(index) + "]";
}

std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  if (node.Tag() == "!") return "the string \"" + node.Scalar() + "\"";
  return "'" + node.Scalar() + "'";
}

std::string format_g(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g", value);
  return buffer;
}

std::string Reader::where(const YAML::Mark& mark) const {
  if (mark.is_null() || mark.line < 0) return file_.string();
  return file_.string() + ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
}

void Reader::fail(const YAML::Mark& mark, const std::string& path, const std::string& what) const {
  throw Error(where(mark) + ": " + (path.empty() ? "" : path + ": ") + what);
}

Fields Reader::fields(const YAML::Node& node, const std::string& path, const std::vector<std::string>& allowed,
                      const std::vector<std::string>& reserved) const {
  if (!node.IsMap()) {
    fail(node.Mark(), path, "expected a mapping with the keys " + join(allowed) + ", got " + describe(node));
  }
  Fields out;
  for (auto it = node.begin(); it != node.end(); ++it) {
    const YAML::Node key = it->first;
    if (!key.IsScalar()) fail(key.Mark(), path, "a key must be a plain name, got " + describe(key));
    const std::string name = key.Scalar();
    const std::string full = child_path(path, name);
    if (std::find(reserved.begin(), reserved.end(), name) != reserved.end()) {
      fail(key.Mark(), full, "'" + name + "' is not supported yet by this version");
    }
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
      fail(key.Mark(), full, "unknown key (expected one of: " + join(allowed) + ")");
    }
    const auto found = out.find(name);
    if (found != out.end()) {
      fail(key.Mark(), full,
           "duplicate key (first given at line " + std::to_string(found->second.key.Mark().line + 1) + ")");
    }
    out.emplace(name, Entry{key, it->second});
  }
  return out;
}

const Entry& Reader::require(const Fields& f, const std::string& name, const YAML::Node& parent,
                             const std::string& path) const {
  const auto it = f.find(name);
  if (it == f.end()) fail(parent.Mark(), child_path(path, name), "required field is missing");
  return it->second;
}

double Reader::number(const YAML::Node& node, const std::string& path) const {
  double value = 0.0;
  if (!node.IsScalar() || node.Tag() == "!" || !parse_double(node.Scalar(), value)) {
    fail(node.Mark(), path, "expected a number, got " + describe(node));
  }
  if (!std::isfinite(value)) fail(node.Mark(), path, "must be a finite number, got " + describe(node));
  return value;
}

int Reader::integer(const YAML::Node& node, const std::string& path) const {
  double value = 0.0;
  if (!node.IsScalar() || node.Tag() == "!" || !parse_double(node.Scalar(), value) || !std::isfinite(value) ||
      value != std::floor(value) || std::fabs(value) > 1.0e9) {
    fail(node.Mark(), path, "expected an integer, got " + describe(node));
  }
  return static_cast<int>(value);
}

std::string Reader::string_value(const YAML::Node& node, const std::string& path) const {
  if (!node.IsScalar() || node.Scalar().empty()) fail(node.Mark(), path, "expected a text, got " + describe(node));
  return node.Scalar();
}

Eigen::Vector3d Reader::vec3(const YAML::Node& node, const std::string& path) const {
  if (!node.IsSequence() || node.size() != 3) {
    fail(node.Mark(), path,
         "expected a list of 3 numbers, got " +
             (node.IsSequence() ? "a list of " + std::to_string(node.size()) : describe(node)));
  }
  Eigen::Vector3d v;
  for (std::size_t i = 0; i < 3; ++i) v[static_cast<Eigen::Index>(i)] = number(node[i], index_path(path, i));
  return v;
}

bool Reader::boolean(const YAML::Node& node, const std::string& path) const {
  bool flag = false;
  if (!node.IsScalar() || node.Tag() == "!" || !YAML::convert<bool>::decode(node, flag)) {
    fail(node.Mark(), path, "expected true or false, got " + describe(node));
  }
  return flag;
}

void Reader::non_empty_list(const YAML::Node& node, const std::string& path, const std::string& what) const {
  if (!node.IsSequence() || node.size() == 0) {
    fail(node.Mark(), path,
         "expected a non-empty list of " + what + ", got " +
             (node.IsSequence() ? std::string("an empty list") : describe(node)));
  }
}

double Reader::positive(const YAML::Node& node, const std::string& path, const char* unit) const {
  const double value = number(node, path);
  if (!(value > 0.0)) fail(node.Mark(), path, std::string("must be > 0") + unit + ", got " + describe(node));
  return value;
}

void Reader::range_failure(const RangeError& e, const YAML::Node& node, const std::string& path,
                           const std::string& prefix) const {
  const std::string& field = e.field();
  if (field.compare(0, prefix.size(), prefix) == 0) {
    std::string rest = field.substr(prefix.size());
    if (!rest.empty() && rest.front() == '.') rest.erase(0, 1);
    // Walks REST ("key", "key[i]", "[i].key", "key.sub") down from `node`; an empty REST is `node` itself.
    YAML::Node at = node;
    bool found = true;
    for (std::size_t i = 0; found && i < rest.size();) {
      if (rest[i] == '.') {
        ++i;
      } else if (rest[i] == '[') {
        const std::size_t close = rest.find(']', i);
        found = close != std::string::npos && close > i + 1 &&
                rest.find_first_not_of("0123456789", i + 1) == close && at.IsSequence();
        const std::size_t index = found ? std::stoul(rest.substr(i + 1, close - i - 1)) : 0;
        found = found && index < at.size();
        if (found) at.reset(at[index]);  // reset, not =: assigning would rewrite the node itself
        i = found ? close + 1 : rest.size();
      } else {
        const std::size_t end = std::min(rest.find('.', i), rest.find('[', i));
        const std::string key = rest.substr(i, end == std::string::npos ? std::string::npos : end - i);
        const YAML::Node map = at;
        found = map.IsMap() && map[key];
        if (found) at.reset(map[key]);
        i = end == std::string::npos ? rest.size() : end;
      }
    }
    if (found) {
      const std::string at_path = rest.empty() ? path : rest.front() == '[' ? path + rest : child_path(path, rest);
      fail(at.Mark(), at_path, e.rule() + (at.IsScalar() ? ", got " + describe(at) : std::string()));
    }
  }
  other_failure(e, node, path);
}

void Reader::other_failure(const Error& e, const YAML::Node& node, const std::string& path) const {
  const std::string what = e.what();
  fail(node.Mark(), what.rfind(path, 0) == 0 ? std::string() : path, what);  // the path once
}

fs::path named_cache(const fs::path& cache, const std::string& name) {
  return cache.parent_path() / (cache.stem().string() + "." + name + cache.extension().string());
}

bool good_folder_name(const std::string& name) {
  if (name.empty() || name.size() > 100 || name == "." || name == "..") return false;
  if (name.front() == '-' || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
           c == '.';
  });
}

std::string unique_name(const Reader& r, const Fields& f, const YAML::Node& item, const std::string& path,
                        const char* list, const char* kind, std::size_t i, std::map<std::string, std::size_t>& names) {
  const YAML::Node& name_node = r.require(f, "name", item, path).value;
  const std::string name = r.string_value(name_node, child_path(path, "name"));
  if (!good_folder_name(name)) {
    r.fail(name_node.Mark(), child_path(path, "name"),
           "'" + name + "' is not a usable name (use letters, digits, '_', '-', '.'; not starting with '.' or '-')");
  }
  const auto [it, inserted] = names.try_emplace(name, i);
  if (!inserted) {
    r.fail(name_node.Mark(), child_path(path, "name"),
           std::string("duplicate ") + kind + " name '" + name + "' (also " + index_path(list, it->second) + ")");
  }
  return name;
}

}  // namespace organbem::scene_io
