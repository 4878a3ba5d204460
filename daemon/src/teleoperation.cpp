#include "teleop/daemon/teleoperation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/cia402/statusword.hpp"
#include "teleop/drivers/error_frame.hpp"

namespace teleop::daemon {

using drivers::CanFrame;
using drivers::ReceivedFrame;
using drivers::cia402::DriveStep;
namespace canopen = drivers::canopen;
namespace cia402 = drivers::cia402;

const char* to_string(RunState state) noexcept {
  switch (state) {
    case RunState::starting: return "starting";
    case RunState::running: return "running";
    case RunState::degraded: return "degraded";
    case RunState::safe_stop: return "safe_stop";
    case RunState::stopping: return "stopping";
    case RunState::stopped: return "stopped";
  }
  return "?";
}

const char* to_string(StopCause cause) noexcept {
  switch (cause) {
    case StopCause::none: return "none";
    case StopCause::startup_failed: return "start-up failed";
    case StopCause::drive_failed: return "drive failed";
    case StopCause::emergency: return "drive emergency (EMCY)";
    case StopCause::feedback_lost: return "feedback lost";
    case StopCause::bus_off: return "bus-off";
    case StopCause::non_finite: return "non-finite value";
    case StopCause::tank_violation: return "energy tank below its minimum";
    case StopCause::startup_timeout: return "start-up did not complete in time";
    case StopCause::position_error: return "master-slave position error above its limit";
    case StopCause::velocity_limit: return "joint velocity above its limit";
    case StopCause::operator_stop: return "operator stop";
    case StopCause::shutdown: return "shutdown";
  }
  return "?";
}

struct Teleoperation::Axis {
  Axis(const cia402::DriveConfig& drive, const cia402::AxisUnits& units, std::size_t bus_index, bool is_master,
       int joint_index, bool drive_velocity, double offset)
      : client(drive), converter(units), bus(bus_index), master(is_master), joint(joint_index),
        use_drive_velocity(drive_velocity), position_offset(offset) {}

