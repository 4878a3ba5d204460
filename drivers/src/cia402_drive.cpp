// The CiA 402 drive client: boot (NMT, SDO configuration), the state machine to operation enabled
// and back, fault handling, heartbeat and EMCY through the canopen consumers, the cyclic PDOs.
// Above 500 lines because the start-up sequence (device check, SDO configuration, power-up) and its
// failure messages read best in one place.
#include <cstdio>
#include <utility>

#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers::cia402 {
namespace {

// The heartbeat timeout a configuration gives: its own, or three producer periods.
std::int64_t heartbeat_timeout_of(const DriveConfig& config) noexcept {
  const std::int64_t producer_ns = static_cast<std::int64_t>(config.heartbeat_producer_ms) * 1'000'000;
  return config.heartbeat_timeout_ns > 0 ? config.heartbeat_timeout_ns : 3 * producer_ns;
}

using canopen::NmtCommand;
using canopen::NmtState;

constexpr std::uint32_t kCobIdInvalid = 0x80000000U;  // bit 31 of a PDO COB-ID: PDO disabled
constexpr std::uint8_t kTransmissionSynchronous = 1;  // every SYNC
constexpr std::uint16_t kRpdo1Communication = 0x1400;  // CiA 301 RPDO1 communication parameter
constexpr std::uint8_t kEventTimer = 5;                // its sub-index 5: event timer (deadline)

std::string node_label(const DriveConfig& config) {
  std::string label = "node " + std::to_string(config.node);
  if (!config.name.empty()) label += " (" + config.name + ")";
  return label;
}

[[noreturn]] void invalid(const DriveConfig& config, const std::string& what) {
  throw Error(ErrorKind::parameter, "drive " + node_label(config) + ": " + what);
}

// How far up the power state machine a state is, for the way down: a step is satisfied when the
// drive is at or below its target.
int power_rank(DriveState state) noexcept {
  switch (state) {
    case DriveState::not_ready_to_switch_on:
    case DriveState::switch_on_disabled:
      return 0;
    case DriveState::ready_to_switch_on:
      return 1;
    case DriveState::switched_on:
      return 2;
    default:
      return 3;  // operation enabled, quick stop active, unknown
  }
}

std::string_view nmt_state_name(NmtState state) noexcept {
  switch (state) {
    case NmtState::boot_up:
      return "boot-up";
    case NmtState::stopped:
      return "stopped";
    case NmtState::operational:
      return "operational";
    case NmtState::pre_operational:
      return "pre-operational";
  }
  return "unknown";
}

long long to_ms(std::int64_t ns) noexcept { return static_cast<long long>(ns / 1'000'000); }

// The client's own writes, in order; `sdo:` entries come after these.
void append_mapping_writes(std::vector<SdoWrite>& writes, std::uint16_t communication,
                           std::uint16_t mapping_object, const canopen::PdoMapping& mapping) {
  const std::uint32_t cob_id = mapping.cob_id;
  const auto add = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) {
    SdoWrite w;
    w.index = index;
    w.subindex = sub;
    w.value = value;
    w.size = size;
    writes.push_back(w);
  };
  // CiA 301 order: disable the PDO, clear the mapping, map, set the count, type, re-enable.
  add(communication, 1, cob_id | kCobIdInvalid, 4);
  add(mapping_object, 0, 0, 1);
  for (std::uint8_t i = 0; i < mapping.count; ++i) {
    const canopen::PdoEntry& entry = mapping.entries[i];
    const std::uint32_t value = (static_cast<std::uint32_t>(entry.index) << 16U) |
                                (static_cast<std::uint32_t>(entry.subindex) << 8U) | entry.bits;
    add(mapping_object, static_cast<std::uint8_t>(i + 1), value, 4);
  }
  add(mapping_object, 0, mapping.count, 1);
  add(communication, 2, kTransmissionSynchronous, 1);
  add(communication, 1, cob_id, 4);
}

// Device checks (CiA 301 / 402 objects).
constexpr std::uint16_t kDeviceType = 0x1000;
constexpr std::uint16_t kIdentity = 0x1018;
constexpr std::uint16_t kSupportedDriveModes = 0x6502;
constexpr std::uint16_t kErrorCode = 0x603F;
constexpr std::uint32_t kCia402Profile = 0x0192;  // 0x1000 low 16 bits: device profile number

// 0x6502's bit of a mode of operation (CiA 402: bit n-1 for modes 1..11); -1: no bit.
int supported_mode_bit(std::int8_t mode) noexcept { return mode >= 1 && mode <= 11 ? mode - 1 : -1; }

std::uint32_t size_mask(std::uint8_t size) noexcept {
  return size >= 4 ? 0xFFFF'FFFFU : (std::uint32_t{1} << (8U * size)) - 1U;
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08X", v);
  return buf;
}

