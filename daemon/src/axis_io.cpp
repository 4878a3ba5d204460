#include "teleop/daemon/axis_io.hpp"

namespace teleop::daemon {

AxisIo::AxisIo(const drivers::cia402::AxisUnits& units, bool relative, double position_offset,
               bool use_drive_velocity)
    : converter_(units), relative_(relative), position_offset_(position_offset),
      use_drive_velocity_(use_drive_velocity) {}

void AxisIo::capture_reference(std::int32_t counts) noexcept {
  reference_counts_ = counts;
  held_cycles_ = 0;
  position_ = relative_ ? 0.0 : converter_.position(counts) + position_offset_;
  velocity_ = 0.0;
}

void AxisIo::take(const drivers::cia402::DriveFeedback& feedback) noexcept {
  held_cycles_ = 0;
  position_ = relative_ ? converter_.displacement(feedback.position_counts, reference_counts_)
                        : converter_.position(feedback.position_counts) + position_offset_;
  if (use_drive_velocity_) velocity_ = converter_.velocity(feedback.velocity);
}

}  // namespace teleop::daemon
