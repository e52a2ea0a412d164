// Fuzz target: the model cache loader (load_organ_model) with the input as the cache file of a small fixed spec
// (fuzz_cache_spec.hpp); a cache that loads is used for both solve paths.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_cache_spec.hpp"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  organbem_fuzz::maybe_write_seed(false);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto& fx = organbem_fuzz::cache_fixture();
  const auto file = organbem_fuzz::write_input("input.obemcache", data, size);
  return organbem_fuzz::expect_error_or_success([&] {
    std::string why;
    const auto model = organbem::load_organ_model(fx.spec, file, &why);
    if (!model && why.empty()) std::abort();  // a refused cache always says why
    if (model) organbem_fuzz::use_model(*model);
  });
}
