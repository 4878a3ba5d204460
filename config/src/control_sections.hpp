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
// station.*: the align rule into the controller's parameters; station.engage (default at_start).
void read_station(const Section& root, control::ControllerParameters& p);
[[nodiscard]] bool read_engage_at_start(const Section& root);
[[nodiscard]] SimConfig read_sim_config(const Section& root);

}  // namespace teleop::config