// The modes 0x6502 lists, in words.
std::string supported_modes_text(std::uint32_t modes) {
  static constexpr std::array<std::string_view, 11> kNames{
      "profile position (pp)", "velocity (vl)", "profile velocity (pv)", "profile torque (tq)", "",
      "homing (hm)", "interpolated position (ip)", "cyclic synchronous position (csp)",
      "cyclic synchronous velocity (csv)", "cyclic synchronous torque (cst)",
      "cyclic synchronous torque with commutation angle (cstca)"};
  std::string text;
  for (std::size_t bit = 0; bit < kNames.size(); ++bit) {
    if ((modes & (1U << bit)) == 0 || kNames[bit].empty()) continue;
    if (!text.empty()) text += ", ";
    text += kNames[bit];
  }
  if ((modes & 0xFFFF'0000U) != 0) text += std::string(text.empty() ? "" : ", ") + "manufacturer-specific modes";
  return text.empty() ? "none" : text;
}

}  // namespace

std::string_view identity_field_name(IdentityField field) noexcept {
  switch (field) {
    case IdentityField::vendor:
      return "vendor";
    case IdentityField::product:
      return "product";
    case IdentityField::revision:
      return "revision";
    case IdentityField::serial:
      return "serial";
  }
  return "unknown";
}

std::string_view step_name(DriveStep step) noexcept {
  switch (step) {
    case DriveStep::idle:
      return "idle";
    case DriveStep::reset_communication:
      return "NMT reset communication";
    case DriveStep::configure:
      return "SDO configuration";
    case DriveStep::nmt_start:
      return "NMT start";
    case DriveStep::fault_reset:
      return "fault reset";
    case DriveStep::shutdown:
      return "shutdown";
    case DriveStep::switch_on:
      return "switch on";
    case DriveStep::enable_operation:
      return "enable operation";
    case DriveStep::operation_enabled:
      return "operation enabled";
    case DriveStep::disable_operation:
      return "disable operation";
    case DriveStep::stopped:
      return "stopped";
    case DriveStep::quick_stop:
      return "quick stop";
    case DriveStep::quick_stopped:
      return "quick stopped";
    case DriveStep::disabled:
      return "disabled";
    case DriveStep::failed:
      return "failed";
  }
  return "unknown step";
}

DriveClient::DriveClient(DriveConfig config)
    : config_(std::move(config)),
      sdo_(config_.node, config_.cob_ids, config_.sdo_timeout_ns),
      pdo_(config_.node, config_.cob_ids),
      heartbeat_(config_.node, config_.cob_ids),
      emcy_(config_.node, config_.cob_ids) {
  if (config_.node < 1 || config_.node > 127) invalid(config_, "node id must be 1..127");
  if (config_.boot_up_timeout_ns <= 0) invalid(config_, "boot_up_timeout must be > 0");
  if (config_.sdo_timeout_ns <= 0) invalid(config_, "sdo_timeout must be > 0");
  if (config_.state_timeout_ns <= 0) invalid(config_, "state_timeout must be > 0");
  const std::int64_t producer_ns = std::int64_t{config_.heartbeat_producer_ms} * 1'000'000;
  heartbeat_timeout_ns_ = heartbeat_timeout_of(config_);
  if (producer_ns > 0 && heartbeat_timeout_ns_ <= producer_ns) {
    invalid(config_, "heartbeat_timeout (" + std::to_string(to_ms(heartbeat_timeout_ns_)) +
                         " ms) must exceed the producer time (" +
                         std::to_string(config_.heartbeat_producer_ms) + " ms)");
  }
  if (config_.consumer_heartbeat_node > 127)
    invalid(config_, "consumer_heartbeat_node must be 0..127");
  if (config_.consumer_heartbeat_node != 0 && config_.consumer_heartbeat_ms == 0) {
    invalid(config_, "consumer_heartbeat_ms must be > 0 when consumer_heartbeat_node is set");
  }

  if (config_.check_device) {
    if (supported_mode_bit(config_.mode_of_operation) < 0) {
      invalid(config_, "mode_of_operation " + std::to_string(config_.mode_of_operation) +
                           " has no bit in 0x6502 to check");
    }
    boot_[boot_count_++] = {BootKind::device_type, kDeviceType, 0, 0, 0, -1};
    boot_[boot_count_++] = {BootKind::supported_modes, kSupportedDriveModes, 0, 0, 0, -1};
    for (std::uint8_t sub = 1; sub <= kIdentityFields; ++sub) {
      boot_[boot_count_++] = {BootKind::identity, kIdentity, sub, 0, 0, -1};
    }
  } else if (config_.identity.any()) {
    invalid(config_, "an identity to check needs check_device");
  }
  std::vector<SdoWrite> writes;
  const auto add = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) {
    SdoWrite w;
    w.index = index;
    w.subindex = sub;
    w.value = value;
    w.size = size;
    writes.push_back(w);
  };
  add(object::modes_of_operation, 0, static_cast<std::uint8_t>(config_.mode_of_operation), 1);
  add(object::producer_heartbeat_time, 0, config_.heartbeat_producer_ms, 2);
  if (config_.consumer_heartbeat_node != 0) {
    add(object::consumer_heartbeat_time, 1,
        (std::uint32_t{config_.consumer_heartbeat_node} << 16U) | config_.consumer_heartbeat_ms, 4);
  }
  if (config_.write_pdo_mapping) {
    append_mapping_writes(writes, 0x1800, 0x1A00, pdo_.tpdo1());
    append_mapping_writes(writes, 0x1801, 0x1A01, pdo_.tpdo2());
    append_mapping_writes(writes, 0x1400, 0x1600, pdo_.rpdo1());
  }
  if (config_.rpdo_deadline_ms != 0) {
    // After the mapping (which disables and re-enables RPDO1): the event timer may be written
    // while the PDO is valid, and monitoring starts with the next RPDO1 the drive receives.
    add(kRpdo1Communication, kEventTimer, config_.rpdo_deadline_ms, 2);
  }
  const std::size_t own_writes = writes.size();
  for (const SdoWrite& extra : config_.extra_sdo_writes) {
    if (extra.size < 1 || extra.size > 4) {
      char object[32];
      std::snprintf(object, sizeof object, "0x%04X:%02X", unsigned{extra.index},
                    unsigned{extra.subindex});
      invalid(config_, std::string("extra SDO write ") + object + ": size must be 1..4 bytes");
    }
    writes.push_back(extra);
  }
  if (writes.size() > kMaxSdoWrites) {
    invalid(config_, std::to_string(writes.size()) + " SDO writes, at most " +
                         std::to_string(kMaxSdoWrites) + " fit");
  }
  for (std::size_t i = 0; i < writes.size(); ++i) {
    const SdoWrite& w = writes[i];
    const int entry = i < own_writes ? -1 : static_cast<int>(i - own_writes);
    boot_[boot_count_++] = {BootKind::write, w.index, w.subindex, w.value, w.size, entry};
    // A drive may accept a write and keep another value (clamped, or a read-only mirror):
    // every `sdo:` entry is read back.
    if (entry >= 0) boot_[boot_count_++] = {BootKind::read_back, w.index, w.subindex, w.value, w.size, entry};
  }
}

