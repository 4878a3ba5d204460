#include "teleop/daemon/calibration_run.hpp"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "teleop/config/calibration_config.hpp"
#include "teleop/control/calibration_fit.hpp"
#include "teleop/daemon/calibration_report.hpp"
#include "teleop/daemon/log.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {

CalibrationRun::CalibrationRun(const config::TeleopdConfig& config, CalibrateOptions options)
    : config_(config), options_(std::move(options)) {
  const control::CalibrationSettings settings = config::calibration_settings(config, options_.quick);
  std::error_code ec;
  std::filesystem::create_directories(options_.out_dir, ec);
  if (ec || ::access(options_.out_dir.c_str(), W_OK | X_OK) != 0) {
    throw Error(ErrorKind::system, "calibrate --out " + options_.out_dir + ": cannot create or write the directory" +
                                       (ec ? ": " + ec.message() : std::string()));
  }
  const int joints = config.controller.joints;
  // With role master or slave this PC drives one side's axes (Teleoperation's axes: master then
  // slave, those it has); --axes all means those.
  const bool has_master = config::drives_side(config.role, /*master=*/true);
  const bool has_slave = config::drives_side(config.role, /*master=*/false);
  if (options_.axes != CalibrateAxes::all && !(options_.axes == CalibrateAxes::master ? has_master : has_slave)) {
    const char* asked = options_.axes == CalibrateAxes::master ? "master" : "slave";
    throw Error(ErrorKind::configuration,
                std::string("calibrate --axes ") + asked + ": this teleopd (role " + config::to_string(config.role) +
                    ") drives no " + asked + " axes; calibrate them on the other PC, or give --axes " +
                    (has_master ? "master" : "slave"));
  }
  for (int side = 0; side < 2; ++side) {
    const bool master = side == 0;
    if (!(master ? has_master : has_slave)) continue;
    const bool chosen = options_.axes == CalibrateAxes::all || (master == (options_.axes == CalibrateAxes::master));
    if (!chosen) continue;
    for (int j = 0; j < joints; ++j) {
      const int index = j + (master || !has_master ? 0 : joints);
      axes_.push_back(Axis{master, j, static_cast<std::size_t>(index),
                           std::make_unique<control::CalibrationController>(settings, config.controller.period_s)});
    }
  }
  axes_in_cycle_ = static_cast<std::size_t>(((has_master ? 1 : 0) + (has_slave ? 1 : 0)) * joints);
}

CalibrationRun::~CalibrationRun() = default;

std::vector<control::CalibrationController*> CalibrationRun::per_axis() const {
  std::vector<control::CalibrationController*> all(axes_in_cycle_, nullptr);
  for (const auto& a : axes_) all[a.index] = a.controller.get();
  return all;
}

std::string CalibrationRun::status_line(const Teleoperation& teleop) const {
  std::string line;
  for (const auto& a : axes_) {
    if (!line.empty()) line += "; ";
    line += calibration_status_line(a.master, a.joint, teleop.calibration_status(a.index));
  }
  return line;
}

bool CalibrationRun::finish(const Teleoperation& teleop, const std::string& config_path) {
  CalibrationReport report;
  report.date = utc_timestamp();
  report.config = config_path;
  report.quick = options_.quick;
  report.joints = config_.controller.joints;
  bool ok = true;
  const std::string disturbed = calibration_disturbance(teleop.totals().cycles, teleop.totals().overruns);
  for (const auto& a : axes_) {
    const control::CalibrationController& c = *a.controller;
    AxisCalibration axis;
    axis.master = a.master;
    axis.axis = a.joint;
    axis.status = c.status();
    axis.device_time_s = c.elapsed_s();
    const auto& id = teleop.drive(a.master, a.joint).identity();
    if (id.identity_read && id.fields[0]) {
      axis.identity = DriveIdentity{.vendor = id.fields[0].value_or(0),
                                    .product = id.fields[1].value_or(0),
                                    .serial = id.fields[3].value_or(0)};
    }
    const auto& axis_config = (a.master ? config_.devices.master : config_.devices.slave)[static_cast<std::size_t>(a.joint)];
    if (c.status().phase == control::CalibrationPhase::done) {
      axis.result = control::analyse_calibration(
          control::fit_input(c, config_.controller.period_s, config::quantization_step(axis_config),
                             config::velocity_quantization_step(axis_config)));
      if (axis.result.ok && !disturbed.empty()) {  // the figures stay in the JSON; nothing is written
        axis.result.ok = false;
        axis.result.failure = disturbed;
      }
      if (!axis.result.ok) log_error("calibrate: %s axis %d: %s", a.master ? "master" : "slave", a.joint,
                                     axis.result.failure.c_str());
    } else {
      axis.result.failure = "not finished: " + calibration_status_line(a.master, a.joint, c.status());
      if (c.status().stop == control::CalibrationStop::none && teleop.stop_cause() != StopCause::shutdown) {
        axis.result.failure += ": " + teleop.stop_message();
      }
      log_error("calibrate: %s", axis.result.failure.c_str());
    }
    ok = ok && axis.result.ok;
    report.axes.push_back(std::move(axis));
  }
  write_calibration_report(report, options_.out_dir);
  log_notice("calibrate: wrote %s/calibration.yaml and calibration.json", options_.out_dir.c_str());
  const std::string script = find_plot_script();
  if (script.empty()) {
    log_warning("calibrate: plot tool not found: no calibration.png");
  } else if (std::system((plot_command(options_.out_dir, script) + " >/dev/null").c_str()) != 0) {
    log_warning("calibrate: the plot (%s) failed: no calibration.png", script.c_str());
  } else {
    log_notice("calibrate: wrote %s/calibration.png", options_.out_dir.c_str());
  }
  return ok;
}

std::string find_plot_script() {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const auto installed = exe.parent_path().parent_path() / "share/teleopd/teleop-plot-figures";
    if (std::filesystem::exists(installed, ec)) return installed.string();
  }
#ifdef TELEOP_SOURCE_DIR
  const std::filesystem::path source = std::filesystem::path(TELEOP_SOURCE_DIR) / "vcan-sim/tools/plot_figures.py";
  if (std::filesystem::exists(source, ec)) return source.string();
#endif
  return {};
}

}  // namespace teleop::daemon