  cia402::DriveClient client;
  cia402::UnitConverter converter;
  std::size_t bus;
  bool master;
  int joint;
  bool use_drive_velocity;
  double position_offset;
  std::int32_t reference_counts = 0;
  std::uint64_t emergencies_seen = 0;  // the client's EMCY count already acted on
  double position = 0.0;  // SI, held when feedback is missing
  double velocity = 0.0;
  std::uint32_t consecutive_missed = 0;

};

namespace {

std::size_t bus_index(const config::TeleopdConfig& config, const std::string& name) {
  for (std::size_t i = 0; i < config.buses.size(); ++i) {
    if (config.buses[i].name == name) return i;
  }
  throw std::invalid_argument("no bus named '" + name + "'");
}

}  // namespace

Teleoperation::Teleoperation(const config::TeleopdConfig& config, std::vector<BusPort> buses, SimPeer* sim,
                             const Clock& clock, SampleRing* samples, CanLogRing* can_log)
    : config_(config), buses_(std::move(buses)), sim_(sim), clock_(clock), samples_(samples), can_log_(can_log),
      period_ns_(std::llround(config.controller.period_s * 1e9)) {
  if (buses_.size() != config_.buses.size()) throw std::invalid_argument("one BusPort per configured bus");
  const int joints = config_.controller.joints;
  for (int side = 0; side < 2; ++side) {
    const bool master = side == 0;
    const auto& axes = master ? config_.devices.master : config_.devices.slave;
    for (int j = 0; j < joints; ++j) {
      const auto& a = axes[static_cast<std::size_t>(j)];
      axes_.push_back(std::make_unique<Axis>(config_.drive_config(master, j), a.units, bus_index(config_, a.bus),
                                             master, j, a.use_drive_velocity, a.position_offset));
    }
  }
  if (config_.devices.force_sensor) {
    force_sensor_.emplace(config_.devices.force_sensor->sensor);
    force_bus_ = bus_index(config_, config_.devices.force_sensor->bus);
  }
  controller_ = std::make_unique<control::BilateralController>(config_.controller);
  for (auto* v : {&measurements_.master_position, &measurements_.slave_position, &measurements_.interaction_force,
                  &measurements_.master_velocity, &measurements_.slave_velocity, &commanded_master_,
                  &commanded_slave_}) {
    v->setZero(joints);
  }
}

Teleoperation::~Teleoperation() = default;

const cia402::DriveClient& Teleoperation::drive(bool master, int joint) const noexcept {
  const std::size_t i = static_cast<std::size_t>(joint + (master ? 0 : config_.controller.joints));
  return axes_[i]->client;
}

std::string Teleoperation::stop_message() const {
  StopRecord r;
  for (;;) {  // seqlock read: retry if the cycle wrote the record meanwhile
    const std::uint32_t before = stop_record_seq_.load(std::memory_order_acquire);
    if (before & 1U) continue;
    r = stop_record_;
    std::atomic_thread_fence(std::memory_order_acquire);
    if (stop_record_seq_.load(std::memory_order_relaxed) == before) break;
  }
  if (r.cause == StopCause::none) return {};
  std::string message = to_string(r.cause);
  if (r.axis >= 0) {
    const auto& axis = *axes_[static_cast<std::size_t>(r.axis)];  // immutable identity
    message += std::string(": ") + (axis.master ? "master" : "slave") + " axis " + std::to_string(axis.joint);
    // The drive's own account when it is the cause (a drive may also fail later, during the stop
    // sequence, and that is not why the stop happened).
    if (r.drive_failure) message += ": " + cia402::DriveClient::describe_failure(axis.client.config(), r.failure);
    if (r.emcy) message += ": " + canopen::describe(*r.emcy);
  } else if (r.cause == StopCause::startup_timeout || (r.cause == StopCause::feedback_lost && force_sensor_)) {
    message += ": force sensor silent";
  }
  return message;
}

void Teleoperation::publish_stop_record() noexcept {
  stop_record_seq_.fetch_add(1, std::memory_order_relaxed);  // odd: writing
  std::atomic_thread_fence(std::memory_order_release);
  stop_record_.cause = cause_.load(std::memory_order_relaxed);
  stop_record_.axis = cause_axis_;
  const auto& client = cause_axis_ >= 0 ? axes_[static_cast<std::size_t>(cause_axis_)]->client : axes_[0]->client;
  const StopCause c = stop_record_.cause;
  stop_record_.drive_failure =
      cause_axis_ >= 0 && client.failed() && (c == StopCause::drive_failed || c == StopCause::startup_failed);
  if (stop_record_.drive_failure) stop_record_.failure = client.failure();
  stop_record_.emcy = c == StopCause::emergency ? cause_emcy_ : std::nullopt;
  stop_record_seq_.fetch_add(1, std::memory_order_release);  // even: done
}

void Teleoperation::request_safe_stop(StopCause cause) noexcept {
  enable_requested_.store(false, std::memory_order_release);  // a stop wins over an enable in flight
  requested_stop_.store(cause, std::memory_order_release);
}
void Teleoperation::request_enable() noexcept { enable_requested_.store(true, std::memory_order_release); }
void Teleoperation::request_shutdown() noexcept { shutdown_requested_.store(true, std::memory_order_release); }

bool Teleoperation::post_retune(const control::ControllerParameters& params) {
  // Checked here, so that the cycle only copies (config_ never changes after construction).
  control::BilateralController::check_retune(config_.controller, params);
  Mailbox expected = Mailbox::free;
  if (!retune_state_.compare_exchange_strong(expected, Mailbox::writing, std::memory_order_acquire)) return false;
  retune_params_ = params;
  retune_state_.store(Mailbox::ready, std::memory_order_release);
  return true;
}

void Teleoperation::apply_pending_retune() noexcept {
  if (retune_state_.load(std::memory_order_acquire) != Mailbox::ready) return;
  controller_->apply_checked_retune(retune_params_);
  retune_state_.store(Mailbox::free, std::memory_order_release);
}

void Teleoperation::send(std::size_t bus, const CanFrame& frame, std::int64_t now) noexcept {
  (void)buses_[bus].bus->send(frame);  // failures are counted by the bus
  if (can_log_) (void)can_log_->try_push(CanLogRecord{now, static_cast<std::uint8_t>(bus), true, frame});
}

namespace {
// Everything a start-up may take: boot-up, the SDO writes, the controlword steps, with room.
std::int64_t startup_budget_ns(const config::CanopenConfig& c) {
  const std::int64_t ms = static_cast<std::int64_t>(c.boot_timeout_ms) + 10 * static_cast<std::int64_t>(c.sdo_timeout_ms) +
                          6 * static_cast<std::int64_t>(c.state_timeout_ms);
  return ms * 1'000'000;
}
}  // namespace

void Teleoperation::begin(std::int64_t now_ns) {
  state_.store(RunState::starting, std::memory_order_release);
  for (auto& axis : axes_) (void)axis->client.begin_startup(now_ns);
  next_master_heartbeat_ns_ = now_ns;
  next_sensor_start_ns_ = now_ns;
  startup_deadline_ns_ = now_ns + startup_budget_ns(config_.canopen);
}

void Teleoperation::dispatch(std::size_t bus, const ReceivedFrame& rx) noexcept {
  ++totals_.frames_received;
  if (can_log_) (void)can_log_->try_push(CanLogRecord{rx.timestamp_ns, static_cast<std::uint8_t>(bus), false, rx.frame});
  if (rx.frame.error) {
    ++totals_.error_frames;
    const auto info = drivers::decode_error_frame(rx.frame);
    if (info && info->bus_off) enter_safe_stop(StopCause::bus_off, -1, rx.timestamp_ns);
    return;
  }
  bool for_someone = canopen::is_sync(rx.frame, config_.canopen.cob_ids);  // another master's SYNC: harmless
  for (auto& axis : axes_) {
    if (axis->bus != bus) continue;
    for_someone = axis->client.on_frame(rx.frame, rx.timestamp_ns) == drivers::cia402::DriveFeed::taken || for_someone;
  }
  if (force_sensor_ && bus == force_bus_) {
    const auto feed = force_sensor_->on_frame(rx.frame, rx.timestamp_ns);
    for_someone = feed == drivers::ForceFeed::updated || feed == drivers::ForceFeed::state || for_someone;
  }
  if (!for_someone) ++totals_.frames_ignored;
}

// Fresh: arrived since this cycle's SYNC. A TPDO that answers the previous SYNC but comes late is
// read in this cycle, yet it is stale: counting it would run the axis one period behind for good.
bool Teleoperation::axis_fresh(const Axis& axis) const noexcept {
  const auto& fb = axis.client.cyclic().feedback();
  return fb.status_fresh && fb.status_ns >= sync_ns_ &&
         (!axis.use_drive_velocity || (fb.motion_fresh && fb.motion_ns >= sync_ns_));
}

bool Teleoperation::force_fresh() const noexcept {
  return !force_sensor_ || (force_sensor_->sample().fresh && force_sensor_->sample().received_ns >= sync_ns_);
}

bool Teleoperation::bus_complete(std::size_t bus) const noexcept {
  for (const auto& axis : axes_) {
    if (axis->bus == bus && !axis_fresh(*axis)) return false;
  }
  return !(force_sensor_ && force_bus_ == bus) || force_fresh();
}

bool Teleoperation::all_feedback_fresh() const noexcept {
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    if (!bus_complete(b)) return false;
  }
  return true;
}