bool DriveClient::busy() const noexcept { return sequence_ != DriveSequence::none; }

void DriveClient::enter(DriveStep step, std::int64_t now_ns) noexcept {
  step_ = step;
  step_started_ns_ = now_ns;
  statusword_seen_in_step_ = false;
  fault_reset_edge_low_sent_ = false;
}

void DriveClient::queue(const CanFrame& frame) noexcept {
  if (queued_count_ == queued_.size()) {
    ++counters_.outbox_overflows;
    return;
  }
  queued_[queued_count_++] = frame;
}

void DriveClient::fail(FailureReason reason, std::int64_t now_ns) noexcept {
  failure_.step = step_;
  failure_.reason = reason;
  failure_.sequence = sequence_;
  failure_.sdo = sdo_.result();
  failure_.statusword = pdo_.feedback().statusword;
  failure_.have_statusword = pdo_.feedback().ever_received;
  failure_.controlword = last_controlword_;
  failure_.waited_ns = now_ns - step_started_ns_;
  failure_.last_emcy = emcy_.last();
  failure_.last_nmt_state = heartbeat_.status().last_state();
  failure_.sdo_entry = step_ == DriveStep::configure && next_sdo_ < boot_count_ ? boot_[next_sdo_].entry : -1;
  failure_.error_code = std::exchange(failure_error_code_, std::nullopt);
  if (reason == FailureReason::identity_mismatch) {
    const auto field = static_cast<std::size_t>(failure_identity_field_);
    failure_.identity_field = failure_identity_field_;
    failure_.identity_expected = config_.identity.fields[field].value_or(0);
    failure_.identity_found = identity_.fields[field];
  }
  reading_error_code_ = false;
  if (sdo_.busy()) (void)sdo_.cancel();  // the transfer no longer matters
  // Leave the drive without power rather than in whatever the last command was.
  if (nmt_started_) {
    last_controlword_ = controlword::disable_voltage;
    queue(pdo_.command_frame(controlword::disable_voltage, 0));
  }
  step_ = DriveStep::failed;
  sequence_ = DriveSequence::none;
}

// A fault during the start-up: the drive has no power stage enabled, so there is time to ask it
// why (0x603F error code) before failing; the message then gives the code in words.
void DriveClient::fail_with_error_code(FailureReason reason, std::int64_t now_ns) noexcept {
  if (sequence_ != DriveSequence::startup || !nmt_started_ || reading_error_code_ || sdo_.busy()) {
    return fail(reason, now_ns);
  }
  const auto request = sdo_.start_upload(kErrorCode, 0, now_ns);
  if (!request) return fail(reason, now_ns);
  queue(*request);
  reading_error_code_ = true;
  pending_failure_ = reason;
}

bool DriveClient::begin_startup(std::int64_t now_ns) noexcept {
  if (step_ != DriveStep::idle && step_ != DriveStep::stopped && step_ != DriveStep::failed)
    return false;
  if (sdo_.busy()) (void)sdo_.cancel();
  failure_ = Failure{};
  pdo_ = DrivePdo(config_.node, config_.cob_ids);  // no stale feedback from an earlier run
  heartbeat_.reset();  // not monitored until the producer time is written
  emcy_.reset();
  nmt_started_ = false;
  last_controlword_ = 0;
  next_sdo_ = 0;
  identity_ = DeviceIdentity{};
  reading_error_code_ = false;
  pending_failure_ = FailureReason::none;
  fault_resets_left_ = config_.fault_reset_attempts;
  sequence_ = DriveSequence::startup;
  nmt_reset_sent_ = false;
  queue(canopen::encode_nmt({NmtCommand::reset_communication, config_.node}, config_.cob_ids));
  enter(DriveStep::reset_communication, now_ns);
  return true;
}

