#pragma once
// Force-included (-include) into every file of a clang build (ORGANBEM_FUZZ, the TSan preset): GCC builtins the
// library uses that clang 14 lacks. plugin/core/bem_integrals.cpp's transpose4 calls GCC's two-vector
// __builtin_shuffle(a, b, mask); clang only has __builtin_shufflevector with constant indices. The same shuffle,
// element by element (clang folds it to the same instructions: every mask there is a constant).
#if defined(__clang__) && defined(__cplusplus)
template <class V, class M>
inline __attribute__((always_inline)) V organbem_clang_shuffle(V a, V b, M mask) {
  constexpr int n = sizeof(V) / sizeof(a[0]);
  V r;
  for (int i = 0; i < n; ++i) {
    const auto k = mask[i] & (2 * n - 1);
    r[i] = k < n ? a[k] : b[k - n];
  }
  return r;
}
#define __builtin_shuffle organbem_clang_shuffle
#endif