void Teleoperation::collect_feedback(std::int64_t deadline_ns) noexcept {
  for (;;) {
    for (std::size_t b = 0; b < buses_.size(); ++b) {
      // Bounded by the queue: a flooded bus cannot hold the cycle past the deadline for long.
      for (std::size_t n; (n = buses_[b].bus->receive_batch(batch_)) > 0;) {
        for (std::size_t i = 0; i < n; ++i) dispatch(b, batch_[i]);
        if (n < batch_.size()) break;
      }
    }
    if (all_feedback_fresh() || clock_.now_ns() >= deadline_ns) return;
    // Wait on a bus whose feedback is still missing and that can deliver while we wait.
    std::size_t waiting = buses_.size();
    for (std::size_t b = 0; b < buses_.size(); ++b) {
      if (!buses_[b].frames_arrive_only_when_polled && !bus_complete(b)) {
        waiting = b;
        break;
      }
    }
    if (waiting == buses_.size()) return;  // only in-memory buses: nothing more can arrive
    ReceivedFrame rx;
    if (buses_[waiting].bus->receive(rx, deadline_ns) == drivers::ReceiveStatus::frame) dispatch(waiting, rx);
  }
}

void Teleoperation::send_drive_frames(std::int64_t now) noexcept {
  for (auto& axis : axes_) {
    for (const CanFrame& f : axis->client.poll(now)) send(axis->bus, f, now);
  }
}

