#pragma once
/// @file Scripted (kinematic) instrument motion: keyframes of position, orientation and grasp / release events.
///
/// Interpolation between the keys that carry a value: linear in position, slerp (shortest arc) in orientation.
/// Before the first key the first value holds, after the last key the last value holds. A script without any
/// orientation key keeps the identity orientation. Quaternions are w, x, y, z and normalised on construction.
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "organbem/tool_shape.hpp"

namespace organbem {

/// A script event.
enum class ScriptEventKind {
  kGrasp,    ///< Tissue inside the jaws attaches to the tool.
  kRelease,  ///< Attached tissue is let go.
};

/// "grasp" or "release".
const char* script_event_name(ScriptEventKind kind);

/// One keyframe: a time and any of position, orientation, event.
struct ScriptKey {
  double t = 0.0;                                ///< Time (s); keys must be strictly increasing.
  std::optional<Eigen::Vector3d> position;       ///< Tool origin in the world (m).
  std::optional<Eigen::Quaterniond> orientation; ///< Tool frame -> world rotation (w, x, y, z).
  std::optional<ScriptEventKind> event;          ///< Event at t.
  std::optional<Eigen::Vector3d> force;          ///< External force on a dynamic instrument (N, world; the hand).
};

/// An event at a time.
struct ScriptEvent {
  double t = 0.0;
  ScriptEventKind kind = ScriptEventKind::kGrasp;
};

/// A validated keyframe script.
class InstrumentScript {
 public:
  /// An empty script: the identity pose at the origin for all times.
  InstrumentScript() = default;
  /// Validates the keys: times finite and strictly increasing, at least one position, finite values (forces too),
  /// non-zero quaternions. Throws Error "FIELD[i].t: ..." etc. with `field` as prefix (e.g. "instruments[0].script").
  explicit InstrumentScript(std::vector<ScriptKey> keys, const std::string& field = "script");

  Eigen::Vector3d position(double t) const;       ///< Interpolated position (m).
  Eigen::Quaterniond orientation(double t) const; ///< Interpolated orientation (unit).
  Pose pose(double t) const;                      ///< make_pose(position(t), orientation(t)).
  /// External force (N), linear between force keys, held outside them; zero when no key gives one.
  Eigen::Vector3d force(double t) const;
  /// Events with t0 < t <= t1, in order.
  std::vector<ScriptEvent> events_between(double t0, double t1) const;
  /// True if the last grasp / release event at or before t is a grasp.
  bool grasping(double t) const;
  /// Time of the last key (0 for an empty script).
  double end_time() const;
  const std::vector<ScriptKey>& keys() const { return keys_; }

 private:
  std::vector<ScriptKey> keys_;
};

}  // namespace organbem
