// One emulated CiA 402 drive: its object dictionary and SDO server, NMT, the CiA 402 state machine,
// the monitors (SYNC, RPDO deadline, heartbeat consumer) and the cyclic PDOs. Above 500 lines
// because a node is one state machine whose parts read each other's state.
#include "teleop/sim/drive_node.hpp"

#include <algorithm>
#include <string>

#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/error.hpp"

namespace teleop::sim {
namespace {

using drivers::CanFrame;
using drivers::canopen::NmtCommand;
using drivers::canopen::NmtState;
using drivers::canopen::SdoKind;
using drivers::canopen::SdoMessage;
using Command = drivers::cia402::ControlCommand;
using drivers::cia402::DriveState;
namespace abort_code = drivers::canopen::sdo_abort;
namespace object = drivers::canopen::object;

std::uint32_t mapping_entry(const drivers::canopen::PdoEntry& entry) noexcept {
  return (std::uint32_t{entry.index} << 16U) | (std::uint32_t{entry.subindex} << 8U) | entry.bits;
}

// Error register (0x1001) bits for an EMCY code (CiA 301 table 47): generic always, plus the class.
std::uint8_t error_register_bits(std::uint16_t error_code) noexcept {
  std::uint8_t bits = 0x01;  // generic error
  switch (error_code & 0xF000U) {
    case 0x2000: bits |= 0x02; break;  // current
    case 0x3000: bits |= 0x04; break;  // voltage
    case 0x4000: bits |= 0x08; break;  // temperature
    case 0x8000: bits |= 0x10; break;  // communication
    case 0xF000: bits |= 0x80; break;  // manufacturer specific
    default: break;
  }
  return bits;
}

constexpr std::int64_t kNever = INT64_MAX;
constexpr std::int64_t kMsNs = 1'000'000;

}  // namespace

const char* fault_cause_name(FaultCause cause) noexcept {
  switch (cause) {
    case FaultCause::none: return "none";
    case FaultCause::heartbeat_lost: return "master heartbeat lost";
    case FaultCause::sync_lost: return "SYNC lost";
    case FaultCause::injected: return "injected";
    case FaultCause::rpdo_timeout: return "RPDO timeout";
  }
  return "unknown";
}

DriveNode::DriveNode(drivers::CanBus& bus, const DriveNodeOptions& options)
    : bus_(bus),
      options_(options),
      sdo_request_id_(static_cast<std::uint16_t>(options.cob_ids.sdo_request_base + options.node)),
      sdo_response_id_(static_cast<std::uint16_t>(options.cob_ids.sdo_response_base + options.node)),
      heartbeat_id_(static_cast<std::uint16_t>(options.cob_ids.heartbeat_base + options.node)),
      emcy_id_(static_cast<std::uint16_t>(options.cob_ids.emcy_base + options.node)),
      rated_torque_mnm_(options.rated_torque_mnm) {
  if (options.node < 1 || options.node > 127) {
    throw Error(ErrorKind::parameter, "drive node " + std::to_string(options.node) + ": node id must be 1..127");
  }
  if (options.rated_torque_mnm == 0) {
    throw Error(ErrorKind::parameter, "drive node " + std::to_string(options.node) + ": rated torque must be > 0");
  }
  if (options.sync_timeout_ns < 0) {
    throw Error(ErrorKind::parameter, "drive node " + std::to_string(options.node) + ": sync timeout must be >= 0");
  }
  for (const std::string* text : {&options.device_name, &options.hardware_version, &options.software_version}) {
    if (text->size() > kMaxValueBytes) {
      throw Error(ErrorKind::parameter, "drive node " + std::to_string(options.node) + ": '" + *text +
                                            "' is longer than " + std::to_string(kMaxValueBytes) + " bytes");
    }
  }
  if (options.quirks.fault_at_power_on != 0 && options.quirks.fault_at_power_on < drivers::canopen::emcy_first_error_code) {
    throw Error(ErrorKind::parameter, "drive node " + std::to_string(options.node) +
                                          ": fault_at_power_on must be an error code 0x1000..0xFFFF");
  }
  const drivers::canopen::PdoMapping defaults[kPdoSlots] = {
      drivers::cia402::default_rpdo1(options.node, options.cob_ids),
      drivers::cia402::default_tpdo1(options.node, options.cob_ids),
      drivers::cia402::default_tpdo2(options.node, options.cob_ids),
      drivers::cia402::default_tpdo3(options.node, options.cob_ids)};
  for (std::size_t slot = 0; slot < kPdoSlots; ++slot) {
    PdoObjects& pdo = default_pdos_[slot];
    pdo.cob_id = defaults[slot].cob_id;
    pdo.transmission_type = 1;
    pdo.count = defaults[slot].count;
    for (std::size_t i = 0; i < pdo.entries.size(); ++i) pdo.entries[i] = mapping_entry(defaults[slot].entries[i]);
  }
  reset_communication();
}

// ---- sending ------------------------------------------------------------------------------------

void DriveNode::send(const CanFrame& frame) noexcept {
  if (bus_.send(frame) != drivers::SendStatus::sent) ++counters_.send_failures;
}

void DriveNode::send_emcy(std::uint16_t error_code) noexcept {
  last_emcy_code_ = error_code;
  if (nmt_ != NmtState::pre_operational && nmt_ != NmtState::operational) return;
  send(drivers::canopen::encode_emcy({options_.node, error_code, error_register_, {}}, options_.cob_ids));
  ++counters_.emcys_sent;
}

void DriveNode::send_sdo_abort(std::uint16_t index, std::uint8_t subindex, std::uint32_t code) noexcept {
  SdoMessage abort{SdoKind::abort, options_.node, index, subindex, 0, 0, code};
  send(drivers::canopen::encode_sdo(abort, false, options_.cob_ids));
  ++counters_.sdo_aborts_sent;
}

// ---- NMT --------------------------------------------------------------------------------------

void DriveNode::power_on(std::int64_t now_ns) noexcept {
  powered_ = true;
  reset_application();
  reset_communication();
  boot(now_ns);
}

void DriveNode::boot(std::int64_t now_ns) noexcept {
  set_nmt(NmtState::boot_up);
  transfer_.kind = SdoTransfer::Kind::none;
  boot_pending_ = false;
  if (!faults_.boot_up) return;  // stuck in initialisation: the master sees no boot-up
  if (options_.quirks.late_boot_ms > 0) {
    // A slow initialisation: silent (no SDO, no heartbeat) until the boot-up goes out at poll().
    boot_pending_ = true;
    boot_due_ns_ = now_ns + std::int64_t{options_.quirks.late_boot_ms} * kMsNs;
    return;
  }
  send_boot_up(now_ns);
}

void DriveNode::send_boot_up(std::int64_t now_ns) noexcept {
  boot_pending_ = false;
  send(drivers::canopen::encode_heartbeat({options_.node, NmtState::boot_up}, options_.cob_ids));
  ++counters_.boot_ups_sent;
  set_nmt(NmtState::pre_operational);
  next_heartbeat_ns_ = now_ns + std::int64_t{heartbeat_ms_} * 1'000'000;
  // A fault present since power-on is announced as soon as EMCY may be sent.
  if (power_ == DriveState::fault && error_code_ != 0) send_emcy(error_code_);
}

void DriveNode::reset_communication() noexcept {
  pdos_ = default_pdos_;
  // TPDO3 keeps its default COB-ID (the only one accepted); off, only the valid bit differs.
  if (!options_.tpdo3) pdos_[kTpdo3].cob_id |= kPdoDisabled;
  heartbeat_ms_ = options_.default_heartbeat_ms;
  consumer_ = 0;
  consumer_armed_ = false;
  rpdo_pending_ = false;
  rpdo_deadline_armed_ = false;  // 0x1400:05 is back to 0 with the PDO objects
}

void DriveNode::reset_application() noexcept {
  power_ = DriveState::switch_on_disabled;
  controlword_ = 0;
  pending_controlword_ = 0;
  mode_ = 0;
  target_torque_ = 0;
  latched_torque_ = 0;
  rated_torque_mnm_ = options_.rated_torque_mnm;
  max_torque_ = options_.max_torque_per_mille;
  torque_clamped_ = false;
  error_register_ = 0;
  error_code_ = 0;
  fault_cause_ = FaultCause::none;
  power_pending_ = false;
  quirk_syncs_ = 0;
  if (options_.quirks.fault_at_power_on != 0) {
    // A fault the drive found while initialising (an encoder, a supply): in fault from the start.
    power_ = DriveState::fault;
    error_code_ = options_.quirks.fault_at_power_on;
    error_register_ = error_register_bits(error_code_);
    fault_cause_ = FaultCause::injected;
  }
}

void DriveNode::set_nmt(NmtState state) noexcept {
  // Without NMT operational nobody commands the drive: switch the power stage off.
  if (nmt_ == NmtState::operational && state != NmtState::operational && power_ != DriveState::fault) {
    power_ = DriveState::switch_on_disabled;
    power_pending_ = false;
  }
  if (state != NmtState::operational) rpdo_pending_ = false;
  nmt_ = state;
}

FrameFeed DriveNode::on_nmt(const drivers::canopen::NmtMessage& message, std::int64_t now_ns) noexcept {
  if (message.node != 0 && message.node != options_.node) return FrameFeed::not_for_us;
  switch (message.command) {
    case NmtCommand::reset_node:
      reset_application();
      reset_communication();
      boot(now_ns);
      return FrameFeed::handled;
    case NmtCommand::reset_communication:
      reset_communication();
      boot(now_ns);
      return FrameFeed::handled;
    default: break;
  }
  if (nmt_ == NmtState::boot_up) return FrameFeed::unexpected;  // not booted: only resets act
  switch (message.command) {
    case NmtCommand::start: set_nmt(NmtState::operational); break;
    case NmtCommand::stop: set_nmt(NmtState::stopped); break;
    case NmtCommand::enter_pre_operational: set_nmt(NmtState::pre_operational); break;
    default: break;
  }
  return FrameFeed::handled;
}

// ---- frame dispatch -----------------------------------------------------------------------------

FrameFeed DriveNode::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  if (!powered_ || frame.error) return FrameFeed::not_for_us;
  const drivers::canopen::CobIds& ids = options_.cob_ids;
  FrameFeed feed = FrameFeed::not_for_us;
  if (frame.id == ids.nmt && !frame.extended) {
    if (const auto message = drivers::canopen::decode_nmt(frame, ids)) {
      feed = on_nmt(*message, now_ns);
    } else {
      feed = FrameFeed::malformed;
    }
  } else if (frame.id == ids.sync && !frame.extended) {
    feed = drivers::canopen::is_sync(frame, ids) ? FrameFeed::sync : FrameFeed::malformed;
    if (feed == FrameFeed::sync) return feed;  // counted in on_sync()
  } else if (frame.extended) {
    feed = FrameFeed::not_for_us;  // every id of the profile is an 11-bit one
  } else if (frame.id == sdo_request_id_) {
    feed = on_sdo_frame(frame, now_ns);
  } else if (frame.id == (pdos_[kRpdo1].cob_id & 0x7FFU)) {
    feed = on_rpdo1(frame, now_ns);
  } else if (consumer_node() != 0 && frame.id == options_.cob_ids.heartbeat_base + consumer_node()) {
    if (drivers::canopen::decode_heartbeat(frame, ids)) {
      on_consumer_heartbeat(now_ns);
      feed = FrameFeed::handled;
    } else {
      feed = FrameFeed::malformed;
    }
  } else if (frame.id == sdo_response_id_ || frame.id == heartbeat_id_ || frame.id == emcy_id_ ||
             frame.id == (pdos_[kTpdo1].cob_id & 0x7FFU) || frame.id == (pdos_[kTpdo2].cob_id & 0x7FFU)) {
    feed = FrameFeed::unexpected;  // someone else transmits on our ids: a node id collision
  } else {
    for (std::size_t i = 1; i < ids.rpdo_base.size(); ++i) {
      if (frame.id == ids.rpdo_base[i] + options_.node) feed = FrameFeed::unexpected;  // unmapped RPDO
    }
  }
  switch (feed) {
    case FrameFeed::handled: ++counters_.frames_handled; break;
    case FrameFeed::malformed: ++counters_.malformed; break;
    case FrameFeed::unexpected: ++counters_.unexpected; break;
    case FrameFeed::not_for_us:
    case FrameFeed::sync: break;
  }
  return feed;
}

