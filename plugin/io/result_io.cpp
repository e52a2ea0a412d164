/// @file Result writers: CSV, VTK XML PolyData, JSON summary.
#include "organbem/result_io.hpp"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <system_error>

#include "organbem/error.hpp"
#include "organbem/detail/hash.hpp"

namespace organbem {
namespace fs = std::filesystem;
namespace {

/// Round-trip text of a double for CSV/VTK (non-finite values as nan / inf).
std::string number_text(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

void check_sizes(const fs::path& path, const SurfaceMesh& mesh, const StaticSolution& solution) {
  const auto v = mesh.vertices.rows();
  if (solution.displacement.rows() != v || solution.traction.rows() != v) {
    throw Error(path.string() + ": cannot write result '" + solution.name + "': the mesh has " + std::to_string(v) +
                " vertices but the solution has " + std::to_string(solution.displacement.rows()) +
                " displacement and " + std::to_string(solution.traction.rows()) + " traction rows");
  }
}

std::ofstream open_output(const fs::path& path) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(path.string() + ": cannot open for writing");
  return out;
}

void finish(std::ofstream& out, const fs::path& path) {
  out.flush();
  if (!out) throw Error(path.string() + ": write failed");
}

void write_vec3(std::ostream& out, const Eigen::Vector3d& v) {
  out << '[' << json_number(v.x()) << ", " << json_number(v.y()) << ", " << json_number(v.z()) << ']';
}

}  // namespace

std::string solution_hash(const StaticSolution& solution) {
  Fnv1a h;
  h.doubles(solution.displacement.data(), static_cast<std::size_t>(solution.displacement.size()));
  h.doubles(solution.traction.data(), static_cast<std::size_t>(solution.traction.size()));
  return h.hex();
}

std::string json_number(double value) {
  if (!std::isfinite(value)) return "null";
  return number_text(value);
}

std::string json_quote(const std::string& text) {
  std::string out;
  out.reserve(text.size() + 2);
  out += '"';
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  const std::size_t n = text.size();
  for (std::size_t i = 0; i < n;) {
    const unsigned char c = s[i];
    if (c < 0x80) {
      switch (c) {
        case '"': out += "\\\""; break;
        case '\\': out += "\\\\"; break;
        case '\b': out += "\\b"; break;
        case '\f': out += "\\f"; break;
        case '\n': out += "\\n"; break;
        case '\r': out += "\\r"; break;
        case '\t': out += "\\t"; break;
        default:
          if (c < 0x20 || c == 0x7f) {
            char buffer[8];
            std::snprintf(buffer, sizeof(buffer), "\\u%04x", c);
            out += buffer;
          } else {
            out += static_cast<char>(c);
          }
      }
      ++i;
      continue;
    }
    // Multi-byte UTF-8: copy a well-formed sequence, replace anything else by U+FFFD.
    int length = 0;
    unsigned min_code = 0;
    unsigned code = 0;
    if ((c & 0xE0) == 0xC0) { length = 2; code = c & 0x1F; min_code = 0x80; }
    else if ((c & 0xF0) == 0xE0) { length = 3; code = c & 0x0F; min_code = 0x800; }
    else if ((c & 0xF8) == 0xF0) { length = 4; code = c & 0x07; min_code = 0x10000; }
    bool ok = length > 0 && i + static_cast<std::size_t>(length) <= n;
    for (int k = 1; ok && k < length; ++k) {
      const unsigned char cc = s[i + static_cast<std::size_t>(k)];
      if ((cc & 0xC0) != 0x80) ok = false;
      code = (code << 6) | (cc & 0x3F);
    }
    if (ok && (code < min_code || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF))) ok = false;
    if (ok) {
      out.append(text, i, static_cast<std::size_t>(length));
      i += static_cast<std::size_t>(length);
    } else {
      out += "\xEF\xBF\xBD";
      ++i;
    }
  }
  out += '"';
  return out;
}

