#pragma once
// Shared helpers of the fuzz targets (libFuzzer in build-fuzz, the plain replay driver in the normal build).
//
// Contract checked: hostile input gives organbem::Error (or is accepted); any other exception escapes and aborts,
// and every memory error / undefined behaviour is reported by the sanitizers.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "organbem/error.hpp"

namespace organbem_fuzz {

/// A per-process scratch folder (libFuzzer -fork / -jobs run several processes side by side).
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path d =
        std::filesystem::temp_directory_path() / ("organbem_fuzz_" + std::to_string(static_cast<long>(getpid())));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

/// Writes the input to scratch_dir()/name and returns the path.
inline std::filesystem::path write_input(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path p = scratch_dir() / name;
  std::FILE* f = std::fopen(p.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return p;
}

/// Runs f; organbem::Error is the documented answer to bad input.
template <class F>
int expect_error_or_success(F&& f) {
  try {
    f();
  } catch (const organbem::Error&) {
  }
  return 0;
}

}  // namespace organbem_fuzz
