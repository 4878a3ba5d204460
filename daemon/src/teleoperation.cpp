// The cycle's sequence, one period per cycle() (docs/design.md "The route of one sample"); the
// set-up and the calls of other threads are teleoperation_setup.cpp.
#include "teleop/daemon/teleoperation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "teleop/daemon/cycle_sample.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/cia402/statusword.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {

using drivers::CanFrame;
using drivers::cia402::DriveStep;
namespace canopen = drivers::canopen;
namespace cia402 = drivers::cia402;

void Teleoperation::publish_stop_record() noexcept {
  stop_record_.write([&](StopRecord& record) {
    record.cause = cause_.load(std::memory_order_relaxed);
    record.axis = cause_axis_;
    const auto& client = cause_axis_ >= 0 ? axes_[static_cast<std::size_t>(cause_axis_)]->client : axes_[0]->client;
    const StopCause c = record.cause;
    record.drive_failure =
        cause_axis_ >= 0 && client.failed() && (c == StopCause::drive_failed || c == StopCause::startup_failed);
    if (record.drive_failure) record.failure = client.failure();
    record.emcy = c == StopCause::emergency ? cause_emcy_ : std::nullopt;
    record.peer_silence_ns = peer_silence_ns_;
    record.no_fresh_feedback = cause_no_fresh_feedback_;
    record.position = c == StopCause::joint_limit ? cause_position_ : 0.0;
    record.hard_limit = c == StopCause::joint_limit ? cause_limit_ : 0.0;
  });
}

void Teleoperation::apply_pending_retune() noexcept {
  if (retune_state_.load(std::memory_order_acquire) != Mailbox::ready) return;
  active_->apply_checked_retune(retune_params_);
  retune_state_.store(Mailbox::free, std::memory_order_release);
}

void Teleoperation::send(std::size_t bus, const CanFrame& frame, std::int64_t now) noexcept {
  (void)buses_[bus].bus->send(frame);  // failures are counted by the bus
  if (can_log_) (void)can_log_->try_push(CanLogRecord{now, static_cast<std::uint8_t>(bus), true, frame});
}

void Teleoperation::begin(std::int64_t now_ns) {
  if (needs_peer() && side_->link() == nullptr) {
    throw Error(ErrorKind::usage, "role master or slave needs its peer link (set_peer_link), unless it calibrates");
  }
  state_.store(RunState::starting, std::memory_order_release);
  fleet_.begin_startup(now_ns);
  next_master_heartbeat_ns_ = now_ns;
  next_sensor_start_ns_ = now_ns;
  startup_deadline_ns_ = now_ns + fleet_.startup_budget_ns();
}

void Teleoperation::on_bus_off(std::int64_t ns) noexcept { enter_safe_stop(StopCause::bus_off, -1, ns); }

void Teleoperation::send_drive_frames(std::int64_t now) noexcept {
  for (auto& axis : axes_) {
    for (const CanFrame& f : axis->client.poll(now)) send(axis->bus, f, now);
  }
}

void Teleoperation::send_torques(std::int64_t now, bool zero) noexcept {
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    auto& axis = axes_[i];
    if (axis->client.step() != DriveStep::operation_enabled || axis->client.busy()) continue;
    feedback_.note_command_sent(i);
    const double torque = zero ? 0.0 : (axis->master ? commanded_master_ : commanded_slave_)[axis->joint];
    // The controller already realized the torque (step and limit): this conversion is exact.
    const auto command = axis->io.torque_command(torque);
    axis->sent_per_mille = command.per_mille;
    send(axis->bus, axis->client.cyclic().command_frame(cia402::controlword::enable_operation, command.per_mille), now);
  }
}

