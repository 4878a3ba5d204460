#pragma once
// A scripted CiA 402 drive for unit tests: answers NMT, SDO expedited writes/reads, heartbeats,
// SYNC-synchronous RPDO1/TPDO1/TPDO2, and walks the CiA 402 power state machine. Knobs make it
// misbehave (no boot-up, SDO abort or silence, fault on enable, heartbeat stops, ...). It works
// purely on frames: the test moves frames between it and the client (the transport seam).
#include <cstdint>
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"

namespace teleop::drivers::cia402::testing {

class FakeDrive {
 public:
  enum class Power {
    switch_on_disabled,
    ready,
    switched_on,
    operation_enabled,
    quick_stop_active,
    fault
  };

  explicit FakeDrive(canopen::NodeId node) : node_(node) {}

  // --- knobs ---
  bool sends_boot_up = true;
  std::optional<std::pair<std::uint16_t, std::uint32_t>> abort_write;  // index -> abort code
  std::optional<std::uint16_t> silent_on_write;                        // no SDO response
  bool fault_on_enable = false;  // 0x0F from switched on -> fault
  bool fault_sticky = false;     // fault reset does not clear it
  bool ignores_switch_on = false;
  bool sends_tpdos = true;
  std::int64_t heartbeat_stops_at_ns = -1;  // stop producing after this time
  std::uint16_t emcy_on_fault = 0x2310;
  Power power = Power::switch_on_disabled;
  // Real drives' quirks (tests/unit/drivers/test_cia402_quirks.cpp):
  std::uint16_t status_flags = statusword_bit::remote | statusword_bit::voltage_enabled;
  std::uint16_t toggling_bits = 0;   // XORed into the statusword at every other SYNC
  bool sto_active = false;           // voltage bit clear; shutdown (transition 2) refused
  int transition_delay_syncs = 0;    // a commanded state change takes effect this many SYNCs late
  std::int64_t boot_up_delay_ns = 0; // the boot-up after a reset comes this late (via tick())
  // Accepts a write to this index but keeps this value (a clamped or read-only parameter).
  std::optional<std::pair<std::uint16_t, std::uint32_t>> keeps_value;

  // --- observations ---
  std::vector<canopen::NmtCommand> nmt_received;
  std::vector<canopen::SdoMessage> sdo_writes;
  std::vector<std::uint16_t> controlwords_applied;  // at each SYNC (changes only)
  std::vector<CanFrame> frames_received;
  std::int16_t last_target_torque = 0;
  canopen::NmtState nmt = canopen::NmtState::pre_operational;
  std::map<std::uint32_t, std::uint32_t> objects;  // (index << 8 | sub) -> value
  std::int32_t position = 1000;

  // Remote and voltage enabled in every state, switch on disabled too: masks must cope.
  std::uint16_t statusword() const {
    std::uint16_t flags = status_flags;
    if (sto_active) flags &= static_cast<std::uint16_t>(~statusword_bit::voltage_enabled);
    if (toggle_phase_) flags ^= toggling_bits;
    return encode_statusword(drive_state(), flags);
  }
  DriveState drive_state() const {
    switch (power) {
      case Power::switch_on_disabled:
        return DriveState::switch_on_disabled;
      case Power::ready:
        return DriveState::ready_to_switch_on;
      case Power::switched_on:
        return DriveState::switched_on;
      case Power::operation_enabled:
        return DriveState::operation_enabled;
      case Power::quick_stop_active:
        return DriveState::quick_stop_active;
      case Power::fault:
        return DriveState::fault;
    }
    return DriveState::unknown;
  }

  void on_frame(const CanFrame& frame, std::int64_t now_ns) {
    frames_received.push_back(frame);
    if (auto nmt_msg = canopen::decode_nmt(frame)) {
      if (nmt_msg->node != 0 && nmt_msg->node != node_) return;
      nmt_received.push_back(nmt_msg->command);
      switch (nmt_msg->command) {
        case canopen::NmtCommand::reset_communication:
        case canopen::NmtCommand::reset_node:
          heartbeat_ms_ = 0;
          nmt = canopen::NmtState::pre_operational;
          if (sends_boot_up && boot_up_delay_ns > 0) {
            boot_up_at_ns_ = now_ns + boot_up_delay_ns;
          } else if (sends_boot_up) {
            out_.push_back(canopen::encode_heartbeat({node_, canopen::NmtState::boot_up}));
          }
          break;
        case canopen::NmtCommand::start:
          nmt = canopen::NmtState::operational;
          break;
        case canopen::NmtCommand::stop:
          nmt = canopen::NmtState::stopped;
          break;
        case canopen::NmtCommand::enter_pre_operational:
          nmt = canopen::NmtState::pre_operational;
          break;
      }
      return;
    }
    if (auto sdo = canopen::decode_sdo(frame)) {
      if (!sdo->to_server || sdo->message.node != node_) return;
      handle_sdo(sdo->message);
      return;
    }
    if (canopen::is_sync(frame)) {
      on_sync();
      return;
    }
    if (nmt == canopen::NmtState::operational && frame.id == 0x200U + node_ && frame.size == 4) {
      pending_controlword_ = static_cast<std::uint16_t>(frame.data[0] | (frame.data[1] << 8));
      last_target_torque = static_cast<std::int16_t>(frame.data[2] | (frame.data[3] << 8));
    }
    (void)now_ns;
  }

