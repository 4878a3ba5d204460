#pragma once
// Real-time set-up of the cycle thread (docs/design.md "Real-time rules"): lock all memory, prefault
// the stack, SCHED_FIFO at the configured priority, pin to the configured CPU, hold
// /dev/cpu_dma_latency (a failure there is a warning, enforce or not). With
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
  // /dev/cpu_dma_latency held at realtime.cpu_dma_latency_us: the descriptor, open for the run
  // (closing it gives the limit back; the process's exit does); -1 = not held.
  int cpu_dma_latency_fd = -1;
  std::vector<std::string> warnings;  // what could not be done, and why
};

// Writes `us` to the PM QoS file at `path` (binary s32, as the kernel takes it) and returns its
// open descriptor, or -1 with `why` set. The limit holds while the descriptor is open.
int hold_cpu_dma_latency(int us, const char* path, std::string& why) noexcept;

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