FrameFeed DriveNode::on_rpdo1(const CanFrame& frame, std::int64_t now_ns) noexcept {
  std::array<std::int64_t, 2> values{};
  const auto mapping = drivers::cia402::default_rpdo1(options_.node, options_.cob_ids);
  if (!drivers::canopen::decode_pdo(mapping, frame, values)) return FrameFeed::malformed;
  if (nmt_ != NmtState::operational || !pdo_active(kRpdo1)) return FrameFeed::unexpected;
  // An RPDO that comes after the deadline finds the drive already in fault (its timer does not
  // wait for this node to look at it).
  supervise(now_ns);
  pending_controlword_ = static_cast<std::uint16_t>(values[0]);
  target_torque_ = static_cast<std::int16_t>(values[1]);
  rpdo_pending_ = true;
  // CiA 301: deadline monitoring runs from the first RPDO after the event timer was set.
  rpdo_deadline_armed_ = pdos_[kRpdo1].event_timer_ms > 0;
  last_rpdo_ns_ = now_ns;
  return FrameFeed::handled;
}

void DriveNode::on_consumer_heartbeat(std::int64_t now_ns) noexcept {
  supervise(now_ns);  // a heartbeat after the consumer time comes too late to prevent the fault
  consumer_armed_ = true;
  consumer_last_ns_ = now_ns;
}

