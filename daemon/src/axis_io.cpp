#include "teleop/daemon/axis_io.hpp"

namespace teleop::daemon {

AxisIo::AxisIo(const drivers::cia402::AxisUnits& units, bool relative, double position_offset,
               bool use_drive_velocity)
    : converter_(units), relative_(relative), position_offset_(position_offset) {
  sample_.drive_velocity = use_drive_velocity;
}

void AxisIo::capture_reference(std::int32_t counts) noexcept {
  reference_counts_ = counts;
  sample_.held_cycles = 0;
  sample_.position = relative_ ? 0.0 : converter_.position(counts) + position_offset_;
  sample_.velocity = 0.0;
}

const JointSample& AxisIo::update(const drivers::cia402::DriveFeedback& feedback, std::uint32_t held_cycles) noexcept {
  sample_.held_cycles = held_cycles;
  if (held_cycles > 0) return sample_;
  sample_.position = relative_ ? converter_.displacement(feedback.position_counts, reference_counts_)
                               : converter_.position(feedback.position_counts) + position_offset_;
  if (sample_.drive_velocity) sample_.velocity = converter_.velocity(feedback.velocity);
  sample_.timestamp_ns = feedback.status_ns;
  return sample_;
}

}  // namespace teleop::daemon
