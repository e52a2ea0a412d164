#pragma once
// Force-included (-include) into every test source by tests/CMakeLists.txt: the folders and the CLI the tests use.
// Their values are in the build folder's generated test_paths.cpp, not in -D options, so that the test sources'
// compile commands hold no absolute path other than those ccache's base_dir makes relative (setup.sh, .ci/run): a
// clone in another folder then reuses their cached objects.

namespace organbem::testing_support::paths {
extern const char* const source_dir;  ///< The source tree (PROJECT_SOURCE_DIR).
extern const char* const shared_dir;  ///< The shared folder beside it (meshes used when present).
extern const char* const cli;         ///< The organbem executable of this build.
}  // namespace organbem::testing_support::paths

#define ORGANBEM_SOURCE_DIR (::organbem::testing_support::paths::source_dir)
#define ORGANBEM_SHARED_DIR (::organbem::testing_support::paths::shared_dir)
#define ORGANBEM_CLI (::organbem::testing_support::paths::cli)
