/// @file `organbem report`: error against run time over mesh levels and quadrature settings, and the source paper's
/// Table 1 (update time of standard BEM against the deformation basis on the tissue, tumor and kidney meshes), and the
/// contact step time against contact vertices (report_contact.cpp), and with --scaling the precompute against size
/// (report_scaling.cpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "organbem/detail/format.hpp"
#include "organbem/error.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/subprocess.hpp"
#include "organbem/detail/verification.hpp"
#include "report_command.hpp"
#include "report_contact.hpp"
#include "report_scaling.hpp"

namespace organbem::cli {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct Preset {
  std::string name;
  QuadratureOptions q;
};

std::vector<Preset> presets(bool quick) {
  Preset fast{"fast", {}}, dflt{"default", {}}, accurate{"accurate", {}};
  fast.q.near_order = 3;
  fast.q.far_order = 1;
  fast.q.far_ratio = 3.0;
  fast.q.subdivide_ratio = 1.0;
  fast.q.singular_order = 5;
  fast.q.lump_ratio = 6.0;  // far elements lumped onto their vertices (degree-1 rule shared per vertex)
  accurate.q.near_order = 6;
  accurate.q.far_order = 3;
  accurate.q.far_ratio = 6.0;
  accurate.q.subdivide_ratio = 2.5;
  accurate.q.singular_order = 12;
  if (quick) return {fast, dflt};
  return {fast, dflt, accurate};
}

struct Row {
  VerificationResult r;
  std::string quadrature;
};

// Median of `reps` timings of f() (s).
template <class F>
double median_seconds(int reps, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = Clock::now();
    f();
    t.push_back(seconds_since(t0));
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

struct PaperRow {
  std::string organ;
  int vertices = 0, triangles = 0, loaded_vertices = 0, columns = 0;
  double paper_bem_ms = 0, paper_basis_ms = 0;
  double precompute_s = 0;       // assembly + factor + basis
  double full_ms = 0;            // standard BEM: assemble + factor + solve per update
  double lu_solve_ms = 0;        // standard BEM with a cached LU (re-integrates the load, back-substitutes)
  double basis_us = 0;           // deformation basis update (median)
  double basis_vs_direct = 0;    // relative difference
};

PaperRow paper_row(const std::string& organ, double paper_bem, double paper_basis, int reps) {
  PaperRow row;
  row.organ = organ;
  row.paper_bem_ms = paper_bem;
  row.paper_basis_ms = paper_basis;
  const OrganModelSpec spec = table1_spec(organ, &row.loaded_vertices);  // shared with the benchmarks
  row.vertices = static_cast<int>(spec.mesh.vertices.rows());
  row.triangles = static_cast<int>(spec.mesh.triangles.rows());
  const SurfaceLoad& load = spec.loads.front();
  auto t0 = Clock::now();
  const auto model = build_organ_model(spec);
  row.precompute_s = seconds_since(t0);
  row.columns = model->basis.column_count();
  const BasisLoad bl = basis_load(*model, load);
  Eigen::VectorXd x;
  row.basis_us = 1e6 * median_seconds(std::max(reps * 50, 50), [&] { apply_basis(model->basis, model->traction_scale, bl, x); });
  row.lu_solve_ms = 1e3 * median_seconds(std::max(reps, 3), [&] { (void)solve_static_direct(*model, load); });
  row.full_ms = 1e3 * median_seconds(std::max(reps / 3, 1), [&] { (void)solve_static_full(spec, load); });
  const StaticSolution a = solve_static_by_basis(*model, load), b = solve_static_direct(*model, load);
  row.basis_vs_direct = (a.displacement - b.displacement).norm() / b.displacement.norm();
  return row;
}

// Standard BEM per update: measured where the row has it, else assembly + factor + one solve.
double full_update_seconds(const VerificationResult& r) {
  return r.full_seconds > 0 ? r.full_seconds : r.timings.assembly_seconds + r.timings.factor_seconds + r.direct_seconds;
}

constexpr auto& fmt = detail::format_cell;

int usage(std::ostream& o, int code) {
  o << "usage: organbem report [--quick] [--scaling MAX_VERTICES [--only-scaling]] --out DIR\n"
       "  Runs the verification problems (uniform strain on a cube and a sphere, Lame thick sphere) over mesh\n"
       "  levels and quadrature settings, and the source paper's Table 1 rows on the tissue, tumor and kidney\n"
       "  meshes, and the contact step time against contact vertices; writes DIR/report.md, DIR/report.csv,\n"
       "  DIR/error_vs_time.png and DIR/contact_vs_k.png (gnuplot).\n"
       "  --quick            fewer levels and settings (about a minute)\n"
       "  --scaling N        adds dense and compressed precompute time and peak memory against size, icospheres of\n"
       "                     1962, 4842, 10242, 20252, 50412 vertices up to N (1962 to 50412; DIR/scaling.png;\n"
       "                     10242: about 4 minutes in all on 2 cores, 20252: 15 more)\n"
       "  --only-scaling     that section alone (--quick has no effect then)\n";
  return code;
}

}  // namespace

int report_command(const std::vector<std::string>& args) {
  if (!args.empty() && args[0] == "--build-child") return scaling_child(args);
  bool quick = false, only_scaling = false;
  int scaling_vertices = 0;
  fs::path out;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--quick") {
      quick = true;
    } else if (args[i] == "--only-scaling") {
      only_scaling = true;
    } else if (args[i] == "--scaling") {
      const std::string v = i + 1 < args.size() ? args[++i] : "";
      const long n = parse_digits(v);
      if (n < 1962 || n > 50412) {
        std::cerr << "organbem report: --scaling: expected a vertex count from 1962 to 50412 (the largest size it "
                     "builds), got '" << v << "'\n";
        return 2;
      }
      scaling_vertices = static_cast<int>(n);
    } else if (args[i] == "--out" && i + 1 < args.size()) {
      out = args[++i];
    } else if (args[i] == "--help" || args[i] == "-h") {
      return usage(std::cout, 0);
    } else {
      std::cerr << "organbem report: unknown argument '" << args[i] << "'\n";
      return usage(std::cerr, 2);
    }
  }
  if (out.empty()) {
    std::cerr << "organbem report: --out DIR is required\n";
    return usage(std::cerr, 2);
  }
  if (only_scaling && scaling_vertices == 0) {
    std::cerr << "organbem report: --only-scaling needs --scaling MAX_VERTICES\n";
    return usage(std::cerr, 2);
  }
  try {
    fs::create_directories(out);
    ScalingReport scaling;
    if (scaling_vertices > 0) scaling = scaling_report("/proc/self/exe", scaling_vertices, out);
    if (only_scaling) {
      std::ofstream md(out / "report.md");
      md << "# OrganBEM report\n\nGenerated by `organbem report --scaling " << scaling_vertices
         << " --only-scaling`. Times are wall seconds on this machine, one build each.\n";
      write_scaling_section(md, scaling, out);
      std::cout << "report written to " << (out / "report.md").string() << "\n";
      return 0;
    }
    std::vector<Row> rows;
    const std::vector<int> box_levels = quick ? std::vector<int>{4, 8} : std::vector<int>{4, 8, 12, 16};
    const std::vector<int> sphere_levels = quick ? std::vector<int>{4, 8} : std::vector<int>{4, 8, 12};
    const std::vector<int> lame_levels = quick ? std::vector<int>{4, 6} : std::vector<int>{4, 6, 8, 11, 14};
    for (const Preset& p : presets(quick)) {
      ModelOptions o;
      o.quadrature = p.q;
      for (int l : box_levels) rows.push_back({verify_uniform_strain("box", l, 1.0e4, 0.3, o), p.name});
      for (int l : sphere_levels) rows.push_back({verify_uniform_strain("sphere", l, 1.0e4, 0.3, o), p.name});
      for (int l : lame_levels) rows.push_back({verify_lame_sphere(l, 0.3, o, true), p.name});
      std::cerr << "report: quadrature '" << p.name << "' done\n";
    }
    std::vector<PaperRow> paper;
    const int reps = quick ? 3 : 9;
    paper.push_back(paper_row("tissue", 92, 16, reps));
    paper.push_back(paper_row("tumor", 251, 31, reps));
    if (!quick) paper.push_back(paper_row("kidney", 703, 125, reps));
    std::cerr << "report: Table 1 done\n";
    const fs::path contact_cache = fs::temp_directory_path() / (quick ? "organbem_report_contact_quick.obemcache"
                                                                     : "organbem_bench_contact.obemcache");
    const ContactRateReport contact = contact_rate_report(quick, contact_cache);

    std::ofstream csv(out / "report.csv");
    csv << "problem,quadrature,level,vertices,unknowns,assembly_s,factor_s,basis_s,update_basis_s,update_lu_s,"
           "update_full_s,error,residual\n";
    for (const Row& row : rows) {
      const VerificationResult& r = row.r;
      const double full = full_update_seconds(r);
      csv << r.problem << ',' << row.quadrature << ',' << r.level << ',' << r.vertices << ',' << r.unknowns << ','
          << r.timings.assembly_seconds << ',' << r.timings.factor_seconds << ',' << r.timings.basis_seconds << ','
          << r.basis_seconds << ',' << r.direct_seconds << ',' << full << ',' << r.error << ',' << r.residual_ratio
          << '\n';
    }
    std::ofstream md(out / "report.md");
    md << "# OrganBEM report\n\n";
    md << "Generated by `organbem report" << (quick ? " --quick" : "") << "`. Times are wall seconds on this machine "
          "(one run each; the Table 1 update times are medians). Errors are relative rms errors against the closed-form "
          "solution: uniform strain (u = E x on the whole surface, traction error against sigma n), Lame thick sphere "
          "(inner radial displacement, inner radius 0.02 m, outer 0.05 m fixed, nu = 0.3).\n\n";
    md << "Update columns: *basis* = deformation-basis product for the load; *LU* = standard BEM with a cached LU "
          "(integrate the load, back-substitute); *full* = standard BEM assembling and factoring every update "
          "(measured for the Lame rows, assembly + factor + solve elsewhere).\n\n";
    md << "| problem | vertices | quadrature | assembly s | factor s | basis s | update basis s | update LU s | update "
          "full s | error |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for (const Row& row : rows) {
      const VerificationResult& r = row.r;
      const double full = full_update_seconds(r);
      md << "| " << r.problem << " | " << r.vertices << " | " << row.quadrature << " | "
         << fmt("%.3f", r.timings.assembly_seconds) << " | " << fmt("%.3f", r.timings.factor_seconds) << " | "
         << fmt("%.3f", r.timings.basis_seconds) << " | " << fmt("%.2e", r.basis_seconds) << " | "
         << fmt("%.2e", r.direct_seconds) << " | " << fmt("%.3f", full) << " | " << fmt("%.3e", r.error) << " |\n";
    }
    md << "\n## Source paper, Table 1 (Zhu, Gu et al.): update time, standard BEM vs deformation basis\n\n";
    md << "Generated meshes at the paper's sizes (`organbem::table1_spec`, also used by `organbem_bench`); G = 10 kPa, "
          "nu = 0.45, bottom 15 % fixed, a 1 kPa load on the triangles of the 10 vertices nearest the top; every free "
          "vertex loadable (full basis). Paper times: Pentium 4.\n\n";
    md << "| organ | vertices | triangles | loaded vertices | basis columns | precompute s | standard BEM (assemble + "
          "factor + solve) ms | standard BEM, cached LU ms | deformation basis us | speed-up vs standard | paper "
          "standard ms | paper basis ms | basis vs direct |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const PaperRow& p : paper) {
      md << "| " << p.organ << " | " << p.vertices << " | " << p.triangles << " | " << p.loaded_vertices << " | "
         << p.columns << " | " << fmt("%.2f", p.precompute_s) << " | " << fmt("%.1f", p.full_ms) << " | "
         << fmt("%.2f", p.lu_solve_ms) << " | " << fmt("%.1f", p.basis_us) << " | "
         << fmt("%.0f", p.full_ms * 1e3 / p.basis_us) << "x | " << p.paper_bem_ms << " | " << p.paper_basis_ms << " | "
         << fmt("%.1e", p.basis_vs_direct) << " |\n";
    }
    md << "\n![error against run time](error_vs_time.png)\n";
    md << "\n## Contact step against contact vertices\n\n";
    md << "The problem of `BM_ContactStep` (tests/bench/bench_contact.cpp): a rigid frictionless sphere R = 0.3 m "
          "sliding 2 mm sideways (sinusoid over 500 steps) at the depth whose Hertz radius covers about k vertices "
          "of the loadable top face of a 100 x 100 x 40 mm block (bottom fixed, G = 10 kPa, nu = 0.45; "
       << contact.vertices << " vertices, " << contact.unknowns << " unknowns, top spacing "
       << fmt("%.2f", 1e3 * contact.spacing) << " mm; model " << contact.model_note
       << "). Step = FCL query + constraints + incremental contact solve + tool force (no full-surface update); "
          "full surface = the surface update of the same tractions; reference = the from-scratch solve_contact. "
          "Wall times in ms, medians and 99th percentiles over the steps.\n\n";
    md << "| k | active contacts | query ms | solve ms (median / p99) | step ms (median / p99) | full surface ms | "
          "reference solve ms | reference active-set mismatches |\n|---|---|---|---|---|---|---|---|\n";
    for (const ContactRateRow& r : contact.rows)
      md << "| " << r.target << " | " << fmt("%.0f", r.active) << " | " << fmt("%.3f", 1e3 * r.query_median) << " | "
         << fmt("%.3f", 1e3 * r.solve_median) << " / " << fmt("%.3f", 1e3 * r.solve_p99) << " | "
         << fmt("%.3f", 1e3 * r.step_median) << " / " << fmt("%.3f", 1e3 * r.step_p99) << " | "
         << fmt("%.3f", 1e3 * r.surface_median) << " | " << fmt("%.3f", 1e3 * r.reference_median) << " | "
         << r.reference_mismatches << " |\n";
    for (const std::string& w : contact.warnings) md << "\nwarning: " << w << "\n";
    md << "\n![step time against contact vertices](contact_vs_k.png)\n";
    if (scaling_vertices > 0) write_scaling_section(md, scaling, out);
    md.close();
    {
      std::ofstream cd(out / "contact_vs_k.dat");
      cd << "# active step_median_ms step_p99_ms surface_median_ms reference_median_ms\n";
      for (const ContactRateRow& r : contact.rows)
        cd << r.active << ' ' << 1e3 * r.step_median << ' ' << 1e3 * r.step_p99 << ' ' << 1e3 * r.surface_median << ' '
           << 1e3 * r.reference_median << '\n';
      std::ofstream cg(out / "contact_vs_k.gp");
      cg << "set terminal pngcairo size 1000,700 noenhanced\nset output 'contact_vs_k.png'\nset logscale xy\n"
            "set xlabel 'active contact vertices'\nset ylabel 'time per step (ms)'\nset grid\nset key top left\n"
            "set title 'OrganBEM: contact step against contact vertices'\n"
            "plot 'contact_vs_k.dat' using 1:2 with linespoints title 'step (query + incremental solve), median', "
            "'' using 1:3 with linespoints title 'step, p99', "
            "'' using 1:4 with linespoints title 'full-surface update, median', "
            "'' using 1:5 with linespoints title 'from-scratch reference solve, median', "
            "1 with lines dashtype 2 title '1 kHz'\n";
    }
    if (const std::string why = run_gnuplot(out, "contact_vs_k.gp"); !why.empty())
      std::cerr << "report: " << why << "; no contact_vs_k.png written\n";

    // Plot: error against precompute time (assembly + factor), one curve per problem and quadrature: the colour is the
    // problem, the marker the quadrature, and the legend names each once.
    std::ofstream dat(out / "error_vs_time.dat");
    std::vector<std::string> problems, quadratures;
    for (const Row& row : rows) {
      if (std::find(problems.begin(), problems.end(), row.r.problem) == problems.end()) problems.push_back(row.r.problem);
      if (std::find(quadratures.begin(), quadratures.end(), row.quadrature) == quadratures.end())
        quadratures.push_back(row.quadrature);
    }
    std::vector<std::pair<int, int>> series;  // (problem, quadrature) of each data block
    for (int pi = 0; pi < int(problems.size()); ++pi)
      for (int qi = 0; qi < int(quadratures.size()); ++qi) {
        bool any = false;
        for (const Row& row : rows)
          if (row.r.problem == problems[pi] && row.quadrature == quadratures[qi]) {
            dat << row.r.timings.assembly_seconds + row.r.timings.factor_seconds << ' ' << row.r.error << '\n';
            any = true;
          }
        if (!any) continue;
        dat << "\n\n";
        series.push_back({pi, qi});
      }
    dat.close();
    const auto quoted = [](std::string t) {
      std::replace(t.begin(), t.end(), '\'', ' ');
      return "'" + t + "'";
    };
    const int markers[] = {7, 5, 9, 11, 13, 4, 6, 8};
    std::ofstream gp(out / "error_vs_time.gp");
    gp << "set terminal pngcairo size 1000,700 noenhanced\nset output 'error_vs_time.png'\nset logscale xy\n"
          "set xlabel 'assembly + factorisation time (s)'\nset ylabel 'relative rms error'\nset grid\n"
          "set format y '%.0e'\nset key below maxrows 3\nset title 'OrganBEM: error against run time (colour: problem, marker: quadrature)'\n";
    gp << "plot";
    for (size_t i = 0; i < series.size(); ++i)
      gp << (i ? "," : "") << " 'error_vs_time.dat' index " << i << " using 1:2 with linespoints lc " << series[i].first + 1
         << " pt " << markers[series[i].second % 8] << " notitle";
    for (size_t pi = 0; pi < problems.size(); ++pi)
      gp << ", NaN with lines lw 2 lc " << pi + 1 << " title " << quoted(problems[pi]);
    for (size_t qi = 0; qi < quadratures.size(); ++qi)
      gp << ", NaN with points pt " << markers[qi % 8] << " lc rgb 'black' title " << quoted(quadratures[qi] + " quadrature");
    gp << "\n";
    gp.close();
    // No shell: gnuplot runs in DIR on the relative names above, whatever characters DIR has.
    if (const std::string why = run_gnuplot(out, "error_vs_time.gp"); !why.empty())
      std::cerr << "report: " << why << "; no PNG written\n";
    std::cout << "report written to " << (out / "report.md").string() << "\n";
    for (const PaperRow& p : paper)
      std::printf("  %-7s V %4d: standard BEM %.1f ms, cached LU %.2f ms, basis %.1f us (%.0fx)\n", p.organ.c_str(),
                  p.vertices, p.full_ms, p.lu_solve_ms, p.basis_us, p.full_ms * 1e3 / p.basis_us);
    return 0;
  } catch (const Error& e) {
    std::cerr << "organbem report: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace organbem::cli
