#pragma once
// The emulated devices of a teleopd configuration: what teleopd's embedded default (buses with
// interface "sim") and teleop-vcan-sim emulate. The only place where the emulator meets config/
// (target teleop::emulator_config), so that the emulator itself does not link it.
#include "teleop/config/teleopd_config.hpp"
#include "teleop/sim/device_emulator.hpp"

namespace teleop::sim {

// A plain copy of the devices, the `sim` section, the control period and the CANopen settings the
// drives need; the emulator validates it (a config that load_teleopd_config() accepted passes).
[[nodiscard]] EmulatorSetup emulator_setup(const config::TeleopdConfig& config);

}  // namespace teleop::sim
