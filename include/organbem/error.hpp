#pragma once
/// @file Error type thrown at load and precompute time (never inside a step loop).
#include <cstdio>
#include <stdexcept>
#include <string>

namespace organbem {

/// Exception for bad input or a failed precompute; what() starts with the file:line:column or field it concerns.
class Error : public std::runtime_error {
 public:
  /// Wraps a complete, user-facing message.
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A number as error messages print it: 17 significant digits, so that it reads back exactly.
inline std::string error_number(double value) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", value);
  return buf;
}

}  // namespace organbem
