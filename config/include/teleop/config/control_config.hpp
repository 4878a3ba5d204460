#pragma once
// The control and simulation sections of a teleopd configuration file:
//   rate_hz, joints, transparency, passivity (tank, damper, estimator, friction), velocity, sim.
// The defaults are the paper's (§V, Table I), so an empty file is the paper's setup.
#include <string>

#include "teleop/config/config_error.hpp"
#include "teleop/control/bilateral_controller.hpp"
#include "teleop/config/plant_model.hpp"

namespace teleop::config {

struct SimConfig {
  control::ControllerParameters controller = control::ControllerParameters::paper_table1();
  PlantModel plant = PlantModel::paper_table1();
  double duration_s = 20.0;

  static SimConfig paper() { return {}; }
};

// For teleop-sim: a file holding only the sections above (and `sim.duration_s`).
[[nodiscard]] SimConfig load_sim_config(const std::string& file);
[[nodiscard]] SimConfig parse_sim_config(const std::string& text, const std::string& name);

}  // namespace teleop::config
