#pragma once
// Private to config/: an axis's boot-time drive setup keys (identity, sdo, eds), read by
// teleopd_config.cpp's axis reader and turned into the drive client's settings.
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "yaml_reader.hpp"

namespace teleop::config {

// An identity map {vendor, product, revision, serial}, each field optional, at least one.
[[nodiscard]] drivers::cia402::ExpectedIdentity read_identity(const Section& parent, const std::string& key);

// Reads `identity:`, `sdo:` and `eds:` of one axis section into `axis` (each optional).
void read_drive_setup(const Section& section, AxisConfig& axis);

// The axis's `sdo:` entries as the drive client writes them (in order, each read back).
[[nodiscard]] std::vector<drivers::cia402::SdoWrite> sdo_writes(const AxisConfig& axis);

}  // namespace teleop::config
