#pragma once
// The daemon's run states (docs/design.md "Run states"), shared by the cycle, the telemetry and
// the control protocol: the one thing teleopctl needs of the cycle.
#include <cstdint>

#include "teleop/control/engage_gate.hpp"

namespace teleop::daemon {

enum class RunState : std::uint8_t { starting, running, degraded, safe_stop, stopping, stopped };
[[nodiscard]] const char* to_string(RunState state) noexcept;

// The operator's station (control/engage_gate.hpp) as teleopctl and the journal show it, and why
// it last changed.
using control::StationState;
enum class StationCause : std::uint8_t { start, command, aligned, stop };
[[nodiscard]] const char* to_string(StationCause cause) noexcept;

}  // namespace teleop::daemon
