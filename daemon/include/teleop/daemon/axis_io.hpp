#pragma once
// One axis between SI and its PDOs: counts -> position (relative to the reference taken at start,
// or absolute plus an offset), velocity actual -> velocity, torque -> per mille (exact: the
// controller already realized the torque as the drive applies it). It also holds the last sample
// while feedback is missing, and counts for how many cycles.
//
// Real-time after construction (the constructor throws on units the drivers refuse).
#include <cstdint>

#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/drivers/cia402/units.hpp"

namespace teleop::daemon {

class AxisIo {
 public:
  // `relative`: positions from the reference captured at start (both sides start at 0);
  // otherwise the drive's position plus `position_offset`.
  AxisIo(const drivers::cia402::AxisUnits& units, bool relative, double position_offset, bool use_drive_velocity);

  // A new position reference, at rest: what a missing sample is held at until the first fresh one.
  void capture_reference(std::int32_t counts) noexcept;
  // A fresh sample.
  void take(const drivers::cia402::DriveFeedback& feedback) noexcept;
  // No fresh sample this cycle: the last one is held one more cycle.
  void hold() noexcept { ++held_cycles_; }

  [[nodiscard]] double position() const noexcept { return position_; }  // SI
  [[nodiscard]] double velocity() const noexcept { return velocity_; }  // the drive's, if it is used
  [[nodiscard]] std::uint32_t held_cycles() const noexcept { return held_cycles_; }  // 0: fresh
  [[nodiscard]] bool use_drive_velocity() const noexcept { return use_drive_velocity_; }

  [[nodiscard]] drivers::cia402::TorqueCommand torque_command(double torque) const noexcept {
    return converter_.torque_command(torque);
  }

 private:
  drivers::cia402::UnitConverter converter_;
  bool relative_;
  double position_offset_;
  bool use_drive_velocity_;
  std::int32_t reference_counts_ = 0;
  double position_ = 0.0;
  double velocity_ = 0.0;
  std::uint32_t held_cycles_ = 0;
};

}  // namespace teleop::daemon
