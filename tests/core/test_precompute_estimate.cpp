// The precompute estimate (include/organbem/precompute_estimate.hpp): its sizes are the model's, its memory the
// build's n^2 + 2 n c doubles, and a build that would not fit is refused with a message saying what to do.
#include <gtest/gtest.h>

#include "organbem/detail/verification.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/precompute_estimate.hpp"

namespace organbem {
namespace {

TEST(PrecomputeEstimate, MemoryIsTheSystemAndTwoCopiesOfTheBasis) {
  const PrecomputeEstimate e = estimate_precompute(3000, 600, 2);
  EXPECT_EQ(e.unknowns, 3000);
  EXPECT_EQ(e.columns, 600);
  EXPECT_DOUBLE_EQ(e.bytes, 8.0 * (3000.0 * 3000.0 + 2.0 * 3000.0 * 600.0));
  EXPECT_GT(e.gflops, 0.0);
  // LU 2/3 n^3 + basis 2 n^2 c at the measured rate, plus the assembly: more than the flops alone.
  EXPECT_GT(e.seconds, ((2.0 / 3.0) * 2.7e10 + 2.0 * 9e6 * 600) / (e.gflops * 1e9));
}

TEST(PrecomputeEstimate, TooLargeABuildIsRefusedWithWhatToDo) {
  const PrecomputeEstimate e = estimate_precompute(30000, 3000, 2);
  EXPECT_EQ(precompute_memory_error(e, 1e9),
            "the dense precompute needs about 8.64 GB (30000 unknowns, 3000 basis columns) but this machine has 1 GB "
            "available; prepare a coarser mesh (organ.mesh.remesh: {target_vertices: 3333} or fewer), a smaller "
            "loadable region or bem.solver: compressed");
  EXPECT_EQ(precompute_memory_error(e, 1e11), "");
  EXPECT_EQ(precompute_memory_error(e, 0.0), "");  // unknown: not refused
  EXPECT_GT(available_memory_bytes(), 0.0);
}

TEST(PrecomputeEstimate, OrganModelEstimateHasTheBuiltModelsSizes) {
  ModelOptions o;
  o.threads = 2;
  const OrganModelSpec spec = box_patch_spec(4, 1e4, 0.45, o);
  const PrecomputeEstimate e = estimate_organ_model(spec);
  const auto model = build_organ_model(spec);
  EXPECT_EQ(e.unknowns, model->layout.size());
  EXPECT_EQ(e.columns, model->basis.column_count());
}

}  // namespace
}  // namespace organbem