bool DriveNode::pdo_active(PdoSlot slot) const noexcept {
  const PdoObjects& pdo = pdos_[slot];
  return (pdo.cob_id & kPdoDisabled) == 0 && pdo.count == default_pdos_[slot].count;
}

// ---- CiA 402 ------------------------------------------------------------------------------------

std::uint16_t DriveNode::statusword() const noexcept {
  // Remote: controlled over the bus. Voltage: the power stage has its supply from switch on
  // disabled up, and in fault (CiA 402 leaves bit 4 open in switch on disabled; with it set there,
  // a drive that is merely slow to leave switch on disabled is not mistaken for STO low).
  const DriveQuirks& q = options_.quirks;
  const bool voltage = power_ != DriveState::not_ready_to_switch_on && !q.voltage_missing;
  const bool enabled = power_ == DriveState::operation_enabled;
  namespace bit = drivers::cia402::statusword_bit;
  std::uint16_t flags = 0;
  if (!q.remote_clear) flags |= bit::remote;
  if (voltage) flags |= bit::voltage_enabled;
  if (q.warning_toggle && ((quirk_syncs_ / 64U) % 2U) == 1U) flags |= 0x0080U;  // bit 7 warning
  if (q.manufacturer_bits) {
    flags |= 0xC000U;                                         // bits 14, 15
    if (((quirk_syncs_ / 32U) % 2U) == 1U) flags |= 0x0100U;  // bit 8
  }
  if (enabled && q.target_reached) flags |= 0x0400U;                          // bit 10
  if (enabled && (q.internal_limit || torque_clamped_)) flags |= 0x0800U;     // bit 11
  return drivers::cia402::encode_statusword(power_, flags);
}