void Teleoperation::send_torques(std::int64_t now, bool zero) noexcept {
  for (auto& axis : axes_) {
    if (axis->client.step() != DriveStep::operation_enabled || axis->client.busy()) continue;
    const double torque = zero ? 0.0 : (axis->master ? commanded_master_ : commanded_slave_)[axis->joint];
    // The controller already realized the torque (step and limit): this conversion is exact.
    const auto command = axis->converter.torque_command(torque);
    send(axis->bus, axis->client.cyclic().command_frame(cia402::controlword::enable_operation, command.per_mille), now);
  }
}

void Teleoperation::capture_reference() noexcept {
  for (auto& axis : axes_) {
    const std::int32_t counts = axis->client.cyclic().feedback().position_counts;
    axis->reference_counts = counts;
    axis->consecutive_missed = 0;
    axis->emergencies_seen = axis->client.counters().emergencies;  // only EMCYs while running count
    // What a missing sample would be held at: the new reference, at rest.
    axis->position = config_.reference == config::ReferenceMode::relative
                         ? 0.0
                         : axis->converter.position(counts) + axis->position_offset;
    axis->velocity = 0.0;
  }
  force_consecutive_missed_ = 0;
  controller_->restart();
  commanded_master_.setZero();
  commanded_slave_.setZero();
}

void Teleoperation::enter_safe_stop(StopCause cause, int axis, std::int64_t now) noexcept {
  const RunState s = state();
  if (s == RunState::safe_stop || s == RunState::stopping || s == RunState::stopped) return;
  cause_axis_ = axis;
  cause_.store(cause, std::memory_order_release);
  state_.store(RunState::safe_stop, std::memory_order_release);
  // Zero torque now: the drives apply it at the next SYNC, then they are disabled.
  controller_->zero_torques();
  commanded_master_.setZero();
  commanded_slave_.setZero();
  send_torques(now, /*zero=*/true);
  stop_effective_ns_ = now + period_ns_;
  publish_stop_record();
}

void Teleoperation::startup_step(std::int64_t now) noexcept {
  send_drive_frames(now);
  // Drives already enabled wait for the others with zero torque, one RPDO1 per period: their
  // RPDO deadline monitoring (0x1400:05, safety.drive_deadline_ms) runs from the first RPDO.
  send_torques(now, /*zero=*/true);
  // A CANopen force sensor waits in pre-operational for NMT start; ask until it answers.
  if (force_sensor_ && !force_fresh() && now >= next_sensor_start_ns_) {
    send(force_bus_, canopen::encode_nmt({canopen::NmtCommand::start, config_.devices.force_sensor->sensor.node},
                                         config_.canopen.cob_ids), now);
    next_sensor_start_ns_ = now + 100'000'000;
  }
  int first_pending = -1;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    const auto& client = axes_[i]->client;
    if (client.failed()) {
      enter_safe_stop(StopCause::startup_failed, static_cast<int>(i), now);
      return;
    }
    if ((client.step() != DriveStep::operation_enabled || client.busy()) && first_pending < 0) {
      first_pending = static_cast<int>(i);
    }
  }
  if (first_pending < 0 && all_feedback_fresh()) {
    capture_reference();
    stop_effective_ns_ = -1;
    reached_running_.store(true, std::memory_order_release);
    state_.store(RunState::running, std::memory_order_release);
  } else if (now >= startup_deadline_ns_) {
    enter_safe_stop(StopCause::startup_timeout, first_pending, now);
  }
}