  // Heartbeat production; call once per millisecond.
  void tick(std::int64_t now_ns) {
    if (boot_up_at_ns_ >= 0 && now_ns >= boot_up_at_ns_) {
      boot_up_at_ns_ = -1;
      out_.push_back(canopen::encode_heartbeat({node_, canopen::NmtState::boot_up}));
    }
    if (heartbeat_ms_ == 0) return;
    if (heartbeat_stops_at_ns >= 0 && now_ns >= heartbeat_stops_at_ns) return;
    if (now_ns >= next_heartbeat_ns_) {
      out_.push_back(canopen::encode_heartbeat({node_, nmt}));
      next_heartbeat_ns_ = now_ns + std::int64_t{heartbeat_ms_} * 1'000'000;
    }
  }

  std::vector<CanFrame> take() { return std::exchange(out_, {}); }
  void go_fault() {
    power = Power::fault;
    out_.push_back(canopen::encode_emcy({node_, emcy_on_fault, 0x03, {}}));
  }

 private:
  void handle_sdo(const canopen::SdoMessage& msg) {
    if (msg.kind == canopen::SdoKind::download_request) {
      sdo_writes.push_back(msg);
      if (silent_on_write && *silent_on_write == msg.index) return;
      if (abort_write && abort_write->first == msg.index) {
        out_.push_back(canopen::encode_sdo(
            {canopen::SdoKind::abort, node_, msg.index, msg.subindex, 0, 0, abort_write->second},
            false));
        return;
      }
      objects[(std::uint32_t{msg.index} << 8) | msg.subindex] =
          keeps_value && keeps_value->first == msg.index ? keeps_value->second : msg.value;
      if (msg.index == 0x1017) {
        heartbeat_ms_ = static_cast<std::uint16_t>(msg.value);
        next_heartbeat_ns_ = 0;
      }
      out_.push_back(canopen::encode_sdo(
          {canopen::SdoKind::download_response, node_, msg.index, msg.subindex, 0, 0, 0}, false));
    } else if (msg.kind == canopen::SdoKind::upload_request) {
      const auto it = objects.find((std::uint32_t{msg.index} << 8) | msg.subindex);
      if (it == objects.end()) {
        out_.push_back(canopen::encode_sdo({canopen::SdoKind::abort, node_, msg.index, msg.subindex,
                                            0, 0, canopen::sdo_abort::no_object},
                                           false));
      } else {
        out_.push_back(canopen::encode_sdo(
            {canopen::SdoKind::upload_response, node_, msg.index, msg.subindex, it->second, 4, 0},
            false));
      }
    }
  }

  void on_sync() {
    if (nmt != canopen::NmtState::operational) return;
    toggle_phase_ = !toggle_phase_;
    if (pending_controlword_) {
      // A slow drive: the controlword must stand this many SYNCs before it acts.
      if (*pending_controlword_ != delayed_controlword_) {
        delayed_controlword_ = *pending_controlword_;
        delay_left_ = transition_delay_syncs;
      }
      if (delay_left_ > 0) {
        --delay_left_;
      } else {
        apply(*pending_controlword_);
      }
      if (controlwords_applied.empty() || controlwords_applied.back() != *pending_controlword_) {
        controlwords_applied.push_back(*pending_controlword_);
      }
      if (delay_left_ == 0) last_controlword_ = *pending_controlword_;
    }
    if (!sends_tpdos) return;
    const std::array<std::int64_t, 2> tpdo1{statusword(), position};
    out_.push_back(canopen::encode_pdo(default_tpdo1(node_), tpdo1));
    const std::array<std::int64_t, 2> tpdo2{-250, last_target_torque};
    out_.push_back(canopen::encode_pdo(default_tpdo2(node_), tpdo2));
  }

  void apply(std::uint16_t cw) {
    if (power == Power::fault) {
      if (is_fault_reset_edge(last_controlword_, cw) && !fault_sticky) {
        power = Power::switch_on_disabled;
      }
      return;
    }
    const ControlCommand command = decode_controlword(cw);
    if (command == ControlCommand::disable_voltage) {
      power = Power::switch_on_disabled;
      return;
    }
    if (command == ControlCommand::quick_stop) {
      const bool stays = power == Power::operation_enabled || power == Power::quick_stop_active;
      power = stays ? Power::quick_stop_active : Power::switch_on_disabled;
      return;
    }
    if (power == Power::quick_stop_active) return;  // only disable voltage leaves it here
    switch (command) {
      case ControlCommand::shutdown:
        if (!sto_active) power = Power::ready;  // with STO low, transition 2 is refused
        break;
      case ControlCommand::switch_on:
        if ((power == Power::ready && !ignores_switch_on) || power == Power::operation_enabled)
          power = Power::switched_on;
        break;
      case ControlCommand::enable_operation:
        if (power == Power::switched_on) {
          if (fault_on_enable)
            go_fault();
          else
            power = Power::operation_enabled;
        } else if (power == Power::ready && !ignores_switch_on) {
          power = Power::switched_on;  // 0x0F from ready: transition 3 (switch on) first
        }
        break;
      default:
        break;
    }
  }

  canopen::NodeId node_;
  std::vector<CanFrame> out_;
  std::uint16_t heartbeat_ms_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
  std::optional<std::uint16_t> pending_controlword_;
  std::uint16_t last_controlword_ = 0;
  bool toggle_phase_ = false;
  std::int64_t boot_up_at_ns_ = -1;
  std::uint16_t delayed_controlword_ = 0xFFFF;
  int delay_left_ = 0;
};

}  // namespace teleop::drivers::cia402::testing
