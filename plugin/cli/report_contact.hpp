#pragma once
/// @file `organbem report`'s contact-rate section: step time against contact vertices (report_contact.cpp).
#include <filesystem>
#include <string>
#include <vector>

namespace organbem::cli {

/// One contact size: medians and p99s over the steps (s).
struct ContactRateRow {
  int target = 0;                 ///< Contact vertices aimed at (k).
  double active = 0;              ///< Mean active contacts per step.
  double query_median = 0;        ///< FCL query and constraints.
  double solve_median = 0;        ///< Incremental contact solve and tool force.
  double solve_p99 = 0;           ///< ... its 99th percentile.
  double step_median = 0;         ///< Query + solve (the step without the full-surface update).
  double step_p99 = 0;            ///< ... its 99th percentile.
  double surface_median = 0;      ///< Full-surface update of the step's tractions.
  double reference_median = 0;    ///< From-scratch solve_contact of the same constraints.
  int reference_mismatches = 0;   ///< Steps whose reference active set differed (should be 0).
};

/// The section: the block, its rows, and what happened on the way.
struct ContactRateReport {
  int vertices = 0;                   ///< Surface vertices of the block.
  int unknowns = 0;                   ///< BEM unknowns.
  double spacing = 0;                 ///< Top-face vertex spacing (m).
  std::string model_note;             ///< Model cache note.
  std::vector<ContactRateRow> rows;   ///< One per k.
  std::vector<std::string> warnings;  ///< Problems met (non-finite forces).
};

/// Measures BM_ContactStep's problem (a sphere R = 0.3 m sliding on a top-loadable 100 x 100 x 40 mm block, G = 10 kPa,
/// nu = 0.45) at k = 20, 100, 250 (quick: 24 x 24 cells on top) and 1000 (40 x 40); the model is cached in `cache`.
/// Throws Error as load_or_build_organ_model does.
ContactRateReport contact_rate_report(bool quick, const std::filesystem::path& cache);

}  // namespace organbem::cli
