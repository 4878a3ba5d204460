#pragma once
// The cycle's running totals (Teleoperation::totals()).
#include <cstdint>

namespace teleop::daemon {

// Running totals kept by the cycle (read at the end of a run, or by tests between cycles).
struct CycleTotals {
  std::uint64_t cycles = 0;
  std::uint64_t missed_feedback = 0;
  std::uint64_t overruns = 0;
  std::uint16_t longest_overrun = 0;  // most periods skipped at once (a stall of the host or of teleopd)
  std::uint64_t saturated_torques = 0;
  std::uint64_t frames_received = 0;
  std::uint64_t frames_ignored = 0;  // not for any client: unknown ids, garbage
  std::uint64_t error_frames = 0;
  std::uint64_t foreign_frames = 0;  // SYNCs and RPDOs of another master (FrameCounts::foreign)
  std::uint64_t receive_drops = 0;   // frames the buses dropped unread (FeedbackCollector::receive_drops)
  double force_error_sq = 0.0;       // sum over running cycles of (master torque - interaction force)^2, joint 0
  double position_error_sq = 0.0;    // sum over running cycles of (master - slave position)^2, joint 0
  std::uint64_t running_cycles = 0;  // cycles whose controller step reached the drives
  std::uint64_t engaged_cycles = 0;  // of them, with the station engaged (tracking)
  // The dead-man input: pressed -> released or lost, and the cycles its TPDO3 did not come.
  std::uint64_t deadman_releases = 0, deadman_lost_cycles = 0;
  std::uint64_t emcy_warnings = 0;   // EMCYs of a class listed in safety.emcy_warnings (no stop)
  // Role master or slave: records exchanged with the peer, as the cycle saw them.
  std::uint64_t peer_states_sent = 0, peer_energy_sent = 0;          // pushed to the link
  std::uint64_t peer_push_refused = 0;                               // the link's ring was full
  std::uint64_t peer_states_received = 0, peer_energy_received = 0;  // polled from the link
  std::int64_t peer_longest_silence_ns = 0;  // running or degraded: the longest wait for a record
  // Age of the peer's states on arrival (this clock's now - the peer's send time, so it holds the
  // two clocks' offset: docs/design.md "Two tanks over a delayed channel"), summed, and its maximum.
  double peer_delay_sum_s = 0.0, peer_delay_max_s = 0.0;
  std::uint64_t peer_delay_samples = 0;
};

}  // namespace teleop::daemon
