#pragma once
// The `calibration:` section of a teleopd config (`teleopd calibrate`, issue 11): the settings of
// control::CalibrationController, one set for every axis. Optional for normal operation; within
// it travel, max_velocity and max_torque are required (no silent defaults for limits).
#include <optional>
#include <string>

#include "teleop/control/calibration_controller.hpp"
#include "teleop/drivers/cia402/drive.hpp"

namespace teleop::config {

struct TeleopdConfig;
struct AxisConfig;

struct CalibrationConfig {
  control::CalibrationSettings settings;  // travel in the positions teleopd uses (reference.mode)
  bool operator==(const CalibrationConfig&) const = default;
};

// The settings `teleopd calibrate [--quick]` runs with; throws ConfigError naming the file when the
// config has no calibration section.
[[nodiscard]] control::CalibrationSettings calibration_settings(const TeleopdConfig& config, bool quick);
// A slave drive that is not the one its friction was calibrated on (passivity.friction.
// calibrated_on against what the drive's 0x1018 gave): the warning, naming both; empty when they
// agree or nothing was recorded. With safety.require_calibrated_drive the boot refuses instead.
[[nodiscard]] std::string calibrated_drive_mismatch(const AxisConfig& axis, int joint,
                                                    const drivers::cia402::DeviceIdentity& found);
// One count of an axis's encoder in joint units: 1 / (counts_per_unit |gear_ratio|).
[[nodiscard]] double quantization_step(const AxisConfig& axis);
// One unit of its velocity actual (0x606C) in joint units per s.
[[nodiscard]] double velocity_quantization_step(const AxisConfig& axis);

}  // namespace teleop::config
