// The precompute progress printer (plugin/cli/progress_printer.cpp): a bar redrawn with \r on a terminal, plain lines
// otherwise, nothing for a phase shorter than the threshold.
#include <gtest/gtest.h>

#include <sstream>
#include <string>

#include "../../plugin/cli/progress_printer.hpp"

namespace {

using organbem::Progress;
using organbem::cli::ProgressStyle;

Progress report(const char* phase, double done, double total, const char* unit, double seconds,
                bool estimated = false) {
  Progress p;
  p.phase = phase;
  p.done = done;
  p.total = total;
  p.unit = unit;
  p.seconds = seconds;
  p.estimated = estimated;
  return p;
}

// A fast phase (0.3 s) and a slow one (4 s), as build_organ_model reports them.
void feed(const organbem::ProgressCallback& print) {
  print(report("assembly", 0, 100, "rows", 0.0));
  print(report("assembly", 100, 100, "rows", 0.3));
  print(report("factorisation", 0, 40, "GFLOP", 0.0, true));
  print(report("factorisation", 5, 40, "GFLOP", 0.5, true));
  print(report("factorisation", 10, 40, "GFLOP", 1.0, true));
  print(report("factorisation", 20, 40, "GFLOP", 2.0, true));
  print(report("factorisation", 40, 40, "GFLOP", 4.0, true));
}

TEST(ProgressPrinter, PlainLinesForPhasesOverTheThreshold) {
  std::ostringstream out;
  ProgressStyle style;
  style.terminal = false;
  feed(organbem::cli::progress_printer(out, style));
  EXPECT_EQ(out.str(),
            "precompute: factorisation ~25 % (10 of 40 GFLOP, 10 GFLOP/s, 0:03 left)\n"
            "precompute: factorisation done: 40 GFLOP in 4.0 s (10 GFLOP/s)\n");
}

TEST(ProgressPrinter, TerminalBarIsRedrawnInPlaceAndEndsWithANewline) {
  std::ostringstream out;
  ProgressStyle style;
  style.terminal = true;
  feed(organbem::cli::progress_printer(out, style));
  const std::string text = out.str();
  EXPECT_EQ(text.find("assembly"), std::string::npos) << text;  // 0.3 s: not shown
  EXPECT_EQ(text.front(), '\r');
  EXPECT_NE(text.find("precompute: factorisation    [######..................] ~25 %  10 of 40 GFLOP, 10 GFLOP/s, "
                      "0:03 left"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("[########################] 100 %  40 GFLOP in 4.0 s (10 GFLOP/s)"), std::string::npos) << text;
  EXPECT_EQ(text.back(), '\n');
  EXPECT_EQ(text.find('\n'), text.size() - 1);  // one line, redrawn
}

TEST(ProgressPrinter, ZeroThresholdShowsEveryPhase) {
  std::ostringstream out;
  ProgressStyle style;
  style.after_seconds = 0.0;
  feed(organbem::cli::progress_printer(out, style));
  EXPECT_EQ(out.str().find("precompute: assembly 0 % (0:00 so far)\nprecompute: assembly done: 100 rows in 0.3 s"), 0u)
      << out.str();
  // A phase of steps (the compressed solver's compression) has nothing to count: its start and its time.
  std::ostringstream steps;
  const organbem::ProgressCallback print = organbem::cli::progress_printer(steps, style);
  print(report("compression", 0, 1, "steps", 0.0));
  print(report("compression", 1, 1, "steps", 2.5));
  EXPECT_EQ(steps.str(), "precompute: compression 0 % (0:00 so far)\nprecompute: compression done: in 2.5 s\n");
}

}  // namespace
