#pragma once
// The EDS files (CiA 306) of a setup's emulated drives, made from the same object dictionary table
// the SDO server answers from (object_dictionary.hpp): `teleop-vcan-sim --write-eds DIR`.
#include <string>
#include <vector>

#include "teleop/sim/device_emulator.hpp"

namespace teleop::sim {

struct EdsExport {
  std::string file_name;  // "node-<id>.eds"; "<bus>-node-<id>.eds" when the id is on several buses
  std::string label;      // "master axis 0 (node 1)"
  std::string text;       // the EDS
};

// One per drive, master axes then slave axes: each node as it powers on (its DefaultValues).
// Throws a parameter Error as DeviceEmulator does for a bad setup.
[[nodiscard]] std::vector<EdsExport> drive_eds_files(const EmulatorSetup& setup);

// Writes them into `dir`, created if missing (output_directory.hpp); returns the paths written.
// Throws Error(system).
std::vector<std::string> write_drive_eds_files(const EmulatorSetup& setup, const std::string& dir);

}  // namespace teleop::sim
