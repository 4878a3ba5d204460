#pragma once
// Private to config/: the readers of the control and simulation sections, shared by the sim
// config (teleop-sim) and the teleopd config.
#include "teleop/config/control_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

// Reads rate_hz, joints, velocity, transparency and passivity from the document's root.
[[nodiscard]] control::ControllerParameters read_controller(const Section& root);
// Reads the optional `sim` section (plant, user motion, environment, encoder).
[[nodiscard]] PlantModel read_plant(const Section& root, int joints);
[[nodiscard]] SimConfig read_sim_config(const Section& root);

}  // namespace teleop::config
