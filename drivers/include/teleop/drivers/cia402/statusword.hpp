#pragma once
// CiA 402 device control: the power state machine as the statusword reports it (0x6041) and the
// controlword commands that move it (0x6040). Pure, constexpr, real-time safe.
#include <cstdint>
#include <string_view>

namespace teleop::drivers::cia402 {

enum class DriveState : std::uint8_t {
  not_ready_to_switch_on,
  switch_on_disabled,
  ready_to_switch_on,
  switched_on,
  operation_enabled,
  quick_stop_active,
  fault_reaction_active,
  fault,
  unknown,  // a bit pattern CiA 402 does not define
};

// CiA 402 statusword decoding: bits 0-3, 5 and 6 (mask 0x6F), or 0x4F where bit 5 (quick stop)
// is "don't care".
[[nodiscard]] constexpr DriveState decode_statusword(std::uint16_t statusword) noexcept {
  switch (statusword & 0x4FU) {
    case 0x00:
      return DriveState::not_ready_to_switch_on;
    case 0x40:
      return DriveState::switch_on_disabled;
    case 0x0F:
      return DriveState::fault_reaction_active;
    case 0x08:
      return DriveState::fault;
    default:
      break;
  }
  switch (statusword & 0x6FU) {
    case 0x21:
      return DriveState::ready_to_switch_on;
    case 0x23:
      return DriveState::switched_on;
    case 0x27:
      return DriveState::operation_enabled;
    case 0x07:
      return DriveState::quick_stop_active;
    default:
      return DriveState::unknown;
  }
}

[[nodiscard]] constexpr bool is_fault(DriveState state) noexcept {
  return state == DriveState::fault || state == DriveState::fault_reaction_active;
}

[[nodiscard]] constexpr std::string_view state_name(DriveState state) noexcept {
  switch (state) {
    case DriveState::not_ready_to_switch_on:
      return "not ready to switch on";
    case DriveState::switch_on_disabled:
      return "switch on disabled";
    case DriveState::ready_to_switch_on:
      return "ready to switch on";
    case DriveState::switched_on:
      return "switched on";
    case DriveState::operation_enabled:
      return "operation enabled";
    case DriveState::quick_stop_active:
      return "quick stop active";
    case DriveState::fault_reaction_active:
      return "fault reaction active";
    case DriveState::fault:
      return "fault";
    case DriveState::unknown:
      return "unknown state";
  }
  return "unknown state";
}

// Controlword commands (bits 0-3 and 7; the operation-mode bits 4-6, 8 stay 0 in CST).
namespace controlword {
inline constexpr std::uint16_t disable_voltage = 0x0000;
inline constexpr std::uint16_t quick_stop = 0x0002;
inline constexpr std::uint16_t shutdown = 0x0006;
inline constexpr std::uint16_t switch_on = 0x0007;
inline constexpr std::uint16_t disable_operation = 0x0007;
inline constexpr std::uint16_t enable_operation = 0x000F;
inline constexpr std::uint16_t fault_reset = 0x0080;  // acts on the rising edge of bit 7
}  // namespace controlword

// Object dictionary entries this client uses (docs/design.md "CAN profile").
namespace object {
inline constexpr std::uint16_t controlword = 0x6040;
inline constexpr std::uint16_t statusword = 0x6041;
inline constexpr std::uint16_t modes_of_operation = 0x6060;
inline constexpr std::uint16_t modes_of_operation_display = 0x6061;
inline constexpr std::uint16_t position_actual = 0x6064;
inline constexpr std::uint16_t velocity_actual = 0x606C;
inline constexpr std::uint16_t target_torque = 0x6071;
inline constexpr std::uint16_t rated_torque = 0x6076;
inline constexpr std::uint16_t torque_actual = 0x6077;
inline constexpr std::uint16_t consumer_heartbeat_time = 0x1016;
inline constexpr std::uint16_t producer_heartbeat_time = 0x1017;
}  // namespace object

inline constexpr std::int8_t kModeCyclicSynchronousTorque = 10;

}  // namespace teleop::drivers::cia402
