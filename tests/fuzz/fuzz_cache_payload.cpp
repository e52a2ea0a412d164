// Fuzz target: a cache file whose header (magic, version, key, sizes) and FNV-1a checksum are right, with the
// input as everything in between (rcond, timings, LU factor, pivots, basis; zero-padded or cut to the length the
// header implies). The checksum guards against disk corruption, not against a crafted file: this target checks that
// what passes it cannot crash the solves. The seed is the valid body ($ORGANBEM_FUZZ_WRITE_SEED, see fuzz_cache_spec).
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "fuzz_cache_spec.hpp"

namespace {

constexpr std::size_t kHeader = 36;  // magic 8, version 4, key 8, n 8, m 8
constexpr std::size_t kUnhashed = 32;  // rcond and three timings: read, not covered by the checksum

std::uint64_t fnv1a(const char* p, std::size_t n) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 1099511628211ull;
  }
  return h;
}

std::string with_body(const std::string& valid, const std::uint8_t* data, std::size_t size) {
  const std::size_t body = valid.size() - kHeader - 8;
  std::string f = valid.substr(0, kHeader);
  std::string b(reinterpret_cast<const char*>(data), std::min(size, body));
  b.resize(body, '\0');
  f += b;
  const std::uint64_t h = fnv1a(b.data() + kUnhashed, b.size() - kUnhashed);
  f.append(reinterpret_cast<const char*>(&h), 8);
  return f;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const auto& fx = organbem_fuzz::cache_fixture();
  // The layout this target assumes must still be the file format: the valid body rebuilt must load.
  const std::string& v = fx.valid;
  const std::string again = with_body(v, reinterpret_cast<const std::uint8_t*>(v.data()) + kHeader, v.size() - kHeader - 8);
  if (again != v) {
    std::fprintf(stderr, "fuzz_cache_payload: the cache layout changed (header %zu bytes, FNV-1a checksum)\n", kHeader);
    std::abort();
  }
  organbem_fuzz::maybe_write_seed(true);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto& fx = organbem_fuzz::cache_fixture();
  const std::string bytes = with_body(fx.valid, data, size);
  const auto file = organbem_fuzz::write_input("input.obemcache", reinterpret_cast<const std::uint8_t*>(bytes.data()),
                                               bytes.size());
  return organbem_fuzz::expect_error_or_success([&] {
    std::string why;
    const auto model = organbem::load_organ_model(fx.spec, file, &why);
    if (model) organbem_fuzz::use_model(*model);
  });
}
