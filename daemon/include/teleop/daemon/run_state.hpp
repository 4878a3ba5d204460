#pragma once
// The daemon's run states (docs/design.md "Run states"), shared by the cycle, the telemetry and
// the control protocol: the one thing teleopctl needs of the cycle.
#include <cstdint>

namespace teleop::daemon {

enum class RunState : std::uint8_t { starting, running, degraded, safe_stop, stopping, stopped };
[[nodiscard]] const char* to_string(RunState state) noexcept;

}  // namespace teleop::daemon
