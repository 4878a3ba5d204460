#pragma once
// Why the cycle stopped the drives: the cause the safety supervisor returns, the run summary and
// teleopctl report.
#include <cstdint>

namespace teleop::daemon {

enum class StopCause : std::uint8_t {
  none,
  startup_failed,    // a drive failed a start-up step
  drive_failed,      // a drive fault, lost heartbeat or unexpected state while running
  emergency,         // an EMCY with an error while running (safety.emcy_warnings: the exceptions)
  feedback_lost,     // feedback missing for more than safety.max_missed_cycles
  bus_off,           // a bus reported bus-off
  non_finite,        // a non-finite measurement or command
  tank_violation,    // the tank went below safety.min_tank_energy
  startup_timeout,   // start-up did not complete in time (a drive or the force sensor silent)
  position_error,    // |q_m - q_s| above safety.max_position_error
  velocity_limit,    // a joint above safety.max_velocity
  foreign_master,    // SYNCs or RPDOs of another CANopen master, above safety.max_foreign_frames
  operator_stop,     // teleopctl stop
  shutdown,          // SIGTERM / SIGINT / end of --duration
  peer_lost,         // role master/slave: no record from the peer for network.timeout_ms
  peer_refused,      // role master/slave: the link refused the peer's records (config hash, protocol)
  joint_limit,       // a joint past its limits + overtravel (devices.<side>.axes[].limits)
};
[[nodiscard]] const char* to_string(StopCause cause) noexcept;

}  // namespace teleop::daemon