void Teleoperation::control_step(std::int64_t now, int periods_elapsed) noexcept {
  const auto& safety = config_.safety;
  send_drive_frames(now);  // heartbeat supervision, nothing else while operation enabled
  std::uint16_t missing = 0;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    auto& axis = *axes_[i];
    if (axis.client.failed() || axis.client.step() != DriveStep::operation_enabled) {
      enter_safe_stop(StopCause::drive_failed, static_cast<int>(i), now);
      return;
    }
    // EMCY policy (docs/design.md "Safety"): an emergency while running stops, unless its class
    // is one the config lists as a warning.
    if (const std::uint64_t n = axis.client.counters().emergencies; n != axis.emergencies_seen) {
      axis.emergencies_seen = n;
      const auto emcy = axis.client.last_emcy();
      if (emcy && config_.safety.emcy_is_warning(emcy->error_code)) {
        ++totals_.emcy_warnings;
        last_emcy_warning_.store(std::uint32_t{emcy->node} << 16U | emcy->error_code, std::memory_order_relaxed);
        emcy_warnings_.fetch_add(1, std::memory_order_relaxed);
      } else {
        cause_emcy_ = emcy;
        enter_safe_stop(StopCause::emergency, static_cast<int>(i), now);
        return;
      }
    }
    const auto& fb = axis.client.cyclic().feedback();
    if (axis_fresh(axis)) {
      axis.consecutive_missed = 0;
      axis.position = config_.reference == config::ReferenceMode::relative
                          ? axis.converter.displacement(fb.position_counts, axis.reference_counts)
                          : axis.converter.position(fb.position_counts) + axis.position_offset;
      if (axis.use_drive_velocity) axis.velocity = axis.converter.velocity(fb.velocity);
    } else {
      ++missing;
      if (++axis.consecutive_missed > safety.max_missed_cycles) {
        enter_safe_stop(StopCause::feedback_lost, static_cast<int>(i), now);
        return;
      }
    }
    auto& m = measurements_;
    auto& side = axis.master ? m.master : m.slave;
    side.held[static_cast<std::size_t>(axis.joint)] = axis.consecutive_missed > 0;
    side.drive_velocity[static_cast<std::size_t>(axis.joint)] = axis.use_drive_velocity;
    (axis.master ? m.master_position : m.slave_position)[axis.joint] = axis.position;
    (axis.master ? m.master_velocity : m.slave_velocity)[axis.joint] = axis.velocity;
  }
  if (force_sensor_) {
    // The drives' rule: fresh means arrived after this cycle's SYNC, and a sensor whose TPDOs
    // always come late is lost after max_missed_cycles like a drive (not degraded for ever).
    const auto& sample = force_sensor_->sample();
    if (force_fresh()) {
      force_consecutive_missed_ = 0;
    } else {
      ++missing;
      if (++force_consecutive_missed_ > safety.max_missed_cycles) {
        enter_safe_stop(StopCause::feedback_lost, -1, now);
        return;
      }
    }
    for (int j = 0; j < config_.controller.joints; ++j) {
      measurements_.interaction_force[j] = sample.force[static_cast<std::size_t>(j)];
    }
  }
  totals_.missed_feedback += missing;
  state_.store(missing ? RunState::degraded : RunState::running, std::memory_order_release);
  measurements_.periods_elapsed = periods_elapsed;

  if (controller_->step(measurements_) != control::StepStatus::ok) {
    enter_safe_stop(StopCause::non_finite, -1, now);
    return;
  }
  const auto& out = controller_->output();
  const auto& energy = controller_->energy();
  if (energy.tank < safety.min_tank_energy) {
    enter_safe_stop(StopCause::tank_violation, -1, now);
    return;
  }
  for (int j = 0; j < config_.controller.joints; ++j) {
    const double error = measurements_.master_position[j] - measurements_.slave_position[j];
    if (safety.max_position_error > 0.0 && std::abs(error) > safety.max_position_error) {
      enter_safe_stop(StopCause::position_error, j + config_.controller.joints, now);
      return;
    }
    if (safety.max_velocity > 0.0) {
      const bool master_over = std::abs(out.master_velocity[j]) > safety.max_velocity;
      if (master_over || std::abs(out.slave_velocity[j]) > safety.max_velocity) {
        enter_safe_stop(StopCause::velocity_limit, master_over ? j : j + config_.controller.joints, now);
        return;
      }
    }
  }
  commanded_master_ = out.master_torque;
  commanded_slave_ = out.slave_torque;
  totals_.saturated_torques += static_cast<std::uint64_t>(out.saturated);
  send_torques(now, /*zero=*/false);

  ++totals_.running_cycles;
  const double force_error = commanded_master_[0] - measurements_.interaction_force[0];
  totals_.force_error_sq += force_error * force_error;
  if (sim_) {
    totals_.max_reclaim_excess = std::max(totals_.max_reclaim_excess, energy.reclaimed - sim_->friction_dissipated());
  }
}

