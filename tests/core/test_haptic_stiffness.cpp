// haptic_stiffness (include/organbem/haptic_probe.hpp): the 6 x 6 tangent of haptic_force at the snapshot's pose, the
// stiffness the implicit coupling of a dynamic tool free in rotation uses. Checked against central differences of
// haptic_force itself on a snapshot with a stick, a frictionless and a Coulomb contact (all active, inside the cone),
// and for the turning of the contact arms alone (no traction change): d(arm x f)/dtheta = [f]x [arm]x.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

#include "organbem/haptic_probe.hpp"

namespace organbem {
namespace {

Eigen::Matrix<double, 3, 6> pattern(double seed) {
  Eigen::Matrix<double, 3, 6> d;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 6; ++j) d(i, j) = std::sin(seed + 1.3 * i + 0.7 * j);
  return d;
}

HapticSnapshot three_contact_snapshot() {
  HapticSnapshot s;
  s.pose = Pose::Identity();
  s.pose.translation() = Eigen::Vector3d(0.01, -0.02, 0.05);
  s.pose.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  HapticContact stick;
  stick.stick = true;
  stick.point = s.pose.translation() + Eigen::Vector3d(0.02, 0.01, -0.03);
  stick.weight = 2e-5;
  stick.traction = Eigen::Vector3d(100, -50, 800);
  stick.dtraction = 1e5 * pattern(0.1);
  HapticContact frictionless;
  frictionless.normal = Eigen::Vector3d(0.1, 0.2, 1.0).normalized();
  frictionless.point = s.pose.translation() + Eigen::Vector3d(-0.02, 0.015, -0.03);
  frictionless.weight = 3e-5;
  frictionless.traction = 600 * frictionless.normal;
  frictionless.dtraction = frictionless.normal * (1e5 * pattern(0.5)).row(0);
  HapticContact coulomb;
  coulomb.mu = 0.5;
  coulomb.normal = Eigen::Vector3d(0, 0, 1);
  coulomb.point = s.pose.translation() + Eigen::Vector3d(0.0, -0.025, -0.03);
  coulomb.weight = 2.5e-5;
  coulomb.traction = Eigen::Vector3d(60, 40, 700);  // |t_t| = 72 < mu p = 350: inside the cone
  coulomb.dtraction = 1e5 * pattern(0.9);
  s.contacts = {stick, frictionless, coulomb};
  return s;
}

// [F; T] of haptic_force at the snapshot pose moved by the twist q = [dy; dtheta] (dtheta world, about the centre).
Eigen::Matrix<double, 6, 1> wrench(const HapticSnapshot& s, const Eigen::Matrix<double, 6, 1>& q) {
  Pose p = s.pose;
  p.translation() += q.head<3>();
  const double a = q.tail<3>().norm();
  if (a > 0) p.linear() = Eigen::AngleAxisd(a, q.tail<3>() / a).toRotationMatrix() * s.pose.linear();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  const Eigen::Vector3d f = haptic_force(s, p, &t);
  Eigen::Matrix<double, 6, 1> w;
  w << f, t;
  return w;
}

Eigen::Matrix<double, 6, 6> central_differences(const HapticSnapshot& s) {
  Eigen::Matrix<double, 6, 6> k;
  for (int j = 0; j < 6; ++j) {
    const double h = j < 3 ? 1e-7 : 1e-6;  // m, rad: the contacts stay active and inside their cones
    Eigen::Matrix<double, 6, 1> q = Eigen::Matrix<double, 6, 1>::Zero();
    q[j] = h;
    k.col(j) = -(wrench(s, q) - wrench(s, -q)) / (2 * h);
  }
  return k;
}

TEST(HapticStiffness, IsTheTangentOfHapticForceWithTheArmsTurning) {
  const HapticSnapshot s = three_contact_snapshot();
  const Eigen::Matrix<double, 6, 6> k = haptic_stiffness(s), fd = central_differences(s);
  EXPECT_LE((k - fd).norm(), 1e-6 * fd.norm()) << "analytic\n" << k << "\ncentral differences\n" << fd;
}

TEST(HapticStiffness, ArmsTurningAloneGiveTheGeometricTerm) {
  HapticSnapshot s = three_contact_snapshot();
  for (HapticContact& c : s.contacts) c.dtraction.setZero();
  const Eigen::Matrix<double, 6, 6> k = haptic_stiffness(s), fd = central_differences(s);
  EXPECT_EQ(k.leftCols<3>(), (Eigen::Matrix<double, 6, 3>::Zero()));
  EXPECT_EQ(k.topRows<3>(), (Eigen::Matrix<double, 3, 6>::Zero()));
  EXPECT_GT((k.bottomRightCorner<3, 3>().norm()), 0.0);
  EXPECT_LE((k - fd).norm(), 1e-6 * fd.norm()) << "analytic\n" << k << "\ncentral differences\n" << fd;
}

TEST(HapticStiffness, EmptySnapshotHasNoStiffness) {
  EXPECT_EQ(haptic_stiffness(HapticSnapshot{}), (Eigen::Matrix<double, 6, 6>::Zero()));
}

}  // namespace
}  // namespace organbem
