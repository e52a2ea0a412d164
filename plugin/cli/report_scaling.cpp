/// @file `organbem report --scaling`: dense and compressed precompute against the vertex count (issue 14).
#include "report_scaling.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

#include "organbem/detail/format.hpp"
#include "organbem/error.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/subprocess.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem::cli {

namespace {

namespace fs = std::filesystem;

constexpr int kLoadable = 100;       // loadable vertices nearest the pole (300 columns)
constexpr int kDenseMaxVertices = 4842;

constexpr auto& fmt = detail::format_cell;

// Least-squares slope and intercept of log y against log x over rows of one solver; false with fewer than 2 rows.
bool fit(const std::vector<ScalingRow>& rows, const std::string& solver, bool memory, double& slope, double& intercept) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (const ScalingRow& r : rows) {
    if (r.solver != solver || !r.error.empty()) continue;
    const double x = std::log(double(r.vertices)), y = std::log(memory ? r.peak_mb : r.total_s);
    sx += x, sy += y, sxx += x * x, sxy += x * y;
    ++n;
  }
  if (n < 2 || sxx * n - sx * sx <= 0) return false;
  slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  intercept = (sy - slope * sx) / n;
  return true;
}

// This process's peak resident set (MiB): VmHWM of /proc/self/status, which starts afresh at exec (getrusage's
// ru_maxrss of a spawned child would carry the parent's peak over the exec); 0 if unreadable.
double own_peak_mib() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::strtod(line.c_str() + 6, nullptr) / 1024.0;  // kB
  return 0.0;
}

// Vertex count where two fitted power laws meet ahead of the data, or a negative number when the compressed fit
// grows at least as fast as the dense one.
double meeting(double ad, double bd, double ac, double bc) {
  if (!(bd > bc)) return -1.0;
  return std::exp((ac - ad) / (bd - bc));
}

}  // namespace

long parse_digits(const std::string& text) {
  if (text.empty() || text.size() > 9 || text.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::strtol(text.c_str(), nullptr, 10);
}

int scaling_child(const std::vector<std::string>& args) {
  if (args.size() != 3) {
    std::cerr << "organbem report --build-child: expected SOLVER FREQUENCY\n";
    return 2;
  }
  try {
    const std::string solver = args[1];
    if (solver != "dense" && solver != "compressed") {
      std::cerr << "organbem report --build-child: unknown solver '" << solver << "'\n";
      return 2;
    }
    const long frequency = parse_digits(args[2]);
    if (frequency < 2 || frequency > 100) {
      std::cerr << "organbem report --build-child: frequency must be a whole number from 2 to 100, got '" << args[2]
                << "'\n";
      return 2;
    }
    OrganModelSpec spec = pole_loadable_sphere_spec(static_cast<int>(frequency), kLoadable, 1e4, 0.3);
    spec.options.solver = solver == "dense" ? BemSolver::dense : BemSolver::compressed;
    const auto t0 = std::chrono::steady_clock::now();
    const auto model = build_organ_model(spec);
    const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%d %d %.17g %.17g %.17g %.17g %.17g\n", static_cast<int>(spec.mesh.vertices.rows()),
                model->basis.column_count(), total, model->timings.assembly_seconds, model->timings.factor_seconds,
                model->timings.basis_seconds, own_peak_mib());
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "organbem report --build-child: " << e.what() << "\n";
    return 1;
  }
}

ScalingReport scaling_report(const std::string& self, int max_vertices, const fs::path& folder) {
  ScalingReport rep;
  // The child's output lands in the report's own folder (no shared temporary names), removed afterwards.
  const fs::path out = folder / "scaling_child.out", err = folder / "scaling_child.err";
  for (const int f : {14, 22, 32, 45, 71}) {
    const int vertices = 10 * f * f + 2;
    if (vertices > max_vertices) break;
    for (const std::string solver : {"dense", "compressed"}) {
      if (solver == "dense" && vertices > kDenseMaxVertices) continue;
      ScalingRow row;
      row.solver = solver;
      row.frequency = f;
      row.vertices = vertices;
      std::cerr << "report: scaling, " << solver << " build of " << vertices << " vertices\n";
      const ProgramResult pr = run_program({self, "report", "--build-child", solver, std::to_string(f)}, {}, out, err);
      std::ifstream in(out);
      if (!pr.ok() || !(in >> row.vertices >> row.columns >> row.total_s >> row.assembly_s >> row.factor_s >>
                        row.basis_s >> row.peak_mb)) {
        std::ifstream e(err);
        std::string why;
        std::getline(e, why);
        row.error = pr.error.empty() ? "no timings" : pr.error;
        if (!why.empty()) row.error += ": " + why;
      }
      rep.rows.push_back(row);
    }
  }
  std::error_code ec;
  fs::remove(out, ec);
  fs::remove(err, ec);
  double ad = 0, ac = 0, md = 0, mc = 0;
  const bool td = fit(rep.rows, "dense", false, rep.dense_time_slope, ad);
  const bool tc = fit(rep.rows, "compressed", false, rep.compressed_time_slope, ac);
  const bool pd = fit(rep.rows, "dense", true, rep.dense_memory_slope, md);
  const bool pc = fit(rep.rows, "compressed", true, rep.compressed_memory_slope, mc);
  std::ostringstream s;
  if (td && tc) {
    const double n = meeting(ad, rep.dense_time_slope, ac, rep.compressed_time_slope);
    s << (n > 0 ? "the fitted build times meet at about " + fmt("%.0f", n) + " vertices"
                : std::string("the compressed build time grows at least as fast as the dense one (no crossover)"));
  }
  if (pd && pc) {
    const double n = meeting(md, rep.dense_memory_slope, mc, rep.compressed_memory_slope);
    s << (s.tellp() > 0 ? "; " : "")
      << (n > 0 ? "the fitted peaks meet at about " + fmt("%.0f", n) + " vertices"
                : std::string("the compressed peak grows at least as fast as the dense one (no crossover)"));
  }
  rep.crossover = s.str();
  const double none = std::nan("");
  if (!td) rep.dense_time_slope = none;
  if (!tc) rep.compressed_time_slope = none;
  if (!pd) rep.dense_memory_slope = none;
  if (!pc) rep.compressed_memory_slope = none;
  return rep;
}