bool DriveClient::begin_enable(std::int64_t now_ns) noexcept {
  if (step_ != DriveStep::disabled && step_ != DriveStep::quick_stopped) return false;
  sequence_ = DriveSequence::enable;
  enter(DriveStep::shutdown, now_ns);
  return true;
}

bool DriveClient::begin_shutdown(std::int64_t now_ns) noexcept {
  if (!nmt_started_ || sequence_ == DriveSequence::shutdown) return false;
  if (step_ == DriveStep::failed) failure_ = Failure{};
  sequence_ = DriveSequence::shutdown;
  enter(DriveStep::disable_operation, now_ns);
  return true;
}

bool DriveClient::begin_quick_stop(std::int64_t now_ns) noexcept {
  if (!nmt_started_ || sequence_ == DriveSequence::quick_stop) return false;
  if (step_ == DriveStep::failed) failure_ = Failure{};
  sequence_ = DriveSequence::quick_stop;
  enter(DriveStep::quick_stop, now_ns);
  return true;
}

bool DriveClient::abort_startup(std::int64_t now_ns) noexcept {
  if (sequence_ != DriveSequence::startup || nmt_started_) return false;
  // Not NMT-started: the power stage was never enabled. Stop the node so that it stays so.
  if (sdo_.busy()) (void)sdo_.cancel();
  queue(canopen::encode_nmt({NmtCommand::stop, config_.node}, config_.cob_ids));
  sequence_ = DriveSequence::none;
  enter(DriveStep::stopped, now_ns);
  return true;
}

bool DriveClient::begin_fault_reset(std::int64_t now_ns) noexcept {
  if (!nmt_started_ || sequence_ == DriveSequence::fault_reset) return false;
  if (step_ == DriveStep::failed) failure_ = Failure{};
  sequence_ = DriveSequence::fault_reset;
  enter(DriveStep::fault_reset, now_ns);
  return true;
}

void DriveClient::send_next_sdo(std::int64_t now_ns) noexcept {
  if (next_sdo_ < boot_count_) {
    const BootTransfer& t = boot_[next_sdo_];
    const auto request =
        t.kind == BootKind::write ? sdo_.start_download(t.index, t.subindex, t.value, t.size, now_ns)
                                  : sdo_.start_upload(t.index, t.subindex, now_ns);
    if (request) queue(*request);
    return;
  }
  queue(canopen::encode_nmt({NmtCommand::start, config_.node}, config_.cob_ids));
  nmt_started_ = true;
  enter(DriveStep::nmt_start, now_ns);
}

void DriveClient::on_boot_transfer_done(std::int64_t now_ns) noexcept {
  const canopen::SdoResult& r = sdo_.result();
  const BootTransfer& t = boot_[next_sdo_];
  switch (t.kind) {
    case BootKind::device_type:
      // Mandatory in CiA 301: a node without it is no CANopen drive either.
      if (!r.ok()) return fail(FailureReason::not_a_drive, now_ns);
      identity_.device_type_read = true;
      identity_.device_type = r.value;
      if ((r.value & 0xFFFFU) != kCia402Profile) return fail(FailureReason::not_a_drive, now_ns);
      break;
    case BootKind::supported_modes:
      // Optional in CiA 402; without it the 0x6060 write is the only check (a warning).
      if (r.ok()) {
        identity_.supported_modes_read = true;
        identity_.supported_modes = r.value;
        const int bit = supported_mode_bit(config_.mode_of_operation);
        if ((r.value & (1U << static_cast<unsigned>(bit))) == 0)
          return fail(FailureReason::mode_not_supported, now_ns);
      }
      break;
    case BootKind::identity: {
      const auto field = static_cast<std::size_t>(t.subindex - 1);
      if (t.subindex == 1) identity_.identity_read = r.ok();
      if (r.ok()) identity_.fields[field] = r.value;
      const auto& expected = config_.identity.fields[field];
      if (expected && identity_.fields[field] != expected) {
        failure_identity_field_ = static_cast<IdentityField>(field);
        return fail(FailureReason::identity_mismatch, now_ns);
      }
      // Sub 1 (vendor) is mandatory: without it there is no 0x1018 to read further, but the
      // fields still expected are each a mismatch (expected, found none).
      if (t.subindex == 1 && !r.ok()) {
        for (std::size_t f = 1; f < kIdentityFields; ++f) {
          if (config_.identity.fields[f]) {
            failure_identity_field_ = static_cast<IdentityField>(f);
            return fail(FailureReason::identity_mismatch, now_ns);
          }
        }
        next_sdo_ += kIdentityFields - 1;
      }
      break;
    }
    case BootKind::write:
      if (!r.ok()) return fail(FailureReason::sdo_abort, now_ns);
      if (r.index == object::producer_heartbeat_time && config_.heartbeat_producer_ms > 0) {
        heartbeat_.monitor(heartbeat_timeout_ns_, now_ns);  // the node must heartbeat from now on
      }
      break;
    case BootKind::read_back:
      if (!r.ok()) return fail(FailureReason::sdo_abort, now_ns);
      if ((r.value & size_mask(t.size)) != (t.value & size_mask(t.size)))
        return fail(FailureReason::readback_mismatch, now_ns);
      break;
  }
  ++next_sdo_;
  send_next_sdo(now_ns);
}

