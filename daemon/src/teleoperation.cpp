#include "teleop/daemon/teleoperation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "teleop/control/parameter_error.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/cia402/statusword.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {

using drivers::CanFrame;
using drivers::cia402::DriveStep;
namespace canopen = drivers::canopen;
namespace cia402 = drivers::cia402;


struct Teleoperation::Axis {
  Axis(const cia402::DriveConfig& drive, AxisIo axis_io, std::size_t bus_index, bool is_master, int joint_index)
      : client(drive), io(axis_io), bus(bus_index), master(is_master), joint(joint_index) {}

  cia402::DriveClient client;
  AxisIo io;
  std::size_t bus;
  bool master;
  int joint;
  std::uint64_t emergencies_seen = 0;  // the client's EMCY count already acted on
};

namespace {

std::size_t bus_index(const config::TeleopdConfig& config, const std::string& name) {
  for (std::size_t i = 0; i < config.buses.size(); ++i) {
    if (config.buses[i].name == name) return i;
  }
  throw Error(ErrorKind::usage, "no bus named '" + name + "'");
}

SafetyLimits safety_limits(const config::SafetyConfig& safety) {
  return SafetyLimits{.max_missed_cycles = safety.max_missed_cycles,
                      .max_position_error = safety.max_position_error,
                      .max_velocity = safety.max_velocity,
                      .min_tank_energy = safety.min_tank_energy,
                      .max_foreign_frames = safety.max_foreign_frames};
}

std::span<const double> values(const control::JointVector& v) noexcept {
  return {v.data(), static_cast<std::size_t>(v.size())};
}

}  // namespace

TeleoperationParams teleoperation_params(const config::TeleopdConfig& config) {
  TeleoperationParams p;
  p.buses = config.buses.size();
  p.controller = config.controller;
  p.role = config.role;
  p.peer_timeout_ns = std::int64_t{config.network.timeout_ms} * 1'000'000;
  for (int side = 0; side < 2; ++side) {
    const bool master = side == 0;
    const auto& axes = master ? config.devices.master : config.devices.slave;  // none: the other teleopd's side
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const auto& a = axes[j];
      (master ? p.master : p.slave)
          .push_back({config.drive_config(master, static_cast<int>(j)), a.units, bus_index(config, a.bus),
                      a.use_drive_velocity, a.position_offset});
    }
  }
  if (config.devices.force_sensor) {
    p.force_sensor = TeleoperationParams::ForceSensor{config.devices.force_sensor->sensor,
                                                      bus_index(config, config.devices.force_sensor->bus)};
  }
  p.relative_reference = config.reference == config::ReferenceMode::relative;
  p.canopen = config.canopen;
  p.safety = config.safety;
  return p;
}

Teleoperation::Teleoperation(TeleoperationParams params, std::vector<BusPort> buses, SimPeer* sim,
                             const Clock& clock, SampleRing* samples, CanLogRing* can_log)
    : params_(std::move(params)), buses_(std::move(buses)), sim_(sim), clock_(clock), samples_(samples),
      can_log_(can_log), period_ns_(std::llround(params_.controller.period_s * 1e9)),
      limits_(safety_limits(params_.safety)), feedback_(buses_, params_.canopen.cob_ids, clock, can_log) {
  if (buses_.size() != params_.buses) throw Error(ErrorKind::usage, "one BusPort per configured bus");
  const int joints = params_.controller.joints;
  const bool local = params_.role == config::Role::local;
  for (int side = 0; side < 2; ++side) {
    const bool master = side == 0;
    const auto& axes = master ? params_.master : params_.slave;
    const bool here = config::drives_side(params_.role, master);
    if (axes.size() != (here ? static_cast<std::size_t>(joints) : 0U)) {
      throw Error(ErrorKind::usage, "one axis per joint and side (none for the side the other teleopd drives)");
    }
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const auto& a = axes[j];
      if (a.bus >= buses_.size()) throw Error(ErrorKind::usage, "an axis on a bus without a BusPort");
      AxisIo io(a.units, params_.relative_reference, a.position_offset, a.use_drive_velocity);
      axes_.push_back(std::make_unique<Axis>(a.drive, io, a.bus, master, static_cast<int>(j)));
      feedback_.add_drive(axes_.back()->client, axes_.back()->bus, a.use_drive_velocity);
      fleet_.add(axes_.back()->client);
    }
  }
  if (params_.force_sensor) {
    if (params_.force_sensor->bus >= buses_.size()) throw Error(ErrorKind::usage, "a force sensor on a bus without a BusPort");
    force_sensor_.emplace(params_.force_sensor->sensor);
    force_bus_ = params_.force_sensor->bus;
    feedback_.set_force_sensor(*force_sensor_, force_bus_);
  }
  if (local) {
    controller_ = std::make_unique<control::BilateralController>(params_.controller);
  } else {
    if (params_.peer_timeout_ns <= 0) throw Error(ErrorKind::usage, "role master or slave needs a peer timeout");
    // Records numbered from this start's time in microseconds: a restarted teleopd numbers above
    // its predecessor, so the peer takes it as new (control/energy_exchange.hpp, first_sequence).
    control::ExchangeSettings exchange = params_.exchange;
    exchange.first_sequence = static_cast<std::uint64_t>(std::max<std::int64_t>(0, clock_.realtime_ns() / 1000));
    side_ = std::make_unique<control::SideController>(
        params_.role == config::Role::master ? control::Side::master : control::Side::slave, params_.controller,
        exchange);
  }
  // The controller refuses more joints than it holds; the cycle's facts are sized the same.
  if (joints > control::kMaxJoints) throw Error(ErrorKind::usage, "more joints than control::kMaxJoints");
  for (auto* v : {&measurements_.master_position, &measurements_.slave_position, &measurements_.interaction_force,
                  &measurements_.master_velocity, &measurements_.slave_velocity, &commanded_master_,
                  &commanded_slave_, &side_in_.position, &side_in_.velocity, &side_in_.interaction_force,
                  &state_record_.position,
                  &state_record_.velocity, &state_record_.force, &state_record_.desired_force}) {
    v->setZero(joints);
  }
}

