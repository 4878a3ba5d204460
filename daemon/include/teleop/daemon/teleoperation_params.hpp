#pragma once
// A configuration as the cycle's own parameters: the one place where the cycle's inputs are taken
// from config::TeleopdConfig (the cycle itself includes no configuration type). Start-up only.
#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/teleoperation.hpp"

namespace teleop::daemon {

// Throws (start-up boundary) on a bus name that is not configured.
[[nodiscard]] TeleoperationParams teleoperation_params(const config::TeleopdConfig& config);

}  // namespace teleop::daemon