DriveFeed DriveClient::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  const canopen::HeartbeatEvent hb = heartbeat_.on_frame(frame, now_ns);
  if (hb.kind == canopen::HeartbeatEventKind::other_node) return DriveFeed::not_for_us;
  if (hb.kind != canopen::HeartbeatEventKind::none) {
    on_heartbeat(hb, now_ns);
    return DriveFeed::taken;
  }
  switch (emcy_.on_frame(frame, now_ns)) {
    case canopen::EmcyFeed::other_node:
      return DriveFeed::not_for_us;
    case canopen::EmcyFeed::received:
      counters_.emergencies = emcy_.counters().errors;  // the consumer's count, shown here too
      return DriveFeed::taken;
    case canopen::EmcyFeed::not_emcy:
      break;
  }
  switch (sdo_.on_frame(frame)) {
    case canopen::SdoFeed::not_for_us:
      break;
    case canopen::SdoFeed::ignored:
      ++counters_.frames_ignored;
      return DriveFeed::rejected;
    case canopen::SdoFeed::progressed:
      return DriveFeed::taken;  // a segment; poll() sends the next request
    case canopen::SdoFeed::completed:
      if (step_ == DriveStep::configure) {
        on_boot_transfer_done(now_ns);
      } else if (reading_error_code_) {
        if (sdo_.result().ok()) failure_error_code_ = static_cast<std::uint16_t>(sdo_.result().value);
        reading_error_code_ = false;
        fail(pending_failure_, now_ns);
      }
      return DriveFeed::taken;
  }
  switch (pdo_.on_frame(frame, now_ns)) {
    case PdoFeed::status:
      if (nmt_started_) {
        on_statusword(now_ns);
        return DriveFeed::taken;
      }
      ++counters_.frames_ignored;  // a TPDO before NMT start: stale or foreign
      return DriveFeed::rejected;
    case PdoFeed::malformed:
      ++counters_.frames_ignored;
      return DriveFeed::rejected;
    case PdoFeed::motion:
      return DriveFeed::taken;
    case PdoFeed::not_for_us:
      break;
  }
  return DriveFeed::not_for_us;
}

// The consumer has recorded the state and restarted its timeout (not for a boot-up); what is
// left is what the heartbeat means for the sequence.
void DriveClient::on_heartbeat(const canopen::HeartbeatEvent& hb, std::int64_t now_ns) noexcept {
  const bool resting_inactive =
      step_ == DriveStep::idle || step_ == DriveStep::stopped || step_ == DriveStep::failed;
  if (hb.state == NmtState::boot_up) {
    // A boot-up that arrives before our NMT reset went out is the node's power-on one (or an
    // older one still queued): not the answer to the reset, and no reason to fail either.
    if (step_ == DriveStep::reset_communication && !nmt_reset_sent_) return;
    if (step_ == DriveStep::reset_communication) {
      enter(DriveStep::configure, now_ns);
      send_next_sdo(now_ns);
    } else if (!resting_inactive) {
      fail(FailureReason::unexpected_boot_up, now_ns);
    }
    return;
  }
  // A TPDO1 proves the node was operational; a later heartbeat saying otherwise means someone
  // else changed its NMT state.
  if (!resting_inactive && nmt_started_ && pdo_.feedback().ever_received &&
      hb.state != NmtState::operational) {
    fail(FailureReason::unexpected_nmt_state, now_ns);
  }
}

void DriveClient::on_statusword(std::int64_t now_ns) noexcept {
  statusword_seen_in_step_ = true;
  if (reading_error_code_) return;  // failing; only the 0x603F answer is awaited
  const DriveState state = pdo_.feedback().state();
  const bool fault = is_fault(state);
  const bool going_down = sequence_ == DriveSequence::shutdown;
  // Bit 9 clear: the drive is under local control and ignores our controlwords. It may report
  // any state meanwhile, so the way up does not advance on it (the step's timeout says why).
  const bool remote = (pdo_.feedback().statusword & statusword_bit::remote) != 0;
  switch (step_) {
    case DriveStep::nmt_start:
      if (!fault) {
        enter(DriveStep::shutdown, now_ns);
      } else if (fault_resets_left_ > 0) {
        --fault_resets_left_;
        enter(DriveStep::fault_reset, now_ns);
      } else {
        fail_with_error_code(FailureReason::drive_fault, now_ns);
      }
      return;
    case DriveStep::fault_reset:
      // Only a non-fault state after the rising edge counts as cleared.
      if (!fault && last_controlword_ == controlword::fault_reset) {
        if (sequence_ == DriveSequence::startup) {
          enter(DriveStep::shutdown, now_ns);
        } else {
          enter(DriveStep::disabled, now_ns);
          sequence_ = DriveSequence::none;
        }
      }
      return;
    case DriveStep::shutdown:
      if (fault) {
        fail_with_error_code(FailureReason::drive_fault, now_ns);
      } else if (going_down && power_rank(state) <= 1) {
        queue(canopen::encode_nmt({NmtCommand::stop, config_.node}, config_.cob_ids));
        nmt_started_ = false;
        enter(DriveStep::stopped, now_ns);
        sequence_ = DriveSequence::none;
      } else if (!going_down && remote && state == DriveState::ready_to_switch_on) {
        enter(DriveStep::switch_on, now_ns);
      }
      return;
    case DriveStep::switch_on:
      if (fault) {
        fail_with_error_code(FailureReason::drive_fault, now_ns);
      } else if (remote && state == DriveState::switched_on) {
        enter(DriveStep::enable_operation, now_ns);
      }
      return;
    case DriveStep::enable_operation:
      if (fault) {
        fail_with_error_code(FailureReason::drive_fault, now_ns);
      } else if (remote && state == DriveState::operation_enabled) {
        enter(DriveStep::operation_enabled, now_ns);
        sequence_ = DriveSequence::none;
      }
      return;
    case DriveStep::operation_enabled:
      // Only these are failures: the statusword's other bits (warning 7, manufacturer 8, 14, 15,
      // target reached 10, internal limit 11) are outside the state's mask and do not count.
      if (fault) {
        fail(FailureReason::drive_fault, now_ns);
      } else if (state != DriveState::operation_enabled) {
        fail(FailureReason::unexpected_state, now_ns);
      } else if (!remote) {
        fail(FailureReason::not_remote, now_ns);  // switched to local control while running
      }
      return;
    case DriveStep::disable_operation:
      if (fault) {
        fail(FailureReason::drive_fault, now_ns);
      } else if (power_rank(state) <= 2) {
        enter(DriveStep::shutdown, now_ns);
      }
      return;
    case DriveStep::quick_stop:
      if (fault) {
        fail(FailureReason::drive_fault, now_ns);
      } else if (state == DriveState::quick_stop_active || power_rank(state) == 0) {
        enter(DriveStep::quick_stopped, now_ns);
        sequence_ = DriveSequence::none;
      }
      return;
    case DriveStep::idle:
    case DriveStep::reset_communication:
    case DriveStep::configure:
    case DriveStep::stopped:
    case DriveStep::quick_stopped:
    case DriveStep::disabled:
    case DriveStep::failed:
      return;  // resting or not yet operational: the statusword is recorded, nothing to do
  }
}

