#include "teleop/control/passivity_layer.hpp"

#include <algorithm>
#include <cmath>

#include "teleop/control/error_bounds.hpp"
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

double displacement_error_bound(double noise_sigma, double quantization_step) noexcept {
  return kBoundSigmas * std::sqrt(2.0) * noise_sigma + quantization_step;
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
                               int actuation_delay_periods, const Actuators& actuators,
                               const MeasurementErrors& errors, const StallBounds& stall)
    : joints_(joints), period_s_(period_s), delay_(actuation_delay_periods), settings_(settings),
      actuators_(actuators), errors_(errors), stall_(stall) {
  require_in_range("joints", joints, 1, kMaxJoints);
  for (int i = 0; i < joints; ++i) {
    actuators.master[static_cast<std::size_t>(i)].validate("master actuator " + std::to_string(i));
    actuators.slave[static_cast<std::size_t>(i)].validate("slave actuator " + std::to_string(i));
  }
  require_in_range("actuation_delay_periods", actuation_delay_periods, 0, 1);
  require_positive("period", period_s);
  settings.validate();
  stall.validate();
  for (JointVector* v : {&applied_master_transparency_,
                         &applied_master_damper_, &applied_slave_, &pending_master_transparency_,
                         &pending_master_damper_, &pending_slave_, &out_.master_torque, &out_.slave_torque}) {
    v->setZero(joints);
  }
  energy_.initial = energy_.tank = energy_.tank_min = settings.initial_energy;
  spare_ = 0.0;  // nothing is sent before a step has reserved for its torques
}

double PassivityLayer::credit_received(double quantum_J) noexcept {
  if (!(quantum_J > 0.0) || !std::isfinite(quantum_J)) return 0.0;
  energy_.tank += quantum_J;
  energy_.received += quantum_J;
  spare_ += quantum_J;  // the reserve was met before it came
  return quantum_J;
}

double PassivityLayer::take_to_send(double quantum_J) noexcept {
  const double taken = quantum_J > 0.0 ? std::min(quantum_J, spare_) : 0.0;  // NaN: nothing
  if (!(taken > 0.0)) return 0.0;
  spare_ -= taken;
  energy_.tank -= taken;
  energy_.sent += taken;
  energy_.tank_min = std::min(energy_.tank_min, energy_.tank);
  return taken;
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
  master_lo_ = master_hi_ = slave_lo_ = slave_hi_ = {};
  out_.master_torque.setZero();
  out_.slave_torque.setZero();
}

// A torque may draw unless it opposes the motion by more than the uncertainty of the coming
// displacement (its worst booking is 0): also one at rest, which draws as soon as its joint moves.
bool PassivityLayer::may_draw(double torque, double velocity, double displacement_error,
                              double velocity_error) const noexcept {
  return torque != 0.0 &&
         (torque * velocity >= 0.0 || worst_booking(torque, velocity, displacement_error, velocity_error) > 0.0);
}

// tau·dq with dq = v·T predicted, within a margin, and measured with an error of at most delta:
// tau·dq <= tau·v·T + |tau|·((margin - 1)·|v|·T + delta). With delta = 0 and margin 2 this is the
// old prediction for a torque along the motion (margin·tau·v·T) and 0 for one against it.
// A stall: the torque acts for up to h = period + deadline, while the velocity may differ from
// its estimate by the estimate's noise and by what max_acceleration adds in h; the displacement
// is also at most max_velocity·h. Without an acceleration bound only max_velocity is left.
double PassivityLayer::worst_booking(double torque, double velocity, double displacement_error,
                                     double velocity_error) const noexcept {
  auto booking = [&](double h, double velocity_uncertainty) {
    const double spread = ((settings_.prediction_margin - 1.0) * std::abs(velocity) + velocity_uncertainty) * h;
    return std::max(0.0, torque * velocity * h + std::abs(torque) * (spread + displacement_error));
  };
  const double normal = booking(period_s_, 0.0);
  if (stall_.drive_deadline_s <= 0.0) return normal;
  const double h = period_s_ + stall_.drive_deadline_s;
  const double capped = stall_.max_velocity > 0.0 ? std::abs(torque) * (stall_.max_velocity * h + displacement_error)
                                                  : std::numeric_limits<double>::infinity();
  const double stalled = stall_.max_acceleration > 0.0
                             ? std::min(capped, booking(h, velocity_error + stall_.max_acceleration * h))
                             : capped;
  return std::max(normal, stalled);
}

