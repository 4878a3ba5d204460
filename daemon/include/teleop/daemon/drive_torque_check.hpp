#pragma once
// Torque actual (0x6077) against the command the drive was applying (docs/design.md "Torque
// actual"): a drive that adds torque of its own (friction or gravity compensation inside the drive)
// reports more than teleopd commanded. The tank books only teleopd's commands, and friction
// compensated by the drive is energy the slave never dissipated: the tank would count it twice.
// Real-time: observe() is a few additions; nothing allocates. The cycle's thread observes; the
// first verdict that a drive adds torque is published once (flagged(): any thread), the rest is
// read after the run.
#include <atomic>
#include <cstdint>
#include <string>

namespace teleop::daemon {

class DriveTorqueCheck {
 public:
  // Samples taken while the joint moves at least this fast (SI units of the axis) count as moving.
  static constexpr double kMovingVelocity = 0.01;
  // A mean excess at or above this many per mille of the rated torque, over at least
  // kMinSamples samples, is a drive that adds torque of its own: warned about. Above the torque's
  // 1 per mille resolution and the one-period shift between command and sample.
  static constexpr double kWarnPerMille = 3.0;
  static constexpr std::uint64_t kMinSamples = 1000;

  // `actual`: 0x6077 as sampled at this SYNC; `in_effect`: the command the drive applied from it.
  void observe(std::int16_t actual, std::int16_t in_effect, double velocity) noexcept {
    const double excess = static_cast<double>(actual) - static_cast<double>(in_effect);
    ++samples_;
    excess_sum_ += excess;
    if (velocity >= kMovingVelocity || velocity <= -kMovingVelocity) {
      ++moving_samples_;
      along_motion_sum_ += velocity > 0.0 ? excess : -excess;
    }
    if (!flagged_.load(std::memory_order_relaxed) && adds_torque()) {
      flagged_mean_.store(mean_excess_per_mille(), std::memory_order_relaxed);
      flagged_along_motion_.store(along_motion_excess_per_mille(), std::memory_order_relaxed);
      flagged_.store(true, std::memory_order_release);
    }
  }

  // Any thread: whether adds_torque() has been true, and the two means when it first was.
  struct Flag {
    bool flagged = false;
    double mean_excess_per_mille = 0.0, along_motion_excess_per_mille = 0.0;
  };
  [[nodiscard]] Flag flagged() const noexcept {
    if (!flagged_.load(std::memory_order_acquire)) return {};
    return {true, flagged_mean_.load(std::memory_order_relaxed), flagged_along_motion_.load(std::memory_order_relaxed)};
  }

  [[nodiscard]] std::uint64_t samples() const noexcept { return samples_; }
  [[nodiscard]] std::uint64_t moving_samples() const noexcept { return moving_samples_; }
  // Mean of actual - command, per mille: a constant load the drive compensates (gravity, offset).
  [[nodiscard]] double mean_excess_per_mille() const noexcept {
    return samples_ ? excess_sum_ / static_cast<double>(samples_) : 0.0;
  }
  // Mean of (actual - command) * sign(velocity) while moving, per mille: friction compensation.
  [[nodiscard]] double along_motion_excess_per_mille() const noexcept {
    return moving_samples_ ? along_motion_sum_ / static_cast<double>(moving_samples_) : 0.0;
  }
  [[nodiscard]] bool adds_torque() const noexcept {
    const auto big = [](double v) { return v >= kWarnPerMille || v <= -kWarnPerMille; };
    return (samples_ >= kMinSamples && big(mean_excess_per_mille())) ||
           (moving_samples_ >= kMinSamples && along_motion_excess_per_mille() >= kWarnPerMille);
  }

 private:
  std::uint64_t samples_ = 0, moving_samples_ = 0;
  double excess_sum_ = 0.0, along_motion_sum_ = 0.0;
  std::atomic<bool> flagged_{false};
  std::atomic<double> flagged_mean_{0.0}, flagged_along_motion_{0.0};
};

// The warning for a flagged axis ("slave axis 0: its torque actual ..."). Allocates: not the cycle's.
[[nodiscard]] std::string describe(const std::string& axis_name, const DriveTorqueCheck::Flag& flag);

}  // namespace teleop::daemon