// Sends what the SDO client has to send now (a segment request, an abort); true when the
// transfer in progress has just timed out.
bool DriveClient::sdo_timed_out(std::int64_t now_ns) noexcept {
  const bool was_busy = sdo_.busy();
  if (auto frame = sdo_.poll(now_ns)) queue(*frame);
  return was_busy && sdo_.status() == canopen::SdoStatus::timed_out;
}

// Why a step's target did not come: a drive that ignores the bus (remote clear) or has no power
// stage voltage (STO) says so in its statusword; only the way up needs either.
FailureReason DriveClient::power_up_timeout_reason() const noexcept {
  const bool going_up = step_ == DriveStep::shutdown || step_ == DriveStep::switch_on ||
                        step_ == DriveStep::enable_operation;
  if (!going_up || sequence_ == DriveSequence::shutdown) return FailureReason::state_timeout;
  const std::uint16_t sw = pdo_.feedback().statusword;
  if ((sw & statusword_bit::remote) == 0) return FailureReason::not_remote;
  if ((sw & statusword_bit::voltage_enabled) == 0) return FailureReason::voltage_missing;
  return FailureReason::state_timeout;
}

std::uint16_t DriveClient::step_controlword() const noexcept {
  if (reading_error_code_) return controlword::disable_voltage;  // failing after a fault
  const bool in_quick_stop = pdo_.feedback().state() == DriveState::quick_stop_active;
  switch (step_) {
    case DriveStep::fault_reset:
      return fault_reset_edge_low_sent_ ? controlword::fault_reset : controlword::disable_voltage;
    case DriveStep::shutdown:
    case DriveStep::disable_operation:
      // Quick stop active only leaves through disable voltage (CiA 402 transition 12).
      if (in_quick_stop) return controlword::disable_voltage;
      return step_ == DriveStep::shutdown ? controlword::shutdown : controlword::disable_operation;
    case DriveStep::switch_on:
      return controlword::switch_on;
    case DriveStep::enable_operation:
      return controlword::enable_operation;
    case DriveStep::quick_stop:
      return controlword::quick_stop;
    default:
      return last_controlword_;
  }
}

void DriveClient::check_timeouts(std::int64_t now_ns) noexcept {
  const bool resting_inactive =
      step_ == DriveStep::idle || step_ == DriveStep::stopped || step_ == DriveStep::failed;
  if (resting_inactive) return;
  if (heartbeat_.poll(now_ns)) {
    fail(FailureReason::heartbeat_lost, now_ns);
    return;
  }
  if (reading_error_code_) {
    if (sdo_timed_out(now_ns)) fail(pending_failure_, now_ns);  // without the code: no answer
    return;
  }
  const std::int64_t waited = now_ns - step_started_ns_;
  switch (step_) {
    case DriveStep::reset_communication:
      if (waited > config_.boot_up_timeout_ns) fail(FailureReason::no_boot_up, now_ns);
      return;
    case DriveStep::configure:
      if (sdo_timed_out(now_ns)) fail(FailureReason::sdo_timeout, now_ns);
      return;
    case DriveStep::nmt_start:
      if (waited > config_.state_timeout_ns) fail(FailureReason::no_feedback, now_ns);
      return;
    case DriveStep::fault_reset:
      if (waited > config_.state_timeout_ns) {
        if (is_fault(pdo_.feedback().state())) {
          fail_with_error_code(FailureReason::fault_not_cleared, now_ns);
        } else {
          fail(FailureReason::state_timeout, now_ns);
        }
      }
      return;
    case DriveStep::shutdown:
    case DriveStep::switch_on:
    case DriveStep::enable_operation:
    case DriveStep::disable_operation:
    case DriveStep::quick_stop:
      if (waited > config_.state_timeout_ns) {
        fail(statusword_seen_in_step_ ? power_up_timeout_reason() : FailureReason::no_feedback, now_ns);
      }
      return;
    default:
      return;
  }
}