void Teleoperation::capture_reference() noexcept {
  // Role master or slave: the reference of the first start is kept through a stop and enable, so
  // that this side's positions, as the side controller and the peer see them, stay continuous.
  const bool keep = side_ && reference_captured_;
  reference_captured_ = true;
  for (auto& axis : axes_) {
    if (!keep) axis->io.capture_reference(axis->client.cyclic().feedback().position_counts);
    axis->emergencies_seen = axis->client.counters().emergencies;  // only EMCYs while running count
  }
  feedback_.reset_held_cycles();
  foreign_at_start_ = feedback_.counts().foreign;
  active_->restart();  // the station starts disengaged and aligns again: the reference never steps
  engage_after_tare_ = false;  // an engage that waited for a tare cut short by the stop
  if (params_.relative_reference && !side_) active_->start_together();  // both positions are 0 now
  pending_station_cause_ = StationCause::start;
  commanded_master_.setZero();
  commanded_slave_.setZero();
}

void Teleoperation::enter_safe_stop(StopCause cause, int axis, std::int64_t now) noexcept {
  const RunState s = state();
  if (s == RunState::safe_stop || s == RunState::stopping || s == RunState::stopped) return;
  cause_axis_ = axis;
  cause_.store(cause, std::memory_order_release);
  state_.store(RunState::safe_stop, std::memory_order_release);
  if (tare_ && tare_->measuring()) {  // a window cut short: nothing to average, the offset stays
    tare_->refuse(control::TareOutcome::refused_state);
    publish_tare();
  }
  if (station_.load(std::memory_order_relaxed) != StationState::disengaged) {
    station_cause_.store(StationCause::stop, std::memory_order_release);
    station_.store(StationState::disengaged, std::memory_order_release);
  }
  // Zero torque now: the drives apply it at the next SYNC, then they are disabled. A calibration
  // ends here.
  waiting_for_peer_ = false;
  active_->zero_torques();
  commanded_master_.setZero();
  commanded_slave_.setZero();
  send_torques(now, /*zero=*/true);
  stop_effective_ns_ = now + period_ns_;
  publish_stop_record();
  if (flight_) {
    flight_->cause = cause;
    flight_->cause_axis = static_cast<std::int8_t>(axis);
  }
}

void Teleoperation::startup_step(std::int64_t now) noexcept {
  send_drive_frames(now);
  // Drives already enabled wait for the others with zero torque, one RPDO1 per period: their
  // RPDO deadline monitoring (0x1400:05, safety.drive_deadline_ms) runs from the first RPDO.
  send_torques(now, /*zero=*/true);
  // A CANopen force sensor waits in pre-operational for NMT start; ask until it answers.
  if (force_sensor_ && !feedback_.force_fresh() && now >= next_sensor_start_ns_) {
    send(force_bus_, canopen::encode_nmt({canopen::NmtCommand::start, params_.force_sensor->sensor.node},
                                         params_.canopen.cob_ids), now);
    next_sensor_start_ns_ = now + 100'000'000;
  }
  const auto progress = fleet_.startup_progress();
  if (progress.failed >= 0) {
    enter_safe_stop(StopCause::startup_failed, progress.failed, now);
    return;
  }
  if (progress.pending < 0 && feedback_.all_fresh()) {
    capture_reference();
    stop_effective_ns_ = -1;
    if (needs_peer()) {
      // The drives hold zero torque and the side controller runs (its records go out) until the
      // peer's first record since this start: exchange_with_peer() then lets it run.
      waiting_for_peer_ = true;
      peer_heard_.store(false, std::memory_order_release);
      return;
    }
    reached_running_.store(true, std::memory_order_release);
    state_.store(RunState::running, std::memory_order_release);
    begin_operation_tare();
  } else if (now >= startup_deadline_ns_) {
    int axis = progress.pending;
    if (axis < 0) {  // every drive enabled: it is the feedback that never came in time
      cause_no_fresh_feedback_ = true;
      for (std::size_t i = 0; i < axes_.size() && axis < 0; ++i) {
        if (!feedback_.drive_fresh(i)) axis = static_cast<int>(i);
      }
    }
    enter_safe_stop(StopCause::startup_timeout, axis, now);
  }
}