void StallBounds::validate(const std::string& where) const {
  require_non_negative(where + ".drive_deadline", drive_deadline_s);
  require_non_negative(where + ".max_velocity", max_velocity);
  require_non_negative(where + ".max_acceleration", max_acceleration);
  if (drive_deadline_s > 0.0 && max_velocity <= 0.0 && max_acceleration <= 0.0) {
    throw ParameterError(where + ": a drive deadline needs max_velocity or max_acceleration to bound what a "
                                 "torque can draw until the drive cuts it off");
  }
}

// A held sample books nothing; its torque waits, as the range of torques in effect while held.
// The catch-up's displacement is dq = sum dq_i over the held periods and the last one, with the
// torques tau_i in effect during each and tau_n during the last. Its work is
//   sum tau_i·dq_i = tau_n·dq + sum (tau_i - tau_n)·dq_i <= tau_n·dq + max|tau_i - tau_n|·sum D_i,
// where D_i bounds the joint's displacement in held period i: from the velocity at the last real
// sample (within its error) and max_acceleration, capped by max_velocity: the stall reserve's
// assumptions (docs/design.md "Held samples"). Without either, |dq| (monotone motion assumed).
double PassivityLayer::reach(int from, int to, double speed) const noexcept {
  const double a = stall_.max_acceleration, cap = stall_.max_velocity, T = period_s_;
  if (to <= from) return 0.0;
  if (a <= 0.0) return cap > 0.0 ? cap * T * (to - from) : std::numeric_limits<double>::infinity();
  // Periods i whose bound (speed + a i T) is below the cap, then the rest at the cap.
  int last_free = to;
  if (cap > 0.0) last_free = std::clamp(static_cast<int>(std::floor((cap - speed) / (a * T))), from, to);
  const auto triangle = [](double n) { return n * (n + 1.0) / 2.0; };
  const double free = (last_free - from) * speed * T + a * T * T * (triangle(last_free) - triangle(from));
  return free + (cap > 0.0 ? cap * T * (to - last_free) : 0.0);
}

double PassivityLayer::booked_work(double torque, double lo, double hi, double displacement, int span,
                                   int held_periods, double speed, HeldTorques& held) const noexcept {
  if (span <= 0) {
    if (held_periods <= 0) return 0.0;  // the first sample: nothing has moved yet
    const bool first = held.periods == 0;
    if (first) held.speed = speed;  // the estimate stays as it was at the last real sample
    held.min = first ? lo : std::min(held.min, lo);
    held.max = first ? hi : std::max(held.max, hi);
    (void)torque;
    held.reach += reach(held.periods, held_periods, held.speed);
    held.periods = held_periods;
    return 0.0;
  }
  // The last period's torque is one of [lo, hi]; the bound below is convex in it, so its worst is
  // at an end (lo == hi == torque unless a command was late).
  const auto work_with = [&](double last) {
    double work = last * displacement;
    if (held.periods > 0) {
      const double moved = std::isfinite(held.reach) ? held.reach : std::abs(displacement);
      work += std::max(std::abs(held.max - last), std::abs(last - held.min)) * moved;
    }
    return work;
  };
  const double work = lo == hi ? work_with(torque) : std::max(work_with(lo), work_with(hi));
  held = {};
  return work;
}

