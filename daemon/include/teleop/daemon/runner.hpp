#pragma once
// teleopd as a process: builds the buses (SocketCAN, or the MemoryBus with the in-process
// emulator for buses whose interface is "sim"), the cycle, telemetry and the control socket;
// sets up real time; runs the cycle at the configured rate until SIGTERM/SIGINT or --duration;
// talks to systemd (READY, STATUS, WATCHDOG, STOPPING); writes the run summary.
#include <optional>
#include <string>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/calibration_run.hpp"
#include "teleop/daemon/teleoperation.hpp"

namespace teleop::daemon {

struct RunOptions {
  std::string config_path;             // for SIGHUP reloads
  std::optional<double> duration_s;    // run this long, then stop cleanly
  std::string summary_path;            // write the run summary JSON here (empty = none)
  bool status_line = false;            // a live status line on stderr (interactive runs)
  std::uint64_t sim_seed = 1;          // encoder noise of the in-process emulator
  // teleopd calibrate: the calibration controllers in place of teleoperation; the run ends when
  // every chosen axis is done or stopped, and writes its report (calibration_run.hpp).
  std::optional<CalibrateOptions> calibrate;
  // The flight recorder's file, last-stop.csv beside the summary (under systemd
  // /var/log/teleopd/); empty without a summary.
  [[nodiscard]] std::string last_stop_path() const;
};

// Returns the process exit code: 0 after a clean stop, 1 when the run went through a safe stop
// that was not left again (teleopctl enable) or never reached running. A safe stop after running
// does not end the process: it waits in safe stop for `enable` or the end of the run. A failed
// start-up (before every drive was in operation enabled) ends it, without READY=1 for systemd.
// First of all it takes the instance locks (instance_lock.hpp): a second teleopd on the same
// buses throws InstanceLockError before any bus is touched.
int run_teleopd(const config::TeleopdConfig& config, const RunOptions& options);

// The summary's `bus_timeline` object: per bus with transmit echoes, the measured timeline
// (bus_timeline.hpp) as JSON. After the cycle has stopped.
[[nodiscard]] std::string bus_timeline_json(const Teleoperation& teleop);
// The summary's `drive_torque_actual` array (drive_torque_check.hpp), after the cycle has stopped.
[[nodiscard]] std::string drive_torque_json(const Teleoperation& teleop);

}  // namespace teleop::daemon
