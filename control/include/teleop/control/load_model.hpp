#pragma once
// A joint's constant load as a model (docs/design.md "Gravity and constant loads"): the torque the
// load exerts on the joint,
//   tau_L(q) = offset + amplitude * sin(q + phase)
// (a constant force, a spring preload; gravity on a revolute joint, or on a prismatic one with
// phase pi/2 and a small travel), and `error_bound`, the largest |true load - model| anywhere on
// the travel. The compensation is the feed-forward torque -tau_L(q), booked in the tank like any
// other torque. It is the gradient of the model's potential V(q) (V' = -tau_L), so over a motion
// it books V(q) - V(q0): energy that went into the load, not into dissipation. The energy balance
// uses V and the error bound (energy_balance.hpp), so a wrong model costs reclaim, never creates it.
#include <cmath>
#include <string>

namespace teleop::control {

struct LoadModel {
  double offset = 0.0;       // N or N·m, along +q
  double amplitude = 0.0;    // N or N·m
  double phase = 0.0;        // rad
  double error_bound = 0.0;  // N or N·m: |true load - this model| on the whole travel

  [[nodiscard]] bool compensates() const noexcept { return offset != 0.0 || amplitude != 0.0; }
  // The load's torque on the joint at q.
  [[nodiscard]] double torque(double q) const noexcept { return offset + amplitude * std::sin(q + phase); }
  // The feed-forward torque that holds the modelled load.
  [[nodiscard]] double compensation(double q) const noexcept { return -torque(q); }
  // Its potential, V' = -torque: the work the load does from q0 to q is V(q0) - V(q).
  [[nodiscard]] double potential(double q) const noexcept { return -offset * q + amplitude * std::cos(q + phase); }
  // The largest |torque(q)| anywhere.
  [[nodiscard]] double max_torque() const noexcept { return std::abs(offset) + std::abs(amplitude); }

  void validate(const std::string& where) const;
  bool operator==(const LoadModel&) const = default;
};

}  // namespace teleop::control
