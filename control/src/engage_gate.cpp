#include "teleop/control/engage_gate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

const char* to_string(StationState s) noexcept {
  switch (s) {
    case StationState::disengaged: return "disengaged";
    case StationState::aligning: return "aligning";
    case StationState::engaged: return "engaged";
    case StationState::clutched: return "clutched";
  }
  return "?";
}

void AlignSettings::validate(const std::string& where) const {
  require_positive(where + ".max_velocity", max_velocity);
  require_positive(where + ".max_acceleration", max_acceleration);
  require_positive(where + ".tolerance", tolerance);
  require_non_negative(where + ".master_damping", master_damping);
}

EngageGate::EngageGate(int joints, const AlignSettings& settings) : joints_(joints), settings_(settings) {
  require_in_range("joints", joints, 1, kMaxJoints);
  settings.validate();
  reference_.setZero(joints);
  reference_velocity_.setZero(joints);
  offset_.setZero(joints);
  goal_.setZero(joints);
  max_lead_.setConstant(joints, std::numeric_limits<double>::infinity());
}

void EngageGate::set_gains(const JointVector& slave_stiffness, const JointVector& slave_damping) noexcept {
  for (int j = 0; j < joints_; ++j) {
    // Without a spring nothing pulls the slave along: no lead to bound.
    max_lead_[j] = slave_stiffness[j] > 0.0
                       ? settings_.max_velocity * slave_damping[j] / slave_stiffness[j] + settings_.tolerance
                       : std::numeric_limits<double>::infinity();
  }
}

void EngageGate::hold_at(const JointVector& slave_position) noexcept {
  state_ = StationState::disengaged;
  reference_ = slave_position;
  reference_velocity_.setZero();
}

bool EngageGate::align_step(const JointVector& goal, const JointVector& slave_position, double dt) noexcept {
  const double v_max = settings_.max_velocity;
  const double a_max = settings_.max_acceleration;
  bool within = true;
  for (int j = 0; j < joints_; ++j) {
    const double offset = goal[j] - reference_[j];
    // The fastest speed from which the reference can still stop at the master, sqrt(2 a |e|), and
    // before it leads the slave by more than max_lead_.
    const double ahead = std::copysign(1.0, offset) * (reference_[j] - slave_position[j]);
    const double room = std::max(0.0, max_lead_[j] - ahead);
    const double speed = std::min({v_max, std::sqrt(2.0 * a_max * std::abs(offset)), std::sqrt(2.0 * a_max * room)});
    const double wanted = std::copysign(speed, offset);
    double& v = reference_velocity_[j];
    v += std::clamp(wanted - v, -a_max * dt, a_max * dt);
    double move = v * dt;
    // Never past the master within a step.
    if (std::abs(move) > std::abs(offset) && move * offset > 0.0) move = offset;
    reference_[j] += move;
    within = within && std::abs(goal[j] - reference_[j]) <= settings_.tolerance;
  }
  return within;
}

const JointVector& EngageGate::step(const JointVector& target, const JointVector& slave_position, double dt) noexcept {
  if (!started_) {
    hold_at(slave_position);
    offset_.setZero();
    started_ = true;
    if (start_together_ && wanted_) state_ = StationState::engaged;
    start_together_ = false;
  }
  if (!wanted_) {
    clutch_ = false;
    if (state_ != StationState::disengaged) {
      hold_at(slave_position);  // the hold spring starts relaxed
      offset_.setZero();        // an engage aligns to the master's target again
    }
    return reference_;
  }
  if (clutch_) {
    // Held like disengaged, from where the slave is now. Disengaged with the clutch held (an input
    // held through a start) stays disengaged until it is let go.
    if (clutch_acts_in(state_) && state_ != StationState::clutched) {
      hold_at(slave_position);
      state_ = StationState::clutched;
    }
    return reference_;
  }
  if (state_ == StationState::clutched) {
    // Re-base: the offset that puts the target where the reference holds, so nothing steps.
    offset_ = reference_ - target;
    state_ = StationState::aligning;
  }
  if (state_ == StationState::disengaged) state_ = StationState::aligning;  // from the hold point, at rest
  goal_ = target + offset_;
  if (state_ == StationState::aligning && align_step(goal_, slave_position, dt)) {
    state_ = StationState::engaged;
    reference_velocity_.setZero();
  }
  if (state_ == StationState::engaged) reference_ = goal_;
  return reference_;
}

}  // namespace teleop::control
