#pragma once
// The outputs of `teleopd calibrate --out DIR` (issue 11), off the real-time cycle:
//   DIR/calibration.yaml  the passivity.friction fragment (and passivity.master_encoder when the
//                         master was calibrated), ready to paste; comments give each fit, its
//                         bound, the date and the drive identity (0x1018) when known;
//   DIR/calibration.json  every axis's figures, segments and notes, and what the fragment holds;
//   DIR/calibration.png   drawn from the JSON by `vcan-sim/tools/plot_figures.py --calibration`
//                         (plot_command() gives the command line).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "teleop/control/calibration_controller.hpp"
#include "teleop/control/calibration_fit.hpp"

namespace teleop::daemon {

// CiA 301 identity object 0x1018 (sub 1 vendor, 2 product, 4 serial), as the drive reported it.
struct DriveIdentity {
  std::uint32_t vendor = 0;
  std::uint32_t product = 0;
  std::uint32_t serial = 0;
};

struct AxisCalibration {
  bool master = false;  // side: master or slave
  int axis = 0;         // joint index
  std::optional<DriveIdentity> identity;
  control::CalibrationStatus status;  // how the run ended (done, or stopped with its reason)
  double device_time_s = 0.0;
  control::CalibrationResult result;
};

struct CalibrationReport {
  std::string date;    // ISO 8601, UTC (utc_timestamp())
  std::string config;  // the config file calibrated with
  bool quick = false;
  int joints = 1;      // of the config: the fragment lists every slave joint
  std::vector<AxisCalibration> axes;
};

[[nodiscard]] std::string utc_timestamp();  // now, "2026-12-15T21:04:05Z"
[[nodiscard]] std::string calibration_yaml(const CalibrationReport& report);
[[nodiscard]] std::string calibration_json(const CalibrationReport& report);
// Writes DIR/calibration.yaml and DIR/calibration.json (each to .tmp, then renamed); creates DIR.
// Throws teleop::Error (kind io) naming the file that could not be written.
void write_calibration_report(const CalibrationReport& report, const std::string& dir);
// The command that draws DIR/calibration.png from DIR/calibration.json.
[[nodiscard]] std::string plot_command(const std::string& dir, const std::string& plot_script);
// The status line: "slave axis 0: friction, segment 3/12, 52 s left" (or the stop's reason).
[[nodiscard]] std::string calibration_status_line(bool master, int axis, const control::CalibrationStatus& status);

// A cycle that cannot hold its period biases the fit: lower Coulomb, higher viscous friction (in
// lockstep with overruns every 4th step, b_v +3 %; in the vcan tier on a VM whose host was
// building, 13 % of the periods overrun, b_v +11 %, 4.4 standard errors, the written bound above
// the truth; calibrations under stress-ng --cpu 1 overran 0.2-0.5 % and fitted within 1.5). Above
// this share of the run's periods overrun, nothing is written: "" or the reason.
inline constexpr double kCalibrationMaxOverrunShare = 0.05;
[[nodiscard]] std::string calibration_disturbance(std::uint64_t cycles, std::uint64_t overrun_periods);

}  // namespace teleop::daemon