void Teleoperation::control_step(std::int64_t now, int periods_elapsed) noexcept {
  send_drive_frames(now);  // heartbeat supervision, nothing else while operation enabled
  // This cycle's facts, read before anything acts on them.
  std::array<AxisSafetyFacts, 2 * control::kMaxJoints> facts{};
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    const auto& axis = *axes_[i];
    auto& f = facts[i];
    f.drive_down = axis.client.failed() || axis.client.step() != DriveStep::operation_enabled;
    // EMCY policy (docs/design.md "Configuration and safety"): an emergency while running stops,
    // unless its class is one the config lists as a warning.
    if (axis.client.counters().emergencies != axis.emergencies_seen) {
      const auto emcy = axis.client.last_emcy();
      f.emergency = !(emcy && params_.safety.emcy_is_warning(emcy->error_code));
    }
    f.missed_cycles = feedback_.held_cycles(i);
  }
  // The same counter and limit for the sensor: one whose TPDOs always come late is lost after
  // max_missed_cycles like a drive (not degraded for ever).
  const std::uint32_t force_missed = feedback_.force_held_cycles();
  SafetyInputs safety{.axes = std::span(facts).first(axes_.size()), .force_missed_cycles = force_missed,
                      .foreign_frames = feedback_.counts().foreign - foreign_at_start_, .step = nullptr,
                      .limits = params_.safety.limits};
  const SafetyVerdict verdict = SafetySupervisor::check(safety);
  if (flight_) record_safety_facts(safety);

  // Book the facts, axis by axis, up to what the supervisor stops on.
  std::uint16_t missing = 0;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    auto& axis = *axes_[i];
    const bool cause = verdict.axis == static_cast<int>(i);
    if (cause && verdict.cause == StopCause::drive_failed) break;
    if (const std::uint64_t n = axis.client.counters().emergencies; n != axis.emergencies_seen) {
      axis.emergencies_seen = n;
      const auto emcy = axis.client.last_emcy();
      if (facts[i].emergency) {
        cause_emcy_ = emcy;  // nothing before it tripped: it is the cause
      } else {
        ++totals_.emcy_warnings;
        last_emcy_warning_.store(std::uint32_t{emcy->node} << 16U | emcy->error_code, std::memory_order_relaxed);
        emcy_warnings_.fetch_add(1, std::memory_order_relaxed);
      }
    }
    if (cause && verdict.cause == StopCause::emergency) break;
    const JointSample& sample = axis.io.update(axis.client.cyclic().feedback(), facts[i].missed_cycles);
    if (sample.held_cycles > 0) ++missing;
    if (cause) break;  // feedback lost
    auto& m = measurements_;
    auto& side = axis.master ? m.master : m.slave;
    side.held[static_cast<std::size_t>(axis.joint)] = sample.held_cycles > 0;
    side.command_late[static_cast<std::size_t>(axis.joint)] = feedback_.command_late(i);
    side.drive_velocity[static_cast<std::size_t>(axis.joint)] = sample.drive_velocity;
    (axis.master ? m.master_position : m.slave_position)[axis.joint] = sample.position;
    (axis.master ? m.master_velocity : m.slave_velocity)[axis.joint] = sample.velocity;
  }
  if (force_sensor_ && verdict.axis < 0) {
    if (force_missed > 0) ++missing;
    if (!verdict) {
      const auto& sample = force_sensor_->sample();
      for (int j = 0; j < params_.controller.joints; ++j) force_reading_[j] = sample.force[static_cast<std::size_t>(j)];
      tare_->apply(force_reading_, measurements_.interaction_force);
    }
  }
  if (verdict) {
    enter_safe_stop(verdict.cause, verdict.axis, now);
    return;
  }
  totals_.missed_feedback += missing;
  if (!waiting_for_peer_) state_.store(missing ? RunState::degraded : RunState::running, std::memory_order_release);
  measurements_.periods_elapsed = periods_elapsed;
  controller_step(now, safety);
}

