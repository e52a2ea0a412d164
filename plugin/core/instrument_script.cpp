/// @file Keyframe interpolation of scripted instruments.
#include "organbem/instrument_script.hpp"

#include <cmath>
#include <cstdio>

#include "organbem/detail/range_error.hpp"

namespace organbem {
namespace {

std::string at(const std::string& field, std::size_t i) { return field + "[" + std::to_string(i) + "]"; }

/// Index of the last key with a value (selected by `has`) at or before t, and the first after it; -1 if none.
template <typename Has>
void bracket(const std::vector<ScriptKey>& keys, double t, Has has, int& before, int& after) {
  before = -1;
  after = -1;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    if (!has(keys[i])) continue;
    if (keys[i].t <= t) {
      before = static_cast<int>(i);
    } else {
      after = static_cast<int>(i);
      break;
    }
  }
}

// The value of `member` at t: blended between the keys before and after t that carry one, held outside them, `none`
// when no key carries one.
template <class T, class Blend>
T interpolate_keys(const std::vector<ScriptKey>& keys, double t, std::optional<T> ScriptKey::*member, const T& none,
                   Blend blend) {
  int a = -1, b = -1;
  bracket(keys, t, [member](const ScriptKey& k) { return (k.*member).has_value(); }, a, b);
  if (a < 0 && b < 0) return none;
  if (a < 0) return *(keys[b].*member);
  if (b < 0) return *(keys[a].*member);
  const double s = (t - keys[a].t) / (keys[b].t - keys[a].t);
  return blend(*(keys[a].*member), *(keys[b].*member), s);
}

Eigen::Vector3d lerp(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double s) { return (1.0 - s) * a + s * b; }

}  // namespace

const char* script_event_name(ScriptEventKind kind) {
  return kind == ScriptEventKind::kGrasp ? "grasp" : "release";
}

InstrumentScript::InstrumentScript(std::vector<ScriptKey> keys, const std::string& field) : keys_(std::move(keys)) {
  // A broken rule is a RangeError "FIELD: RULE"; the scene parser reports the same rule at the key's line and column.
  const auto refuse = [](const std::string& name, const std::string& rule) {
    throw RangeError(name, rule, name + ": " + rule);
  };
  if (keys_.empty()) throw Error(field + ": a script needs at least one key");
  bool any_position = false;
  for (std::size_t i = 0; i < keys_.size(); ++i) {
    ScriptKey& k = keys_[i];
    if (!std::isfinite(k.t)) throw Error(at(field, i) + ".t: must be a finite time");
    if (i > 0 && !(k.t > keys_[i - 1].t)) {
      char previous[32];
      std::snprintf(previous, sizeof previous, "%g", keys_[i - 1].t);
      refuse(at(field, i) + ".t", "times must be strictly increasing (" + at(field, i - 1) + ".t is " + previous + ")");
    }
    if (k.position) {
      if (!k.position->allFinite()) throw Error(at(field, i) + ".position: must be finite");
      any_position = true;
    }
    if (k.force && !k.force->allFinite()) throw Error(at(field, i) + ".force: must be finite");
    if (k.orientation) {
      const double n = k.orientation->coeffs().norm();
      if (!std::isfinite(n) || !(n > 0.0)) refuse(at(field, i) + ".orientation", "must be a non-zero quaternion");
      k.orientation->normalize();
    }
  }
  if (!any_position) refuse(field, "no key gives a position");
}

Eigen::Vector3d InstrumentScript::position(double t) const {
  return interpolate_keys(keys_, t, &ScriptKey::position, Eigen::Vector3d(Eigen::Vector3d::Zero()), lerp);
}

Eigen::Quaterniond InstrumentScript::orientation(double t) const {
  return interpolate_keys(keys_, t, &ScriptKey::orientation, Eigen::Quaterniond::Identity(),
                          [](const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double s) {
                            return Eigen::Quaterniond(a.slerp(s, b).normalized());
                          });
}

Pose InstrumentScript::pose(double t) const { return make_pose(position(t), orientation(t)); }

Eigen::Vector3d InstrumentScript::force(double t) const {
  return interpolate_keys(keys_, t, &ScriptKey::force, Eigen::Vector3d(Eigen::Vector3d::Zero()), lerp);
}

std::vector<ScriptEvent> InstrumentScript::events_between(double t0, double t1) const {
  std::vector<ScriptEvent> out;
  for (const ScriptKey& k : keys_) {
    if (k.event && k.t > t0 && k.t <= t1) out.push_back({k.t, *k.event});
  }
  return out;
}

bool InstrumentScript::grasping(double t) const {
  bool grasp = false;
  for (const ScriptKey& k : keys_) {
    if (k.t > t) break;
    if (k.event) grasp = *k.event == ScriptEventKind::kGrasp;
  }
  return grasp;
}

double InstrumentScript::end_time() const { return keys_.empty() ? 0.0 : keys_.back().t; }

}  // namespace organbem
