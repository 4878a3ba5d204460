#include "teleop/control/passivity_layer.hpp"

#include <algorithm>
#include <cmath>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

double ActuatorModel::realize(double torque) const noexcept {
  if (!std::isfinite(torque)) return 0.0;
  const double clamped = std::clamp(torque, -torque_limit, torque_limit);
  if (torque_step <= 0.0) return clamped;
  // Round to the step, then clamp in whole steps, as the drive's per-mille codec does.
  const double steps_max = std::floor(torque_limit / torque_step + 1e-9);
  return std::clamp(std::round(torque / torque_step), -steps_max, steps_max) * torque_step;
}

void ActuatorModel::validate(const std::string& where) const {
  require_non_negative(where + ".torque_step", torque_step);
  if (!(torque_limit > 0.0)) {
    throw ParameterError(where + ".torque_limit = " + std::to_string(torque_limit) + ": expected > 0");
  }
}

void TankSettings::validate(const std::string& where) const {
  require_non_negative(where + ".tank.initial_energy", initial_energy);
  require_non_negative(where + ".tank.desired_energy", desired_energy);
  require_non_negative(where + ".damper.alpha", damper_gain);
  require_at_least(where + ".tank.prediction_margin", prediction_margin, 1.0);
  require_non_negative(where + ".damper.max_damping", max_damping);
}

PassivityLayer::PassivityLayer(int joints, double period_s, const TankSettings& settings,
                               int actuation_delay_periods, const Actuators& actuators)
    : joints_(joints), period_s_(period_s), delay_(actuation_delay_periods), settings_(settings),
      actuators_(actuators) {
  require_in_range("joints", joints, 1, kMaxJoints);
  for (int i = 0; i < joints; ++i) {
    actuators.master[static_cast<std::size_t>(i)].validate("master actuator " + std::to_string(i));
    actuators.slave[static_cast<std::size_t>(i)].validate("slave actuator " + std::to_string(i));
  }
  require_in_range("actuation_delay_periods", actuation_delay_periods, 0, 1);
  require_positive("period", period_s);
  settings.validate();
  for (JointVector* v : {&last_master_position_, &last_slave_position_, &applied_master_transparency_,
                         &applied_master_damper_, &applied_slave_, &pending_master_transparency_,
                         &pending_master_damper_, &pending_slave_, &out_.master_torque, &out_.slave_torque}) {
    v->setZero(joints);
  }
  energy_.tank = energy_.tank_min = settings.initial_energy;
}

void PassivityLayer::set_settings(const TankSettings& settings) {
  settings.validate();
  settings_ = settings;
}

void PassivityLayer::zero_applied_torques() noexcept {
  applied_master_transparency_.setZero();
  applied_master_damper_.setZero();
  applied_slave_.setZero();
  pending_master_transparency_.setZero();
  pending_master_damper_.setZero();
  pending_slave_.setZero();
  out_.master_torque.setZero();
  out_.slave_torque.setZero();
}

double PassivityLayer::predicted_draw(const JointVector& master, const JointVector& slave,
                                      const JointVector& vm, const JointVector& vs) const noexcept {
  const double power = master.cwiseProduct(vm).cwiseMax(0.0).sum() + slave.cwiseProduct(vs).cwiseMax(0.0).sum();
  return settings_.prediction_margin * period_s_ * power;
}

const PassivityOutput& PassivityLayer::step(const PassivityInput& in) noexcept {
  // 1. A-posteriori energy exchange of the period that just ended (eq. 2-3) and reclaim.
  if (started_) {
    const auto dq_master = *in.master_position - last_master_position_;
    const auto dq_slave = *in.slave_position - last_slave_position_;
    const double master_work = applied_master_transparency_.dot(dq_master);
    const double damper_work = applied_master_damper_.dot(dq_master);  // <= 0 when it extracts
    const double slave_work = applied_slave_.dot(dq_slave);
    energy_.injected_master += master_work;
    energy_.injected_slave += slave_work;
    energy_.damper_extracted -= damper_work;
    energy_.reclaimed += in.reclaimed_energy;
    energy_.tank += in.reclaimed_energy - master_work - damper_work - slave_work;
    energy_.tank_min = std::min(energy_.tank_min, energy_.tank);
  }
  started_ = true;
  last_master_position_ = *in.master_position;
  last_slave_position_ = *in.slave_position;
  if (delay_ == 1) {  // what was commanded last time is in effect from now on
    applied_master_transparency_ = pending_master_transparency_;
    applied_master_damper_ = pending_master_damper_;
    applied_slave_ = pending_slave_;
  }

  // 2. Modulated damper (eq. 1), on the tank level available for the coming period.
  const double deficit = settings_.desired_energy - energy_.tank;
  const double max_damping =
      settings_.max_damping > 0.0 ? settings_.max_damping : settings_.damper_gain * settings_.desired_energy;
  out_.damping = deficit > 0.0 ? std::min(settings_.damper_gain * deficit, max_damping) : 0.0;
  JointVector& damper = delay_ == 1 ? pending_master_damper_ : applied_master_damper_;
  JointVector& master = delay_ == 1 ? pending_master_transparency_ : applied_master_transparency_;
  JointVector& slave = delay_ == 1 ? pending_slave_ : applied_slave_;
  damper = -out_.damping * *in.master_velocity;

  // 3. Torque limiting: only torques predicted to draw from the tank are scaled. With a delay the
  // torques already commanded act first, so their predicted draw is set aside.
  out_.torque_scale = 1.0;
  if (settings_.limit_torques) {
    double available = energy_.tank;
    if (delay_ == 1) {
      available -= predicted_draw(applied_master_transparency_, applied_slave_, *in.master_velocity,
                                  *in.slave_velocity);
    }
    available = std::max(available, 0.0);
    const double draw = predicted_draw(*in.master_request, *in.slave_request, *in.master_velocity,
                                       *in.slave_velocity);
    // An empty tank stops every drawing torque, also those of joints at rest (they would start
    // drawing within the period).
    if (available <= 0.0) {
      out_.torque_scale = 0.0;
    } else if (draw > available) {
      out_.torque_scale = available / draw;
    }
  }
  const double scale = out_.torque_scale;
  out_.saturated = 0;
  for (int i = 0; i < joints_; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const double m = (*in.master_request)[i];
    const double s = (*in.slave_request)[i];
    // A torque along (or at) the motion draws from the tank; one against it feeds the tank.
    const double m_limited = m * (*in.master_velocity)[i] >= 0.0 ? scale * m : m;
    const double s_limited = s * (*in.slave_velocity)[i] >= 0.0 ? scale * s : s;
    // What the drives will apply, and so what is booked: the master's damper and transparency
    // torques are one command; the damper keeps its own part of the books.
    const double m_total = actuators_.master[j].realize(m_limited + damper[i]);
    const double s_total = actuators_.slave[j].realize(s_limited);
    out_.saturated += (std::abs(m_limited + damper[i]) > actuators_.master[j].torque_limit) +
                      (std::abs(s_limited) > actuators_.slave[j].torque_limit);
    master[i] = m_total - damper[i];
    slave[i] = s_total;
  }
  out_.master_torque = master + damper;
  out_.slave_torque = slave;
  return out_;
}

}  // namespace teleop::control
