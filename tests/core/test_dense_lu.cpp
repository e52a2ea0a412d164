// Dense LU (plugin/core/dense_lu.cpp): the non-throwing variants used inside the step loop give the throwing ones'
// answers, and a status where those throw.
#include <gtest/gtest.h>

#include <string>

#include <Eigen/Core>

#include "organbem/detail/dense_lu.hpp"
#include "organbem/error.hpp"

namespace organbem {
namespace {

TEST(DenseLu, TryVariantsMatchTheThrowingOnesAndReportFailures) {
  Eigen::MatrixXd a(3, 3);
  a << 4, 1, 0, 1, 3, 1, 0, 1, 2;
  const Eigen::MatrixXd b = Eigen::MatrixXd::Identity(3, 2);
  DenseLu f = dense_lu_factor(Eigen::MatrixXd(a));
  DenseLu g;
  ASSERT_EQ(dense_lu_try_factor(Eigen::MatrixXd(a), g), LuStatus::kOk);
  EXPECT_EQ(f.rcond, g.rcond);
  Eigen::MatrixXd x = b, y = b;
  dense_lu_solve(f, x);
  ASSERT_EQ(dense_lu_try_solve(g, y), LuStatus::kOk);
  EXPECT_TRUE((x.array() == y.array()).all());
  EXPECT_LE((a * y - b).norm(), 1e-14);  // A X = B

  Eigen::MatrixXd singular(2, 2);
  singular << 1, 2, 2, 4;
  EXPECT_EQ(dense_lu_try_factor(Eigen::MatrixXd(singular), g), LuStatus::kSingular);
  try {
    dense_lu_factor(Eigen::MatrixXd(singular));
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "dense_lu_factor: the system matrix is exactly singular (zero pivot in column 2)");
  }
  EXPECT_EQ(dense_lu_try_factor(Eigen::MatrixXd(2, 3), g), LuStatus::kNotSquare);
  Eigen::MatrixXd wrong(4, 1);
  EXPECT_EQ(dense_lu_try_solve(f, wrong), LuStatus::kSizeMismatch);
}

}  // namespace
}  // namespace organbem