const control::EnergyBookkeeping& Teleoperation::energy() const noexcept {
  return side_ ? side_->energy() : controller_->energy();
}

void Teleoperation::set_peer_link(PeerLink* link) {
  if (!side_ || link == nullptr) throw Error(ErrorKind::usage, "a peer link is for role master or slave only");
  link_ = link;
  refused_seen_ = link->refused();  // refusals before the cycle existed are the log's, not a stop
}

Teleoperation::~Teleoperation() = default;

const cia402::DriveClient& Teleoperation::drive(bool master, int joint) const noexcept {
  for (const auto& axis : axes_) {
    if (axis->master == master && axis->joint == joint) return axis->client;
  }
  return axes_.front()->client;  // not one of this teleopd's axes (role master or slave): a misuse
}

std::string Teleoperation::stop_message() const {
  const StopRecord r = stop_record_.read();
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
  } else if (r.cause == StopCause::peer_lost) {
    message += ": peer silent for " + std::to_string(r.peer_silence_ns / 1'000'000) + " ms (network.timeout_ms " +
               std::to_string(params_.peer_timeout_ns / 1'000'000) + ")";
  } else if (r.cause == StopCause::peer_refused && link_) {
    message += ": " + link_->last_refusal();
  }
  return message;
}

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
  });
}

void Teleoperation::request_safe_stop(StopCause cause) noexcept {
  enable_requested_.store(false, std::memory_order_release);  // a stop wins over an enable in flight
  requested_stop_.store(cause, std::memory_order_release);
}
void Teleoperation::request_enable() noexcept { enable_requested_.store(true, std::memory_order_release); }
void Teleoperation::request_shutdown() noexcept { shutdown_requested_.store(true, std::memory_order_release); }

bool Teleoperation::post_retune(const control::ControllerParameters& params) {
  // Checked here, so that the cycle only copies (params_ never change after construction).
  control::BilateralController::check_retune(params_.controller, params);
  Mailbox expected = Mailbox::free;
  if (!retune_state_.compare_exchange_strong(expected, Mailbox::writing, std::memory_order_acquire)) return false;
  retune_params_ = params;
  retune_state_.store(Mailbox::ready, std::memory_order_release);
  return true;
}

void Teleoperation::apply_pending_retune() noexcept {
  if (retune_state_.load(std::memory_order_acquire) != Mailbox::ready) return;
  if (side_) {
    side_->apply_checked_retune(retune_params_);
  } else {
    controller_->apply_checked_retune(retune_params_);
  }
  retune_state_.store(Mailbox::free, std::memory_order_release);
}

void Teleoperation::send(std::size_t bus, const CanFrame& frame, std::int64_t now) noexcept {
  (void)buses_[bus].bus->send(frame);  // failures are counted by the bus
  if (can_log_) (void)can_log_->try_push(CanLogRecord{now, static_cast<std::uint8_t>(bus), true, frame});
}

