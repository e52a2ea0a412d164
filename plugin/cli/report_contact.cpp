/// @file `organbem report`: contact step time against contact vertices (issue 9), the problem of BM_ContactStep.
#include "report_contact.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <string>

#include "organbem/contact_detection.hpp"
#include "organbem/contact_solve.hpp"
#include "organbem/contact_solver.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/tool_shape.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem::cli {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

double quantile(std::vector<double> t, double q) {
  if (t.empty()) return NAN;
  std::sort(t.begin(), t.end());
  return t[std::min(t.size() - 1, static_cast<size_t>(q * static_cast<double>(t.size())))];
}

}  // namespace

ContactRateReport contact_rate_report(bool quick, const std::filesystem::path& cache) {
  ContactRateReport rep;
  const double size = 0.1, top = 0.04, radius = 0.3;
  const int cells = quick ? 24 : 40;
  rep.spacing = size / cells;
  const OrganModelSpec spec = top_loadable_box_spec({size, size, top}, {cells, cells, 3}, 1.0e4, 0.45);
  const auto model = load_or_build_organ_model(spec, cache, &rep.model_note);
  const OrganModel& m = *model;
  rep.vertices = m.layout.vertex_count;
  rep.unknowns = m.layout.size();
  const OrganCollider collider(m.spec.mesh);
  const ToolGeometry tool(ToolShape::sphere(radius));
  const Eigen::VectorXd& hat = m.vertex_areas;
  const std::vector<int> ks = quick ? std::vector<int>{20, 100, 250} : std::vector<int>{20, 100, 250, 1000};
  const int steps = quick ? 100 : 300;
  for (int k : ks) {
    // The sphere at the depth d = a^2 / R whose Hertz radius a covers about k top vertices, sliding 2 mm sideways
    // sinusoidally over 500 steps (new normals and a changing set every step).
    const double a = rep.spacing * std::sqrt(k / M_PI), d = a * a / radius;
    auto constraints_at = [&](long i) {
      const double x = 0.002 * std::sin(2.0 * M_PI * static_cast<double>(i) / 500.0);
      std::vector<ContactConstraint> out;
      for (const VertexContact& vc : collider.find_contacts(tool, make_pose({x, 0.0, top + radius - d}), 5e-4)) {
        ContactConstraint c;
        c.vertex = vc.vertex;
        c.normal = vc.normal;
        c.target = -vc.distance * vc.normal;  // the surface at rest: u = 0
        out.push_back(c);
      }
      return out;
    };
    ContactRateRow row;
    row.target = k;
    ContactSolver solver;
    solver.solve(m, constraints_at(0), m.basis.prescribed_response, 50, false);  // a contact that starts: not timed
    std::vector<double> query, solve, step, surface, reference;
    double active = 0;
    Eigen::VectorXd x;
    for (long i = 1; i <= steps; ++i) {
      const auto t0 = Clock::now();
      const std::vector<ContactConstraint> cons = constraints_at(i);
      const double tq = seconds_since(t0);
      const auto t1 = Clock::now();
      const ContactSolution s = solver.solve(m, cons, m.basis.prescribed_response, 50, false);
      const Eigen::Vector3d f = tool_force(cons, s, 0, hat);
      const double ts = seconds_since(t1);
      if (!f.allFinite()) rep.warnings.push_back("k = " + std::to_string(k) + ": non-finite force");
      query.push_back(tq);
      solve.push_back(ts);
      step.push_back(tq + ts);
      for (char c : s.active) active += c;
      if (i % 10 == 0) {
        const auto t2 = Clock::now();
        contact_response(m, cons, s, m.basis.prescribed_response, x, nullptr, /*full_surface=*/true);
        surface.push_back(seconds_since(t2));
      }
      if (i <= (quick ? 3 : 8)) {  // the from-scratch reference (refactors every active-set iteration)
        const auto t3 = Clock::now();
        const ContactSolution r = solve_contact(m, cons);
        reference.push_back(seconds_since(t3));
        if (r.active != s.active) ++row.reference_mismatches;
      }
    }
    row.active = active / steps;
    row.query_median = quantile(query, 0.5);
    row.solve_median = quantile(solve, 0.5);
    row.solve_p99 = quantile(solve, 0.99);
    row.step_median = quantile(step, 0.5);
    row.step_p99 = quantile(step, 0.99);
    row.surface_median = quantile(surface, 0.5);
    row.reference_median = quantile(reference, 0.5);
    rep.rows.push_back(row);
    std::cerr << "report: contact rate k = " << k << " done\n";
  }
  return rep;
}

}  // namespace organbem::cli
