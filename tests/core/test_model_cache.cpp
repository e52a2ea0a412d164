// The model cache (plugin/core/organ_model.cpp) under hostile conditions: concurrent writers, a path that cannot be
// written, corrupted header fields. A cache is an optimisation: failing to write it never fails the build.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <thread>
#include <vector>

#include "../test_support.hpp"
#include "organbem/error.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

class ModelCache : public testing_support::FolderTest {
 protected:
  /// Names of the entries of dir_ (sorted).
  std::vector<std::string> entries() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

  /// Overwrites `bytes` bytes at `offset` of `file`.
  static void poke(const fs::path& file, std::streamoff offset, const void* bytes, std::size_t size) {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(offset);
    f.write(static_cast<const char*>(bytes), static_cast<std::streamsize>(size));
  }

  const OrganModelSpec spec_ = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
};

// Header layout: magic 8, version 4, key 8, n 8, m 8, then rcond, assembly, factor, basis seconds (8 each).
constexpr std::streamoff kRcondOffset = 36;
constexpr std::streamoff kAssemblyOffset = 44;
constexpr std::streamoff kPayloadOffset = 68;

TEST_F(ModelCache, ConcurrentWritersOfOneFileAllSucceed) {
  // 820 KB per write: with one shared FILE.tmp (the old scheme) about 1 in 5 of these writes failed ("cannot rename:
  // No such file or directory") because another writer had already renamed the temporary away.
  const OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.3, ModelOptions{});
  const auto model = build_organ_model(spec);
  const fs::path file = dir_ / "shared.obemcache";
  std::vector<std::string> errors(4);
  std::vector<std::thread> writers;
  for (int w = 0; w < 4; ++w) {
    writers.emplace_back([&, w] {
      try {
        for (int i = 0; i < 10; ++i) save_organ_model(*model, file);
      } catch (const std::exception& e) {
        errors[w] = e.what();
      }
    });
  }
  for (std::thread& t : writers) t.join();
  for (const std::string& e : errors) EXPECT_EQ(e, "");
  EXPECT_EQ(entries(), std::vector<std::string>{"shared.obemcache"});  // no temporary left
  std::string why;
  EXPECT_NE(load_organ_model(spec, file, &why), nullptr) << why;  // one whole file, not a mix of writers
}

TEST_F(ModelCache, ConcurrentLoadOrBuildBothBuildAndWrite) {
  const fs::path file = dir_ / "race.obemcache";
  std::string notes[2];
  std::shared_ptr<const OrganModel> models[2];
  std::thread a([&] { models[0] = load_or_build_organ_model(spec_, file, &notes[0]); });
  std::thread b([&] { models[1] = load_or_build_organ_model(spec_, file, &notes[1]); });
  a.join();
  b.join();
  for (int i = 0; i < 2; ++i) {  // each either wrote the file or (started later) loaded the other's
    ASSERT_NE(models[i], nullptr);
    EXPECT_TRUE(notes[i] == "built (no cache file), cache written to " + file.string() ||
                notes[i] == "loaded from cache " + file.string())
        << notes[i];
  }
  EXPECT_EQ(entries(), std::vector<std::string>{"race.obemcache"});
}

TEST_F(ModelCache, ADirectoryAsCachePathIsAWarningAndLeavesNoTemporary) {
  const fs::path file = dir_ / "cache_dir";
  fs::create_directories(file);
  std::string note, warning;
  const auto model = load_or_build_organ_model(spec_, file, &note, &warning);
  ASSERT_NE(model, nullptr);
  EXPECT_FALSE(model->timings.from_cache);
  const std::string reason = file.string() +
                             ": cannot write the model cache: cannot move the temporary file into place (Is a "
                             "directory)";
  EXPECT_EQ(warning, reason);
  EXPECT_EQ(note, "built (the cache path is a directory), cache not written: " + reason);
  EXPECT_EQ(entries(), std::vector<std::string>{"cache_dir"});  // the temporary (written in full) was removed
  EXPECT_TRUE(fs::is_empty(file));
  EXPECT_THROW(save_organ_model(*model, file), Error);  // the direct call still reports it
  // The model is as good as one built without a cache.
  const StaticSolution s = solve_static_direct(*model, spec_.loads[0]);
  const StaticSolution r = solve_static_direct(*build_organ_model(spec_), spec_.loads[0]);
  EXPECT_TRUE((s.displacement.array() == r.displacement.array()).all());
}

TEST_F(ModelCache, AnUnwritableFolderIsAWarning) {
  // A regular file where the cache's folder should be (refused even to root, unlike permission bits).
  write("plain.txt", "not a folder\n");
  const fs::path file = dir_ / "plain.txt" / "model.obemcache";
  std::string note, warning;
  ASSERT_NE(load_or_build_organ_model(spec_, file, &note, &warning), nullptr);
  EXPECT_EQ(warning, file.string() +
                         ": cannot write the model cache: cannot create a temporary file next to it (Not a directory)");
  EXPECT_EQ(note, "built (no cache file), cache not written: " + warning);
  EXPECT_EQ(entries(), std::vector<std::string>{"plain.txt"});
}