void Teleoperation::controller_step(std::int64_t now, SafetyInputs& safety) noexcept {
  if (!waiting_for_peer_) check_drive_torques();
  const CycleStep step = active_->step(measurements_);
  if (flight_) record_step_facts(step.facts);
  if (!step.check_position_error) safety.limits.max_position_error = 0.0;
  safety.step = &step.facts;
  if (const SafetyVerdict after = SafetySupervisor::check(safety)) {
    // The supervisor names a joint of the pair (master joints, then slave joints); this teleopd's
    // axis of it, or none when it is the peer's (with a role, the other side's stand-in).
    const int joints = params_.controller.joints;
    const bool master = after.axis >= 0 && after.axis < joints;
    const int joint = after.axis >= 0 ? after.axis % joints : -1;
    int axis = -1;
    for (std::size_t i = 0; i < axes_.size() && joint >= 0; ++i) {
      if (axes_[i]->master == master && axes_[i]->joint == joint) axis = static_cast<int>(i);
    }
    if (after.cause == StopCause::joint_limit && joint >= 0) {
      cause_position_ = (master ? measurements_.master_position : measurements_.slave_position)[joint];
      const HardLimit& hard = (master ? safety.limits.master_hard : safety.limits.slave_hard)[static_cast<std::size_t>(joint)];
      cause_limit_ = cause_position_ > hard.max ? hard.max : hard.min;
    }
    enter_safe_stop(after.cause, axis, now);
    return;
  }
  if (waiting_for_peer_) {
    active_->zero_torques();  // nothing is applied, so nothing is booked
    commanded_master_.setZero();
    commanded_slave_.setZero();
  } else {
    if (step.master_torque) commanded_master_ = *step.master_torque;
    if (step.slave_torque) commanded_slave_ = *step.slave_torque;
    totals_.saturated_torques += step.saturated;
  }
  send_torques(now, /*zero=*/false);
  active_->after_send();
  if (!waiting_for_peer_) {
    count_running_cycle(step.tracking, step.facts.slave_reference);
    if (tare_) tare_step(step.facts.slave_velocity, feedback_.force_held_cycles() == 0);
  }
  update_station();
}

void Teleoperation::begin_operation_tare() noexcept {
  if (tare_ && tare_->settings().enabled() && tare_->settings().at_start) tare_->begin();
  publish_tare();
}

void Teleoperation::tare_step(std::span<const double> slave_velocity, bool sensor_fresh) noexcept {
  if (tare_requested_.exchange(false, std::memory_order_acq_rel)) tare_->begin();
  control::JointVector velocity(static_cast<int>(slave_velocity.size()));
  for (std::size_t j = 0; j < slave_velocity.size(); ++j) velocity[static_cast<int>(j)] = slave_velocity[j];
  tare_->sample(force_reading_, velocity, sensor_fresh);
  publish_tare();
  if (engage_after_tare_ && !tare_->measuring()) {
    engage_after_tare_ = false;
    active_->request_engage(true);
  }
}

void Teleoperation::publish_tare() noexcept {
  if (!tare_ || tare_->result().sequence == tare_published_) return;
  tare_published_ = tare_->result().sequence;
  if (tare_->result().outcome == control::TareOutcome::applied) {
    // The tare's zero and the configuration's disagree by the offset: either may be the wrong one
    // (a drift, or a load at rest taken for one), so the energy balance allows for the difference.
    for (int j = 0; j < params_.controller.joints; ++j) {
      const double configured = params_.controller.slave_balance[static_cast<std::size_t>(j)].force_error;
      active_->set_force_error(j, configured + std::abs(tare_->offset()[j]));
    }
  }
  tare_result_.write([&](control::TareResult& r) { r = tare_->result(); });
}

