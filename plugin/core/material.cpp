/// @file Range checks of the elastic constants.
#include "organbem/material.hpp"

#include <cmath>
#include <charconv>
#include <string>

#include "organbem/detail/range_error.hpp"

namespace organbem {
namespace {

std::string number(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

}  // namespace

void validate_material(const Material& material) {
  // "FIELD: RULE (got VALUE)"; the scene parser reports the same rule at the value's line and column.
  const auto refuse = [](const char* field, const char* rule, double value) {
    throw RangeError(field, rule, std::string(field) + ": " + rule + " (got " + number(value) + ")");
  };
  const double g = material.shear_modulus;
  const double nu = material.poisson_ratio;
  if (!std::isfinite(g)) refuse("shear_modulus", "must be a finite number", g);
  if (!(g > 0.0)) refuse("shear_modulus", "must be > 0 Pa", g);
  if (!std::isfinite(nu)) refuse("poisson_ratio", "must be a finite number", nu);
  if (!(nu > -1.0 && nu <= 0.5)) refuse("poisson_ratio", "must be in (-1, 0.5]", nu);
}

}  // namespace organbem
