#pragma once
// Private to config/: the reader of the `calibration:` section.
#include <optional>

#include "teleop/config/calibration_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

// Absent: nullopt (normal operation needs none).
[[nodiscard]] std::optional<CalibrationConfig> read_calibration(const Section& root);

}  // namespace teleop::config
