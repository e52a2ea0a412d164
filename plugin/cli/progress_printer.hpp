#pragma once
// The precompute progress of `organbem solve` and `organbem run` (issue 12 §4): a bar redrawn with \r on a terminal,
// plain lines otherwise, for the phases that last longer than a threshold.
#include <iosfwd>

#include "organbem/progress.hpp"

namespace organbem::cli {

/// How the printer draws.
struct ProgressStyle {
  bool terminal = false;       ///< A bar redrawn in place (\r); false: a plain line at most every 5 s and at the end.
  double after_seconds = 1.0;  ///< A phase is shown once it has run this long (s); shorter ones print nothing.
};

/// A callback for ModelOptions::progress that writes to `out` (which must outlive the builds it is given to).
organbem::ProgressCallback progress_printer(std::ostream& out, ProgressStyle style);

/// progress_printer on std::cerr: a bar when stderr is a terminal, plain lines when not; the threshold is 1 s, or
/// ORGANBEM_PROGRESS_AFTER (seconds) when set (tests set 0 to see every phase).
organbem::ProgressCallback stderr_progress_printer();

}  // namespace organbem::cli
