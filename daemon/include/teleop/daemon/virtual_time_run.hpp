#pragma once
// teleopd --virtual-time: the configuration's cycle against its emulated devices (the `sim:`
// section's plant and user), every bus in memory, in virtual time: one period per cycle, as fast
// as the CPU computes. No real-time set-up, no instance lock, no socket, no thread: the same
// Teleoperation and DeviceEmulator as a run over CAN, without the machine's timing. For checking
// a configuration's gains, deadline and tank against the plant before the motors, and as the
// reference the vcan tier holds its runs to (tests/vcan/scenarios/01-operation.sh).
#include <cstdio>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/runner.hpp"

namespace teleop::daemon {

// Runs options.duration_s (default: the config's sim.duration_s) from the start-up on, then stops
// cleanly; prints its figures to `out` in one line (docs/man: teleopd(8), --virtual-time). Returns
// 0 after a clean stop, 1 when it stopped otherwise.
int run_virtual_time(const config::TeleopdConfig& config, const RunOptions& options, std::FILE* out);

}  // namespace teleop::daemon