// Each drive's torque actual at this SYNC against the command it applied from it: the one sent
// last cycle, when it is known to have reached the drive before the SYNC (its echo), and when
// TPDO2, which carries both velocity and torque actual, came this cycle.
void Teleoperation::check_drive_torques() noexcept {
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    Axis& axis = *axes_[i];
    const auto& feedback = axis.client.cyclic().feedback();
    if (!feedback.motion_fresh || feedback_.command_late(i)) continue;
    axis.torque_check.observe(feedback.torque_per_mille, axis.sent_per_mille, axis.io.velocity(feedback.velocity));
  }
}

void Teleoperation::station_requests() noexcept {
  if (const std::int8_t c = clutch_request_.exchange(-1, std::memory_order_acq_rel); c >= 0) {
    active_->request_clutch(c == 1);
    pending_station_cause_ = StationCause::command;
  }
  const std::uint32_t grace = params_.safety.limits.max_missed_cycles;
  if (clutch_axis_ >= 0) {
    // The pedal's TPDO3 lost reads as held: the slave holds, the master is free (the safe side; a
    // lost pedal must not start the slave tracking again). Taken on change only.
    const auto axis = static_cast<std::size_t>(clutch_axis_);
    const InputSample in = clutch_input_.read(feedback_.inputs_fresh(axis), axes_[axis]->client.cyclic().feedback().digital_inputs, grace);
    const bool held = in.lost || in.on;
    if (held != clutch_held_) {
      active_->request_clutch(held);
      pending_station_cause_ = in.lost ? StationCause::clutch_lost : held ? StationCause::clutch_pressed
                                                                          : StationCause::clutch_released;
      clutch_held_ = held;
    }
  }
  const std::int8_t command = engage_request_.exchange(-1, std::memory_order_acq_rel);
  if (deadman_axis_ < 0) {
    if (command >= 0) {
      request_engage_tared(command == 1);
      pending_station_cause_ = StationCause::command;
    }
    return;
  }
  // A TPDO3 missing for longer than the held-sample grace reads as released: a lost input must
  // disengage, never hold its last value beyond what a held position may (docs/design.md "The
  // dead-man input").
  const auto axis = static_cast<std::size_t>(deadman_axis_);
  const bool fresh = feedback_.inputs_fresh(axis);
  const InputSample in = deadman_input_.read(fresh, axes_[axis]->client.cyclic().feedback().digital_inputs, grace);
  const bool pressed = !in.lost && in.on;
  if (!fresh) ++totals_.deadman_lost_cycles;
  deadman_.store(pressed ? InputState::pressed : in.lost ? InputState::lost : InputState::released,
                 std::memory_order_release);
  if (!pressed) {
    // Released (or lost): disengaged, and teleopctl cannot engage (the control API refuses too).
    if (deadman_pressed_) ++totals_.deadman_releases;
    request_engage_tared(false);
    pending_station_cause_ = in.lost ? StationCause::deadman_lost : StationCause::deadman_released;
  } else if (!deadman_pressed_) {
    request_engage_tared(true);  // pressed again: aligns, then tracks
    pending_station_cause_ = StationCause::deadman_pressed;
  } else if (command >= 0) {
    // Held: teleopctl disengage holds the slave until the input is released and pressed again
    // (or teleopctl engage, which the operator holding the input may ask for).
    request_engage_tared(command == 1);
    pending_station_cause_ = StationCause::command;
  }
  deadman_pressed_ = pressed;
}

void Teleoperation::request_engage_tared(bool engage) noexcept {
  if (!engage) {
    engage_after_tare_ = false;  // a window under way finishes on its own; nothing engages after it
  } else if (tare_ && tare_->settings().enabled() && tare_->settings().at_engage &&
             active_->station_state() == StationState::disengaged) {
    // The slave is held and the master free: a standstill to tare in. The gate gets the request
    // when the window ends (tare_step), whatever its outcome: a refusal is logged, not a veto.
    if (!engage_after_tare_) tare_->begin();
    engage_after_tare_ = true;
    return;
  }
  active_->request_engage(engage);
}