bool DriveNode::producing() const noexcept {
  return powered_ && nmt_ == NmtState::operational && power_ == DriveState::operation_enabled;
}

std::int16_t DriveNode::applied_torque_per_mille() const noexcept {
  if (!producing()) return 0;
  const int compensation = options_.quirks.friction_compensation_per_mille;
  if (compensation == 0 || velocity_ == 0) return latched_torque_;
  return static_cast<std::int16_t>(std::clamp(latched_torque_ + (velocity_ > 0 ? compensation : -compensation), -32768, 32767));
}

// The monitors' expiries, each INT64_MAX when it is off. Each expires strictly after its time
// (poll: now - last > timeout), so the torque acts up to and including that instant.
std::int64_t DriveNode::rpdo_deadline_ns() const noexcept {
  const std::uint16_t ms = pdos_[kRpdo1].event_timer_ms;
  return rpdo_deadline_armed_ && ms > 0 ? last_rpdo_ns_ + std::int64_t{ms} * kMsNs : kNever;
}
std::int64_t DriveNode::sync_deadline_ns() const noexcept {
  return options_.sync_timeout_ns > 0 ? last_sync_ns_ + options_.sync_timeout_ns : kNever;
}
std::int64_t DriveNode::consumer_deadline_ns() const noexcept {
  const auto ms = static_cast<std::uint16_t>(consumer_ & 0xFFFFU);
  return consumer_armed_ && ms > 0 ? consumer_last_ns_ + std::int64_t{ms} * kMsNs : kNever;
}

