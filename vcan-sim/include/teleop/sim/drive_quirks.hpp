#pragma once
// The emulated drives' identity and quirks (the `sim.drives` section), as the configuration owns
// them (teleop/config/drive_quirks.hpp), under the emulator's names.
#include "teleop/config/drive_quirks.hpp"

namespace teleop::sim {

using config::DriveIdentity;
using config::DriveQuirks;
using config::SimResponseTime;
using config::SimDriveSettings;

}  // namespace teleop::sim