void Teleoperation::update_station() noexcept {
  // Waiting for the peer, nothing is applied: the station counts as disengaged until then.
  const StationState now = waiting_for_peer_ ? StationState::disengaged : active_->station_state();
  const StationState before = station_.load(std::memory_order_relaxed);
  if (now == before) return;
  const StationCause cause = now == StationState::engaged && before == StationState::aligning ? StationCause::aligned
                                                                                               : pending_station_cause_;
  station_cause_.store(cause, std::memory_order_release);
  station_.store(now, std::memory_order_release);
}

// Joint 0's tracking figures of a running cycle, as this side sees them: the master's torque
// against the slave's measured force, the master's position against the slave's (with a role,
// the other side's as its peer last reported it, delayed).
void Teleoperation::count_running_cycle(Tracking tracking, std::span<const double> slave_reference) noexcept {
  ++totals_.running_cycles;
  if (active_->station_state() == StationState::engaged) ++totals_.engaged_cycles;
  if (tracking == Tracking::none) return;
  if (tracking == Tracking::position_and_force) {
    const double force_error = commanded_master_[0] - measurements_.interaction_force[0];
    totals_.force_error_sq += force_error * force_error;
  }
  // Against the reference the slave tracks: the master's position times transparency.position_scale,
  // plus the clutch's offset once engaged (the station's reference then).
  const bool engaged = active_->station_state() == StationState::engaged && !slave_reference.empty();
  const double target = engaged ? slave_reference[0]
                                : params_.controller.gains.position_scale[0] * measurements_.master_position[0];
  const double position_error = target - measurements_.slave_position[0];
  totals_.position_error_sq += position_error * position_error;
}

void Teleoperation::exchange_with_peer(std::int64_t now) noexcept {
  const RunState s = state();
  const bool running = s == RunState::running || s == RunState::degraded;
  const PeerExchange peer = side_->exchange(now, running);
  if (peer.refused) {
    enter_safe_stop(StopCause::peer_refused, -1, now);
    return;
  }
  if (waiting_for_peer_ && peer.heard) {
    waiting_for_peer_ = false;
    peer_heard_.store(true, std::memory_order_release);
    reached_running_.store(true, std::memory_order_release);
    state_.store(RunState::running, std::memory_order_release);
    begin_operation_tare();
    return;
  }
  if (running && peer.silence_ns > params_.peer_timeout_ns) {
    peer_silence_ns_ = peer.silence_ns;
    enter_safe_stop(StopCause::peer_lost, -1, now);
  }
}

void Teleoperation::stop_step(std::int64_t now) noexcept {
  // Zero torque first (applied at the next SYNC), then the drives are taken down.
  if (stop_effective_ns_ >= 0 && now >= stop_effective_ns_) {
    fleet_.begin_stop_sequences(now, state() == RunState::stopping);
  }
  send_torques(now, /*zero=*/true);  // only drives still resting in operation enabled get one
  send_drive_frames(now);
  if (state() == RunState::stopping && stop_effective_ns_ >= 0 && now >= stop_effective_ns_ &&
      fleet_.all_shut_down()) {
    state_.store(RunState::stopped, std::memory_order_release);
  }
}

