#pragma once
// The output directory of the simulator's tools (`teleop-sim --out DIR`, `teleop-vcan-sim
// --write-eds DIR`): created with its parents when missing, as every --out does.
#include <string>

namespace teleop::sim {

// Creates `dir` (and its parents) if missing. Throws Error(system) "OPTION DIR: cannot create the
// directory: REASON" when it cannot, or when it is there but not a writable directory.
void make_output_directory(const std::string& dir, const std::string& option);

}  // namespace teleop::sim
