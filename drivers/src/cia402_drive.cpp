// The CiA 402 drive client's sequencer (drive.hpp): what the client does over time with its boot
// plan (boot_plan.hpp) and CiA 402's transition table (transitions.hpp), on frames and the clock:
// NMT, the plan's SDO transfers, the power state machine to operation enabled and back, fault
// handling, heartbeat and EMCY through the canopen consumers. The messages are in
// cia402_failure_text.cpp.
#include <utility>

#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/cia402/transitions.hpp"

namespace teleop::drivers::cia402 {
namespace {

using canopen::NmtCommand;
using canopen::NmtState;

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

}  // namespace

DriveClient::DriveClient(DriveConfig config)
    : config_(std::move(config)),
      sdo_(config_.node, config_.cob_ids, config_.sdo_timeout_ns),
      pdo_(config_.node, config_.cob_ids),
      heartbeat_(config_.node, config_.cob_ids),
      emcy_(config_.node, config_.cob_ids),
      boot_(make_boot_plan(config_)),
      heartbeat_timeout_ns_(heartbeat_timeout_of(config_)) {}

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
  failure_.sdo_entry = step_ == DriveStep::configure && next_sdo_ < boot_.size() ? boot_.transfers[next_sdo_].entry : -1;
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
  const auto request = sdo_.start_upload(object::error_code, 0, now_ns);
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
  if (next_sdo_ < boot_.size()) {
    const BootTransfer& t = boot_.transfers[next_sdo_];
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
  const BootResult r = check_boot_result(config_, boot_.transfers[next_sdo_], sdo_.result(), identity_);
  if (r.failure != FailureReason::none) {
    failure_identity_field_ = r.identity_field;
    return fail(r.failure, now_ns);
  }
  if (r.monitor_heartbeat) heartbeat_.monitor(heartbeat_timeout_ns_, now_ns);
  next_sdo_ += r.skip + 1;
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
    case PdoFeed::inputs:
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
  // Each step's command, by the CiA 402 transition it asks for.
  const auto command_of = [](std::uint8_t number) { return transition(number).controlword; };
  switch (step_) {
    case DriveStep::fault_reset:
      // Transition 15 acts on the rising edge of bit 7: disable voltage first, then fault reset.
      return fault_reset_edge_low_sent_ ? command_of(15) : controlword::disable_voltage;
    case DriveStep::shutdown:
    case DriveStep::disable_operation:
      // Quick stop active only leaves through disable voltage (transition 12).
      if (in_quick_stop) return command_of(12);
      return step_ == DriveStep::shutdown ? command_of(2) : command_of(5);
    case DriveStep::switch_on:
      return command_of(3);
    case DriveStep::enable_operation:
      return command_of(4);
    case DriveStep::quick_stop:
      return command_of(11);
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

}  // namespace teleop::drivers::cia402
