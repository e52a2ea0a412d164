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

}  // namespace organbem::detail
