#pragma once
// Soft walls at the joint limits (docs/design.md "Walls at the joint limits"): a spring and a
// damper that start wall_margin inside each limit and push the joint back. The wall's torque is
// added to the transparency request and goes through the passivity layer like any other: the
// tank books its work, so a wall that stores energy on the way in gives back no more on the way
// out (the spring's potential returns to where it came from, the damper only takes).
#include <array>
#include <string>

#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

struct JointWall {
  bool enabled = false;   // `limits: off`, or not configured: no wall
  double min = 0.0;       // the limits, joint units (m or rad) as the controller sees the position
  double max = 0.0;
  double margin = 0.0;    // the wall starts this far inside each limit
  double stiffness = 0.0; // N/m or N·m/rad
  double damping = 0.0;   // N·s/m or N·m·s/rad, only while inside the wall
  double overtravel = 0.0;  // past max + overtravel (or min - overtravel): safe stop (the daemon's)

  // The wall's torque at position q and velocity v: 0 between the walls; inside one, the spring
  // pushes back with its depth and the damper opposes the velocity (never pulls the joint in).
  [[nodiscard]] double torque(double q, double v) const noexcept;
  void validate(const std::string& where) const;  // throws ParameterError
  bool operator==(const JointWall&) const = default;
};

using JointWalls = std::array<JointWall, kMaxJoints>;

// How far past its limit a joint of moving mass `mass` can get when it enters the wall at `speed`
// and is pushed in by at most `push` (the actuator's limit, to which the walls clamp the
// transparency request, plus any other force on the joint): the spring alone stops it at depth
// x = (push + sqrt(push² + k·mass·speed²)) / k into the wall (the damper and friction only take),
// and the overtravel is x less the margin, at least 0. Infinite without stiffness.
// docs/design.md "Walls at the joint limits".
[[nodiscard]] double wall_overtravel_bound(const JointWall& wall, double push, double mass, double speed) noexcept;

// request[j] += walls[j].torque(q[j], v[j]) for each joint with a wall; a request the wall acts
// on is first clamped to +-limit[j] (its actuator's), so that the wall keeps its full strength
// against any push (the overtravel bound of docs/design.md uses that limit). Real-time.
void add_wall_torques(const JointWalls& walls, const JointVector& position, const JointVector& velocity,
                      const std::array<double, kMaxJoints>& limit, JointVector& request) noexcept;

}  // namespace teleop::control
