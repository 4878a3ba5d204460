#include "teleop/daemon/safety_supervisor.hpp"

#include <cmath>
#include <cstddef>

namespace teleop::daemon {

const char* to_string(StopCause cause) noexcept {
  switch (cause) {
    case StopCause::none: return "none";
    case StopCause::startup_failed: return "start-up failed";
    case StopCause::drive_failed: return "drive failed";
    case StopCause::emergency: return "drive emergency (EMCY)";
    case StopCause::feedback_lost: return "feedback lost";
    case StopCause::bus_off: return "bus-off";
    case StopCause::non_finite: return "non-finite value";
    case StopCause::tank_violation: return "energy tank below its minimum";
    case StopCause::startup_timeout: return "start-up did not complete in time";
    case StopCause::position_error: return "master-slave position error above its limit";
    case StopCause::velocity_limit: return "joint velocity above its limit";
    case StopCause::foreign_master: return "another CANopen master on the bus (SYNC or RPDO not sent by teleopd)";
    case StopCause::operator_stop: return "operator stop";
    case StopCause::shutdown: return "shutdown";
    case StopCause::peer_lost: return "peer lost";
    case StopCause::peer_refused: return "peer refused";
    case StopCause::joint_limit: return "joint past its hard limit (limits + overtravel)";
  }
  return "?";
}

SafetyVerdict SafetySupervisor::check(const SafetyInputs& in) noexcept {
  const auto& limits = in.limits;
  for (std::size_t i = 0; i < in.axes.size(); ++i) {
    const auto& a = in.axes[i];
    const int axis = static_cast<int>(i);
    if (a.drive_down) return {StopCause::drive_failed, axis};
    if (a.emergency) return {StopCause::emergency, axis};
    if (a.missed_cycles > limits.max_missed_cycles) return {StopCause::feedback_lost, axis};
  }
  if (in.force_missed_cycles > limits.max_missed_cycles) return {StopCause::feedback_lost, -1};
  if (in.foreign_frames > limits.max_foreign_frames) return {StopCause::foreign_master, -1};
  if (!in.step) return {};

  const auto& s = *in.step;
  if (!s.finite) return {StopCause::non_finite, -1};
  if (s.tank < limits.min_tank_energy) return {StopCause::tank_violation, -1};
  const std::size_t joints = s.master_position.size();
  const int slave_axis = static_cast<int>(joints);  // axis of slave joint 0
  for (std::size_t j = 0; j < joints; ++j) {
    const int joint = static_cast<int>(j);
    const double reference = j < s.slave_reference.size() ? s.slave_reference[j] : s.master_position[j];
    const double error = reference - s.slave_position[j];
    // The position error concerns the pair; the slave's axis is the one named.
    if (limits.max_position_error > 0.0 && std::abs(error) > limits.max_position_error) {
      return {StopCause::position_error, joint + slave_axis};
    }
    if (limits.max_velocity > 0.0) {
      const bool master_over = std::abs(s.master_velocity[j]) > limits.max_velocity;
      if (master_over || std::abs(s.slave_velocity[j]) > limits.max_velocity) {
        return {StopCause::velocity_limit, master_over ? joint : joint + slave_axis};
      }
    }
    if (j < limits.master_hard.size() && !limits.master_hard[j].admits(s.master_position[j])) {
      return {StopCause::joint_limit, joint};
    }
    if (j < limits.slave_hard.size() && !limits.slave_hard[j].admits(s.slave_position[j])) {
      return {StopCause::joint_limit, joint + slave_axis};
    }
  }
  return {};
}

}  // namespace teleop::daemon
