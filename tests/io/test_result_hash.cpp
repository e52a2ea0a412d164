// Determinism hash of static results (plugin/io/result_io.cpp): the summary's "hash" must not depend on threads.
#include <gtest/gtest.h>

#include "organbem/result_io.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

TEST(ResultHash, IdenticalForAnyThreadCountAndSensitiveToTheResult) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  spec.options.threads = 1;
  const StaticSolution one = solve_static_direct(*build_organ_model(spec), spec.loads[0]);
  spec.options.threads = 2;
  const StaticSolution two = solve_static_direct(*build_organ_model(spec), spec.loads[0]);
  EXPECT_EQ(solution_hash(one), solution_hash(two));
  EXPECT_EQ(solution_hash(one).size(), 16u);
  StaticSolution changed = one;
  changed.displacement(3, 1) = std::nextafter(changed.displacement(3, 1), 1.0);
  EXPECT_NE(solution_hash(changed), solution_hash(one));
}

}  // namespace
}  // namespace organbem
