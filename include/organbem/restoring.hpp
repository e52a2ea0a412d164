#pragma once
/// @file Restoring dynamics: every vertex is pulled back to rest by a damped spring, u'' = -k u - c u'
/// (source paper eq. 9), integrated exactly over a step so that any k, c and dt are stable by construction.
///
/// No connectivity is used (Mueller et al. 2005 shape matching is not provided: no scene needs the organ to move
/// rigidly as a whole, the organ is held by its fixed vertices).
#include <Eigen/Core>

#include "organbem/organ_model.hpp"
#include "organbem/surface_mesh.hpp"

namespace organbem {

/// Spring constants of the restoring dynamics u'' = -stiffness u - damping u' (per unit mass, per vertex); the member
/// defaults are 100 rad/s critically damped, but organ states use default_restoring(model) unless told otherwise.
struct RestoringOptions {
  double stiffness = 1.0e4;  ///< k (1/s^2), > 0: the undamped angular frequency is sqrt(k) (rad/s).
  double damping = 200.0;    ///< c (1/s), >= 0: c = 2 sqrt(k) is critical damping.
};

/// Throws organbem::Error naming "restoring.stiffness" (not finite or <= 0) or "restoring.damping" (not finite or < 0).
void validate_restoring(const RestoringOptions& options);

/// Options from a natural frequency f (Hz) and damping ratio zeta (-): k = (2 pi f)^2, c = 2 zeta sqrt(k); throws
/// Error naming "restoring.frequency_hz" (not finite or <= 0) or "restoring.damping_ratio" (not finite or < 0).
RestoringOptions restoring_from_frequency(double frequency_hz, double damping_ratio);

/// Undamped natural frequency sqrt(k) / (2 pi) of the options (Hz); never throws.
double restoring_frequency_hz(const RestoringOptions& options);

/// Damping ratio c / (2 sqrt(k)) of the options (-; 1 = critical); never throws.
double restoring_damping_ratio(const RestoringOptions& options);

/// Default restoring of a model: the fundamental shear-wave frequency of a body of size L, f = sqrt(G / rho) / (2 L)
/// (Hz; G = shear modulus, L = model.length_scale, the largest bounding-box extent, rho = density in kg/m^3),
/// critically damped (zeta = 1: fastest return without overshoot). E.g. G = 10 kPa, L = 0.1 m, rho = 1000 kg/m^3
/// gives f = 15.8 Hz, k = 9870 1/s^2, c = 199 1/s (time constant 1/sqrt(k) = 10 ms). Throws Error naming "density"
/// if density is not finite or <= 0.
RestoringOptions default_restoring(const OrganModel& model, double density = 1000.0);

/// Exact one-step map of u'' = -k u - c u' over dt: [u; u'](t + dt) = P [u; u'](t), P is 2 by 2 with units
/// [-, s; 1/s^2, -]. Closed form for the under-, critically and over-damped cases, written without any division by
/// the discriminant c^2 - 4k (stable forms expm1(x)/x and sin(x)/x), so it is finite and contractive in the energy
/// norm for any k >= 0, c >= 0, dt >= 0. dt <= 0 or not finite gives the identity; never throws.
Eigen::Matrix2d restoring_propagator(double k, double c, double dt);

/// Advances one scalar oscillator u'' = -k u - c u' (k in 1/s^2, c in 1/s, u in m, v in m/s) exactly by dt (s), in
/// place; dt <= 0 or not finite leaves u, v unchanged; never throws.
void oscillator_step(double k, double c, double dt, double& u, double& v);

/// Advances #V by 3 displacements u (m) and velocities v (m/s) of every vertex exactly by dt (s), in place, with the
/// (validated) options; v is reset to zeros when its shape differs from u's; dt <= 0 or not finite changes nothing;
/// never throws.
void restore_step(const RestoringOptions& options, double dt, Vertices& u, Vertices& v);

}  // namespace organbem
