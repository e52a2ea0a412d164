#pragma once
/// @file `organbem report --scaling`: precompute time and peak memory against the vertex count, dense and compressed
/// (report_scaling.cpp).
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

namespace organbem::cli {

/// One build: a pole-loadable icosphere (pole_loadable_sphere_spec, 100 loadable vertices = 300 columns).
struct ScalingRow {
  std::string solver;       ///< "dense" or "compressed".
  int frequency = 0;        ///< Icosphere frequency (10 f^2 + 2 vertices).
  int vertices = 0;         ///< Surface vertices.
  int columns = 0;          ///< Basis columns.
  double total_s = 0;       ///< build_organ_model wall time (s).
  double assembly_s = 0;    ///< Assembly (compressed: H-matrix and B) (s).
  double factor_s = 0;      ///< LU (compressed: the H-LU preconditioner) (s).
  double basis_s = 0;       ///< Basis columns (s).
  double peak_mb = 0;       ///< Peak resident set (VmHWM) of the child process that built it (MiB).
  std::string error;        ///< Why the build failed (empty on success).
};

/// The section's rows and fits.
struct ScalingReport {
  std::vector<ScalingRow> rows;       ///< Dense up to 4842 vertices, compressed up to the largest size asked.
  double dense_time_slope = 0;        ///< Fitted exponent b of time ~ V^b (least squares in log-log).
  double compressed_time_slope = 0;   ///< ...
  double dense_memory_slope = 0;      ///< Of peak memory.
  double compressed_memory_slope = 0; ///< ...
  std::string crossover;              ///< Where the fits cross (a sentence).
};

/// A whole number written in digits only (at most 9: no sign, space or exponent), else -1.
long parse_digits(const std::string& text);

/// The hidden child `organbem report --build-child SOLVER FREQUENCY`: builds the model and prints one line of
/// timings on stdout; returns the exit code.
int scaling_child(const std::vector<std::string>& args);

/// Runs each build in a child process of the `organbem` binary at `self` (each reports its own peak), sizes 1962,
/// 4842, 10242, 20252, 50412 vertices up to max_vertices (dense only to 4842: at 10242 it would hold 7.5 GB); the
/// children's output goes to `folder` (scaling_child.out / .err, removed afterwards). Never throws for a failed build
/// (its row carries the error).
ScalingReport scaling_report(const std::string& self, int max_vertices, const std::filesystem::path& folder);

/// Appends the section to report.md (md) and writes scaling.dat, scaling.gp and scaling.png in `out`.
void write_scaling_section(std::ostream& md, const ScalingReport& r, const std::filesystem::path& out);

}  // namespace organbem::cli