std::int64_t DriveNode::monitor_cutoff_ns() const noexcept {
  if (!producing()) return kNever;
  return std::min({rpdo_deadline_ns(), sync_deadline_ns(), consumer_deadline_ns()});
}

std::int16_t DriveNode::torque_at(std::int64_t t_ns) const noexcept {
  if (t_ns < off_ns_) return off_torque_;  // cut at off_ns_, noticed later: it acted until then
  return t_ns < monitor_cutoff_ns() ? applied_torque_per_mille() : std::int16_t{0};
}

std::int64_t DriveNode::next_torque_change_ns(std::int64_t t_ns) const noexcept {
  std::int64_t next = kNever;
  if (off_ns_ > t_ns) next = off_ns_;
  const std::int64_t cutoff = monitor_cutoff_ns();
  if (cutoff > t_ns && cutoff < next) next = cutoff;
  return next;
}

void DriveNode::apply_controlword(std::uint16_t controlword, std::int64_t now_ns) noexcept {
  const bool fault_reset_edge = drivers::cia402::is_fault_reset_edge(controlword_, controlword);
  controlword_ = controlword;
  if (options_.quirks.remote_clear) {
    ++counters_.commands_refused;  // local control: the bus's controlword does nothing
    return;
  }
  if (power_ == DriveState::fault || power_ == DriveState::fault_reaction_active) {
    if (!fault_reset_edge) return;
    if (options_.quirks.fault_at_power_on != 0 && error_code_ == options_.quirks.fault_at_power_on &&
        !options_.quirks.fault_clearable) {
      send_emcy(error_code_);  // the cause is still there: the fault stays, announced again
      return;
    }
    power_ = DriveState::switch_on_disabled;  // transition 15
    power_pending_ = false;
    error_register_ = 0;
    error_code_ = 0;
    fault_cause_ = FaultCause::none;
    send_emcy(emcy_code::error_reset);
    return;
  }
  // slow_transitions_ms: the state machine works on the state the drive is heading for; the
  // statusword shows it once the transition's time is up (poll()).
  const DriveState shown = power_;
  if (power_pending_) power_ = pending_power_;
  const DriveState before = power_;
  const bool cst = mode_ == drivers::cia402::kModeCyclicSynchronousTorque;
  const auto enable = [&] {
    if (!cst) {
      ++counters_.enables_refused;
      power_ = DriveState::switched_on;  // refused: stays (or ends) switched on
    } else if (faults_.fault_on_enable) {
      raise_fault(FaultCause::injected, emcy_code::over_current, now_ns);
    } else {
      power_ = DriveState::operation_enabled;
      last_rpdo_ns_ = now_ns;  // the deadline runs from here (an enable by SDO has no RPDO)
    }
  };
  const Command command = drivers::cia402::decode_controlword(controlword);
  switch (power_) {
    case DriveState::not_ready_to_switch_on:
    case DriveState::switch_on_disabled:
      if (command == Command::shutdown && options_.quirks.voltage_missing) {
        ++counters_.commands_refused;  // STO low: no power stage to switch on
      } else if (command == Command::shutdown) {
        power_ = DriveState::ready_to_switch_on;  // 2
      }
      break;
    case DriveState::ready_to_switch_on:
      if ((command == Command::switch_on || command == Command::enable_operation) && faults_.ignores_switch_on) {
        ++counters_.commands_refused;  // transition 3 not carried out
        break;
      }
      if (command == Command::switch_on) power_ = DriveState::switched_on;  // 3
      if (command == Command::enable_operation) enable();                   // 3 + 4
      if (command == Command::disable_voltage || command == Command::quick_stop) {
        power_ = DriveState::switch_on_disabled;  // 7
      }
      break;
    case DriveState::switched_on:
      if (command == Command::enable_operation) enable();                       // 4
      if (command == Command::shutdown) power_ = DriveState::ready_to_switch_on;  // 6
      if (command == Command::disable_voltage || command == Command::quick_stop) {
        power_ = DriveState::switch_on_disabled;  // 10
      }
      break;
    case DriveState::operation_enabled:
      if (command == Command::switch_on) power_ = DriveState::switched_on;          // 5
      if (command == Command::shutdown) power_ = DriveState::ready_to_switch_on;    // 8
      if (command == Command::disable_voltage) power_ = DriveState::switch_on_disabled;  // 9
      if (command == Command::quick_stop) power_ = DriveState::quick_stop_active;   // 11
      break;
    case DriveState::quick_stop_active:
      if (command == Command::disable_voltage) power_ = DriveState::switch_on_disabled;  // 12
      break;
    default: break;
  }
  const std::uint32_t slow_ms = options_.quirks.slow_transitions_ms;
  if (slow_ms == 0 || power_ == DriveState::fault) {
    power_pending_ = false;
    return;
  }
  if (power_ == shown) {
    power_pending_ = false;  // back where it is: nothing to show
  } else if (!power_pending_ || power_ != before) {
    pending_power_ = power_;  // a new destination: its time starts now
    power_pending_ = true;
    power_due_ns_ = now_ns + std::int64_t{slow_ms} * kMsNs;
  }
  power_ = shown;
}

