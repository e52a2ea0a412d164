#pragma once
/// @file RangeError: an organbem::Error that also says which value broke which rule (for file readers).
#include <string>
#include <utility>

#include "organbem/error.hpp"

namespace organbem {

/// A value outside the range its rule allows, thrown by the library's validators. what() is the validator's message;
/// field() (e.g. "restoring.stiffness") and rule() (e.g. "must be finite and > 0 (1/s^2)") apart let a file reader
/// report the same rule at the value's own place (the scene parser: "FILE:LINE:COLUMN: PATH: RULE, got 'TEXT'"), so
/// that a rule is checked once and worded once.
class RangeError : public Error {
 public:
  RangeError(std::string field, std::string rule, const std::string& message)
      : Error(message), field_(std::move(field)), rule_(std::move(rule)) {}
  /// The usual message: "FIELD: RULE, got VALUE".
  static RangeError got(const std::string& field, const std::string& rule, const std::string& value) {
    return RangeError(field, rule, field + ": " + rule + ", got " + value);
  }

  const std::string& field() const noexcept { return field_; }  ///< The value's name, as the validator calls it.
  const std::string& rule() const noexcept { return rule_; }    ///< What the value must be, without the value.

 private:
  std::string field_;
  std::string rule_;
};

}  // namespace organbem
