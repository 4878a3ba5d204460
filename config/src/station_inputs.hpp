#pragma once
// Private to config/: `station.engage: input` with `station.inputs` (the dead-man input and the
// clutch, each a bit of a drive's 0x60FD), and `sim.inputs` (the emulated drives' 0x60FD over time).
#include "teleop/config/teleopd_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

// Needs cfg.devices read. Sets engage_by_input and station_inputs.
void read_station_inputs(const Section& root, TeleopdConfig& cfg);
// Needs cfg.devices read.
[[nodiscard]] std::vector<SimInputEvent> read_sim_inputs(const Section& root, const TeleopdConfig& cfg);

}  // namespace teleop::config
