#pragma once
// The non-real-time consumer of the cycle's telemetry rings (see telemetry.hpp).
//
// One std::thread pops SampleRing and CanLogRing, writes the CSV trace and the candump log when
// configured, keeps the statistics (latency histograms, missed feedback, overruns, last sample)
// and logs them every stats_period_s. snapshot() is thread-safe: it takes the worker's own mutex,
// which only the worker thread and status readers (control socket) use; the cycle only touches
// the lock-free rings.
//
// Totals (missed feedback, overruns, histograms) count the samples the worker received: a sample
// dropped by a full ring is missing from them, which telemetry_dropped says. The cycle count is
// taken from the samples' own counter, so it is exact even with drops.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "teleop/daemon/control_api.hpp"
#include "teleop/daemon/telemetry.hpp"

namespace teleop::daemon {

class TelemetryStream;

struct TelemetryOptions {
  std::string trace_path;               // CSV trace; empty = off
  std::string candump_path;             // candump log; empty = off
  std::vector<std::string> interfaces;  // candump interface name per bus index
  int joints = 1;                       // per-joint columns in the trace
  double stats_period_s = 10.0;         // periodic statistics on stderr; <= 0 = off
  bool log_state_changes = true;  // "<5>teleopd: state running -> safe_stop" as seen in samples
  std::chrono::milliseconds poll_interval{5};  // sleep when both rings are empty
  // The control socket's subscribe stream (telemetry_stream.hpp): every sample, and the wake-up
  // histogram once a second. Not owned; null = none.
  TelemetryStream* stream = nullptr;
};

// What the worker knows; the daemon adds the cycle's own view (cause, rate) for status.
struct TelemetryStats {
  std::uint64_t samples = 0;  // samples popped
  std::uint64_t cycles = 0;   // last sample's cycle counter + 1
  bool have_sample = false;
  CycleSample last;                                                   // the most recent sample
  LatencyPercentiles wakeup_latency, compute_time, feedback_arrival;  // since start
  LatencyPercentiles cycle_cpu_time;  // the cycle thread's CPU time per cycle (none in virtual time)
  std::uint64_t missed_feedback = 0, overruns = 0;
  std::uint64_t stalls_host = 0, stalls_teleopd = 0;  // stall_account.hpp, as the samples said
  std::uint64_t samples_dropped = 0, frames_dropped = 0;  // ring drops, from the rings' counters
  std::uint64_t frames_logged = 0;
  std::uint64_t trace_rows = 0, candump_lines = 0;
  bool trace_failed = false, candump_failed = false;  // a write failed; that output was stopped
};

class TelemetryWorker {
 public:
  // Opens the output files (throws std::system_error naming the path): call at start-up.
  TelemetryWorker(SampleRing& samples, CanLogRing& frames, TelemetryOptions options);
  ~TelemetryWorker();  // stop()
  TelemetryWorker(const TelemetryWorker&) = delete;
  TelemetryWorker& operator=(const TelemetryWorker&) = delete;

  void start();
  // Drains what is in the rings, flushes the files, logs the final statistics, joins.
  // Idempotent. After stop() the producer may keep pushing; nothing pops any more.
  void stop();

  [[nodiscard]] TelemetryStats snapshot() const;
  // Fills the telemetry part of a StatusSnapshot: state (from the last sample), cycles, latency
  // percentiles, missed feedback, overruns, drops, energies. Leaves state_cause and rate_hz.
  void fill_status(StatusSnapshot& status) const;

  // Pops and processes whatever is in the rings now; returns the number of records. The thread
  // calls it in a loop; tests may call it instead of start() to run deterministically.
  std::size_t drain_once();

 private:
  struct State;
  void run();
  void consume(const CycleSample& sample);
  void flush_files();
  void publish_histogram();
  void log_stats(double interval_s);

  SampleRing& samples_;
  CanLogRing& frames_;
  TelemetryOptions options_;
  std::unique_ptr<State> state_;  // histograms and writers: large, kept off the caller's stack

  mutable std::mutex mutex_;      // guards state_'s statistics (not the rings)
  std::condition_variable wake_;  // stop() wakes the sleeping thread
  bool stop_requested_ = false;
  std::thread thread_;
};

}  // namespace teleop::daemon
