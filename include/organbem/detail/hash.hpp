#pragma once
/// @file The project's one hash: 64-bit FNV-1a (Fowler, Noll, Vo) over bytes, used for the model cache key, the run and
/// solution determinism hashes and the cache checksum. Not cryptographic.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace organbem {

/// 64-bit FNV-1a state; feed bytes, read `h` or hex().
struct Fnv1a {
  std::uint64_t h = 1469598103934665603ull;  ///< Offset basis, then the running hash.
  /// Mixes n bytes at p into the hash.
  void bytes(const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= c[i];
      h *= 1099511628211ull;
    }
  }
  /// Mixes a trivially copyable value's bytes.
  template <class T>
  void pod(const T& v) { bytes(&v, sizeof(v)); }
  /// Mixes count doubles.
  void doubles(const double* p, std::size_t count) { bytes(p, sizeof(double) * count); }
  /// The hash as 16 lower-case hex digits.
  std::string hex() const {
    char buf[17];
    std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
    return buf;
  }
};

}  // namespace organbem
