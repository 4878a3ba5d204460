#pragma once
// Private to config/: the reader of `sim.drives` (the emulated drives' identity and quirks).
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

// Reads the optional `sim.drives` list; each entry names a configured axis by node (and bus when
// the node id is on several buses). Needs cfg.buses and cfg.devices already read.
[[nodiscard]] std::vector<SimDriveSettings> read_sim_drives(const Section& root, const TeleopdConfig& cfg);

}  // namespace teleop::config