void Teleoperation::cycle(std::int64_t scheduled_ns, std::uint16_t overrun_periods) noexcept {
  const std::int64_t wake = clock_.now_ns();
  flight_ = recorder_ ? recorder_->begin_row() : nullptr;
  totals_.overruns += overrun_periods;
  totals_.longest_overrun = std::max(totals_.longest_overrun, overrun_periods);
  apply_pending_retune();

  // Requests from other threads, at the cycle boundary.
  if (shutdown_requested_.exchange(false, std::memory_order_acq_rel)) {
    const RunState s = state();
    if (s != RunState::stopping && s != RunState::stopped) {
      enter_safe_stop(StopCause::shutdown, -1, wake);  // keeps the cause of an earlier safe stop
      state_.store(RunState::stopping, std::memory_order_release);
      if (stop_effective_ns_ < 0 || stop_effective_ns_ > wake + period_ns_) stop_effective_ns_ = wake + period_ns_;
    }
  }
  if (const StopCause c = requested_stop_.exchange(StopCause::none, std::memory_order_acq_rel); c != StopCause::none) {
    enter_safe_stop(c, -1, wake);
  }
  // Enable waits while a drive is still on its way down (it would refuse the new sequence).
  if (!fleet_.any_busy() && state() == RunState::safe_stop &&
      enable_requested_.exchange(false, std::memory_order_acq_rel)) {
    fleet_.begin_enable(wake);
    cause_.store(StopCause::none, std::memory_order_release);
    cause_axis_ = -1;
    cause_no_fresh_feedback_ = false;
    publish_stop_record();
    startup_deadline_ns_ = wake + fleet_.startup_budget_ns();
    state_.store(RunState::starting, std::memory_order_release);
  }

  // A tare asked for outside operation has no standstill to measure: refused now (a running
  // cycle takes the request in tare_step()).
  if (const RunState s = state(); tare_ && (waiting_for_peer_ || (s != RunState::running && s != RunState::degraded)) &&
                                  tare_requested_.exchange(false, std::memory_order_acq_rel)) {
    tare_->refuse(control::TareOutcome::refused_state);
    publish_tare();
  }

  // SYNC on every bus, and teleopd's own heartbeat when due.
  for (std::size_t b = 0; b < buses_.size(); ++b) send(b, canopen::encode_sync(params_.canopen.cob_ids), wake);
  if (params_.canopen.master_heartbeat_ms > 0 && wake >= next_master_heartbeat_ns_) {
    const auto hb = canopen::encode_heartbeat({params_.canopen.master_node, canopen::NmtState::operational},
                                              params_.canopen.cob_ids);
    for (std::size_t b = 0; b < buses_.size(); ++b) send(b, hb, wake);
    next_master_heartbeat_ns_ = wake + static_cast<std::int64_t>(params_.canopen.master_heartbeat_ms) * 1'000'000;
  }
  feedback_.begin_cycle(wake);
  if (sim_) sim_->poll(wake);

  const std::int64_t deadline = wake + static_cast<std::int64_t>(params_.canopen.feedback_deadline_us) * 1000;
  feedback_.collect(deadline, *this);
  totals_.frames_received = feedback_.counts().received;
  totals_.frames_ignored = feedback_.counts().ignored;
  totals_.error_frames = feedback_.counts().error_frames;
  if (const std::uint64_t drops = feedback_.receive_drops(); drops != totals_.receive_drops) {
    totals_.receive_drops = drops;
    receive_drops_.store(drops, std::memory_order_relaxed);
  }
  if (feedback_.counts().foreign != totals_.foreign_frames) {
    totals_.foreign_frames = feedback_.counts().foreign;
    foreign_frames_.store(totals_.foreign_frames, std::memory_order_relaxed);
  }
  const std::int64_t feedback_ns = feedback_.arrival_ns();
  station_requests();
  if (needs_peer() && side_->link()) exchange_with_peer(wake);

  std::uint16_t missed = 0;
  switch (state()) {
    case RunState::starting:
      if (waiting_for_peer_) {
        control_step(wake, 1 + overrun_periods);  // zero torque, records out
      } else {
        startup_step(wake);
      }
      break;
    case RunState::running:
    case RunState::degraded: {
      const auto before = totals_.missed_feedback;
      control_step(wake, 1 + overrun_periods);
      missed = static_cast<std::uint16_t>(std::min<std::uint64_t>(totals_.missed_feedback - before, 0xFFFF));
      break;
    }
    case RunState::safe_stop:
    case RunState::stopping: stop_step(wake); break;
    case RunState::stopped: break;
  }
  if (stall_hook_) stall_hook_(totals_.cycles);  // tests only: a stall after the RPDOs went out
  ++totals_.cycles;
  publish(scheduled_ns, wake, feedback_ns, missed, overrun_periods);
  if (flight_) {
    record_flight(wake);
    recorder_->commit();  // a stop's row freezes the recorder: the last row is the stop's cycle
    flight_ = nullptr;
  }
  heartbeat_.fetch_add(1, std::memory_order_relaxed);
}

