/// @file Result writers: CSV, VTK XML PolyData (static results and run frames), ParaView collections.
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
#include "organbem/detail/output_file.hpp"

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

double max_displacement(const Vertices& displacement) {
  double m = 0.0;
  for (Eigen::Index v = 0; v < displacement.rows(); ++v) m = std::max(m, displacement.row(v).norm());
  return m;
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
  finish_output(out, path);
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
  finish_output(out, path);
}


void write_frame_vtp(const fs::path& path, const SurfaceMesh& mesh, const Vertices& displacement,
                     const Vertices& traction, const std::vector<char>& contact) {
  const Eigen::Index nv = mesh.vertices.rows();
  const bool has_traction = traction.rows() == nv && nv > 0;
  const bool has_contact = static_cast<Eigen::Index>(contact.size()) == nv && nv > 0;
  std::ostringstream o;
  o.precision(9);
  o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
    << "<PolyData>\n<Piece NumberOfPoints=\"" << nv << "\" NumberOfPolys=\"" << mesh.triangles.rows() << "\">\n"
    << "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) {
    const Eigen::RowVector3d p = mesh.vertices.row(v) + displacement.row(v);
    o << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  }
  o << "</DataArray>\n</Points>\n<Polys>\n<DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">\n";
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    o << mesh.triangles(f, 0) << ' ' << mesh.triangles(f, 1) << ' ' << mesh.triangles(f, 2) << '\n';
  }
  o << "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n";
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) o << 3 * (f + 1) << '\n';
  o << "</DataArray>\n</Polys>\n<PointData Vectors=\"displacement\">\n"
    << "<DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) {
    o << displacement(v, 0) << ' ' << displacement(v, 1) << ' ' << displacement(v, 2) << '\n';
  }
  o << "</DataArray>\n<DataArray type=\"Float64\" Name=\"traction\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) {
    if (has_traction) {
      o << traction(v, 0) << ' ' << traction(v, 1) << ' ' << traction(v, 2) << '\n';
    } else {
      o << "0 0 0\n";
    }
  }
  o << "</DataArray>\n<DataArray type=\"UInt8\" Name=\"contact\" format=\"ascii\">\n";
  for (Eigen::Index v = 0; v < nv; ++v) o << (has_contact && contact[static_cast<std::size_t>(v)] ? 1 : 0) << '\n';
  o << "</DataArray>\n</PointData>\n</Piece>\n</PolyData>\n</VTKFile>\n";
  std::ofstream out = open_output(path);
  out << o.str();
  finish_output(out, path);
}

void write_pvd(const fs::path& path, const std::vector<PvdDataSet>& data_sets) {
  std::ostringstream o;
  o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
    << "<Collection>\n";
  for (const PvdDataSet& d : data_sets) {
    o << "  <DataSet timestep=\"" << json_number(d.timestep) << "\" group=\"\" part=\"" << d.part << "\" file=\""
      << d.file << "\"/>\n";
  }
  o << "</Collection>\n</VTKFile>\n";
  std::ofstream out = open_output(path);
  out << o.str();
  finish_output(out, path);
}

}  // namespace organbem
