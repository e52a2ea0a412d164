/// @file Range checks of the elastic constants.
#include "organbem/material.hpp"

#include <cmath>
#include <charconv>
#include <string>

#include "organbem/error.hpp"

namespace organbem {
namespace {

std::string number(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

}  // namespace

void validate_material(const Material& material) {
  const double g = material.shear_modulus;
  const double nu = material.poisson_ratio;
  if (!std::isfinite(g)) throw Error("shear_modulus: must be a finite number (got " + number(g) + ")");
  if (!(g > 0.0)) throw Error("shear_modulus: must be > 0 Pa (got " + number(g) + ")");
  if (!std::isfinite(nu)) throw Error("poisson_ratio: must be a finite number (got " + number(nu) + ")");
  if (!(nu > -1.0 && nu <= 0.5)) throw Error("poisson_ratio: must be in (-1, 0.5] (got " + number(nu) + ")");
}

}  // namespace organbem