// Safe stop and shutdown, every cycle until each drive rests: zero torque first (applied at the
// next SYNC), then each drive that is not already down is taken down: quick stop for a safe stop
// (teleopctl enable brings it back), the full shutdown to NMT stopped for the process's end. A
// drive still in its start-up is stopped before NMT start. Checking every cycle, rather than once,
// also catches drives that finish a sequence (or a start-up) after the stop began.
void Teleoperation::begin_stop_sequences(std::int64_t now) noexcept {
  const bool shutting_down = state() == RunState::stopping;
  for (auto& axis : axes_) {
    auto& client = axis->client;
    if (client.failed()) continue;
    const DriveStep step = client.step();
    const bool down = step == DriveStep::stopped || step == DriveStep::idle ||
                      (!shutting_down && (step == DriveStep::quick_stopped || step == DriveStep::disabled));
    if (down) continue;
    const auto wanted = shutting_down ? cia402::DriveSequence::shutdown : cia402::DriveSequence::quick_stop;
    if (client.busy() && client.sequence() == wanted) continue;  // on its way down
    const bool started = shutting_down ? client.begin_shutdown(now) : client.begin_quick_stop(now);
    if (!started) (void)client.abort_startup(now);
  }
}

void Teleoperation::stop_step(std::int64_t now) noexcept {
  if (stop_effective_ns_ >= 0 && now >= stop_effective_ns_) begin_stop_sequences(now);
  send_torques(now, /*zero=*/true);  // only drives still resting in operation enabled get one
  send_drive_frames(now);
  if (state() == RunState::stopping && stop_effective_ns_ >= 0 && now >= stop_effective_ns_) {
    bool all_down = true;
    for (const auto& axis : axes_) {
      const DriveStep step = axis->client.step();
      all_down = all_down && (axis->client.failed() || step == DriveStep::stopped || step == DriveStep::idle);
    }
    if (all_down) state_.store(RunState::stopped, std::memory_order_release);
  }
}