void Teleoperation::begin(std::int64_t now_ns) {
  if (needs_peer() && link_ == nullptr) {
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
  for (auto& axis : axes_) {
    if (axis->client.step() != DriveStep::operation_enabled || axis->client.busy()) continue;
    const double torque = zero ? 0.0 : (axis->master ? commanded_master_ : commanded_slave_)[axis->joint];
    // The controller already realized the torque (step and limit): this conversion is exact.
    const auto command = axis->io.torque_command(torque);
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
  if (controller_) controller_->restart();
  commanded_master_.setZero();
  commanded_slave_.setZero();
}

void Teleoperation::enter_safe_stop(StopCause cause, int axis, std::int64_t now) noexcept {
  const RunState s = state();
  if (s == RunState::safe_stop || s == RunState::stopping || s == RunState::stopped) return;
  cause_axis_ = axis;
  cause_.store(cause, std::memory_order_release);
  state_.store(RunState::safe_stop, std::memory_order_release);
  // Zero torque now: the drives apply it at the next SYNC, then they are disabled. A calibration
  // ends here (it is not resumed by enable: its record would have a gap).
  for (auto* calibration : calibration_) {
    if (calibration && !calibration->status().finished()) calibration->abort();
  }
  if (!calibration_.empty()) calibration_finished_.store(true, std::memory_order_release);
  waiting_for_peer_ = false;
  if (side_) {
    side_->zero_torques();
  } else {
    controller_->zero_torques();
  }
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
  } else if (now >= startup_deadline_ns_) {
    enter_safe_stop(StopCause::startup_timeout, progress.pending, now);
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
                      .limits = limits_};
  const SafetyVerdict verdict = SafetySupervisor::check(safety);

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
    side.drive_velocity[static_cast<std::size_t>(axis.joint)] = sample.drive_velocity;
    (axis.master ? m.master_position : m.slave_position)[axis.joint] = sample.position;
    (axis.master ? m.master_velocity : m.slave_velocity)[axis.joint] = sample.velocity;
  }
  if (force_sensor_ && verdict.axis < 0) {
    if (force_missed > 0) ++missing;
    if (!verdict) {
      const auto& sample = force_sensor_->sample();
      for (int j = 0; j < params_.controller.joints; ++j) {
        measurements_.interaction_force[j] = sample.force[static_cast<std::size_t>(j)];
      }
    }
  }
  if (verdict) {
    enter_safe_stop(verdict.cause, verdict.axis, now);
    return;
  }
  totals_.missed_feedback += missing;
  if (!waiting_for_peer_) state_.store(missing ? RunState::degraded : RunState::running, std::memory_order_release);
  measurements_.periods_elapsed = periods_elapsed;
  if (!calibration_.empty()) {
    calibration_step(now, periods_elapsed, safety);  // this side's axes, any role: no peer needed
  } else if (side_) {
    side_step(now, safety);
  } else {
    teleoperation_step(now, safety);
  }
}

void Teleoperation::teleoperation_step(std::int64_t now, SafetyInputs& safety) noexcept {
  const bool finite = controller_->step(measurements_) == control::StepStatus::ok;
  const auto& out = controller_->output();
  const auto& energy = controller_->energy();
  const StepSafetyFacts step{.finite = finite, .tank = energy.tank,
                             .master_position = values(measurements_.master_position),
                             .slave_position = values(measurements_.slave_position),
                             .master_velocity = values(out.master_velocity),
                             .slave_velocity = values(out.slave_velocity)};
  safety.step = &step;
  if (const SafetyVerdict after = SafetySupervisor::check(safety)) {
    enter_safe_stop(after.cause, after.axis, now);
    return;
  }
  commanded_master_ = out.master_torque;
  commanded_slave_ = out.slave_torque;
  totals_.saturated_torques += static_cast<std::uint64_t>(out.saturated);
  send_torques(now, /*zero=*/false);

  count_running_cycle(/*with_force=*/true);
}

// Joint 0's tracking figures of a running cycle, as this side sees them: the master's torque
// against the slave's measured force, the master's position against the slave's (with a role,
// the other side's as its peer last reported it, delayed).
void Teleoperation::count_running_cycle(bool with_force) noexcept {
  ++totals_.running_cycles;
  if (with_force) {
    const double force_error = commanded_master_[0] - measurements_.interaction_force[0];
    totals_.force_error_sq += force_error * force_error;
  }
  const double position_error = measurements_.master_position[0] - measurements_.slave_position[0];
  totals_.position_error_sq += position_error * position_error;
}

