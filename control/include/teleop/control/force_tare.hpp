#pragma once
// The force sensor's tare: the mean reading over a standstill window becomes the offset that is
// subtracted from every later reading. A tare is refused, and the offset kept, when the slave
// moves during the window (|v| above max_velocity on any joint, at any sample: a moving slave
// pushes on its sensor with its own inertia and friction, which is not an offset), when the mean
// is larger than max_offset on any axis (more than a drift: a load or contact the tare must not
// hide), or when the sensor's sample is missing during the window.
//
// Why it is safe for the books: the interaction force enters the slave's energy balance, which
// trusts it within BalanceSettings::force_error. After a tare the configured zero and the tare's
// disagree by the offset removed (<= max_offset); the cycle adds |offset| to that error
// (docs/design.md "Force-sensor tare").
//
// Pure and real-time: begin() and sample() are noexcept and allocate nothing.
#include <array>
#include <cstdint>
#include <string>

#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

struct TareSettings {
  double max_offset = 0.0;     // N or N·m, per axis; 0: tares are off (every request refused)
  int window_samples = 200;    // control periods averaged
  double max_velocity = 0.01;  // m/s or rad/s: the slave's standstill bound during the window
  bool at_start = true;        // the start of operation tares (with tares on)
  // An engage from disengaged (teleopctl engage, the dead-man input pressed) tares first, the
  // slave held, and aligns when the window ends (applied or refused): the moment a station starts
  // tracking is the one at which the sensor's zero matters (with tares on).
  bool at_engage = true;

  [[nodiscard]] bool enabled() const noexcept { return max_offset > 0.0; }
  void validate(const std::string& where) const;  // throws ParameterError
  bool operator==(const TareSettings&) const = default;
};

enum class TareOutcome : std::uint8_t {
  none,            // no tare has run
  measuring,       // a window is under way
  applied,         // the new offset is subtracted
  refused_off,     // no max_offset configured: tares are off
  refused_motion,  // the slave moved: `joint`, its velocity `value`, the bound `limit`
  refused_offset,  // the mean on `joint` was `value`, beyond `limit` (max_offset)
  refused_sensor,  // the sensor's sample was missing in the window
  refused_state,   // not operating (starting, stopped): no standstill to trust
};

struct TareResult {
  TareOutcome outcome = TareOutcome::none;
  int joint = -1;
  double value = 0.0;
  double limit = 0.0;
  std::array<double, kMaxJoints> offset{};  // in effect after this tare (the old one if refused)
  std::uint32_t sequence = 0;               // tares finished so far (applied or refused)
};

// "applied: offset 0.3 N", "refused: the slave moved (joint 0 at 0.12 m/s, standstill is below
// 0.01)". Not real-time: allocates.
[[nodiscard]] std::string describe_tare(const TareResult& result, int joints);

class ForceTare {
 public:
  ForceTare(int axes, const TareSettings& settings);  // validates (throws ParameterError)

  // Real-time. Starts a window (one under way starts over); refused at once when tares are off.
  void begin() noexcept;
  // Real-time. A refusal that needs no window (refused_state): finished now, offset kept.
  void refuse(TareOutcome why) noexcept;
  // Real-time, once per control period while a window runs (ignored otherwise): the reading as
  // the sensor gives it (before this tare's offset), the slave's velocity, and whether the
  // sensor's sample is fresh this period.
  void sample(const JointVector& reading, const JointVector& slave_velocity, bool fresh) noexcept;
  // The force the controller gets: the reading minus the offset in effect (real-time).
  void apply(const JointVector& reading, JointVector& out) const noexcept;

  [[nodiscard]] bool measuring() const noexcept { return count_ >= 0; }
  [[nodiscard]] const JointVector& offset() const noexcept { return offset_; }
  [[nodiscard]] const TareResult& result() const noexcept { return result_; }
  [[nodiscard]] const TareSettings& settings() const noexcept { return settings_; }

 private:
  void finish(TareOutcome outcome, int joint, double value, double limit) noexcept;

  int axes_;
  TareSettings settings_;
  JointVector offset_;
  JointVector sum_;
  int count_ = -1;  // samples in the window so far; -1: none under way
  TareResult result_;
};

}  // namespace teleop::control
