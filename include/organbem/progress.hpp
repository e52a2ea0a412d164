#pragma once
/// @file Progress of the model precompute (issue 12 §4): a callback in ModelOptions that build_organ_model calls at
/// coarse granularity; it changes neither the results nor the model's cache key.
#include <functional>

namespace organbem {

/// One report on one phase of a model build.
struct Progress {
  const char* phase = "";   ///< "assembly", "factorisation", "basis"; compressed: "compression", "right-hand sides".
  double done = 0.0;        ///< Work done, in `unit`: 0 first, non-decreasing, `total` last (per phase).
  double total = 1.0;       ///< The phase's work, in `unit` (> 0).
  const char* unit = "";    ///< "rows" (collocation points), "columns", "GFLOP" (estimated) or "steps".
  double seconds = 0.0;     ///< Wall time since the phase began (s).
  bool estimated = false;   ///< True when `done` is the elapsed time times the measured LU rate (inside LAPACK).
};

/// Receives the reports of a build: the phases one after another, each from done = 0 to done = total, no more often
/// than about every 0.1 s and 1 % in between; never two calls at once (the factorisation's and the dense basis
/// solves' come from a helper thread while the building thread waits in LAPACK). An exception it throws is dropped and
/// ends that build's reports. With one set, a dense build measures the LU rate first (about 50 ms, once per process;
/// see estimate_precompute).
using ProgressCallback = std::function<void(const Progress&)>;

}  // namespace organbem
