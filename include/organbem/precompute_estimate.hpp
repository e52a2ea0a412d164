#pragma once
/// @file What a dense model build will cost before it starts: unknowns, basis columns, peak memory and time from the
/// machine's measured LU rate, and a refusal instead of being killed when the memory is not there.
#include <cstdint>
#include <string>

namespace organbem {

/// The size and cost of one dense precompute (build_organ_model).
struct PrecomputeEstimate {
  int unknowns = 0;          ///< n: 3 per collocation point.
  int columns = 0;           ///< Basis columns (loadable load nodes x 3, pressure columns).
  double bytes = 0.0;        ///< Peak memory of the build: the system (n^2) and the basis twice (2 n columns), doubles.
  double seconds = 0.0;      ///< Expected wall time (s): assembly + LU (2/3 n^3) + basis solves (2 n^2 columns).
  double gflops = 0.0;       ///< The LU rate it used (GFLOP/s, measured once per process on this machine).
};

/// The estimate for n unknowns and `columns` basis columns. The first call measures the LU rate (a 1000 x 1000
/// factorisation, about 50 ms); assembly is taken as 5e-7 s per vertex pair with 2 threads (the project's 2-core
/// machine: 2e-7 for icospheres, 1.1e-6 for the kidney under load; it scales with 1 / threads). An estimate within a
/// factor of about 2, not a promise. Never throws.
PrecomputeEstimate estimate_precompute(int unknowns, int columns, int threads);

/// Memory the machine can give now (bytes): MemAvailable of /proc/meminfo, else physical pages; 0 if unknown.
double available_memory_bytes();

/// Empty when the estimate fits `available` bytes (0: unknown, always fits), else the error text: "the dense
/// precompute needs about X GB (n unknowns, c basis columns) but this machine has Y GB available; prepare a coarser
/// mesh (organ.mesh.remesh: {target_vertices: N} or fewer), a smaller loadable region or bem.solver: compressed".
/// Never throws.
std::string precompute_memory_error(const PrecomputeEstimate& estimate, double available);

}  // namespace organbem
