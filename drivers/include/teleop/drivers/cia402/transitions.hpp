#pragma once
// CiA 402's power state machine as a table keyed by transition number (CiA 402 / IEC 61800-7-201,
// "device control": transitions 0..16): from which state, on what (nothing, a controlword command,
// a fault, the fault reset edge), to which state. Pure and constexpr; the client picks its
// controlwords from it (drive.hpp), and tests/unit/drivers/test_cia402_tables.cpp checks it
// against the statusword and controlword tables of statusword.hpp.
#include <array>
#include <cstdint>
#include <optional>

#include "teleop/drivers/cia402/statusword.hpp"

namespace teleop::drivers::cia402 {

enum class TransitionTrigger : std::uint8_t {
  automatic,         // the drive moves by itself (0, 1, 14; 12 after a quick stop completes)
  command,           // a controlword command (bits 0-3) of `commands`
  fault,             // a fault occurs (13)
  fault_reset_edge,  // the rising edge of controlword bit 7 (15)
};

// A set of ControlCommands, one bit each.
[[nodiscard]] constexpr std::uint8_t command_bit(ControlCommand command) noexcept {
  return static_cast<std::uint8_t>(1U << static_cast<unsigned>(command));
}

struct Transition {
  std::uint8_t number;
  DriveState from;  // `unknown`: any state (transition 13) or none (transition 0: the start)
  DriveState to;
  TransitionTrigger trigger;
  std::uint8_t commands;     // command: the ControlCommands that take it (command_bit())
  std::uint16_t controlword; // the controlword the client sends for it (0 when automatic/fault)
};

inline constexpr std::array<Transition, 17> kTransitions{{
    {0, DriveState::unknown, DriveState::not_ready_to_switch_on, TransitionTrigger::automatic, 0, 0},
    {1, DriveState::not_ready_to_switch_on, DriveState::switch_on_disabled,
     TransitionTrigger::automatic, 0, 0},
    {2, DriveState::switch_on_disabled, DriveState::ready_to_switch_on, TransitionTrigger::command,
     command_bit(ControlCommand::shutdown), controlword::shutdown},
    // "Switch on + enable operation" (0x0F) from ready to switch on takes 3 first, then 4.
    {3, DriveState::ready_to_switch_on, DriveState::switched_on, TransitionTrigger::command,
     static_cast<std::uint8_t>(command_bit(ControlCommand::switch_on) |
                               command_bit(ControlCommand::enable_operation)),
     controlword::switch_on},
    {4, DriveState::switched_on, DriveState::operation_enabled, TransitionTrigger::command,
     command_bit(ControlCommand::enable_operation), controlword::enable_operation},
    {5, DriveState::operation_enabled, DriveState::switched_on, TransitionTrigger::command,
     command_bit(ControlCommand::switch_on), controlword::disable_operation},
    {6, DriveState::switched_on, DriveState::ready_to_switch_on, TransitionTrigger::command,
     command_bit(ControlCommand::shutdown), controlword::shutdown},
    {7, DriveState::ready_to_switch_on, DriveState::switch_on_disabled, TransitionTrigger::command,
     static_cast<std::uint8_t>(command_bit(ControlCommand::disable_voltage) |
                               command_bit(ControlCommand::quick_stop)),
     controlword::disable_voltage},
    {8, DriveState::operation_enabled, DriveState::ready_to_switch_on, TransitionTrigger::command,
     command_bit(ControlCommand::shutdown), controlword::shutdown},
    {9, DriveState::operation_enabled, DriveState::switch_on_disabled, TransitionTrigger::command,
     command_bit(ControlCommand::disable_voltage), controlword::disable_voltage},
    {10, DriveState::switched_on, DriveState::switch_on_disabled, TransitionTrigger::command,
     static_cast<std::uint8_t>(command_bit(ControlCommand::disable_voltage) |
                               command_bit(ControlCommand::quick_stop)),
     controlword::disable_voltage},
    {11, DriveState::operation_enabled, DriveState::quick_stop_active, TransitionTrigger::command,
     command_bit(ControlCommand::quick_stop), controlword::quick_stop},
    {12, DriveState::quick_stop_active, DriveState::switch_on_disabled, TransitionTrigger::command,
     command_bit(ControlCommand::disable_voltage), controlword::disable_voltage},
    {13, DriveState::unknown, DriveState::fault_reaction_active, TransitionTrigger::fault, 0, 0},
    {14, DriveState::fault_reaction_active, DriveState::fault, TransitionTrigger::automatic, 0, 0},
    {15, DriveState::fault, DriveState::switch_on_disabled, TransitionTrigger::fault_reset_edge, 0,
     controlword::fault_reset},
    {16, DriveState::quick_stop_active, DriveState::operation_enabled, TransitionTrigger::command,
     command_bit(ControlCommand::enable_operation), controlword::enable_operation},
}};

// Transition `number` (0..16) of the table.
[[nodiscard]] constexpr const Transition& transition(std::uint8_t number) noexcept {
  return kTransitions[number < kTransitions.size() ? number : 0];
}

// The commanded transition (2-12, 15, 16) that `controlword`, following `previous`, takes out of
// `from`; nullopt when the command leaves the state as it is. The fault reset edge acts only in
// fault; 16 (quick stop active → operation enabled) is optional in CiA 402 and listed, so a caller
// that does not want it checks the number.
[[nodiscard]] constexpr std::optional<Transition> commanded_transition(
    DriveState from, std::uint16_t previous, std::uint16_t controlword) noexcept {
  if (from == DriveState::fault) {
    if (is_fault_reset_edge(previous, controlword)) return kTransitions[15];
    return std::nullopt;
  }
  const std::uint8_t bit = command_bit(decode_controlword(controlword));
  for (const Transition& t : kTransitions) {
    if (t.trigger == TransitionTrigger::command && t.from == from && (t.commands & bit) != 0) return t;
  }
  return std::nullopt;
}

}  // namespace teleop::drivers::cia402