void DriveNode::raise_fault(FaultCause cause, std::uint16_t error_code, std::int64_t now_ns,
                            std::int64_t off_ns) noexcept {
  // The plant has been integrated up to the last SYNC at most: keep the torque that acted until
  // the fault (a monitor's expiry), so that it is not taken away before it went off.
  if (producing() && latched_torque_ != 0) {
    off_ns_ = off_ns == INT64_MIN ? now_ns : off_ns;
    off_torque_ = latched_torque_;
  }
  power_ = DriveState::fault;  // the fault reaction is immediate: torque off
  power_pending_ = false;
  latched_torque_ = 0;
  error_code_ = error_code;
  fault_cause_ = cause;
  error_register_ = static_cast<std::uint8_t>(error_register_ | error_register_bits(error_code));
  send_emcy(error_code);
}

void DriveNode::inject_fault(std::uint16_t error_code, std::int64_t now_ns) noexcept {
  raise_fault(FaultCause::injected, error_code, now_ns);
}

void DriveNode::quick_stop_input(std::int64_t now_ns) noexcept {
  if (power_ != DriveState::operation_enabled) return;
  set_power(DriveState::quick_stop_active, now_ns);  // transition 11, from the input
}

void DriveNode::set_power(DriveState state, std::int64_t now_ns) noexcept {
  if (state == DriveState::operation_enabled && power_ != DriveState::operation_enabled) {
    last_rpdo_ns_ = now_ns;  // the deadline runs from the enable the master sees
  }
  power_ = state;
}

// ---- cyclic -------------------------------------------------------------------------------------

void DriveNode::on_sync(std::int64_t now_ns) noexcept {
  if (!powered_ || nmt_ == NmtState::boot_up) return;
  // A monitor that expired before this SYNC has cut the torque: the SYNC must not latch a new one.
  supervise(now_ns);
  ++counters_.syncs;
  ++quirk_syncs_;
  last_sync_ns_ = now_ns;
  if (nmt_ != NmtState::operational) return;
  if (rpdo_pending_) {
    apply_controlword(pending_controlword_, now_ns);
    rpdo_pending_ = false;
  } else if (power_ == DriveState::operation_enabled) {
    ++counters_.syncs_without_rpdo;
  }
  // The newest target torque (RPDO or SDO) acts from this SYNC to the next one.
  // 0x6072 limits it (CiA 402); the statusword says so (bit 11, internal limit active).
  const std::int16_t limit = static_cast<std::int16_t>(std::min<std::uint16_t>(max_torque_, 0x7FFF));
  const std::int16_t target = std::clamp<std::int16_t>(target_torque_, static_cast<std::int16_t>(-limit), limit);
  torque_clamped_ = target != target_torque_;
  latched_torque_ = power_ == DriveState::operation_enabled ? target : std::int16_t{0};
}

void DriveNode::set_motion(std::int32_t position_counts, std::int32_t velocity) noexcept {
  position_counts_ = position_counts;
  velocity_ = velocity;
}

