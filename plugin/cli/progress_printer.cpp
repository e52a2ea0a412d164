// The precompute progress printer of the command line (progress_printer.hpp).
#include "progress_printer.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>

namespace organbem::cli {

namespace {

std::string format(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// 0:07, 1:23:45.
std::string clock_text(double s) {
  const long t = std::lround(std::max(0.0, s));
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", t / 60, t % 60);
  return buf;
}

std::string amount(double v) { return v >= 100.0 || v == std::floor(v) ? format("%.0f", v) : format("%.3g", v); }

struct Printer {
  std::ostream* out;
  ProgressStyle style;
  std::string phase;     // the phase of the last report
  bool shown = false;    // something of it was printed
  bool drawn = false;    // a bar is on the current terminal line
  double last_line = 0;  // seconds into the phase of the last plain line

  void operator()(const organbem::Progress& p) {
    if (phase != p.phase) {
      phase = p.phase;
      shown = drawn = false;
      last_line = 0.0;
    }
    const bool end = p.done >= p.total;
    if (p.seconds < style.after_seconds && !shown) return;
    const double fraction = std::clamp(p.done / p.total, 0.0, 1.0);
    const double rate = p.seconds > 0.0 ? p.done / p.seconds : 0.0;
    const std::string per = std::string(p.unit) + "/s";
    const std::string percent = (p.estimated && !end ? "~" : "") + format("%.0f", 100.0 * fraction) + " %";
    std::string text;
    const bool counted = std::string(p.unit) != "steps";  // compression: a start and an end, nothing to count
    if (end) {
      text = (counted ? amount(p.total) + " " + p.unit + " " : std::string()) + "in " + format("%.1f", p.seconds) +
             " s";
      if (rate > 0.0 && counted) text += " (" + amount(rate) + " " + per + ")";
    } else if (p.done > 0.0) {
      text = amount(p.done) + " of " + amount(p.total) + " " + p.unit + ", " + amount(rate) + " " + per +
             ", " + clock_text((p.total - p.done) / rate) + " left";
    } else {
      text = clock_text(p.seconds) + " so far";
    }
    if (style.terminal) {
      constexpr int kWidth = 24;
      const int filled = static_cast<int>(std::floor(fraction * kWidth));
      std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
      char head[48];
      std::snprintf(head, sizeof head, "precompute: %-16s", p.phase);
      std::string line = std::string(head) + " [" + bar + "] " + percent + "  " + text;
      if (line.size() < 100) line.append(100 - line.size(), ' ');
      *out << '\r' << line;
      if (end) *out << '\n';
      out->flush();
      drawn = !end;
    } else if (end || !shown || p.seconds - last_line >= 5.0) {
      *out << "precompute: " << p.phase << (end ? " done: " + text : " " + percent + " (" + text + ")") << '\n';
      out->flush();
      last_line = p.seconds;
    }
    shown = true;
  }
};

}  // namespace

organbem::ProgressCallback progress_printer(std::ostream& out, ProgressStyle style) {
  auto printer = std::make_shared<Printer>();
  printer->out = &out;
  printer->style = style;
  return [printer](const organbem::Progress& p) { (*printer)(p); };
}

organbem::ProgressCallback stderr_progress_printer() {
  ProgressStyle style;
  style.terminal = ::isatty(STDERR_FILENO) == 1;
  if (const char* after = std::getenv("ORGANBEM_PROGRESS_AFTER")) {
    char* end = nullptr;
    const double s = std::strtod(after, &end);
    if (end != after && std::isfinite(s) && s >= 0.0) style.after_seconds = s;
  }
  return progress_printer(std::cerr, style);
}

}  // namespace organbem::cli