std::span<const CanFrame> DriveClient::poll(std::int64_t now_ns) noexcept {
  check_timeouts(now_ns);
  // The caller sends what this call returns; in reset_communication that includes the reset.
  if (step_ == DriveStep::reset_communication) nmt_reset_sent_ = true;
  switch (step_) {
    case DriveStep::fault_reset:
    case DriveStep::shutdown:
    case DriveStep::switch_on:
    case DriveStep::enable_operation:
    case DriveStep::disable_operation:
    case DriveStep::quick_stop: {
      const std::uint16_t command = step_controlword();
      if (step_ == DriveStep::fault_reset) fault_reset_edge_low_sent_ = true;
      last_controlword_ = command;
      queue(pdo_.command_frame(command, 0));
      break;
    }
    default:
      break;
  }
  const std::size_t count = queued_count_;
  for (std::size_t i = 0; i < count; ++i) outgoing_[i] = queued_[i];
  queued_count_ = 0;
  return {outgoing_.data(), count};
}

std::string DriveClient::failure_message() const {
  if (step_ != DriveStep::failed) return {};
  return describe_failure(config_, failure_);
}

std::string DriveClient::describe_identity(const DriveConfig& config, const DeviceIdentity& id) {
  std::string text = node_label(config) + ": ";
  if (!id.device_type_read) return text + "device not checked (check_device off)";
  text += "device type " + hex32(id.device_type) + " (CiA 402)";
  if (id.supported_modes_read) text += ", supported modes " + supported_modes_text(id.supported_modes);
  for (std::size_t i = 0; i < kIdentityFields; ++i) {
    if (id.fields[i]) text += ", " + std::string(identity_field_name(static_cast<IdentityField>(i))) + " " + hex32(*id.fields[i]);
  }
  if (!id.supported_modes_read) {
    text += "; warning: no supported drive modes object 0x6502, the mode is checked only by the 0x6060 write";
  }
  if (!id.identity_read) {
    text += "; warning: no identity object 0x1018, so vendor, product, revision and serial are unknown";
  }
  return text;
}