double relative_residual(const StaticSolution& solution) {
  const double applied = solution.applied_force.norm();
  if (!(applied > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return solution.residual().norm() / applied;
}

namespace {
template <class Solution>
double ratio_of(const Solution& s) {
  if constexpr (requires { s.residual_ratio(); }) {
    return s.residual_ratio();
  } else {
    return relative_residual(s);
  }
}
}  // namespace

double equilibrium_ratio(const StaticSolution& solution) { return ratio_of(solution); }

RunSummary make_run_summary(const OrganModel& model) {
  RunSummary summary;
  const auto& spec = model.spec;
  summary.vertices = static_cast<int>(spec.mesh.vertices.rows());
  summary.triangles = static_cast<int>(spec.mesh.triangles.rows());
  for (std::size_t v = 0; v < spec.bc.fixed.size(); ++v) summary.fixed_vertices += spec.bc.fixed[v] ? 1 : 0;
  if (spec.loadable.empty()) {
    summary.loadable_vertices = summary.vertices - summary.fixed_vertices;
  } else {
    for (char flag : spec.loadable) summary.loadable_vertices += flag ? 1 : 0;
  }
  summary.basis_columns = model.basis.column_count();
  summary.timings = model.timings;
  return summary;
}

void write_displacement_csv(const fs::path& path, const SurfaceMesh& mesh, const StaticSolution& solution) {
  check_sizes(path, mesh, solution);
  std::ofstream out = open_output(path);
  out << "vertex,x,y,z,ux,uy,uz,tx,ty,tz\n";
  std::string line;
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    line = std::to_string(v);
    for (int k = 0; k < 3; ++k) (line += ',') += number_text(mesh.vertices(v, k));
    for (int k = 0; k < 3; ++k) (line += ',') += number_text(solution.displacement(v, k));
    for (int k = 0; k < 3; ++k) (line += ',') += number_text(solution.traction(v, k));
    line += '\n';
    out << line;
  }
  finish(out, path);
}

void write_vtp(const fs::path& path, const SurfaceMesh& mesh, const StaticSolution& solution) {
  check_sizes(path, mesh, solution);
  const Eigen::Index v_count = mesh.vertices.rows();
  const Eigen::Index f_count = mesh.triangles.rows();
  std::ofstream out = open_output(path);
  const auto write_rows = [&out](const Vertices& rows) {
    for (Eigen::Index i = 0; i < rows.rows(); ++i) {
      out << "          " << number_text(rows(i, 0)) << ' ' << number_text(rows(i, 1)) << ' '
          << number_text(rows(i, 2)) << '\n';
    }
  };
  out << "<?xml version=\"1.0\"?>\n"
         "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
         "  <PolyData>\n"
      << "    <Piece NumberOfPoints=\"" << v_count
      << "\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"" << f_count << "\">\n"
      << "      <PointData Vectors=\"displacement\">\n"
         "        <DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  write_rows(solution.displacement);
  out << "        </DataArray>\n"
         "        <DataArray type=\"Float64\" Name=\"traction\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  write_rows(solution.traction);
  out << "        </DataArray>\n"
         "      </PointData>\n"
         "      <Points>\n"
         "        <DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  write_rows(mesh.vertices);
  out << "        </DataArray>\n"
         "      </Points>\n"
         "      <Polys>\n"
         "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (Eigen::Index f = 0; f < f_count; ++f) {
    out << "          " << mesh.triangles(f, 0) << ' ' << mesh.triangles(f, 1) << ' ' << mesh.triangles(f, 2) << '\n';
  }
  out << "        </DataArray>\n"
         "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (Eigen::Index f = 0; f < f_count; ++f) {
    out << (f % 16 == 0 ? "          " : " ") << 3 * (f + 1);
    if (f % 16 == 15 || f + 1 == f_count) out << '\n';
  }
  out << "        </DataArray>\n"
         "      </Polys>\n"
         "    </Piece>\n"
         "  </PolyData>\n"
         "</VTKFile>\n";
  finish(out, path);
}

void write_summary_json(const fs::path& path, const RunSummary& summary, const std::vector<StaticSolution>& solutions) {
  std::ostringstream out;
  out << "{\n";
  out << "  \"scene\": " << json_quote(summary.scene) << ",\n";
  out << "  \"mesh\": {\"source\": " << json_quote(summary.mesh_source) << ", \"vertices\": " << summary.vertices
      << ", \"triangles\": " << summary.triangles << ", \"fixed_vertices\": " << summary.fixed_vertices
      << ", \"loadable_vertices\": " << summary.loadable_vertices << "},\n";
  out << "  \"model\": {\"assembly_seconds\": " << json_number(summary.timings.assembly_seconds)
      << ", \"factor_seconds\": " << json_number(summary.timings.factor_seconds)
      << ", \"basis_seconds\": " << json_number(summary.timings.basis_seconds)
      << ", \"basis_columns\": " << summary.basis_columns
      << ", \"from_cache\": " << (summary.timings.from_cache ? "true" : "false") << "},\n";
  out << "  \"cache\": {\"file\": " << (summary.cache_file.empty() ? "null" : json_quote(summary.cache_file))
      << ", \"note\": " << json_quote(summary.cache_note) << "},\n";
  out << "  \"solver\": " << json_quote(summary.solver) << ",\n";
  out << "  \"warnings\": [";
  for (std::size_t i = 0; i < summary.warnings.size(); ++i) {
    out << (i ? ", " : "") << json_quote(summary.warnings[i]);
  }
  out << "],\n";
  out << "  \"loads\": [";
  for (std::size_t i = 0; i < solutions.size(); ++i) {
    const StaticSolution& s = solutions[i];
    double max_displacement = 0.0;
    for (Eigen::Index v = 0; v < s.displacement.rows(); ++v) {
      max_displacement = std::max(max_displacement, s.displacement.row(v).norm());
    }
    out << (i ? ",\n" : "\n");
    out << "    {\"name\": " << json_quote(s.name) << ", \"solve_seconds\": " << json_number(s.solve_seconds)
        << ",\n     \"applied_force\": ";
    write_vec3(out, s.applied_force);
    out << ", \"reaction_force\": ";
    write_vec3(out, s.reaction_force);
    out << ",\n     \"residual\": ";
    write_vec3(out, s.residual());
    out << ", \"relative_residual\": " << json_number(relative_residual(s))
        << ", \"residual_ratio\": " << json_number(equilibrium_ratio(s))
        << ", \"max_displacement\": " << json_number(max_displacement)
        << ", \"hash\": " << json_quote(solution_hash(s)) << "}";
  }
  out << (solutions.empty() ? "]\n" : "\n  ]\n");
  out << "}\n";
  std::ofstream file = open_output(path);
  file << out.str();
  finish(file, path);
}

}  // namespace organbem
