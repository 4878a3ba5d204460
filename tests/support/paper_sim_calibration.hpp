#pragma once
// What the daemon tests calibrate paper-sim.yaml's emulated slave with: travel inside the wall
// (at -0.2 m), a velocity and torque limit above what the quick plan needs (under 20 s of device
// time), and the fit of the finished record as teleopd calibrate makes it.
#include "teleop/config/calibration_config.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/calibration_controller.hpp"
#include "teleop/control/calibration_fit.hpp"

namespace teleop::testing {

inline control::CalibrationSettings paper_sim_calibration_settings() {
  control::CalibrationSettings s;
  s.travel_min = -0.15;  // the wall is at -0.2
  s.travel_max = 0.3;
  s.max_velocity = 0.5;
  s.max_torque = 3.0;
  return s;
}

inline control::CalibrationResult fit_slave_axis(const control::CalibrationController& calibration,
                                                 const config::TeleopdConfig& config) {
  const config::AxisConfig& axis = config.devices.slave.front();
  return control::analyse_calibration(control::fit_input(calibration, config.controller.period_s,
                                                         config::quantization_step(axis),
                                                         config::velocity_quantization_step(axis)));
}

}  // namespace teleop::testing