void DriveNode::send_tpdos() noexcept {
  if (!powered_ || nmt_ != NmtState::operational || !faults_.tpdos) return;
  if (pdo_active(kTpdo1)) {
    const std::array<std::int64_t, 2> values{statusword(), position_counts_};
    send(drivers::canopen::encode_pdo(drivers::cia402::default_tpdo1(options_.node, options_.cob_ids), values));
    ++counters_.tpdos_sent;
  }
  if (pdo_active(kTpdo2)) {
    const std::array<std::int64_t, 2> values{velocity_, applied_torque_per_mille()};
    send(drivers::canopen::encode_pdo(drivers::cia402::default_tpdo2(options_.node, options_.cob_ids), values));
    ++counters_.tpdos_sent;
  }
  if (pdo_active(kTpdo3) && faults_.tpdo3) {
    const std::array<std::int64_t, 1> values{digital_inputs_};
    send(drivers::canopen::encode_pdo(drivers::cia402::default_tpdo3(options_.node, options_.cob_ids), values));
    ++counters_.tpdos_sent;
  }
}

void DriveNode::poll(std::int64_t now_ns) noexcept {
  if (powered_ && boot_pending_ && now_ns >= boot_due_ns_) send_boot_up(now_ns);
  if (!powered_ || nmt_ == NmtState::boot_up) return;
  if (power_pending_ && now_ns >= power_due_ns_) {
    power_pending_ = false;
    set_power(pending_power_, now_ns);
  }
  if (transfer_.kind != SdoTransfer::Kind::none && options_.sdo_timeout_ns > 0 &&
      now_ns - transfer_.last_ns > options_.sdo_timeout_ns) {
    // The client went silent in a segmented transfer: end it, and say so (CiA 301).
    transfer_.kind = SdoTransfer::Kind::none;
    send_sdo_abort(transfer_.entry->index, transfer_.entry->subindex, drivers::canopen::sdo_abort::timeout);
  }
  if (heartbeat_ms_ > 0 && now_ns >= next_heartbeat_ns_) {
    if (faults_.heartbeat) {
      send(drivers::canopen::encode_heartbeat({options_.node, nmt_}, options_.cob_ids));
      ++counters_.heartbeats_sent;
    }
    // Fixed schedule without bursts: a late poll sends one heartbeat, not the missed ones.
    const std::int64_t period_ns = std::int64_t{heartbeat_ms_} * 1'000'000;
    next_heartbeat_ns_ += period_ns;
    if (next_heartbeat_ns_ <= now_ns) next_heartbeat_ns_ = now_ns + period_ns;
  }
  supervise(now_ns);
}

void DriveNode::supervise(std::int64_t now_ns) noexcept {
  if (!powered_ || nmt_ == NmtState::boot_up) return;
  // Several may have expired while nobody looked (a stall of the master): the first one to expire
  // is the cause, and the torque went off at its expiry.
  if (producing()) {
    const std::int64_t rpdo = rpdo_deadline_ns();
    const std::int64_t sync = sync_deadline_ns();
    const std::int64_t consumer = consumer_deadline_ns();
    const std::int64_t first = std::min({rpdo, sync, consumer});
    if (first != kNever && now_ns > first) {
      if (first == rpdo) {
        rpdo_deadline_armed_ = false;  // one event per loss; the next RPDO1 re-arms
        raise_fault(FaultCause::rpdo_timeout, emcy_code::rpdo_timeout, now_ns, first);
      } else if (first == sync) {
        raise_fault(FaultCause::sync_lost, emcy_code::sync_lost, now_ns, first);
      } else {
        consumer_armed_ = false;
        raise_fault(FaultCause::heartbeat_lost, emcy_code::heartbeat_lost, now_ns, first);
      }
    }
  }
  // The heartbeat consumer acts in any state (CiA 301): its own EMCY even when already stopped.
  const std::int64_t consumer = consumer_deadline_ns();
  if (consumer != kNever && now_ns > consumer) {
    consumer_armed_ = false;  // one event per loss; the next heartbeat re-arms
    raise_fault(FaultCause::heartbeat_lost, emcy_code::heartbeat_lost, now_ns, consumer);
  }
}

}  // namespace teleop::sim
