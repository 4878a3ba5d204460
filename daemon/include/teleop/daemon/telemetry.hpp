#pragma once
// What leaves the 1 kHz cycle, and how: the cycle fills one CycleSample per period (and one
// CanLogRecord per frame it sends or receives) and pushes them into lock-free single-producer /
// single-consumer rings; a non-real-time thread (TelemetryWorker) pops them, writes the CSV trace
// and the candump log, keeps the statistics, and answers teleopctl. The cycle never blocks on it:
// a full ring drops the record and counts the drop.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

#include "teleop/control/joint_vector.hpp"
#include "teleop/daemon/run_state.hpp"
#include "teleop/daemon/stall_account.hpp"
#include "teleop/drivers/can_frame.hpp"
#include "teleop/drivers/spsc_ring.hpp"

namespace teleop::daemon {

inline constexpr int kMaxJoints = control::kMaxJoints;


// One control period, as the cycle saw it. Plain data, fixed size: copied into the ring.
struct CycleSample {
  std::uint64_t cycle = 0;
  std::int64_t time_ns = 0;  // CLOCK_MONOTONIC (or virtual time) of the cycle's wake-up
  RunState state = RunState::starting;
  StationState station = StationState::disengaged;
  StationCause station_cause = StationCause::start;  // of its last change
  std::uint8_t joints = 1;
  std::array<double, kMaxJoints> master_position{}, slave_position{};  // SI, as measured
  std::array<double, kMaxJoints> interaction_force{}, master_torque{}, slave_torque{};
  double tank = 0.0, damping = 0.0, torque_scale = 1.0;
  double reclaimed = 0.0, damper_extracted = 0.0, injected_master = 0.0, injected_slave = 0.0;  // cumulative
  // The tank's set point H_d and the reclaim's bound (CycleController); NaN where none.
  double desired_energy = 0.0, reclaim_bound = 0.0;
  std::uint64_t saturated_torques = 0;  // cumulative: torques clamped to their actuator's limit
  // Timing of this cycle, ns: wake-up minus the scheduled time; from wake-up to the RPDOs sent;
  // from SYNC sent to the last feedback frame received (-1 when feedback was incomplete).
  std::int32_t wakeup_latency_ns = 0, compute_ns = 0, feedback_arrival_ns = -1;
  std::uint16_t missed_feedback = 0;  // feedback frames that did not arrive by the deadline
  std::uint16_t overrun_periods = 0;  // whole periods skipped before this cycle
  // The cycle thread's CPU time in this cycle; -1 where the cycle does not account for itself
  // (virtual time).
  std::int32_t cpu_ns = -1;
  // A cycle that ran past the next period's start, and whose it was (stall_account.hpp); owner
  // none (and zeros) otherwise.
  StallOwner stall_owner = StallOwner::none;
  std::int32_t stall_ns = 0, stall_host_ns = 0, stall_teleopd_ns = 0;
  std::int32_t stall_run_delay_ns = 0, stall_woken_late_ns = 0;
  std::int16_t stall_voluntary_switches = 0, stall_involuntary_switches = 0;
};

// A CAN frame the cycle sent or received, for the candump-format log.
struct CanLogRecord {
  std::int64_t timestamp_ns = 0;  // CLOCK_MONOTONIC; the log writer maps it to wall-clock time
  std::uint8_t bus = 0;           // index into the configured buses
  bool transmitted = false;
  drivers::CanFrame frame;
};

// The lock-free SPSC ring (drivers/spsc_ring.hpp), shared with the DDS link.
using drivers::SpscRing;

using SampleRing = SpscRing<CycleSample, 4096>;     // 4 s at 1 kHz
using CanLogRing = SpscRing<CanLogRecord, 16384>;   // ~3 s of 5 frames per cycle

}  // namespace teleop::daemon
