#pragma once
// Private to config/: the keys a config on real buses must give (rules.hpp, RequiredKey), checked
// against the document before the device readers take their defaults.
#include <vector>

#include "teleop/config/network_config.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

// Refuses the first key of required_with_real_buses() that the document lacks, unless the buses
// are `sim`. Of devices, only the sides the role drives (the reader refuses the others).
void require_real_bus_keys(const Section& root, const std::vector<BusConfig>& buses, Role role);

}  // namespace teleop::config
