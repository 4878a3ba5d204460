#pragma once
// Private to config/: the reader of `role:` and the `network:` section (network_config.hpp).
#include "teleop/config/network_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

[[nodiscard]] Role read_role(const Section& root);
// Required with role master or slave; read and checked, then unused, with role local.
[[nodiscard]] drivers::NetworkSettings read_network(const Section& root, Role role, double period_s);

}  // namespace teleop::config
