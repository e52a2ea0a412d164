// Cost of a dense precompute before it starts (include/organbem/precompute_estimate.hpp).
#include "organbem/precompute_estimate.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <sstream>

#include <Eigen/Core>

#include "organbem/detail/dense_lu.hpp"

namespace organbem {

namespace {

double measured_lu_gflops() {
  static std::once_flag once;
  static double rate = 0.0;
  std::call_once(once, [] {
    const int n = 1000;
    Eigen::MatrixXd a = Eigen::MatrixXd::Random(n, n);
    a.diagonal().array() += n;  // well conditioned
    const auto t0 = std::chrono::steady_clock::now();
    DenseLu lu;
    const LuStatus status = dense_lu_try_factor(std::move(a), lu);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rate = status == LuStatus::kOk && s > 0.0 ? (2.0 / 3.0) * n * double(n) * n / s / 1e9 : 1.0;
  });
  return rate;
}

std::string gb(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", bytes / 1e9);
  return buf;
}

}  // namespace

PrecomputeEstimate estimate_precompute(int unknowns, int columns, int threads) {
  PrecomputeEstimate e;
  e.unknowns = std::max(unknowns, 0);
  e.columns = std::max(columns, 0);
  const double n = e.unknowns, c = e.columns, v = n / 3.0;
  e.bytes = 8.0 * (n * n + 2.0 * n * c);
  e.gflops = measured_lu_gflops();
  const double flops = (2.0 / 3.0) * n * n * n + 2.0 * n * n * c;
  const double assembly = 5e-7 * v * v * 2.0 / std::max(threads, 1);
  e.seconds = assembly + flops / (std::max(e.gflops, 1e-3) * 1e9);
  return e;
}

double available_memory_bytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  double kb = 0.0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024.0;
  const long pages = ::sysconf(_SC_PHYS_PAGES), size = ::sysconf(_SC_PAGE_SIZE);
  return pages > 0 && size > 0 ? double(pages) * double(size) : 0.0;
}

std::string precompute_memory_error(const PrecomputeEstimate& e, double available) {
  if (!(available > 0.0) || e.bytes <= available) return {};
  const int target = std::max(4, static_cast<int>(std::sqrt(0.8 * available / 8.0) / 3.0));
  return "the dense precompute needs about " + gb(e.bytes) + " GB (" + std::to_string(e.unknowns) + " unknowns, " +
         std::to_string(e.columns) + " basis columns) but this machine has " + gb(available) +
         " GB available; prepare a coarser mesh (organ.mesh.remesh: {target_vertices: " + std::to_string(target) +
         "} or fewer), a smaller loadable region or bem.solver: compressed";
}

}  // namespace organbem