void Teleoperation::side_step(std::int64_t now, SafetyInputs& safety) noexcept {
  const bool master = params_.role == config::Role::master;
  side_in_.position = master ? measurements_.master_position : measurements_.slave_position;
  side_in_.interaction_force = measurements_.interaction_force;
  side_in_.periods_elapsed = measurements_.periods_elapsed;
  side_in_.held = master ? measurements_.master.held : measurements_.slave.held;
  side_in_.drive_velocity = master ? measurements_.master.drive_velocity : measurements_.slave.drive_velocity;
  side_in_.velocity = master ? measurements_.master_velocity : measurements_.slave_velocity;  // the drives'
  const bool finite = side_->step(side_in_, 1e-9 * static_cast<double>(clock_.realtime_ns())) == control::StepStatus::ok;
  const auto& out = side_->output();
  (master ? measurements_.master_velocity : measurements_.slave_velocity) = out.velocity;
  // The other side as the peer last reported it (delayed) stands in for it in the telemetry and
  // in the checks (position error, velocity); before its first state, this side's own.
  if (const control::StateRecord* remote = side_->state_receiver().latest()) {
    (master ? measurements_.slave_position : measurements_.master_position) = remote->position;
    (master ? measurements_.slave_velocity : measurements_.master_velocity) = remote->velocity;
    if (master) measurements_.interaction_force = remote->force;  // the slave's sensor
  } else {
    (master ? measurements_.slave_position : measurements_.master_position) = side_in_.position;
    (master ? measurements_.slave_velocity : measurements_.master_velocity) = out.velocity;
  }
  const StepSafetyFacts step{.finite = finite, .tank = side_->energy().tank,
                             .master_position = values(measurements_.master_position),
                             .slave_position = values(measurements_.slave_position),
                             .master_velocity = values(measurements_.master_velocity),
                             .slave_velocity = values(measurements_.slave_velocity)};
  safety.step = &step;
  if (const SafetyVerdict after = SafetySupervisor::check(safety)) {
    enter_safe_stop(after.cause, after.axis, now);
    return;
  }
  control::JointVector& commanded = master ? commanded_master_ : commanded_slave_;
  if (waiting_for_peer_) {
    side_->zero_torques();  // nothing is applied, so nothing is booked
    commanded.setZero();
  } else {
    commanded = out.torque;
    totals_.saturated_torques += static_cast<std::uint64_t>(out.saturated);
  }
  send_torques(now, /*zero=*/false);
  push_records();
  if (waiting_for_peer_) return;
  count_running_cycle(/*with_force=*/master);  // the slave side has no master torque
}

void Teleoperation::push_records() noexcept {
  if (!side_->output().sent) return;
  const bool master = params_.role == config::Role::master;
  const control::StateRecord& r = side_->state_to_send();
  drivers::StateMessage& m = state_message_;
  m.sequence = r.sequence;
  m.send_time_ns = std::llround(r.send_time_s * 1e9);
  m.joints = static_cast<std::uint8_t>(params_.controller.joints);
  // JointState's effort: from the slave its measured force (what the master's eq. 26 scales), from
  // the master the force its Transparency Layer asks of the slave (for inspection).
  for (int j = 0; j < params_.controller.joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    m.position[i] = r.position[j];
    m.velocity[i] = r.velocity[j];
    m.effort[i] = master ? r.desired_force[j] : r.force[j];
  }
  if (link_->try_push_state(m)) {
    ++totals_.peer_states_sent;
  } else {
    ++totals_.peer_push_refused;
  }
  const control::EnergyRecord& e = side_->energy_to_send();
  energy_message_ = drivers::EnergyMessage{.sequence = e.sequence, .quantum_J = e.quantum_J,
                                           .sender_tank_J = e.sender_tank_J, .acknowledged = e.acknowledged};
  // Refused by a full ring, the quantum is lost: it has left the tank already, which is safe.
  if (link_->try_push_energy(energy_message_)) {
    ++totals_.peer_energy_sent;
  } else {
    ++totals_.peer_push_refused;
  }
}