void Teleoperation::cycle(std::int64_t scheduled_ns, std::uint16_t overrun_periods) noexcept {
  const std::int64_t wake = clock_.now_ns();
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
  bool any_busy = false;
  for (const auto& axis : axes_) any_busy = any_busy || axis->client.busy();
  if (!any_busy && state() == RunState::safe_stop && enable_requested_.exchange(false, std::memory_order_acq_rel)) {
    for (auto& axis : axes_) {
      auto& client = axis->client;
      // From quick stop straight back; a drive that failed or was stopped starts over.
      if (!client.begin_enable(wake)) (void)client.begin_startup(wake);
    }
    cause_.store(StopCause::none, std::memory_order_release);
    cause_axis_ = -1;
    publish_stop_record();
    startup_deadline_ns_ = wake + startup_budget_ns(config_.canopen);
    state_.store(RunState::starting, std::memory_order_release);
  }

  // SYNC on every bus, and teleopd's own heartbeat when due.
  for (std::size_t b = 0; b < buses_.size(); ++b) send(b, canopen::encode_sync(config_.canopen.cob_ids), wake);
  if (config_.canopen.master_heartbeat_ms > 0 && wake >= next_master_heartbeat_ns_) {
    const auto hb = canopen::encode_heartbeat({config_.canopen.master_node, canopen::NmtState::operational},
                                              config_.canopen.cob_ids);
    for (std::size_t b = 0; b < buses_.size(); ++b) send(b, hb, wake);
    next_master_heartbeat_ns_ = wake + static_cast<std::int64_t>(config_.canopen.master_heartbeat_ms) * 1'000'000;
  }
  sync_ns_ = wake;
  for (auto& axis : axes_) axis->client.cyclic().begin_cycle();
  if (force_sensor_) force_sensor_->begin_cycle();
  if (sim_) sim_->poll(wake);

  const std::int64_t deadline = wake + static_cast<std::int64_t>(config_.canopen.feedback_deadline_us) * 1000;
  collect_feedback(deadline);
  std::int64_t feedback_ns = -1;
  if (all_feedback_fresh()) {
    std::int64_t last = wake;
    for (const auto& axis : axes_) last = std::max(last, axis->client.cyclic().feedback().status_ns);
    if (force_sensor_) last = std::max(last, force_sensor_->sample().received_ns);
    feedback_ns = last - wake;
  }

  std::uint16_t missed = 0;
  switch (state()) {
    case RunState::starting: startup_step(wake); break;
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
  heartbeat_.fetch_add(1, std::memory_order_relaxed);
}

void Teleoperation::publish(std::int64_t scheduled, std::int64_t wake, std::int64_t feedback_ns, std::uint16_t missed,
                            std::uint16_t overrun) noexcept {
  if (!samples_) return;
  CycleSample s;
  s.cycle = totals_.cycles;
  s.time_ns = wake;
  s.state = state();
  const int joints = config_.controller.joints;
  s.joints = static_cast<std::uint8_t>(joints);
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    s.master_position[i] = measurements_.master_position[j];
    s.slave_position[i] = measurements_.slave_position[j];
    s.interaction_force[i] = measurements_.interaction_force[j];
    s.master_torque[i] = commanded_master_[j];
    s.slave_torque[i] = commanded_slave_[j];
  }
  const auto& e = controller_->energy();
  const auto& out = controller_->output();
  s.tank = e.tank;
  s.damping = out.damping;
  s.torque_scale = out.torque_scale;
  s.reclaimed = e.reclaimed;
  s.damper_extracted = e.damper_extracted;
  s.injected_master = e.injected_master;
  s.injected_slave = e.injected_slave;
  auto clamp32 = [](std::int64_t v) {
    return static_cast<std::int32_t>(std::clamp<std::int64_t>(v, INT32_MIN, INT32_MAX));
  };
  s.wakeup_latency_ns = clamp32(wake - scheduled);
  s.compute_ns = clamp32(clock_.now_ns() - wake);
  s.feedback_arrival_ns = clamp32(feedback_ns);
  s.missed_feedback = missed;
  s.overrun_periods = overrun;
  (void)samples_->try_push(s);
}

}  // namespace teleop::daemon
