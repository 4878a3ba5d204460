#include "teleop/daemon/drive_torque_check.hpp"

#include <cstdio>

namespace teleop::daemon {

std::string describe(const std::string& axis_name, const DriveTorqueCheck::Flag& flag) {
  char text[512];
  std::snprintf(text, sizeof text,
                "%s: its torque actual (0x6077) exceeds the torque it was commanded by %.1f per mille of the rated "
                "torque on average, %.1f along the motion: the drive adds torque of its own (friction or gravity "
                "compensation). The tank books only teleopd's torques, so it would count that energy twice: turn "
                "the drive's compensation off (an sdo: entry)",
                axis_name.c_str(), flag.mean_excess_per_mille, flag.along_motion_excess_per_mille);
  return text;
}

}  // namespace teleop::daemon