void Teleoperation::exchange_with_peer(std::int64_t now) noexcept {
  const bool master = params_.role == config::Role::master;
  const double now_s = 1e-9 * static_cast<double>(clock_.realtime_ns());
  const int joints = params_.controller.joints;
  // Heard: a state newer than any before (a restarted peer numbers above its predecessor; records
  // that are all old say nothing about the peer now). Energy records alone are not the peer's state.
  bool heard = false;
  while (link_->poll_state(state_message_)) {
    ++totals_.peer_states_received;
    const drivers::StateMessage& m = state_message_;
    control::StateRecord& r = state_record_;
    if (m.joints != joints) {
      r.position.setConstant(std::numeric_limits<double>::quiet_NaN());  // refused (counted) by the controller
    } else {
      for (int j = 0; j < joints; ++j) {
        const auto i = static_cast<std::size_t>(j);
        r.position[j] = m.position[i];
        r.velocity[j] = m.velocity[i];
        r.force[j] = master ? m.effort[i] : 0.0;  // the master has no sensor
        r.desired_force[j] = master ? 0.0 : m.effort[i];
      }
    }
    r.sequence = m.sequence;
    r.send_time_s = 1e-9 * static_cast<double>(m.send_time_ns);
    heard = side_->receive_state(r, now_s) || heard;
    if (const double age = now_s - r.send_time_s; std::isfinite(age)) {
      totals_.peer_delay_sum_s += age;
      ++totals_.peer_delay_samples;
      totals_.peer_delay_max_s = std::max(totals_.peer_delay_max_s, age);
    }
  }
  while (link_->poll_energy(energy_message_)) {
    ++totals_.peer_energy_received;
    const drivers::EnergyMessage& m = energy_message_;
    // Credited once per sequence number, whatever the state: the quantum has left the peer's tank.
    (void)side_->receive_energy(control::EnergyRecord{.sequence = m.sequence, .quantum_J = m.quantum_J,
                                                      .sender_tank_J = m.sender_tank_J,
                                                      .acknowledged = m.acknowledged});
  }
  const RunState s = state();
  if (s == RunState::running || s == RunState::degraded) {
    totals_.peer_longest_silence_ns = std::max(totals_.peer_longest_silence_ns, now - last_heard_ns_);
  }
  if (heard) last_heard_ns_ = now;
  if (const std::uint64_t refused = link_->refused(); refused != refused_seen_) {
    refused_seen_ = refused;
    enter_safe_stop(StopCause::peer_refused, -1, now);
    return;
  }
  if (waiting_for_peer_ && heard) {
    waiting_for_peer_ = false;
    peer_heard_.store(true, std::memory_order_release);
    reached_running_.store(true, std::memory_order_release);
    state_.store(RunState::running, std::memory_order_release);
    return;
  }
  if ((s == RunState::running || s == RunState::degraded) && now - last_heard_ns_ > params_.peer_timeout_ns) {
    peer_silence_ns_ = now - last_heard_ns_;
    enter_safe_stop(StopCause::peer_lost, -1, now);
  }
}

void Teleoperation::set_calibration(std::vector<control::CalibrationController*> per_axis) {
  if (per_axis.size() != axes_.size()) throw Error(ErrorKind::usage, "one calibration entry per axis");
  calibration_ = std::move(per_axis);
  calibration_status_.write([&](auto& statuses) { statuses.assign(axes_.size(), control::CalibrationStatus{}); });
  calibration_finished_.store(false, std::memory_order_release);
}

control::CalibrationStatus Teleoperation::calibration_status(std::size_t axis) const noexcept {
  // The vector's size is fixed before begin(): only its elements change under the seqlock.
  if (axis >= calibration_.size()) return {};
  return calibration_status_.read([axis](const auto& statuses) { return statuses[axis]; });
}

