#pragma once
// Real-time set-up of the cycle thread (docs/design.md "Real-time rules"): lock all memory, prefault
// the stack, SCHED_FIFO at the configured priority, pin to the configured CPU. With
// `realtime.enforce: true` a step that fails is fatal; with false it is reported and skipped
// (development machines).
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"

namespace teleop::daemon {

struct RealtimeReport {
  bool memory_locked = false;
  bool fifo = false;
  bool pinned = false;
  std::vector<std::string> warnings;  // what could not be done, and why
};

// Call on the cycle thread, after every other thread has been created (they must not inherit
// SCHED_FIFO). Throws teleop::Error (kind system) when enforce is set and a step fails.
RealtimeReport setup_realtime(const config::RealtimeConfig& config);

// For a helper thread (telemetry, control socket, signals, supervisor), which inherits the cycle
// thread's set-up: back to SCHED_OTHER, and off the cycle's CPU when the cycle is pinned (onto
// every other online CPU), so that it never competes with the cycle. Returns false
// if a call failed.
bool make_current_thread_non_realtime() noexcept;

// Touches `bytes` of stack so that the cycle never takes a page fault growing it.
void prefault_stack(std::size_t bytes = 256 * 1024) noexcept;

}  // namespace teleop::daemon
