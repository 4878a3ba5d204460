#include "teleop/control/side_controller.hpp"

#include <algorithm>
#include <cmath>

namespace teleop::control {
namespace {

// The limiter's error bounds for this side's device only: the other half of the passivity layer
// carries no torque.
MeasurementErrors side_errors(Side side, const ControllerParameters& p) noexcept {
  MeasurementErrors e = BilateralController::measurement_errors(p);
  if (side == Side::master) {
    e.slave.fill(0.0);
    e.slave_velocity.fill(0.0);
  } else {
    e.master.fill(0.0);
    e.master_velocity.fill(0.0);
  }
  return e;
}

// The two tanks are the local tank split in halves: the downhill exchange (energy_exchange.hpp)
// keeps their levels about equal. The master's damper sees only its own half, so it aims at H_d/2
// with twice the gain: 2·alpha·(H_d/2 − H_m) = alpha·(H_d − H_m − H_s) at equal levels, the
// local damping of the pair's total, with the same cap alpha·H_d. Each starts with half of the
// local initial energy.
TankSettings side_tank(Side side, const ControllerParameters& p) {
  TankSettings t = p.tank;
  t.initial_energy = 0.5 * p.tank.initial_energy;
  if (side == Side::slave) {
    t.damper_gain = 0.0;  // the damper acts on the user, at the master
  } else {
    t.desired_energy = 0.5 * p.tank.desired_energy;
    t.damper_gain = 2.0 * p.tank.damper_gain;
  }
  return t;
}

const ControllerParameters& validated(const ControllerParameters& p) {
  p.validate();
  return p;
}

}  // namespace

bool StateReceiver::receive(const StateRecord& record, double now_s) noexcept {
  if (have_ && record.sequence <= latest_.sequence) {
    ++ignored_;
    return false;
  }
  latest_ = record;
  have_ = true;
  delay_s_ = now_s - record.send_time_s;
  return true;
}

SideController::SideController(Side side, const ControllerParameters& params, const ExchangeSettings& exchange)
    : side_(side),
      joints_(validated(params).joints),
      motion_(params.joints),
      velocity_(params.joints, params.period_s, params.velocity_cutoff_hz, params.velocity_slow_cutoff_hz,
                side == Side::master ? master_position_sigma(params) : slave_position_sigma(params),
                side == Side::master ? "master velocity" : "slave velocity"),
      transparency_(params.joints, params.gains),
      passivity_(params.joints, params.period_s, side_tank(side, params), params.actuation_delay_periods,
                 params.actuators, side_errors(side, params), params.stall),
      reclaim_(params),
      gate_(params.joints, params.align),
      period_s_(params.period_s),
      master_damping_(params.align.master_damping),
      sender_(exchange),
      load_(side == Side::master ? params.master_load : params.slave_load),
      next_state_sequence_(exchange.first_sequence) {
  walls_ = side == Side::master ? params.master_walls : params.slave_walls;
  torque_limit_ = torque_limits(side == Side::master ? params.actuators.master : params.actuators.slave);
  gate_.set_gains(params.gains.slave_stiffness, params.gains.slave_damping);
  idle_.displacement.setZero(joints_);
  for (JointVector* v : {&zero_, &request_, &remote_request_, &velocity_used_, &predicting_, &out_.torque,
                         &out_.velocity, &state_out_.position,
                         &state_out_.velocity, &state_out_.force, &state_out_.desired_force}) {
    v->setZero(joints_);
  }
}

bool SideController::receive_state(const StateRecord& record, double now_s) noexcept {
  bool usable = std::isfinite(record.send_time_s);
  for (const JointVector* v : {&record.position, &record.velocity, &record.force}) {
    usable = usable && v->size() == joints_ && v->allFinite();
  }
  if (!usable) {
    ++refused_states_;
    return false;
  }
  return state_in_.receive(record, now_s);
}

void SideController::apply_checked_retune(const ControllerParameters& next) noexcept {
  const bool master = side_ == Side::master;
  transparency_.set_gains_unchecked(next.gains);
  gate_.set_gains(next.gains.slave_stiffness, next.gains.slave_damping);
  passivity_.set_settings_unchecked(side_tank(side_, next));
  passivity_.set_measurement_errors(side_errors(side_, next));
  velocity_.set_position_sigma(master ? master_position_sigma(next) : slave_position_sigma(next));
  if (!master) reclaim_.apply_checked_retune(next);
}

void SideController::restart() noexcept {
  motion_.restart();
  velocity_.restart();
  passivity_.restart();
  reclaim_.restart();
  gate_.restart();
  out_.torque.setZero();
}

void SideController::zero_torques() noexcept {
  passivity_.zero_applied_torques();
  out_.torque.setZero();
}

StepStatus SideController::step(const SideMeasurements& in, double now_s) noexcept {
  const bool master = side_ == Side::master;
  out_.sent = false;
  if (!in.position.allFinite() || (!master && !in.interaction_force.allFinite()) || !std::isfinite(now_s) ||
      !reported_finite(in.velocity, in.drive_velocity)) {
    zero_torques();
    return StepStatus::non_finite_input;
  }
  const JointMotion& motion = motion_.update(in.position, in.periods_elapsed, in.held);
  choose_velocity(velocity_.update(motion), in.velocity, in.drive_velocity, velocity_used_);
  choose_velocity(velocity_.fast_velocity(), in.velocity, in.drive_velocity, predicting_);
  const JointVector& v = velocity_used_;
  const JointVector& predicting = predicting_;
  out_.velocity = v;

  // Transparency on the delayed remote state; before the first one the reference is this side's
  // own position at rest (no torque at the master, the slave's damping only).
  const StateRecord* remote = state_in_.latest();
  out_.remote_age_s = remote != nullptr ? now_s - remote->send_time_s : std::numeric_limits<double>::quiet_NaN();
  const JointVector& force = master ? zero_ : in.interaction_force;
  const double dt = period_s_ * std::max(1, in.periods_elapsed);
  if (master) {
    const JointVector& slave_position = remote ? remote->position : in.position;
    // Before the first remote state there is nothing to align with: the gate waits.
    if (remote) {
      (void)gate_.step(transparency_.slave_target(in.position), slave_position, dt);
    } else {
      gate_.restart();
    }
    const auto& r = transparency_.step(transparency_.slave_target(in.position), slave_position,
                                       remote ? remote->velocity : zero_, remote ? remote->force : zero_);
    if (gate_.engaged()) {
      request_ = r.master;
    } else {
      request_ = -master_damping_ * v;
    }
    remote_request_ = r.slave;
  } else {
    if (!remote) gate_.restart();  // nothing to align with yet: the slave's own position, damping only
    const JointVector& reference =
        remote ? gate_.step(transparency_.slave_target(remote->position), in.position, dt) : in.position;
    const auto& r = transparency_.step(reference, in.position, v, force);
    request_ = r.slave;
    remote_request_ = r.master;
  }
  add_load_compensation(load_, in.position, request_);  // booked and limited with the rest
  add_wall_torques(walls_, in.position, v, torque_limit_, request_);  // this side's own: the peer's are its own

  out_.reclaimed_this_step = 0.0;
  if (!master) {
    const SideSample sample{.held = in.held, .drive_velocity = in.drive_velocity};
    out_.reclaimed_this_step =
        reclaim_.update(in.position, motion, v, sample, velocity_, passivity_.slave_torque_in_effect(), force).reclaimed;
  }
  const PassivityOutput& p = passivity_.step(PassivityInput{
      .master_motion = master ? &motion : &idle_,
      .slave_motion = master ? &idle_ : &motion,
      .master_velocity = master ? &predicting : &zero_,
      .slave_velocity = master ? &zero_ : &predicting,
      .master_request = master ? &request_ : &zero_,
      .slave_request = master ? &zero_ : &request_,
      .reclaimed_energy = out_.reclaimed_this_step,
      .damper_velocity = master ? &v : &zero_,
  });
  out_.damping = p.damping;
  out_.torque_scale = p.torque_scale;
  out_.saturated = p.saturated;
  const JointVector& torque = master ? p.master_torque : p.slave_torque;
  if (!torque.allFinite()) {
    zero_torques();
    return StepStatus::non_finite_output;
  }
  out_.torque = torque;

  energy_out_ = sender_.send(passivity_, energy_in_);  // after the step: the level left for the peer
  state_out_.sequence = next_state_sequence_++;
  state_out_.send_time_s = now_s;
  state_out_.position = in.position;
  state_out_.velocity = v;
  state_out_.force = force;
  state_out_.desired_force = remote_request_;
  out_.sent = true;
  return StepStatus::ok;
}

}  // namespace teleop::control
