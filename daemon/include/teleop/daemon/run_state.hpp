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
enum class StationCause : std::uint8_t { start, command, aligned, stop, deadman_pressed, deadman_released, deadman_lost,
                                          clutch_pressed, clutch_released, clutch_lost };
[[nodiscard]] const char* to_string(StationCause cause) noexcept;
inline constexpr StationCause kStationCauses[] = {StationCause::start,           StationCause::command,
                                                  StationCause::aligned,         StationCause::stop,
                                                  StationCause::deadman_pressed, StationCause::deadman_released,
                                                  StationCause::deadman_lost,    StationCause::clutch_pressed,
                                                  StationCause::clutch_released, StationCause::clutch_lost};

// The dead-man input (station.inputs.deadman) as the cycle read it: none configured, pressed,
// released, or lost (its TPDO3 did not come this cycle: counted as released).
enum class InputState : std::uint8_t { none, pressed, released, lost };
[[nodiscard]] const char* to_string(InputState state) noexcept;
// Why teleopctl engage is refused with the dead-man input in `state` (the input wins), or null
// when it may engage (pressed, or no input configured).
[[nodiscard]] const char* engage_refusal(InputState state) noexcept;

}  // namespace teleop::daemon
