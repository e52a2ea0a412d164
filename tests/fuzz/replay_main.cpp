// Plain driver for the fuzz targets in the normal build: feeds every file named on the command line (folders: every
// regular file in them, sorted) to LLVMFuzzerTestOneInput once. ctest runs it over tests/fuzz/regressions/TARGET,
// so each crash a fuzzer found stays a regression test of the gcc build (a clean organbem::Error or success).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <cstdlib>
#include <new>

// As libFuzzer's -malloc_limit_mb (= -rss_limit_mb, 2048 in .ci/fuzz.sh): one allocation above the limit is a crash,
// not a quietly caught std::bad_alloc (hostile files must need memory of the order of their size; see mesh_io.hpp).
// Replaces the global operator new of the whole process (assimp's and yaml-cpp's allocations too). Not in ASan or
// TSan builds: their runtimes own new/delete (ASan reports oversized allocations: allocator_may_return_null=0).
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define ORGANBEM_REPLAY_SANITIZER_ALLOCATOR 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define ORGANBEM_REPLAY_SANITIZER_ALLOCATOR 1
#endif
#if !defined(ORGANBEM_REPLAY_SANITIZER_ALLOCATOR)
namespace {
std::size_t max_allocation() {
  static const std::size_t limit = [] {
    const char* mb = std::getenv("ORGANBEM_REPLAY_MALLOC_LIMIT_MB");
    return static_cast<std::size_t>(mb ? std::strtoull(mb, nullptr, 10) : 2048) << 20;
  }();
  return limit;
}
}  // namespace
void* operator new(std::size_t size) {
  if (size > max_allocation()) {
    std::fprintf(stderr, "replay: out-of-memory: one allocation of %zu bytes (limit %zu MB, as libFuzzer's "
                 "-malloc_limit_mb)\n", size, max_allocation() >> 20);
    std::abort();
  }
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
extern "C" __attribute__((weak)) int LLVMFuzzerInitialize(int* argc, char*** argv);

int main(int argc, char** argv) {
  if (LLVMFuzzerInitialize) LLVMFuzzerInitialize(&argc, &argv);
  std::vector<std::filesystem::path> files;
  for (int i = 1; i < argc; ++i) {
    const std::filesystem::path p = argv[i];
    if (std::filesystem::is_directory(p)) {
      for (const auto& e : std::filesystem::directory_iterator(p))
        if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path());  // not .gitkeep
    } else if (std::filesystem::exists(p)) {
      files.push_back(p);
    } else {
      std::fprintf(stderr, "%s: no such file or folder\n", p.c_str());
      return 2;
    }
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::printf("replaying %s (%zu bytes)\n", f.c_str(), data.size());
    std::fflush(stdout);
    LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(data.data()), data.size());
  }
  std::printf("%zu inputs replayed without a crash\n", files.size());
  return 0;
}
