#pragma once
// What teleopctl can ask of a running teleopd, as the daemon implements it. The control socket
// server (a non-real-time thread) calls these; none of them is called from the cycle, and the
// implementation hands commands to the cycle through atomics / a mailbox, never a lock the cycle
// could wait on.
#include <cstdint>
#include <string>
#include <vector>

#include "teleop/daemon/run_state.hpp"

namespace teleop::daemon {

struct LatencyPercentiles {
  double p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0;
  std::uint64_t samples = 0;
};

struct StatusSnapshot {
  RunState state = RunState::starting;
  std::string state_cause;  // why the daemon is in safe stop (or degraded), empty otherwise
  StationState station = StationState::disengaged;  // the operator's station (control/engage_gate.hpp)
  StationCause station_cause = StationCause::start;  // why it last changed
  InputState deadman = InputState::none;             // station.inputs.deadman, as the cycle last read it
  std::string last_stop_file;  // the flight recorder's last-stop.csv, once written; empty before
  double rate_hz = 0.0;
  std::uint64_t cycles = 0;
  LatencyPercentiles wakeup_latency;
  LatencyPercentiles compute_time;
  std::uint64_t missed_feedback = 0;   // frames, since start
  std::uint64_t overruns = 0;          // periods skipped, since start
  std::uint64_t telemetry_dropped = 0; // ring drops
  double tank = 0.0, reclaimed = 0.0, damper_extracted = 0.0, injected_master = 0.0, injected_slave = 0.0;
  // The force sensor's last tare (control/force_tare.hpp): what it did, and how many have
  // finished (teleopctl tare waits for this to grow). Empty text: none yet (not in the JSON).
  std::string tare;
  std::uint64_t tare_sequence = 0;
  bool tare_applied = false;
};

// A key `set` takes, from the configuration's rule table, with the value in effect.
struct TunableInfo {
  std::string key;   // as `set` takes it; per-joint keys also take [i]
  std::string unit;
  double min = 0.0, max = 0.0;  // accepted range (of |value| with `magnitude`)
  bool magnitude = false;
  bool per_joint = false;
  bool is_switch = false;  // true or false, no range (passivity.tank.limit_torques)
  std::string what;
  std::vector<double> values;  // in effect: one per joint for a per-joint key, else one (a switch: 0 or 1)
};

struct CommandResult {
  bool ok = false;
  std::string message;  // what happened, or why not
};

class ControlApi {
 public:
  virtual ~ControlApi() = default;
  [[nodiscard]] virtual StatusSnapshot status() = 0;
  virtual CommandResult stop() = 0;    // safe stop now
  virtual CommandResult enable() = 0;  // leave safe stop: drives back to operation enabled
  // teleopctl engage / disengage (a daemon without a station refuses).
  virtual CommandResult engage(bool /*engage*/) { return {false, "this daemon has no operator's station"}; }
  // teleopctl clutch on / off (the same refusal without a station).
  virtual CommandResult clutch(bool /*clutch*/) { return {false, "this daemon has no operator's station"}; }
  virtual CommandResult set(const std::string& key, const std::string& value) = 0;  // a tunable
  // Starts a tare of the force sensor (its result follows in status()); refused at once, and
  // named, without a sensor, with tares off, or when not operating.
  virtual CommandResult tare() { return {false, "tare: this teleopd has no force sensor"}; }
  [[nodiscard]] virtual std::vector<TunableInfo> tunables() = 0;  // what set takes, and the values now
};

}  // namespace teleop::daemon
