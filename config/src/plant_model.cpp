#include "teleop/config/plant_model.hpp"

#include <algorithm>
#include <cmath>

#include "teleop/control/joint_vector.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::config {

using control::require_in_range;
using control::require_non_negative;
using control::require_positive;

void DeviceModel::validate(const std::string& name) const {
  require_positive(name + ".mass", mass);
  require_non_negative(name + ".coulomb", coulomb);
  require_non_negative(name + ".viscous", viscous);
  require_non_negative(name + ".stribeck.breakaway", stribeck_breakaway);
  if (stribeck_breakaway > 0.0) {
    require_positive(name + ".stribeck.velocity", stribeck_velocity);
    // Below the sliding friction the joint would break away and stop again within a substep.
    control::require_at_least(name + ".stribeck.breakaway", stribeck_breakaway, coulomb);
  } else {
    require_non_negative(name + ".stribeck.velocity", stribeck_velocity);
  }
  if (coulomb_negative) {
    require_non_negative(name + ".coulomb_negative", *coulomb_negative);
    if (stribeck_breakaway > 0.0 && coulomb == 0.0) {
      throw control::ParameterError(name + ".coulomb = 0: expected a finite number > 0 with both stribeck and "
                                    "coulomb_negative set (the negative side's breakaway is "
                                    "breakaway·coulomb_negative/coulomb)");
    }
  }
  require_non_negative(name + ".ripple.amplitude", ripple_amplitude);
  if (ripple_amplitude > 0.0) {
    require_positive(name + ".ripple.period", ripple_period);
  } else {
    require_non_negative(name + ".ripple.period", ripple_period);
  }
  control::require_finite(name + ".offset", offset);
  if (end_stops) {
    control::require_finite(name + ".end_stops.min", end_stop_min);
    control::require_finite(name + ".end_stops.max", end_stop_max);
    if (!(end_stop_max > end_stop_min)) {
      throw control::ParameterError(name + ".end_stops.max = " + std::to_string(end_stop_max) +
                                    ": expected above min (" + std::to_string(end_stop_min) + ")");
    }
    require_positive(name + ".end_stops.stiffness", end_stop_stiffness);
  }
  control::require_finite(name + ".gravity.amplitude", gravity_amplitude);
  control::require_finite(name + ".gravity.phase", gravity_phase);
  control::require_finite(name + ".initial_position", initial_position);
}

double DeviceModel::conservative_force(double q) const noexcept {
  return offset + gravity_amplitude * std::sin(q + gravity_phase);
}

void PlantModel::validate() const {
  require_in_range("sim.joints", joints, 1, control::kMaxJoints);
  master.validate("sim.master");
  slave.validate("sim.slave");
  control::require_finite("sim.environment.wall_position", wall.position);
  require_non_negative("sim.environment.stiffness", wall.stiffness);
  require_non_negative("sim.environment.damping", wall.damping);
  require_non_negative("sim.user.amplitude", user.amplitude);
  control::require_finite("sim.user.omega", user.omega);
  require_non_negative("sim.encoder.quantization_step", encoder.quantization_step);
  require_non_negative("sim.encoder.noise_sigma", encoder.noise_sigma);
  require_in_range("sim.substeps", substeps, 1, 10000);
}

}  // namespace teleop::config
