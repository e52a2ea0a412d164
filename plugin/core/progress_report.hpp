#pragma once
// Internal: one phase of a model build reported to a ProgressCallback (include/organbem/progress.hpp).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "organbem/progress.hpp"

namespace organbem::detail {

/// Reports one phase: done = 0 at construction, then update() at coarse granularity, done = total at finish().
/// Without a callback every call is a no-op. Not thread-safe: one thread calls update (see count_row).
class PhaseProgress {
 public:
  /// Starts the phase (reports done = 0); `callback` may be null or empty.
  PhaseProgress(const ProgressCallback* callback, const char* phase, double total, const char* unit,
                bool estimated = false);
  PhaseProgress(const PhaseProgress&) = delete;
  PhaseProgress& operator=(const PhaseProgress&) = delete;
  /// Stops the estimating thread, if any (no final report unless finish() was called).
  ~PhaseProgress();

  /// True when there is a callback to report to.
  bool active() const { return active_; }
  /// Reports `done` (clamped to [last reported, total]) if 1 % more and 0.1 s later than the last report.
  void update(double done);
  /// One more unit done, from any thread; the calling thread reports when it is OpenMP's thread 0.
  void count_row();
  /// Reports done = total (once).
  void finish();
  /// From a helper thread, every 0.2 s until finish(): done = min(elapsed * rate, 0.99 total) (LAPACK inside).
  void estimate_with_rate(double units_per_second);

 private:
  void report(double done);
  double elapsed() const;

  const ProgressCallback* callback_ = nullptr;
  bool active_ = false;
  const char* phase_;
  double total_;
  const char* unit_;
  bool estimated_;
  double last_done_ = 0.0;
  std::chrono::steady_clock::time_point start_, last_time_;
  std::atomic<long> rows_{0};
  std::thread ticker_;
  std::mutex mutex_;
  std::condition_variable stop_;
  bool stopping_ = false;
  bool finished_ = false;
};

}  // namespace organbem::detail
