#pragma once
// `teleopd calibrate`: the controller that drives one axis through the two phases of a friction
// and noise calibration, in place of the teleoperation controller (issue 11).
//   phase 1, standstill: zero torque (or a gentle position hold, `hold`) for `standstill_s`; the
//            encoder noise sigma is tracked online, for the velocity list and the margins.
//   phase 2, friction:   closed-loop constant-velocity segments in both directions inside
//            `travel`. A segment is one (velocity level, direction); at high velocity it is made of
//            several passes between the reversal points. A PD loop tracks a position ramp, so in
//            steady state the mean torque is the friction at that velocity (the tracking error is
//            constant: no mass term).
// Safety: leaving `travel`, a filtered velocity above `max_velocity` or a torque reaching
// `max_torque` is a stop with its reason, torque zero from that step on.
//
// step() is real-time: noexcept, no allocation (the sample record is reserved at construction).
// The analysis of the record is calibration_fit.hpp, off the cycle.
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace teleop::control {

struct CalibrationSettings {
  static constexpr int kMaxLevels = 16;
  double standstill_s = 10.0;  // phase 1
  bool hold = false;           // phase 1 holds the start position (joints under gravity)
  double travel_min = 0.0;     // m or rad: the window the axis must stay in (required in the config)
  double travel_max = 0.0;
  double max_velocity = 0.0;   // m/s or rad/s: a stop above it; the default list tops at 0.8 of it
  double max_torque = 0.0;     // N or N·m: a stop when the command reaches it
  // Velocity levels (positive, increasing); level_count = 0: `levels` log-spaced from 10 sigma/s
  // (sigma from phase 1) up to 0.8 max_velocity.
  std::array<double, kMaxLevels> velocities{};
  int velocity_count = 0;
  int levels = 6;
  double segment_s = 5.5;      // time per level and direction (several passes at high velocity)
  double settle_s = 0.5;       // after each reversal's ramp, before samples count
  double acceleration = 5.0;   // m/s² (rad/s²) of the reference's ramps
  double stiffness = 50.0;     // the velocity loop's PD, N/m (N·m/rad)
  double damping = 5.0;        // N·s/m (N·m·s/rad), on a filtered velocity
  double velocity_cutoff_hz = 5.0;
  double contact_force = 0.05;  // |force sensor| above this: the sample is in contact (excluded)
  // The analysis fits the load's gravity term too (calibration_fit.hpp), not only its offset.
  bool gravity = false;

  // The `--quick` variant: shorter phases, fewer levels (wider bounds).
  double quick_standstill_s = 3.0;
  double quick_segment_s = 2.0;
  int quick_levels = 4;
  [[nodiscard]] CalibrationSettings quick() const;

  // Throws ParameterError naming `where` (e.g. "calibration") and the field.
  void validate(const std::string& where) const;
  bool operator==(const CalibrationSettings&) const = default;
};

enum class CalibrationPhase : std::uint8_t { standstill, friction, done, stopped };
enum class CalibrationStop : std::uint8_t { none, travel, velocity, torque, non_finite };
[[nodiscard]] std::string_view to_string(CalibrationPhase phase) noexcept;
[[nodiscard]] std::string_view to_string(CalibrationStop stop) noexcept;  // "left the travel window", ...

// What one step returns: the torque to command and the progress for the status line.
struct CalibrationStatus {
  double torque = 0.0;
  CalibrationPhase phase = CalibrationPhase::standstill;
  int segment = 0;   // 1-based in phase 2 (0 in phase 1)
  int segments = 0;  // planned segments (known once phase 1 is over; 2 per level)
  double time_left_s = 0.0;  // of the whole calibration, planned
  CalibrationStop stop = CalibrationStop::none;
  double stop_value = 0.0;   // the position, velocity or torque that stopped it
  [[nodiscard]] bool finished() const noexcept {
    return phase == CalibrationPhase::done || phase == CalibrationPhase::stopped;
  }
};

// One period as recorded for the analysis.
struct CalibrationSample {
  double time = 0.0;      // s since start
  double position = 0.0;  // measured
  double torque = 0.0;    // commanded in this step (acts from the next, as over CANopen)
  double force = 0.0;     // force sensor (0 without one)
  double reference_velocity = 0.0;
  // The drive's own velocity (velocity actual, use_drive_velocity), NaN when not reported: its
  // noise at standstill is measured (calibration_fit.hpp).
  double drive_velocity = std::numeric_limits<double>::quiet_NaN();
  std::int16_t segment = -1;  // -1 standstill, else the 0-based segment (2 level + (dir < 0))
  bool settled = false;   // counts for the analysis
  // The feedback missed this period: `position` is the last real one. The torque acted all the
  // same and counts for the segment's mean (leaving held periods out biases it: their stale
  // position makes the loop push harder, by about stiffness x v x T); the position does not.
  bool held = false;
};

// A planned segment: a level in one direction.
struct CalibrationSegmentPlan {
  double velocity = 0.0;  // signed, m/s
};

class CalibrationController {
 public:
  // Throws ParameterError for bad settings or period.
  CalibrationController(const CalibrationSettings& settings, double period_s);

  // Real-time. `position` measured this period, `force` from the force sensor (0 without),
  // `periods` control periods since the previous call (> 1 after an overrun). `held`: the
  // position is the last real one again (feedback missing): not differentiated, not recorded.
  // `drive_velocity`: the drive's own, NaN when it reports none.
  [[nodiscard]] CalibrationStatus step(double position, double force = 0.0, int periods = 1, bool held = false,
                                       double drive_velocity = std::numeric_limits<double>::quiet_NaN()) noexcept;
  // Stops now (Ctrl-C, teleopctl stop, a teleopd safety trigger): zero torque from here on.
  void abort() noexcept;

  [[nodiscard]] const CalibrationStatus& status() const noexcept { return status_; }
  [[nodiscard]] const std::vector<CalibrationSample>& record() const noexcept { return record_; }
  [[nodiscard]] long dropped_samples() const noexcept { return dropped_; }
  [[nodiscard]] const std::array<CalibrationSegmentPlan, 2 * CalibrationSettings::kMaxLevels>& plan() const noexcept {
    return plan_;
  }
  [[nodiscard]] int segment_count() const noexcept { return 2 * level_count_; }
  [[nodiscard]] double standstill_sigma() const noexcept;  // online estimate from phase 1
  [[nodiscard]] double elapsed_s() const noexcept { return time_; }
  // The joint's velocity as the controller filters it (velocity_cutoff_hz), for safety checks.
  [[nodiscard]] double velocity() const noexcept { return velocity_; }
  [[nodiscard]] const CalibrationSettings& settings() const noexcept { return settings_; }
  // Upper bound of the device time a calibration with these settings takes, s.
  [[nodiscard]] static double planned_duration_s(const CalibrationSettings& settings) noexcept;

 private:
  void begin_friction() noexcept;
  [[nodiscard]] int level_count_plan() const noexcept {
    return settings_.velocity_count > 0 ? settings_.velocity_count : settings_.levels;
  }
  CalibrationStatus stop(CalibrationStop why, double value) noexcept;
  void push(double position, double torque, double force, bool held, double drive_velocity) noexcept;

  CalibrationSettings settings_;
  double period_s_;
  double alpha_;  // velocity filter gain per period
  CalibrationStatus status_;
  double time_ = 0.0;
  bool started_ = false;
  double last_position_ = 0.0;
  double velocity_ = 0.0;  // filtered
  double since_real_ = 0.0;  // s since the last real (not held) sample
  // Phase 1: running mean and variance of the positions (Welford).
  long n_ = 0;
  double mean_ = 0.0, m2_ = 0.0;
  double hold_position_ = 0.0;
  // Phase 2.
  std::array<CalibrationSegmentPlan, 2 * CalibrationSettings::kMaxLevels> plan_{};
  int level_count_ = 0;
  int level_ = 0;
  int direction_ = 1;
  double reference_ = 0.0, reference_velocity_ = 0.0;
  double direction_time_[2] = {0.0, 0.0};  // time spent per direction in this level (+, -)
  int settled_samples_[2] = {0, 0};         // recorded settled samples per direction in this level
  // A direction short of settled samples (held or skipped ones) goes on up to this x segment_s.
  static constexpr double kSegmentStretch = 6.0;
  double pass_time_ = 0.0;                 // since the last reversal
  double cruise_time_ = 0.0;               // since the reference reached its target velocity
  double reverse_low_ = 0.0, reverse_high_ = 0.0;
  std::vector<CalibrationSample> record_;
  long dropped_ = 0;
};

}  // namespace teleop::control
