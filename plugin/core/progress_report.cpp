// One phase of a model build reported to a ProgressCallback (progress_report.hpp).
#include "progress_report.hpp"

#include <algorithm>

#include <omp.h>

namespace organbem::detail {

PhaseProgress::PhaseProgress(const ProgressCallback* callback, const char* phase, double total, const char* unit,
                             bool estimated)
    : callback_(callback), active_(callback && *callback), phase_(phase), total_(total > 0.0 ? total : 1.0),
      unit_(unit), estimated_(estimated), start_(std::chrono::steady_clock::now()), last_time_(start_) {
  if (active_) report(0.0);
}

PhaseProgress::~PhaseProgress() {
  if (ticker_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    stop_.notify_all();
    ticker_.join();
  }
}

double PhaseProgress::elapsed() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void PhaseProgress::report(double done) {
  Progress p;
  p.phase = phase_;
  p.done = done;
  p.total = total_;
  p.unit = unit_;
  p.seconds = elapsed();
  p.estimated = estimated_;
  last_done_ = done;
  last_time_ = std::chrono::steady_clock::now();
  try {
    (*callback_)(p);
  } catch (...) {  // a failing printer must not fail the build: it gets no more reports
    active_ = false;
  }
}

void PhaseProgress::update(double done) {
  if (!active_ || finished_) return;
  done = std::clamp(done, last_done_, total_);
  if (done - last_done_ < 0.01 * total_) return;
  if (std::chrono::steady_clock::now() - last_time_ < std::chrono::milliseconds(100)) return;
  report(done);
}

void PhaseProgress::count_row() {
  if (!active_) return;
  const long done = rows_.fetch_add(1, std::memory_order_relaxed) + 1;
  if (omp_get_thread_num() == 0) update(static_cast<double>(done));
}

void PhaseProgress::finish() {
  if (ticker_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    stop_.notify_all();
    ticker_.join();
  }
  if (active_ && !finished_) report(total_);
  finished_ = true;
}

void PhaseProgress::estimate_with_rate(double units_per_second) {
  if (!active_ || ticker_.joinable() || !(units_per_second > 0.0)) return;
  ticker_ = std::thread([this, units_per_second] {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_.wait_for(lock, std::chrono::milliseconds(200), [this] { return stopping_; })) {
      if (!active_) return;
      update(std::min(elapsed() * units_per_second, 0.99 * total_));
    }
  });
}

}  // namespace organbem::detail
