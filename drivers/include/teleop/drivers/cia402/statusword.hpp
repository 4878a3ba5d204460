#pragma once
// CiA 402 device control: the power state machine as the statusword reports it (0x6041) and the
// controlword commands that move it (0x6040). Pure, constexpr, real-time safe.
#include <array>
#include <cstdint>
#include <string_view>

#include "teleop/drivers/canopen/objects.hpp"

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

// CiA 402's table of the statusword (0x6041): each state's bits 0-3, 5 and 6 (mask 0x6F), or
// 0x4F where bit 5 (quick stop) is "don't care". The one statement of it, for both directions.
struct StatusPattern {
  DriveState state;
  std::uint16_t mask;
  std::uint16_t value;
};
inline constexpr std::array<StatusPattern, 8> kStatusPatterns{{
    {DriveState::not_ready_to_switch_on, 0x4F, 0x00},
    {DriveState::switch_on_disabled, 0x4F, 0x40},
    {DriveState::ready_to_switch_on, 0x6F, 0x21},
    {DriveState::switched_on, 0x6F, 0x23},
    {DriveState::operation_enabled, 0x6F, 0x27},
    {DriveState::quick_stop_active, 0x6F, 0x07},
    {DriveState::fault_reaction_active, 0x4F, 0x0F},
    {DriveState::fault, 0x4F, 0x08},
}};

// No two patterns match one word (their values differ under the common mask 0x4F), so the
// table's order does not matter.
[[nodiscard]] constexpr DriveState decode_statusword(std::uint16_t statusword) noexcept {
  for (const auto& p : kStatusPatterns) {
    if ((statusword & p.mask) == p.value) return p.state;
  }
  return DriveState::unknown;
}

// Statusword bits outside the state's pattern (0x6F) that a device adds (the emulator's).
namespace statusword_bit {
inline constexpr std::uint16_t voltage_enabled = 0x0010;  // bit 4: high voltage applied
inline constexpr std::uint16_t remote = 0x0200;           // bit 9: controlled over the bus
}  // namespace statusword_bit

// The device side of decode_statusword(): the state's bits of CiA 402's table, the "don't care"
// quick stop bit (5) left 0, plus `flags` (bits of the state's mask 0x6F in them are ignored, so
// that the word always decodes to `state`). `unknown` has no pattern: it encodes as fault.
[[nodiscard]] constexpr std::uint16_t encode_statusword(DriveState state,
                                                        std::uint16_t flags = 0) noexcept {
  std::uint16_t bits = 0x0008;  // fault (and `unknown`)
  for (const auto& p : kStatusPatterns) {
    if (p.state == state) bits = p.value;
  }
  return static_cast<std::uint16_t>(bits | (flags & ~0x006FU));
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

// What bits 0-3 of a controlword command (CiA 402's table; bit 7, fault reset, is an edge: see
// is_fault_reset_edge()). switch_on is also "disable operation": the same bits, the state decides.
enum class ControlCommand : std::uint8_t {
  disable_voltage,   // xxxx xx0x
  quick_stop,        // xxxx x01x
  shutdown,          // xxxx x110
  switch_on,         // xxxx 0111
  enable_operation,  // xxxx 1111
};

[[nodiscard]] constexpr ControlCommand decode_controlword(std::uint16_t controlword) noexcept {
  if ((controlword & 0x0002U) == 0) return ControlCommand::disable_voltage;
  if ((controlword & 0x0006U) == 0x0002U) return ControlCommand::quick_stop;
  if ((controlword & 0x0007U) == 0x0006U) return ControlCommand::shutdown;
  if ((controlword & 0x000FU) == 0x0007U) return ControlCommand::switch_on;
  return ControlCommand::enable_operation;
}

// Fault reset acts on the rising edge of bit 7, from the previous controlword to this one.
[[nodiscard]] constexpr bool is_fault_reset_edge(std::uint16_t previous,
                                                 std::uint16_t controlword) noexcept {
  return (controlword & controlword::fault_reset) != 0 &&
         (previous & controlword::fault_reset) == 0;
}

// Object dictionary entries this client uses: canopen/objects.hpp names them all.
namespace object = canopen::object;

inline constexpr std::int8_t kModeCyclicSynchronousTorque = 10;

}  // namespace teleop::drivers::cia402
