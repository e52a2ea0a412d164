// Precompute progress (include/organbem/progress.hpp, plugin/core/progress_report.hpp): the callback in ModelOptions
// sees every phase from 0 to 100 % in order, never going back, and changes neither the model nor its cache key.
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "../../plugin/core/progress_report.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

// Every report, copied (phase and unit are only valid during the call).
struct Seen {
  std::string phase, unit;
  double done, total, seconds;
  bool estimated;
};

ProgressCallback recorder(std::vector<Seen>& seen) {
  return [&seen](const Progress& p) {
    seen.push_back({p.phase, p.unit, p.done, p.total, p.seconds, p.estimated});
  };
}

// The phases in the order first seen; each one's reports start at 0, never decrease, end at its total and come
// together (one phase after another).
std::vector<std::string> check_phases(const std::vector<Seen>& seen) {
  std::vector<std::string> phases;
  for (size_t i = 0; i < seen.size(); ++i) {
    const Seen& s = seen[i];
    EXPECT_GT(s.total, 0.0) << s.phase;
    EXPECT_LE(s.done, s.total) << s.phase;
    EXPECT_GE(s.seconds, 0.0) << s.phase;
    if (phases.empty() || phases.back() != s.phase) {
      for (const std::string& p : phases) EXPECT_NE(p, s.phase) << "phase " << s.phase << " came back";
      phases.push_back(s.phase);
      EXPECT_EQ(s.done, 0.0) << s.phase;
      if (i > 0) EXPECT_EQ(seen[i - 1].done, seen[i - 1].total) << seen[i - 1].phase << " did not end at 100 %";
    } else {
      EXPECT_GE(s.done, seen[i - 1].done) << s.phase;
      EXPECT_EQ(s.total, seen[i - 1].total) << s.phase;
      EXPECT_GE(s.seconds, seen[i - 1].seconds) << s.phase;
    }
  }
  if (!seen.empty()) EXPECT_EQ(seen.back().done, seen.back().total) << seen.back().phase;
  return phases;
}

// A box (100 x 100 x 50 mm, 258 vertices) with its top face loadable (243 basis columns).
OrganModelSpec box_spec(int nx, int nz) { return top_loadable_box_spec({0.1, 0.1, 0.05}, {nx, nx, nz}, 1.0e4, 0.45); }

TEST(Progress, DenseBuildReportsEachPhaseToItsEndAndBuildsTheSameModel) {
  OrganModelSpec spec = box_spec(8, 4);
  const auto plain = build_organ_model(spec);
  std::vector<Seen> seen;
  spec.options.progress = recorder(seen);
  const auto watched = build_organ_model(spec);
  EXPECT_EQ(check_phases(seen), (std::vector<std::string>{"assembly", "factorisation", "basis"}));
  EXPECT_EQ(seen.front().total, double(plain->layout.points.size()));
  EXPECT_EQ(seen.front().unit, "rows");
  EXPECT_EQ(seen.back().total, double(plain->basis.column_count()));
  for (const Seen& s : seen) EXPECT_EQ(s.estimated, s.phase != "assembly");
  // Bit for bit the same model, key and all; the built model keeps no callback.
  EXPECT_EQ(watched->key, plain->key);
  EXPECT_EQ(organ_model_key(spec), plain->key);
  EXPECT_TRUE(watched->lu.lu == plain->lu.lu);
  EXPECT_TRUE(watched->basis.columns == plain->basis.columns);
  EXPECT_TRUE(watched->basis.prescribed_response == plain->basis.prescribed_response);
  EXPECT_FALSE(watched->spec.options.progress);
  // A callback that throws is dropped: the build goes on and gives the same model.
  int calls = 0;
  spec.options.progress = [&calls](const Progress&) {
    ++calls;
    throw std::runtime_error("printer broke");
  };
  const auto after_throw = build_organ_model(spec);
  EXPECT_EQ(calls, 1);
  EXPECT_TRUE(after_throw->basis.columns == plain->basis.columns);
}

TEST(Progress, CompressedBuildReportsItsPhases) {
  OrganModelSpec spec = box_spec(4, 2);
  spec.options.solver = BemSolver::compressed;
  const auto plain = build_organ_model(spec);
  std::vector<Seen> seen;
  spec.options.progress = recorder(seen);
  const auto watched = build_organ_model(spec);
  EXPECT_EQ(check_phases(seen), (std::vector<std::string>{"compression", "right-hand sides", "basis"}));
  EXPECT_EQ(watched->key, plain->key);
  // GMRES with threads is not bit-reproducible from one build to the next (about 5e-15 apart), with or without progress.
  EXPECT_LE((watched->basis.columns - plain->basis.columns).cwiseAbs().maxCoeff(),
            1e-12 * plain->basis.columns.cwiseAbs().maxCoeff());
}

// The factorisation's estimate: a helper thread reports elapsed time x rate, held below 99 % until the phase ends.
TEST(Progress, EstimatedPhaseAdvancesWithTimeAndStopsShortOfTheEnd) {
  std::vector<Seen> seen;
  const ProgressCallback cb = recorder(seen);
  {
    detail::PhaseProgress phase(&cb, "factorisation", 1.0, "GFLOP", true);
    phase.estimate_with_rate(2.0);  // would be done after 0.5 s
    std::this_thread::sleep_for(std::chrono::milliseconds(900));
    phase.finish();
  }
  ASSERT_GE(seen.size(), 3u);  // 0, at least one estimate (every 0.2 s), the end
  check_phases(seen);
  for (size_t i = 1; i + 1 < seen.size(); ++i) EXPECT_LE(seen[i].done, 0.99);
  EXPECT_GT(seen[seen.size() - 2].done, 0.5);
  // Without a callback nothing runs and nothing is reported.
  detail::PhaseProgress none(nullptr, "assembly", 10.0, "rows");
  EXPECT_FALSE(none.active());
  none.update(5.0);
  none.finish();
}

}  // namespace
}  // namespace organbem