const PassivityOutput& PassivityLayer::step(const PassivityInput& in) noexcept {
  // 1. A-posteriori energy exchange of the period that just ended (eq. 2-3) and reclaim. What a
  // held sample's uncertainty adds is the master's transparency work (the damper's share stays
  // what its own torque did).
  const JointMotion& mm = *in.master_motion;
  const JointMotion& ms = *in.slave_motion;
  double master_work = 0.0, damper_work = 0.0, slave_work = 0.0;
  for (int i = 0; i < joints_; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const double transparency = applied_master_transparency_[i];
    const double damper = applied_master_damper_[i];
    const double master_speed = std::abs((*in.master_velocity)[i]) + errors_.master_velocity[j];
    const double slave_speed = std::abs((*in.slave_velocity)[i]) + errors_.slave_velocity[j];
    const double master_total = booked_work(transparency + damper, master_lo_[j], master_hi_[j], mm.displacement[i],
                                            mm.span[j], mm.held[j], master_speed, master_held_[j]);
    damper_work += damper * mm.displacement[i];
    master_work += master_total - damper * mm.displacement[i];
    const double slave_total = booked_work(applied_slave_[i], slave_lo_[j], slave_hi_[j], ms.displacement[i],
                                           ms.span[j], ms.held[j], slave_speed, slave_held_[j]);
    slave_work += slave_total;
    energy_.booked_master[j] += master_total;
    energy_.booked_slave[j] += slave_total;
  }
  energy_.injected_master += master_work;
  energy_.injected_slave += slave_work;
  energy_.damper_extracted -= damper_work;  // >= 0 when it extracts
  energy_.reclaimed += in.reclaimed_energy;
  energy_.tank += in.reclaimed_energy - master_work - damper_work - slave_work;
  energy_.tank_min = std::min(energy_.tank_min, energy_.tank);
  if (delay_ == 1) {  // what was commanded last time is in effect from now on
    applied_master_transparency_ = pending_master_transparency_;
    applied_master_damper_ = pending_master_damper_;
    applied_slave_ = pending_slave_;
    // ...unless it is not known to have reached the drive before this SYNC: then the torque
    // before it may go on acting (a late RPDO), and the range spans both.
    for (int i = 0; i < joints_; ++i) {
      const auto j = static_cast<std::size_t>(i);
      const double m = applied_master_transparency_[i] + applied_master_damper_[i];
      const bool m_late = in.master_late != nullptr && (*in.master_late)[j];
      master_lo_[j] = m_late ? std::min(m, master_lo_[j]) : m;
      master_hi_[j] = m_late ? std::max(m, master_hi_[j]) : m;
      const double sl = applied_slave_[i];
      const bool s_late = in.slave_late != nullptr && (*in.slave_late)[j];
      slave_lo_[j] = s_late ? std::min(sl, slave_lo_[j]) : sl;
      slave_hi_[j] = s_late ? std::max(sl, slave_hi_[j]) : sl;
    }
  }

  // 2. Modulated damper (eq. 1), on the tank level available for the coming period.
  const double deficit = settings_.desired_energy - energy_.tank;
  const double max_damping =
      settings_.max_damping > 0.0 ? settings_.max_damping : settings_.damper_gain * settings_.desired_energy;
  out_.damping = deficit > 0.0 ? std::min(settings_.damper_gain * deficit, max_damping) : 0.0;
  JointVector& damper = delay_ == 1 ? pending_master_damper_ : applied_master_damper_;
  JointVector& master = delay_ == 1 ? pending_master_transparency_ : applied_master_transparency_;
  JointVector& slave = delay_ == 1 ? pending_slave_ : applied_slave_;
  damper = -out_.damping * *(in.damper_velocity != nullptr ? in.damper_velocity : in.master_velocity);

  // 3. Torque limiting. A joint's command (at the master: transparency and damper, one torque)
  // whose worst booking is > 0 may draw from the tank; all of those are scaled alike so that
  // their worst bookings, and those of the torques already commanded (they act first, with the
  // delay), fit in the tank. A command that can only feed the tank is left alone.
  const JointVector& vm = *in.master_velocity;
  const JointVector& vs = *in.slave_velocity;
  auto clamped = [](const ActuatorModel& a, double t) { return std::clamp(t, -a.torque_limit, a.torque_limit); };
  out_.torque_scale = 1.0;
  if (settings_.limit_torques) {
    double available = energy_.tank;
    double draw = 0.0;
    for (int i = 0; i < joints_; ++i) {
      const auto j = static_cast<std::size_t>(i);
      if (delay_ == 1) {  // convex in the torque: the worst of a range is at an end
        available -= std::max(worst_booking(master_lo_[j], vm[i], errors_.master[j], errors_.master_velocity[j]),
                              worst_booking(master_hi_[j], vm[i], errors_.master[j], errors_.master_velocity[j])) +
                     std::max(worst_booking(slave_lo_[j], vs[i], errors_.slave[j], errors_.slave_velocity[j]),
                              worst_booking(slave_hi_[j], vs[i], errors_.slave[j], errors_.slave_velocity[j]));
      }
      // Rounding to the drive's step may add half a step to what is scaled here.
      available -= 0.5 * actuators_.master[j].torque_step *
                       (settings_.prediction_margin * std::abs(vm[i]) * period_s_ + errors_.master[j]) +
                   0.5 * actuators_.slave[j].torque_step *
                       (settings_.prediction_margin * std::abs(vs[i]) * period_s_ + errors_.slave[j]);
      draw += worst_booking(clamped(actuators_.master[j], (*in.master_request)[i] + damper[i]), vm[i],
                            errors_.master[j], errors_.master_velocity[j]) +
              worst_booking(clamped(actuators_.slave[j], (*in.slave_request)[i]), vs[i], errors_.slave[j],
                            errors_.slave_velocity[j]);
    }
    // An empty tank stops every torque that may draw, also those of joints at rest.
    if (available <= 0.0) {
      out_.torque_scale = 0.0;
    } else if (draw > available) {
      out_.torque_scale = available / draw;
    }
    spare_ = std::max(0.0, available - draw);
  } else {
    spare_ = std::max(0.0, energy_.tank);
  }
  const double scale = out_.torque_scale;
  out_.saturated = 0;
  for (int i = 0; i < joints_; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const double m_request = (*in.master_request)[i] + damper[i];
    const double s_request = (*in.slave_request)[i];
    out_.saturated += (std::abs(m_request) > actuators_.master[j].torque_limit) +
                      (std::abs(s_request) > actuators_.slave[j].torque_limit);
    const double m_clamped = clamped(actuators_.master[j], m_request);
    const double s_clamped = clamped(actuators_.slave[j], s_request);
    const double m_scale = may_draw(m_clamped, vm[i], errors_.master[j], errors_.master_velocity[j]) ? scale : 1.0;
    const double s_scale = may_draw(s_clamped, vs[i], errors_.slave[j], errors_.slave_velocity[j]) ? scale : 1.0;
    // What the drives will apply, and so what is booked; the damper keeps its own part of the
    // books (scaled with its command), the rest of the master's torque is transparency.
    const double m_total = actuators_.master[j].realize(m_scale * m_clamped);
    damper[i] = m_clamped != 0.0 ? damper[i] * (m_scale * m_clamped) / m_request : 0.0;
    master[i] = m_total - damper[i];
    slave[i] = actuators_.slave[j].realize(s_scale * s_clamped);
  }
  out_.master_torque = master + damper;
  out_.slave_torque = slave;
  if (delay_ == 0) {  // in effect at once: known
    for (int i = 0; i < joints_; ++i) {
      const auto j = static_cast<std::size_t>(i);
      master_lo_[j] = master_hi_[j] = out_.master_torque[i];
      slave_lo_[j] = slave_hi_[j] = slave[i];
    }
  }
  return out_;
}

}  // namespace teleop::control
