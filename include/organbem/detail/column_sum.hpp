#pragma once
/// @file x += sum of factor * column over many columns, eight columns per pass over x (the full-surface update's
/// kernel, for the dense basis and the blocks of the compressed one).
#include <cstddef>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace organbem::detail {

/// x[r] += f * col[r] for every (col, f) term, on the row ranges [first, second) (none: no row). Eight columns per
/// pass over x, each x[r] kept in a register across the eight, so x is read and written once per eight columns
/// instead of once per column and the columns stream sequentially (eight prefetch streams; about twice Eigen's
/// matrix-vector product on tall matrices here). The additions happen in the same order and are rounded one by one
/// (no FMA contraction: the build does not enable it), so the result is bit-identical to column-by-column axpys.
/// No bounds checks; never throws.
/// `term(j)` gives the j-th (col, f) pair, so that a caller with column indices needs no pointer array; col is
/// const double* or const float* (each entry widened to double: the sum is a double one on float data).
template <typename Term>
inline void add_scaled_columns_of(std::size_t count, Term&& term,
                                  const std::vector<std::pair<Eigen::Index, Eigen::Index>>& ranges, double* x) {
  using Column = decltype(term(std::size_t{0}).first);
  constexpr std::size_t kGroup = 8;
  std::size_t j = 0;
  for (; j + kGroup <= count; j += kGroup) {
    Column c[kGroup];
    double f[kGroup];
    for (std::size_t g = 0; g < kGroup; ++g) {
      const auto t = term(j + g);
      c[g] = t.first, f[g] = t.second;
    }
    for (const auto& [b, e] : ranges)
      for (Eigen::Index r = b; r < e; ++r) {
        double acc = x[r];
        acc += f[0] * c[0][r];
        acc += f[1] * c[1][r];
        acc += f[2] * c[2][r];
        acc += f[3] * c[3][r];
        acc += f[4] * c[4][r];
        acc += f[5] * c[5][r];
        acc += f[6] * c[6][r];
        acc += f[7] * c[7][r];
        x[r] = acc;
      }
  }
  for (; j < count; ++j) {
    const auto [c, f] = term(j);
    for (const auto& [b, e] : ranges)
      for (Eigen::Index r = b; r < e; ++r) x[r] += f * c[r];
  }
}

/// add_scaled_columns_of over an array of (col, f) terms.
inline void add_scaled_columns(const std::pair<const double*, double>* terms, std::size_t count,
                               const std::vector<std::pair<Eigen::Index, Eigen::Index>>& ranges, double* x) {
  add_scaled_columns_of(count, [terms](std::size_t j) { return terms[j]; }, ranges, x);
}

}  // namespace organbem::detail
