#include "teleop/daemon/calibration_cycle.hpp"

#include <cmath>
#include <cstddef>
#include <limits>

namespace teleop::daemon {

CalibrationCycle::CalibrationCycle(std::vector<Axis> axes, int joints, bool force_sensor, CycleController& base)
    : axes_(std::move(axes)), joints_(joints), force_sensor_(force_sensor), base_(base) {
  master_torque_.setZero(joints_);
  slave_torque_.setZero(joints_);
  status_.write([&](auto& statuses) { statuses.assign(axes_.size(), control::CalibrationStatus{}); });
}

control::CalibrationStatus CalibrationCycle::status(std::size_t axis) const noexcept {
  // The vector's size is fixed at construction: only its elements change under the seqlock.
  if (axis >= axes_.size()) return {};
  return status_.read([axis](const auto& statuses) { return statuses[axis]; });
}

CycleStep CalibrationCycle::step(control::Measurements& m) noexcept {
  const auto joints = static_cast<std::size_t>(joints_);
  StepSafetyFacts facts{.finite = true, .tank = std::numeric_limits<double>::infinity(),
                        .master_position = std::span(positions_).first(joints),
                        .slave_position = std::span(positions_).first(joints),
                        .master_velocity = std::span(master_velocity_).first(joints),
                        .slave_velocity = std::span(slave_velocity_).first(joints),
                        .slave_reference = {}};  // the sides move apart on purpose: no error check
  bool finished = true;
  status_.write([&](std::vector<control::CalibrationStatus>& statuses) {
    for (std::size_t i = 0; i < axes_.size(); ++i) {
      const Axis& axis = axes_[i];
      const auto j = static_cast<std::size_t>(axis.joint);
      double torque = 0.0;
      if (control::CalibrationController* calibration = axis.controller) {
        // This cycle's sample of the axis, as the orchestrator put it in the measurements.
        const control::SideSample& side = axis.master ? m.master : m.slave;
        const double position = (axis.master ? m.master_position : m.slave_position)[axis.joint];
        const double drive_velocity = (axis.master ? m.master_velocity : m.slave_velocity)[axis.joint];
        const double force = !axis.master && force_sensor_ ? m.interaction_force[axis.joint] : 0.0;
        const control::CalibrationStatus status =
            calibration->step(position, force, m.periods_elapsed, side.held[j],
                              side.drive_velocity[j] ? drive_velocity : std::numeric_limits<double>::quiet_NaN());
        statuses[i] = status;
        finished = finished && status.finished();
        torque = status.torque;
        facts.finite = facts.finite && std::isfinite(torque);
        (axis.master ? master_velocity_ : slave_velocity_)[j] = calibration->velocity();
      }
      (axis.master ? master_torque_ : slave_torque_)[axis.joint] = torque;
    }
  });
  step_finished_ = finished;
  return CycleStep{.facts = facts, .check_position_error = false, .master_torque = &master_torque_,
                   .slave_torque = &slave_torque_, .saturated = 0, .tracking = Tracking::none};
}

void CalibrationCycle::zero_torques() noexcept {
  for (const Axis& axis : axes_) {
    if (axis.controller && !axis.controller->status().finished()) axis.controller->abort();
  }
  finished_.store(true, std::memory_order_release);
  base_.zero_torques();
}

}  // namespace teleop::daemon