void Teleoperation::publish(std::int64_t scheduled, std::int64_t wake, std::int64_t feedback_ns, std::uint16_t missed,
                            std::uint16_t overrun) noexcept {
  const CycleTimeline timeline{.scheduled_ns = scheduled, .wake_ns = wake, .end_ns = clock_.now_ns(),
                               .waited_ns = feedback_.waited_ns(), .waited_late_ns = feedback_.waited_late_ns()};
  const Stall stall = accountant_ ? accountant_->end_cycle(timeline) : Stall{};
  if (!samples_) return;
  CycleSample s;
  s.cycle = totals_.cycles;
  s.time_ns = wake;
  s.state = state();
  s.station = station();
  s.station_cause = station_cause();
  record_state(s, measurements_, commanded_master_, commanded_slave_, *active_);
  s.saturated_torques = totals_.saturated_torques;
  record_timing(s, timeline, stall, accountant_ != nullptr, feedback_ns, missed, overrun);
  (void)samples_->try_push(s);
}

void Teleoperation::record_safety_facts(const SafetyInputs& safety) noexcept {
  for (std::size_t i = 0; i < safety.axes.size(); ++i) {
    flight_->drive_down[i] = safety.axes[i].drive_down;
    flight_->emergency[i] = safety.axes[i].emergency;
  }
  flight_->foreign_frames = safety.foreign_frames;
}

void Teleoperation::record_step_facts(const StepSafetyFacts& facts) noexcept {
  flight_->stepped = true;
  flight_->finite = facts.finite;
  const std::size_t joints = std::min<std::size_t>(facts.master_velocity.size(), FlightRow::kJoints);
  for (std::size_t j = 0; j < joints && j < facts.slave_velocity.size(); ++j) {
    flight_->master_velocity[j] = facts.master_velocity[j];
    flight_->slave_velocity[j] = facts.slave_velocity[j];
  }
}

void Teleoperation::record_flight(std::int64_t wake) noexcept {
  FlightRow& r = *flight_;
  r.cycle = totals_.cycles;  // as the telemetry sample numbers it (counted above)
  r.time_ns = wake;
  r.state = state();
  r.station = station();
  const int joints = params_.controller.joints;
  r.joints = static_cast<std::uint8_t>(joints);
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    r.master_position[i] = measurements_.master_position[j];
    r.slave_position[i] = measurements_.slave_position[j];
    r.force[i] = measurements_.interaction_force[j];
    r.master_torque[i] = commanded_master_[j];
    r.slave_torque[i] = commanded_slave_[j];
  }
  for (std::size_t a = 0; a < axes_.size(); ++a) {
    const Axis& axis = *axes_[a];
    const auto j = static_cast<std::size_t>(axis.joint);
    ++(axis.master ? r.master_axes : r.slave_axes);
    r.held_cycles[a] = feedback_.held_cycles(a);
    // Torque actual comes with TPDO2, which a drive whose velocity nobody reads does not send
    // (config::sends_tpdo2): none this cycle is NaN (an empty cell), not a torque of 0.
    const auto& feedback = axis.client.cyclic().feedback();
    (axis.master ? r.master_torque_actual : r.slave_torque_actual)[j] =
        feedback.motion_fresh ? axis.io.torque(feedback.torque_per_mille) : std::numeric_limits<double>::quiet_NaN();
  }
  r.force_held_cycles = force_sensor_ ? feedback_.force_held_cycles() : 0;
  const control::EnergyBookkeeping& e = active_->energy();
  r.tank = e.tank;
  r.reclaimed = e.reclaimed;
  r.damper_extracted = e.damper_extracted;
  r.injected_master = e.injected_master;
  r.injected_slave = e.injected_slave;
  r.master_booked = e.booked_master;
  r.slave_booked = e.booked_slave;
}

}  // namespace teleop::daemon
