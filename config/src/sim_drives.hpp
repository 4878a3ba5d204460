#pragma once
// Private to config/: the readers of `sim.drives` (the emulated drives' identity, quirks and
// response), `sim.bus` and `sim.force_sensor`.
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

// Reads the optional `sim.drives` list; each entry names a configured axis by node (and bus when
// the node id is on several buses). Needs cfg.buses and cfg.devices already read.
[[nodiscard]] std::vector<SimDriveSettings> read_sim_drives(const Section& root, const TeleopdConfig& cfg);
// A device's `response_us: {mean, jitter}` under `s` (none: answers at once).
[[nodiscard]] SimResponseTime read_response_time(const Section& s);
// `sim.bus` (the adapter's latencies) and `sim.force_sensor` (its response); needs cfg.devices.
void read_sim_timing(const Section& root, TeleopdConfig& cfg);

}  // namespace teleop::config
