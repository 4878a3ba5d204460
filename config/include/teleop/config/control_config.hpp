#pragma once
// The control and simulation sections of a teleopd configuration file:
//   rate_hz, joints, transparency, passivity (tank, damper, estimator, friction), velocity, sim.
// The defaults are the paper's (§V, Table I), so an empty file is the paper's setup.
#include <string>

#include "teleop/config/yaml_reader.hpp"
#include "teleop/control/bilateral_controller.hpp"
#include "teleop/sim/plant_model.hpp"

namespace teleop::config {

// Reads rate_hz, joints, velocity, transparency and passivity from the document's root.
[[nodiscard]] control::ControllerParameters read_controller(const Section& root);
// Reads the optional `sim` section (plant, user motion, environment, encoder).
[[nodiscard]] sim::PlantModel read_plant(const Section& root, int joints);

struct SimConfig {
  control::ControllerParameters controller = control::ControllerParameters::paper_table1();
  sim::PlantModel plant = sim::PlantModel::paper_table1();
  double duration_s = 20.0;

  static SimConfig paper() { return {}; }
};

// For teleop-sim: a file holding only the sections above (and `sim.duration_s`).
[[nodiscard]] SimConfig read_sim_config(const Section& root);
[[nodiscard]] SimConfig load_sim_config(const std::string& file);
[[nodiscard]] SimConfig parse_sim_config(const std::string& text, const std::string& name);

}  // namespace teleop::config
