// The CiA 402 drive client: boot (NMT, SDO configuration), the state machine to operation enabled
// and back, fault handling, heartbeat and EMCY through the canopen consumers, the cyclic PDOs.
// Above 500 lines because the start-up sequence and its failure messages read best in one place.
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

void append_mapping_writes(std::vector<SdoWrite>& writes, std::uint16_t communication,
                           std::uint16_t mapping_object, const canopen::PdoMapping& mapping) {
  const std::uint32_t cob_id = mapping.cob_id;
  // CiA 301 order: disable the PDO, clear the mapping, map, set the count, type, re-enable.
  writes.push_back({communication, 1, cob_id | kCobIdInvalid, 4});
  writes.push_back({mapping_object, 0, 0, 1});
  for (std::uint8_t i = 0; i < mapping.count; ++i) {
    const canopen::PdoEntry& entry = mapping.entries[i];
    const std::uint32_t value = (static_cast<std::uint32_t>(entry.index) << 16U) |
                                (static_cast<std::uint32_t>(entry.subindex) << 8U) | entry.bits;
    writes.push_back({mapping_object, static_cast<std::uint8_t>(i + 1), value, 4});
  }
  writes.push_back({mapping_object, 0, mapping.count, 1});
  writes.push_back({communication, 2, kTransmissionSynchronous, 1});
  writes.push_back({communication, 1, cob_id, 4});
}

}  // namespace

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

  std::vector<SdoWrite> writes;
  writes.push_back(
      {object::modes_of_operation, 0, static_cast<std::uint8_t>(config_.mode_of_operation), 1});
  writes.push_back({object::producer_heartbeat_time, 0, config_.heartbeat_producer_ms, 2});
  if (config_.consumer_heartbeat_node != 0) {
    writes.push_back(
        {object::consumer_heartbeat_time, 1,
         (std::uint32_t{config_.consumer_heartbeat_node} << 16U) | config_.consumer_heartbeat_ms,
         4});
  }
  if (config_.write_pdo_mapping) {
    append_mapping_writes(writes, 0x1800, 0x1A00, pdo_.tpdo1());
    append_mapping_writes(writes, 0x1801, 0x1A01, pdo_.tpdo2());
    append_mapping_writes(writes, 0x1400, 0x1600, pdo_.rpdo1());
  }
  if (config_.rpdo_deadline_ms != 0) {
    // After the mapping (which disables and re-enables RPDO1): the event timer may be written
    // while the PDO is valid, and monitoring starts with the next RPDO1 the drive receives.
    writes.push_back({kRpdo1Communication, kEventTimer, config_.rpdo_deadline_ms, 2});
  }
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
  for (const SdoWrite& write : writes) sdo_writes_[sdo_write_count_++] = write;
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
  if (sdo_.busy()) (void)sdo_.cancel();  // the transfer no longer matters
  // Leave the drive without power rather than in whatever the last command was.
  if (nmt_started_) {
    last_controlword_ = controlword::disable_voltage;
    queue(pdo_.command_frame(controlword::disable_voltage, 0));
  }
  step_ = DriveStep::failed;
  sequence_ = DriveSequence::none;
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
  if (next_sdo_ < sdo_write_count_) {
    const SdoWrite& write = sdo_writes_[next_sdo_];
    if (auto request =
            sdo_.start_download(write.index, write.subindex, write.value, write.size, now_ns)) {
      queue(*request);
    }
    return;
  }
  queue(canopen::encode_nmt({NmtCommand::start, config_.node}, config_.cob_ids));
  nmt_started_ = true;
  enter(DriveStep::nmt_start, now_ns);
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
    case canopen::SdoFeed::completed:
      if (step_ != DriveStep::configure) return DriveFeed::taken;
      if (!sdo_.result().ok()) {
        fail(FailureReason::sdo_abort, now_ns);
        return DriveFeed::taken;
      }
      if (sdo_.result().index == object::producer_heartbeat_time &&
          config_.heartbeat_producer_ms > 0) {
        heartbeat_.monitor(heartbeat_timeout_ns_, now_ns);  // the node must heartbeat from now on
      }
      ++next_sdo_;
      send_next_sdo(now_ns);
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
  const DriveState state = pdo_.feedback().state();
  const bool fault = is_fault(state);
  const bool going_down = sequence_ == DriveSequence::shutdown;
  switch (step_) {
    case DriveStep::nmt_start:
      if (!fault) {
        enter(DriveStep::shutdown, now_ns);
      } else if (fault_resets_left_ > 0) {
        --fault_resets_left_;
        enter(DriveStep::fault_reset, now_ns);
      } else {
        fail(FailureReason::drive_fault, now_ns);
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
        fail(FailureReason::drive_fault, now_ns);
      } else if (going_down && power_rank(state) <= 1) {
        queue(canopen::encode_nmt({NmtCommand::stop, config_.node}, config_.cob_ids));
        nmt_started_ = false;
        enter(DriveStep::stopped, now_ns);
        sequence_ = DriveSequence::none;
      } else if (!going_down && state == DriveState::ready_to_switch_on) {
        enter(DriveStep::switch_on, now_ns);
      }
      return;
    case DriveStep::switch_on:
      if (fault) {
        fail(FailureReason::drive_fault, now_ns);
      } else if (state == DriveState::switched_on) {
        enter(DriveStep::enable_operation, now_ns);
      }
      return;
    case DriveStep::enable_operation:
      if (fault) {
        fail(FailureReason::drive_fault, now_ns);
      } else if (state == DriveState::operation_enabled) {
        enter(DriveStep::operation_enabled, now_ns);
        sequence_ = DriveSequence::none;
      }
      return;
    case DriveStep::operation_enabled:
      if (fault) {
        fail(FailureReason::drive_fault, now_ns);
      } else if (state != DriveState::operation_enabled) {
        fail(FailureReason::unexpected_state, now_ns);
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

std::uint16_t DriveClient::step_controlword() const noexcept {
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
  const std::int64_t waited = now_ns - step_started_ns_;
  switch (step_) {
    case DriveStep::reset_communication:
      if (waited > config_.boot_up_timeout_ns) fail(FailureReason::no_boot_up, now_ns);
      return;
    case DriveStep::configure:
      if (auto abort = sdo_.poll(now_ns)) {
        queue(*abort);
        fail(FailureReason::sdo_timeout, now_ns);
      }
      return;
    case DriveStep::nmt_start:
      if (waited > config_.state_timeout_ns) fail(FailureReason::no_feedback, now_ns);
      return;
    case DriveStep::fault_reset:
      if (waited > config_.state_timeout_ns) {
        fail(is_fault(pdo_.feedback().state()) ? FailureReason::fault_not_cleared
                                               : FailureReason::state_timeout,
             now_ns);
      }
      return;
    case DriveStep::shutdown:
    case DriveStep::switch_on:
    case DriveStep::enable_operation:
    case DriveStep::disable_operation:
    case DriveStep::quick_stop:
      if (waited > config_.state_timeout_ns) {
        fail(statusword_seen_in_step_ ? FailureReason::state_timeout : FailureReason::no_feedback,
             now_ns);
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

std::string DriveClient::describe_failure(const DriveConfig& config, const Failure& f) {
  const std::string step = std::string(step_name(f.step));
  char buf[160];
  std::string text = node_label(config) + ": ";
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
    case FailureReason::state_timeout: {
      std::string_view target = "the target state";
      switch (f.step) {
        case DriveStep::shutdown:
          target = f.sequence == DriveSequence::shutdown ? "ready to switch on or lower"
                                                         : "ready to switch on";
          break;
        case DriveStep::switch_on:
        case DriveStep::disable_operation:
          target = "switched on";
          break;
        case DriveStep::enable_operation:
          target = "operation enabled";
          break;
        case DriveStep::quick_stop:
          target = "quick stop active";
          break;
        case DriveStep::fault_reset:
          target = "fault cleared";
          break;
        default:
          break;
      }
      std::snprintf(buf, sizeof buf, "no '%s' within %lld ms after controlword 0x%04X (%s): ",
                    std::string(target).c_str(), to_ms(config.state_timeout_ns),
                    unsigned{f.controlword}, step.c_str());
      text += buf;  // before statusword_text(), which reuses buf
      text += statusword_text();
      break;
    }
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
  if (f.last_emcy && f.last_emcy->error_code != 0) {
    text += "; last " + canopen::describe(*f.last_emcy);
  }
  return text;
}

}  // namespace teleop::drivers::cia402
