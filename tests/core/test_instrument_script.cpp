// Instrument scripts: linear position, slerp orientation, hold before / after the keys, grasp / release events.
#include <gtest/gtest.h>

#include <cmath>

#include "organbem/error.hpp"
#include "organbem/instrument_script.hpp"

namespace organbem {
namespace {

ScriptKey key(double t, std::optional<Eigen::Vector3d> p, std::optional<Eigen::Quaterniond> q = std::nullopt,
              std::optional<ScriptEventKind> e = std::nullopt) {
  ScriptKey k;
  k.t = t;
  k.position = p;
  k.orientation = q;
  k.event = e;
  return k;
}

TEST(InstrumentScript, LinearPositionAndHold) {
  const InstrumentScript s({key(0.0, Eigen::Vector3d(0, 0, 0.04)), key(1.0, Eigen::Vector3d(0, 0, 0.02)),
                            key(2.0, Eigen::Vector3d(0.01, 0, 0.02))});
  EXPECT_NEAR((s.position(-1.0) - Eigen::Vector3d(0, 0, 0.04)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((s.position(0.25) - Eigen::Vector3d(0, 0, 0.035)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((s.position(1.0) - Eigen::Vector3d(0, 0, 0.02)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((s.position(1.5) - Eigen::Vector3d(0.005, 0, 0.02)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((s.position(7.0) - Eigen::Vector3d(0.01, 0, 0.02)).norm(), 0.0, 1e-15);  // hold after the last key
  EXPECT_DOUBLE_EQ(s.end_time(), 2.0);
  EXPECT_TRUE(s.orientation(0.5).isApprox(Eigen::Quaterniond::Identity()));
}

TEST(InstrumentScript, SlerpOrientation) {
  const Eigen::Quaterniond q0 = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond q1(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  // Not normalised on input: the script normalises.
  const Eigen::Quaterniond q1_scaled(2 * q1.w(), 2 * q1.x(), 2 * q1.y(), 2 * q1.z());
  const InstrumentScript s({key(0.0, Eigen::Vector3d::Zero(), q0), key(1.0, std::nullopt, q1_scaled),
                            key(2.0, Eigen::Vector3d(1, 0, 0))});
  const Eigen::Quaterniond mid = s.orientation(0.5);
  EXPECT_NEAR(mid.norm(), 1.0, 1e-14);
  EXPECT_NEAR(Eigen::AngleAxisd(mid).angle(), M_PI / 4, 1e-12);
  EXPECT_NEAR(std::abs(Eigen::AngleAxisd(mid).axis().z()), 1.0, 1e-12);
  EXPECT_TRUE(s.orientation(1.5).isApprox(q1));  // hold after the last orientation key
  // Position interpolates only between keys with a position: t = 1 lies half way between 0 and 2.
  EXPECT_NEAR((s.position(1.0) - Eigen::Vector3d(0.5, 0, 0)).norm(), 0.0, 1e-15);
  const Pose pose = s.pose(1.0);
  EXPECT_NEAR((pose * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(0.5, 1, 0)).norm(), 0.0, 1e-12);
  // Shortest arc: q and -q are the same rotation.
  const Eigen::Quaterniond minus_q1(-q1.w(), -q1.x(), -q1.y(), -q1.z());
  const InstrumentScript t({key(0.0, Eigen::Vector3d::Zero(), q0), key(1.0, std::nullopt, minus_q1)});
  EXPECT_NEAR(Eigen::AngleAxisd(t.orientation(0.5)).angle(), M_PI / 4, 1e-12);
}

TEST(InstrumentScript, Events) {
  const InstrumentScript s({key(0.0, Eigen::Vector3d::Zero()), key(1.0, std::nullopt, std::nullopt, ScriptEventKind::kGrasp),
                            key(2.0, Eigen::Vector3d(0, 0, 1)),
                            key(3.0, std::nullopt, std::nullopt, ScriptEventKind::kRelease)});
  EXPECT_FALSE(s.grasping(0.5));
  EXPECT_TRUE(s.grasping(1.0));
  EXPECT_TRUE(s.grasping(2.9));
  EXPECT_FALSE(s.grasping(3.0));
  const auto e = s.events_between(0.5, 3.0);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[0].kind, ScriptEventKind::kGrasp);
  EXPECT_DOUBLE_EQ(e[0].t, 1.0);
  EXPECT_EQ(e[1].kind, ScriptEventKind::kRelease);
  EXPECT_TRUE(s.events_between(1.0, 2.5).empty());  // (t0, t1]: the grasp at 1.0 is not repeated
  EXPECT_STREQ(script_event_name(ScriptEventKind::kGrasp), "grasp");
  EXPECT_STREQ(script_event_name(ScriptEventKind::kRelease), "release");
}

TEST(InstrumentScript, Validation) {
  EXPECT_THROW(InstrumentScript(std::vector<ScriptKey>{}), Error);
  EXPECT_THROW(InstrumentScript({key(0.0, std::nullopt, Eigen::Quaterniond::Identity())}), Error);
  try {
    InstrumentScript({key(0.0, Eigen::Vector3d::Zero()), key(0.0, Eigen::Vector3d::Zero())}, "instruments[0].script");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("instruments[0].script[1].t: times must be strictly increasing", 0), 0u)
        << e.what();
  }
  EXPECT_THROW(InstrumentScript({key(0.0, Eigen::Vector3d::Zero(), Eigen::Quaterniond(0, 0, 0, 0))}), Error);
  const InstrumentScript empty;
  EXPECT_TRUE(empty.position(1.0).isZero());
}

}  // namespace
}  // namespace organbem
