#pragma once
/// @file Linear isotropic elastic material of an organ.

namespace organbem {

/// Isotropic linear elastic material given by two physical numbers.
struct Material {
  double shear_modulus = 1.0e4;  ///< G (Pa), > 0.
  double poisson_ratio = 0.45;   ///< nu (-), in (-1, 0.5].
};

/// Throws organbem::Error naming the field ("shear_modulus" / "poisson_ratio") if a value is out of range or not finite.
void validate_material(const Material& material);

}  // namespace organbem
