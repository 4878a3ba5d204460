#include "teleop/sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "teleop/control/parameter_error.hpp"

namespace teleop::sim {

using control::require_in_range;
using control::require_non_negative;
using control::require_positive;

Encoder::Encoder(const EncoderModel& model, std::uint64_t seed)
    : model_(model), rng_(seed), noise_(0.0, model.noise_sigma > 0.0 ? model.noise_sigma : 1.0) {}

double Encoder::measure(double position) noexcept {
  double measured = position;
  if (model_.quantization_step > 0.0) {
    measured = std::floor(position / model_.quantization_step) * model_.quantization_step;
  }
  if (model_.noise_sigma > 0.0) measured += noise_(rng_);
  return measured;
}

double wall_force(const WallModel& wall, double q, double v) noexcept {
  const double penetration = q - wall.position;
  if (!wall.enabled || penetration >= 0.0) return 0.0;
  return -wall.stiffness * penetration - wall.damping * std::abs(penetration) * v;
}

double end_stop_force(const DeviceModel& d, double q) noexcept {
  if (!d.end_stops) return 0.0;
  if (q > d.end_stop_max) return -d.end_stop_stiffness * (q - d.end_stop_max);
  if (q < d.end_stop_min) return d.end_stop_stiffness * (d.end_stop_min - q);
  return 0.0;
}

double coulomb_magnitude(const DeviceModel& d, double direction, double v, double q) noexcept {
  double sliding = d.coulomb;
  double breakaway = d.stribeck_breakaway;
  if (direction < 0.0 && d.coulomb_negative) {
    if (breakaway > 0.0) breakaway = breakaway * *d.coulomb_negative / d.coulomb;  // coulomb > 0: validate()
    sliding = *d.coulomb_negative;
  }
  double f = sliding;
  if (breakaway > 0.0) f += (breakaway - sliding) * std::exp(-std::abs(v) / d.stribeck_velocity);
  if (d.ripple_amplitude > 0.0) f += d.ripple_amplitude * std::sin(2.0 * std::numbers::pi * q / d.ripple_period);
  return std::max(f, 0.0);
}

Plant::Plant(const PlantModel& model) : model_(model) {
  model.validate();
  for (JointVector* v : {&qm_, &vm_, &qs_, &vs_}) v->setZero(model.joints);
  qs_.setConstant(model.slave.initial_position);
  set_master_motion(0.0);
}

void Plant::set_master_motion(double t) noexcept {
  const auto& u = model_.user;
  qm_.setConstant(model_.master.initial_position + u.amplitude * std::sin(u.omega * t));
  vm_.setConstant(u.amplitude * u.omega * std::cos(u.omega * t));
}

double Plant::slave_kinetic_energy() const noexcept {
  return 0.5 * model_.slave.mass * vs_.squaredNorm();
}

JointVector Plant::interaction_force() const noexcept {
  JointVector f(model_.joints);
  for (int i = 0; i < model_.joints; ++i) f[i] = wall_force(model_.wall, qs_[i], vs_[i]);
  return f;
}

void Plant::advance(const JointVector& master_torque, const JointVector& slave_torque,
                    double period_s) noexcept {
  const double h = period_s / model_.substeps;
  const DeviceModel& s = model_.slave;
  for (int step = 0; step < model_.substeps; ++step) {
    // Master: position source; its actuator's work follows from the prescribed motion.
    const JointVector vm_before = vm_;
    set_master_motion(time_ + h);
    energy_.master_actuator += master_torque.dot(0.5 * (vm_before + vm_)) * h;

    // Slave: semi-analytic step with stick–slip friction. Velocity is taken linear over the
    // substep and the forces are held at their start-of-substep values, which makes the energy
    // integrals below those of the step actually taken.
    for (int i = 0; i < model_.joints; ++i) {
      const double q = qs_[i];
      const double v0 = vs_[i];
      const double wall = wall_force(model_.wall, q, v0);
      const double conservative = s.conservative_force(q);
      // The end stop's spring at the substep's predicted midpoint: a stiff spring held at its
      // start-of-substep value would gain energy at every bounce (in at less, out at more force).
      const double stop = end_stop_force(s, q + 0.5 * v0 * h);
      const double drive = slave_torque[i] + wall + conservative + stop;
      const double direction = v0 != 0.0 ? std::copysign(1.0, v0) : std::copysign(1.0, drive);
      const double friction = coulomb_magnitude(s, direction, v0, q);  // static friction when v0 = 0
      double v1;
      if (v0 == 0.0 && std::abs(drive) <= friction) {
        v1 = 0.0;  // sticking: static friction balances the applied force
      } else {
        const double accel = (drive - friction * direction - s.viscous * v0) / s.mass;
        v1 = v0 + accel * h;
        if (v1 * direction < 0.0) v1 = 0.0;  // friction stops it within the step: no chattering
      }
      const double dq = 0.5 * (v0 + v1) * h;
      const double mean_square = (v0 * v0 + v0 * v1 + v1 * v1) / 3.0;
      energy_.slave_coulomb += friction * std::abs(dq);
      energy_.slave_viscous += s.viscous * mean_square * h;
      energy_.slave_actuator += slave_torque[i] * dq;
      energy_.environment += wall * dq;
      energy_.slave_conservative += conservative * dq;
      energy_.slave_end_stop += stop * dq;
      qs_[i] = q + dq;
      vs_[i] = v1;
    }
    time_ += h;
  }
}

}  // namespace teleop::sim