void Teleoperation::calibration_step(std::int64_t now, int periods_elapsed, SafetyInputs& safety) noexcept {
  // The checks that apply to axes moving on their own: the drives' (above), non-finite values and
  // safety.max_velocity on each calibrated joint's filtered velocity; not the tank (the
  // calibration's torques are not booked) nor the master-slave position error.
  std::array<double, control::kMaxJoints> positions{}, master_velocity{}, slave_velocity{};
  const auto joints = static_cast<std::size_t>(params_.controller.joints);
  StepSafetyFacts step{.finite = true, .tank = std::numeric_limits<double>::infinity(),
                       .master_position = std::span(positions).first(joints),
                       .slave_position = std::span(positions).first(joints),
                       .master_velocity = std::span(master_velocity).first(joints),
                       .slave_velocity = std::span(slave_velocity).first(joints)};
  safety.limits.max_position_error = 0.0;
  safety.step = &step;
  bool finished = true;
  calibration_status_.write([&](std::vector<control::CalibrationStatus>& statuses) {
    for (std::size_t i = 0; i < axes_.size(); ++i) {
      const auto& axis = *axes_[i];
      double torque = 0.0;
      if (control::CalibrationController* calibration = calibration_[i]) {
        const double force = !axis.master && force_sensor_ ? measurements_.interaction_force[axis.joint] : 0.0;
        const JointSample& sample = axis.io.sample();
        const control::CalibrationStatus status =
            calibration->step(sample.position, force, periods_elapsed, sample.held_cycles > 0,
                              sample.drive_velocity ? sample.velocity : std::numeric_limits<double>::quiet_NaN());
        statuses[i] = status;
        finished = finished && status.finished();
        torque = status.torque;
        step.finite = step.finite && std::isfinite(torque);
        (axis.master ? master_velocity : slave_velocity)[static_cast<std::size_t>(axis.joint)] = calibration->velocity();
      }
      (axis.master ? commanded_master_ : commanded_slave_)[axis.joint] = torque;
    }
  });
  if (const SafetyVerdict after = SafetySupervisor::check(safety)) {
    enter_safe_stop(after.cause, after.axis, now);
    return;
  }
  send_torques(now, /*zero=*/false);
  ++totals_.running_cycles;
  calibration_finished_.store(finished, std::memory_order_release);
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
    publish_stop_record();
    startup_deadline_ns_ = wake + fleet_.startup_budget_ns();
    state_.store(RunState::starting, std::memory_order_release);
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
  if (needs_peer() && link_) exchange_with_peer(wake);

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
  heartbeat_.fetch_add(1, std::memory_order_relaxed);
}

void Teleoperation::publish(std::int64_t scheduled, std::int64_t wake, std::int64_t feedback_ns, std::uint16_t missed,
                            std::uint16_t overrun) noexcept {
  const std::int64_t end = clock_.now_ns();
  const Stall stall = accountant_ ? accountant_->end_cycle(CycleTimeline{.scheduled_ns = scheduled,
                                                                          .wake_ns = wake,
                                                                          .end_ns = end,
                                                                          .waited_ns = feedback_.waited_ns(),
                                                                          .waited_late_ns = feedback_.waited_late_ns()})
                                  : Stall{};
  if (!samples_) return;
  CycleSample s;
  s.cycle = totals_.cycles;
  s.time_ns = wake;
  s.state = state();
  const int joints = params_.controller.joints;
  s.joints = static_cast<std::uint8_t>(joints);
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    s.master_position[i] = measurements_.master_position[j];
    s.slave_position[i] = measurements_.slave_position[j];
    s.interaction_force[i] = measurements_.interaction_force[j];
    s.master_torque[i] = commanded_master_[j];
    s.slave_torque[i] = commanded_slave_[j];
  }
  const auto& e = energy();
  s.tank = e.tank;
  s.damping = side_ ? side_->output().damping : controller_->output().damping;
  s.torque_scale = side_ ? side_->output().torque_scale : controller_->output().torque_scale;
  s.reclaimed = e.reclaimed;
  s.damper_extracted = e.damper_extracted;
  s.injected_master = e.injected_master;
  s.injected_slave = e.injected_slave;
  auto clamp32 = [](std::int64_t v) {
    return static_cast<std::int32_t>(std::clamp<std::int64_t>(v, INT32_MIN, INT32_MAX));
  };
  s.wakeup_latency_ns = clamp32(wake - scheduled);
  s.compute_ns = clamp32(end - wake);
  auto clamp16 = [](std::int64_t v) { return static_cast<std::int16_t>(std::clamp<std::int64_t>(v, 0, INT16_MAX)); };
  if (accountant_ && stall.cpu_ns >= 0) s.cpu_ns = clamp32(stall.cpu_ns);
  s.stall_owner = stall.owner;
  s.stall_ns = clamp32(stall.length_ns);
  s.stall_host_ns = clamp32(stall.host_ns);
  s.stall_teleopd_ns = clamp32(stall.teleopd_ns);
  s.stall_run_delay_ns = clamp32(stall.run_delay_ns);
  s.stall_woken_late_ns = clamp32(stall.woken_late_ns);
  s.stall_voluntary_switches = clamp16(stall.voluntary_switches);
  s.stall_involuntary_switches = clamp16(stall.involuntary_switches);
  s.feedback_arrival_ns = clamp32(feedback_ns);
  s.missed_feedback = missed;
  s.overrun_periods = overrun;
  (void)samples_->try_push(s);
}

}  // namespace teleop::daemon
