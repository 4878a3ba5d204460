#pragma once
// `teleopd calibrate`: what the runner adds to a normal run (runner.cpp). Before anything touches a
// bus, the calibration section is read and one CalibrationController is made per chosen axis;
// the cycle runs them in place of the bilateral controller (Teleoperation::set_calibration),
// behind the same start-up, safety state machine and real-time cycle. When every axis is done
// or stopped the run ends; then, off the cycle, each record is analysed and DIR/calibration.yaml,
// .json and .png are written (calibration_report.hpp).
#include <memory>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/calibration_controller.hpp"

namespace teleop::daemon {

class Teleoperation;

enum class CalibrateAxes : std::uint8_t { slave, master, all };

struct CalibrateOptions {
  std::string out_dir;
  CalibrateAxes axes = CalibrateAxes::slave;
  bool quick = false;
};

class CalibrationRun {
 public:
  // Start-up boundary: throws (config::ConfigError) on a missing or bad `calibration:` section,
  // and a teleop::Error when DIR cannot be created or written.
  CalibrationRun(const config::TeleopdConfig& config, CalibrateOptions options);
  ~CalibrationRun();

  // One entry per axis, master axes then slave axes; null for an axis that is not calibrated.
  [[nodiscard]] std::vector<control::CalibrationController*> per_axis() const;
  // "slave axis 0: friction, segment 3/12, 52 s left" for each calibrated axis (any thread).
  [[nodiscard]] std::string status_line(const Teleoperation& teleop) const;
  // After the cycle ended (its thread joined): analyses each record, writes the report and draws
  // the plot. True if every chosen axis finished and was fitted.
  [[nodiscard]] bool finish(const Teleoperation& teleop, const std::string& config_path);

 private:
  struct Axis {
    bool master = false;
    int joint = 0;
    std::size_t index = 0;  // in Teleoperation's axes
    std::unique_ptr<control::CalibrationController> controller;
  };
  const config::TeleopdConfig& config_;
  CalibrateOptions options_;
  std::vector<Axis> axes_;
  std::size_t axes_in_cycle_ = 0;  // Teleoperation's axes: both sides', or this PC's side's
};

// The plot tool, installed (share/teleopd/teleop-plot-figures beside bin/) or in the source tree.
[[nodiscard]] std::string find_plot_script();

}  // namespace teleop::daemon
