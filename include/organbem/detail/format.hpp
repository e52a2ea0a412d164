#pragma once
// Internal: numbers in messages, the one formatter behind every error and report text that prints a value.
#include <cstdio>
#include <string>

namespace organbem::detail {

/// v with `significant` significant digits, printf's %g (as an iostream at that precision). Never throws but bad_alloc.
inline std::string format_g(double v, int significant = 6) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*g", significant, v);
  return buffer;
}

/// v by the printf format `f` (one double conversion, e.g. "%.3f"), or "-" when v is not finite: the cells of the
/// report's tables. Never throws but bad_alloc.
inline std::string format_cell(const char* f, double v) {
  if (!(v == v) || v - v != 0.0) return "-";  // NaN, or an infinity
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, f, v);
  return buffer;
}

}  // namespace organbem::detail