TEST_F(ModelCache, CorruptHeaderFieldsAreRebuilt) {
  const fs::path file = dir_ / "header.obemcache";
  save_organ_model(*build_organ_model(spec_), file);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    std::streamoff offset;
    double value;
    const char* why;
  } cases[] = {
      {kRcondOffset, nan, "corrupt cache (header field rcond is nan, out of range)"},
      {kRcondOffset, 1e-10, "corrupt cache (header field rcond is 1e-10, out of range)"},  // below build's threshold
      {kRcondOffset, 2.0, "corrupt cache (header field rcond is 2, out of range)"},        // rcond <= 1 by definition
      {kAssemblyOffset, -1.0, "corrupt cache (header field assembly_seconds is -1, out of range)"},
      {kAssemblyOffset + 8, std::numeric_limits<double>::infinity(),
       "corrupt cache (header field factor_seconds is inf, out of range)"},
      {kAssemblyOffset + 16, 1e300, "corrupt cache (header field basis_seconds is 1e+300, out of range)"},
  };
  for (const Case& c : cases) {
    save_organ_model(*build_organ_model(spec_), file);
    poke(file, c.offset, &c.value, sizeof(double));
    std::string why;
    EXPECT_EQ(load_organ_model(spec_, file, &why), nullptr) << c.why;
    EXPECT_EQ(why, c.why);
    std::string note;
    const auto model = load_or_build_organ_model(spec_, file, &note);
    EXPECT_FALSE(model->timings.from_cache);
    EXPECT_EQ(note, std::string("built (") + c.why + "), cache written to " + file.string());
    EXPECT_NE(load_organ_model(spec_, file, &why), nullptr) << why;  // the rewritten file is good
  }
}

// FNV-1a 64 as the cache's checksum, to forge a file whose checksum matches a hostile payload.
std::uint64_t fnv1a(const std::vector<char>& bytes, std::size_t begin, std::size_t end) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = begin; i < end; ++i) {
    h ^= static_cast<unsigned char>(bytes[i]);
    h *= 1099511628211ull;
  }
  return h;
}

TEST_F(ModelCache, AForgedPayloadWithAValidChecksumIsStillRefused) {
  const auto model = build_organ_model(spec_);
  const fs::path file = dir_ / "forged.obemcache";
  const std::int64_t n = model->lu.lu.rows();
  const auto forge = [&](std::streamoff offset, const void* value, std::size_t size) {
    save_organ_model(*model, file);
    std::ifstream in(file, std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::memcpy(bytes.data() + offset, value, size);
    const std::uint64_t h = fnv1a(bytes, kPayloadOffset, bytes.size() - 8);
    std::memcpy(bytes.data() + bytes.size() - 8, &h, 8);
    std::ofstream(file, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  };
  std::string why;
  const int pivot = static_cast<int>(n) + 7;  // dgetrs would index out of the matrix
  forge(kPayloadOffset + static_cast<std::streamoff>(sizeof(double) * n * n), &pivot, sizeof(int));
  EXPECT_EQ(load_organ_model(spec_, file, &why), nullptr);
  EXPECT_EQ(why, "corrupt cache (pivot out of range)");
  const double inf = std::numeric_limits<double>::infinity();
  forge(kPayloadOffset + 8 * 5, &inf, sizeof(double));
  EXPECT_EQ(load_organ_model(spec_, file, &why), nullptr);
  EXPECT_EQ(why, "corrupt cache (NaN or infinity in the factors or the basis)");
}

}  // namespace
}  // namespace organbem

namespace organbem {
namespace {

// Derived facts live on the model (issue 13 §1), made once by the one skeleton builder on both paths: a built model and
// the same model read from its cache carry the same vertex areas, each a third of its triangles' areas, summing to the
// surface area of the 0.1 x 0.1 x 0.05 m box (0.04 m^2).
TEST(ModelDerivedFacts, VertexAreasAndReachableRegionAreOnTheModelAndTheSameFromTheCache) {
  const OrganModelSpec spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  const auto built = build_organ_model(spec);
  ASSERT_EQ(built->vertex_areas.size(), spec.mesh.vertices.rows());
  EXPECT_NEAR(built->vertex_areas.sum(), 2 * (0.1 * 0.1) + 4 * (0.1 * 0.05), 1e-15);
  EXPECT_TRUE((built->vertex_areas.array() > 0).all());
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "organbem_vertex_areas.cache";
  save_organ_model(*built, file);
  std::string why;
  const auto cached = load_organ_model(spec, file, &why);
  std::filesystem::remove(file);
  ASSERT_TRUE(cached) << why;
  EXPECT_EQ(cached->vertex_areas, built->vertex_areas);
  EXPECT_EQ(cached->layout.free_index, built->layout.free_index);

  // The reachable region too: the triangles with a loadable corner, their vertices and the rest, a partition.
  const ReachableRegion& r = built->reachable;
  ASSERT_EQ(r.triangles.size(), static_cast<size_t>(spec.mesh.triangles.rows()));
  std::vector<int> in(spec.mesh.vertices.rows(), 0);
  for (Eigen::Index f = 0; f < spec.mesh.triangles.rows(); ++f) {
    bool loadable = false;
    for (int k = 0; k < 3; ++k) loadable |= vertex_loadable(*built, spec.mesh.triangles(f, k));
    EXPECT_EQ(r.triangles[f] != 0, loadable) << "triangle " << f;
    if (loadable)
      for (int k = 0; k < 3; ++k) in[spec.mesh.triangles(f, k)] = 1;
  }
  for (int v : r.vertices) EXPECT_EQ(in[v], 1) << v;
  for (int v : r.far_vertices) EXPECT_EQ(in[v], 0) << v;
  EXPECT_EQ(r.vertices.size() + r.far_vertices.size(), in.size());
  EXPECT_FALSE(r.vertices.empty());
  EXPECT_FALSE(r.far_vertices.empty());  // the patch does not reach the whole box
  EXPECT_EQ(cached->reachable.triangles, r.triangles);
  EXPECT_EQ(cached->reachable.vertices, r.vertices);
  EXPECT_EQ(cached->reachable.rows, r.rows);
  EXPECT_EQ(cached->reachable.far_rows, r.far_rows);
}

}  // namespace
}  // namespace organbem