std::string DriveClient::describe_failure(const DriveConfig& config, const Failure& f) {
  const std::string step = std::string(step_name(f.step));
  char buf[160];
  if (f.reason == FailureReason::not_a_drive) {
    // The device answers CANopen but is something else (an I/O module, a sensor, a gateway).
    std::string text = node_label(config) + " is not a CiA 402 drive: ";
    if (!f.sdo.ok()) return text + "no device type: " + canopen::describe(f.sdo, config.sdo_timeout_ns);
    std::snprintf(buf, sizeof buf, "device type 0x%08X (profile %u in its low 16 bits, a drive has 402)",
                  f.sdo.value, f.sdo.value & 0xFFFFU);
    return text + buf;
  }
  std::string text = node_label(config) + ": ";
  // What the step waited for, for the timeouts' messages.
  const auto target_text = [&]() -> std::string {
    switch (f.step) {
      case DriveStep::shutdown:
        return f.sequence == DriveSequence::shutdown ? "ready to switch on or lower" : "ready to switch on";
      case DriveStep::switch_on:
      case DriveStep::disable_operation:
        return "switched on";
      case DriveStep::enable_operation:
        return "operation enabled";
      case DriveStep::quick_stop:
        return "quick stop active";
      case DriveStep::fault_reset:
        return "fault cleared";
      default:
        return "the target state";
    }
  };
  const auto no_target_text = [&] {
    std::snprintf(buf, sizeof buf, "no '%s' within %lld ms after controlword 0x%04X (%s): ",
                  target_text().c_str(), to_ms(config.state_timeout_ns), unsigned{f.controlword},
                  step.c_str());
    return std::string(buf);
  };
  // An `sdo:` entry's failure names where it was configured.
  if (f.sdo_entry >= 0 && static_cast<std::size_t>(f.sdo_entry) < config.extra_sdo_writes.size()) {
    const std::string& origin = config.extra_sdo_writes[static_cast<std::size_t>(f.sdo_entry)].origin;
    text += "sdo entry " + std::to_string(f.sdo_entry) + (origin.empty() ? "" : " at " + origin) + ": ";
  }
  const auto statusword_text = [&] {
    std::snprintf(buf, sizeof buf, "statusword 0x%04X (%s)", unsigned{f.statusword},
                  std::string(state_name(decode_statusword(f.statusword))).c_str());
    return std::string(buf);
  };
  switch (f.reason) {
    case FailureReason::none:
      text += "failed";
      break;
    case FailureReason::no_boot_up:
      text += "no boot-up within " + std::to_string(to_ms(config.boot_up_timeout_ns)) +
              " ms after NMT reset communication";
      break;
    case FailureReason::sdo_abort:
    case FailureReason::sdo_timeout:
      text += canopen::describe(f.sdo, config.sdo_timeout_ns);
      if (f.reason == FailureReason::sdo_abort && f.sdo.index == kRpdo1Communication &&
          f.sdo.subindex == kEventTimer) {
        // Without it a stall of teleopd leaves the last torque acting until the next RPDO.
        text += ": the drive lacks RPDO deadline monitoring (0x1400:05 event timer), needed to bound "
                "a stall of teleopd (safety.drive_deadline_ms); its communication-error reaction 0x6007 "
                "would be the fallback, which teleopd does not implement";
      }
      break;
    case FailureReason::no_feedback:
      std::snprintf(buf, sizeof buf, "no statusword (TPDO1 0x%03X) within %lld ms ",
                    unsigned{default_tpdo1(config.node, config.cob_ids).cob_id}, to_ms(config.state_timeout_ns));
      text += buf;
      if (f.step == DriveStep::nmt_start) {
        text += "after NMT start";
      } else {
        std::snprintf(buf, sizeof buf, "during %s (controlword 0x%04X)", step.c_str(),
                      unsigned{f.controlword});
        text += buf;
      }
      break;
    case FailureReason::state_timeout:
      text += no_target_text();  // before statusword_text(), which reuses buf
      text += statusword_text();
      break;
    case FailureReason::voltage_missing:
      text += no_target_text();
      text += statusword_text();
      text += " shows voltage disabled (bit 4 clear): STO (safe torque off) is active or the power "
              "stage has no supply; release STO and power the drive";
      break;
    case FailureReason::not_remote:
      text += "not under network control: ";
      text += statusword_text();
      text += " has the remote bit 9 clear during " + step +
              ", so the drive ignores teleopd's controlwords; switch it to bus (CANopen) control";
      break;
    case FailureReason::not_a_drive:
      break;  // formatted above
    case FailureReason::mode_not_supported: {
      const int bit = supported_mode_bit(config.mode_of_operation);
      const std::string mode = bit >= 0 ? supported_modes_text(1U << static_cast<unsigned>(bit)) : "the mode";
      std::snprintf(buf, sizeof buf, "does not support %s (mode %d): 0x6502 supported drive modes is 0x%08X: ",
                    mode.c_str(), int{config.mode_of_operation}, f.sdo.value);
      text += buf;
      text += supported_modes_text(f.sdo.value);
      break;
    }
    case FailureReason::identity_mismatch: {
      const auto sub = static_cast<unsigned>(f.identity_field) + 1;
      std::snprintf(buf, sizeof buf, "identity %s (0x1018:%02X): expected 0x%08X, found ",
                    std::string(identity_field_name(f.identity_field)).c_str(), sub, f.identity_expected);
      text += buf;
      if (f.identity_found) {
        text += hex32(*f.identity_found);
      } else {
        std::snprintf(buf, sizeof buf, "none (the drive has no 0x1018:%02X)", sub);
        text += buf;
      }
      break;
    }
    case FailureReason::readback_mismatch:
      std::snprintf(buf, sizeof buf, "SDO write 0x%04X:%02X = %u was accepted but reads back %u",
                    unsigned{f.sdo.index}, unsigned{f.sdo.subindex},
                    f.sdo_entry >= 0 && static_cast<std::size_t>(f.sdo_entry) < config.extra_sdo_writes.size()
                        ? config.extra_sdo_writes[static_cast<std::size_t>(f.sdo_entry)].value
                        : 0U,
                    f.sdo.value);
      text += buf;
      break;
    case FailureReason::drive_fault:
      std::snprintf(buf, sizeof buf, "fault during %s (statusword 0x%04X)", step.c_str(),
                    unsigned{f.statusword});
      text += buf;
      break;
    case FailureReason::fault_not_cleared:
      std::snprintf(buf, sizeof buf,
                    "fault reset did not clear the fault within %lld ms (statusword 0x%04X)",
                    to_ms(config.state_timeout_ns), unsigned{f.statusword});
      text += buf;
      break;
    case FailureReason::heartbeat_lost:
      text += "heartbeat lost during " + step + ": none within " +
              std::to_string(to_ms(heartbeat_timeout_of(config))) + " ms";
      if (f.last_nmt_state)
        text += " (last NMT state " + std::string(nmt_state_name(*f.last_nmt_state)) + ")";
      break;
    case FailureReason::unexpected_boot_up:
      text += "unexpected boot-up during " + step + ": the node reset";
      break;
    case FailureReason::unexpected_nmt_state:
      text += "heartbeat reports NMT state " +
              std::string(f.last_nmt_state ? nmt_state_name(*f.last_nmt_state) : "unknown") +
              " during " + step + ", expected operational";
      break;
    case FailureReason::unexpected_state:
      text += "left operation enabled: ";
      text += statusword_text();
      break;
  }
  if (f.error_code) {
    std::snprintf(buf, sizeof buf, "; error code (0x603F) 0x%04X ", unsigned{*f.error_code});
    text += buf + std::string(canopen::emcy_text(*f.error_code));
  }
  if (f.last_emcy && f.last_emcy->error_code != 0) {
    text += "; last " + canopen::describe(*f.last_emcy);
  }
  return text;
}

}  // namespace teleop::drivers::cia402
