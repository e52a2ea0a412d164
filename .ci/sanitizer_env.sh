# Runtime options of the sanitizer builds (build-asan, build-fuzz, a ThreadSanitizer build); sourced by .ci/run and
# .ci/fuzz.sh. To run such a build's tests by hand:  . .ci/sanitizer_env.sh && ctest --test-dir build-asan -j2
# Suppression files (one reason per entry) are .ci/lsan.supp, .ci/ubsan.supp and .ci/tsan.supp.
_organbem_ci=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
# ASan: leaks on (LeakSanitizer, with suppressions for third-party one-time allocations only), abort with a core-free
# exit code 1 on the first error, check C++ initialisation order and container overflows.
export ASAN_OPTIONS="detect_leaks=1:check_initialization_order=1:strict_init_order=1:detect_container_overflow=1:strict_string_checks=1:allocator_may_return_null=0:${ORGANBEM_ASAN_OPTIONS_EXTRA:-}"
export LSAN_OPTIONS="suppressions=$_organbem_ci/lsan.supp:print_suppressions=0"
# UBSan: a stack trace for every report; -fno-sanitize-recover=undefined (CMake) makes each one fatal.
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$_organbem_ci/ubsan.supp"
# TSan (clang preset, see tsan.supp): fail on the first report; accesses made inside uninstrumented libraries
# (OpenBLAS threads, Bullet, assimp) are not reported; LLVM's libomp is made visible to TSan by its Archer tool.
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:ignore_noninstrumented_modules=1:suppressions=$_organbem_ci/tsan.supp"
# (Run a TSan build's tests with OMP_TOOL_LIBRARIES=/usr/lib/llvm-14/lib/libarcher.so; not set here: the ASan
# fuzz build uses libomp too, and Archer only makes sense under TSan.)
unset _organbem_ci
