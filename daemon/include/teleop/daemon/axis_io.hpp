#pragma once
// One axis between SI and its PDOs: counts -> position (relative to the reference taken at start,
// or absolute plus an offset), velocity actual -> velocity, torque -> per mille (exact: the
// controller already realized the torque as the drive applies it). Its JointSample is what the
// cycle hands the controller: the last real sample, held while feedback is missing.
//
// Real-time after construction (the constructor throws on units the drivers refuse).
#include <cstdint>

#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/drivers/cia402/units.hpp"

namespace teleop::daemon {

// One joint's sample, in SI. Freshness is decided once, by the FeedbackCollector (arrived since
// this cycle's SYNC), and counted there; the sample carries the count.
struct JointSample {
  double position = 0.0;
  double velocity = 0.0;         // the drive's own (velocity actual), when the axis uses it; else 0
  bool drive_velocity = false;   // per joint: use_drive_velocity of its axis
  std::uint32_t held_cycles = 0; // 0: fresh; n: the last real sample, held for n cycles
  std::int64_t timestamp_ns = 0; // when the real sample's TPDO arrived (receive time)
};

class AxisIo {
 public:
  // `relative`: positions from the reference captured at start (both sides start at 0);
  // otherwise the drive's position plus `position_offset`.
  AxisIo(const drivers::cia402::AxisUnits& units, bool relative, double position_offset, bool use_drive_velocity);

  // A new position reference, at rest: what a missing sample is held at until the first fresh one.
  void capture_reference(std::int32_t counts) noexcept;
  // This cycle's sample: `held_cycles` 0 takes the drive's feedback, more holds the last one.
  const JointSample& update(const drivers::cia402::DriveFeedback& feedback, std::uint32_t held_cycles) noexcept;

  [[nodiscard]] const JointSample& sample() const noexcept { return sample_; }
  [[nodiscard]] drivers::cia402::TorqueCommand torque_command(double torque) const noexcept {
    return converter_.torque_command(torque);
  }
  // A per-mille torque the drive reports (0x6077), in SI.
  [[nodiscard]] double torque(std::int16_t per_mille) const noexcept { return converter_.torque(per_mille); }
  // A velocity actual the drive reports (0x606C), in SI.
  [[nodiscard]] double velocity(std::int32_t velocity_actual) const noexcept {
    return converter_.velocity(velocity_actual);
  }

 private:
  drivers::cia402::UnitConverter converter_;
  bool relative_;
  double position_offset_;
  std::int32_t reference_counts_ = 0;
  JointSample sample_;
};

}  // namespace teleop::daemon