void write_scaling_section(std::ostream& md, const ScalingReport& r, const fs::path& out) {
  md << "\n## Precompute against size: dense and compressed BEM\n\n";
  md << "Icosphere of radius 50 mm, bottom quarter clamped, G = 10 kPa, nu = 0.3, the " << kLoadable
     << " vertices nearest the top pole loadable (" << 3 * kLoadable
     << " basis columns); each build in its own process (`organbem report --build-child`), peak = that process's "
        "peak resident set (VmHWM, MiB). Compressed: bem.tolerance 1e-8, GMRES preconditioned by the H-LU of A. Dense only up to "
     << kDenseMaxVertices << " vertices (at 10242 it would hold about 7.5 GB for about 7 minutes).\n\n";
  md << "| vertices | solver | build s | assembly s | factor / preconditioner s | columns s | peak MiB |\n"
        "|---|---|---|---|---|---|---|\n";
  for (const ScalingRow& row : r.rows) {
    if (!row.error.empty()) {
      md << "| " << row.vertices << " | " << row.solver << " | failed: " << row.error << " | | | | |\n";
      continue;
    }
    md << "| " << row.vertices << " | " << row.solver << " | " << fmt("%.1f", row.total_s) << " | "
       << fmt("%.1f", row.assembly_s) << " | " << fmt("%.1f", row.factor_s) << " | " << fmt("%.1f", row.basis_s)
       << " | " << fmt("%.0f", row.peak_mb) << " |\n";
  }
  md << "\nFitted exponents (time, peak ~ V^b): dense " << fmt("%.2f", r.dense_time_slope) << ", "
     << fmt("%.2f", r.dense_memory_slope) << "; compressed " << fmt("%.2f", r.compressed_time_slope) << ", "
     << fmt("%.2f", r.compressed_memory_slope) << (r.crossover.empty() ? "" : "; " + r.crossover) << ".\n";
  md << "\n![precompute against size](scaling.png)\n";
  {
    std::ofstream dat(out / "scaling.dat");
    for (const std::string solver : {"dense", "compressed"}) {
      dat << "# " << solver << ": vertices build_s peak_MiB\n";
      for (const ScalingRow& row : r.rows)
        if (row.solver == solver && row.error.empty()) dat << row.vertices << ' ' << row.total_s << ' ' << row.peak_mb << '\n';
      dat << "\n\n";
    }
    std::ofstream gp(out / "scaling.gp");
    gp << "set terminal pngcairo size 1000,700 noenhanced\nset output 'scaling.png'\nset logscale xy\nset logscale y2\n"
          "set xlabel 'surface vertices'\nset ylabel 'build time (s)'\nset y2label 'peak memory (MiB)'\nset ytics nomirror\n"
          "set y2tics\nset grid\nset key top left\n"
          "set title 'OrganBEM: precompute against size (300 basis columns)'\n"
          "plot 'scaling.dat' index 0 using 1:2 with linespoints lc 1 pt 7 title 'dense, time', "
          "'' index 1 using 1:2 with linespoints lc 2 pt 7 title 'compressed, time', "
          "'' index 0 using 1:3 axes x1y2 with linespoints lc 1 pt 4 dashtype 2 title 'dense, peak', "
          "'' index 1 using 1:3 axes x1y2 with linespoints lc 2 pt 4 dashtype 2 title 'compressed, peak'\n";
  }
  if (const std::string why = run_gnuplot(out, "scaling.gp"); !why.empty())
    std::cerr << "report: " << why << "; no scaling.png written\n";
}

}  // namespace organbem::cli
