#include "teleop/control/joint_walls.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

double JointWall::torque(double q, double v) const noexcept {
  if (!enabled) return 0.0;
  const double upper = q - (max - margin);  // depth into the upper wall
  if (upper > 0.0) return std::min(0.0, -stiffness * upper - damping * v);
  const double lower = (min + margin) - q;  // depth into the lower wall
  if (lower > 0.0) return std::max(0.0, stiffness * lower - damping * v);
  return 0.0;
}

void JointWall::validate(const std::string& where) const {
  if (!enabled) return;
  require_finite(where + ".min", min);
  require_finite(where + ".max", max);
  if (!(max > min)) throw ParameterError(where + ".max = " + std::to_string(max) + ": expected above min (" + std::to_string(min) + ")");
  require_non_negative(where + ".wall_margin", margin);
  if (2.0 * margin > max - min) {
    throw ParameterError(where + ".wall_margin = " + std::to_string(margin) +
                         ": expected at most half of max - min (the two walls may not overlap)");
  }
  require_non_negative(where + ".wall_stiffness", stiffness);
  require_non_negative(where + ".wall_damping", damping);
  require_non_negative(where + ".overtravel", overtravel);
}

double wall_overtravel_bound(const JointWall& wall, double push, double mass, double speed) noexcept {
  const double k = wall.stiffness;
  if (!(k > 0.0)) return std::numeric_limits<double>::infinity();
  const double depth = (push + std::sqrt(push * push + k * mass * speed * speed)) / k;
  return std::max(0.0, depth - wall.margin);
}

void add_wall_torques(const JointWalls& walls, const JointVector& position, const JointVector& velocity,
                      const std::array<double, kMaxJoints>& limit, JointVector& request) noexcept {
  for (int i = 0; i < request.size(); ++i) {
    const auto j = static_cast<std::size_t>(i);
    const double wall = walls[j].torque(position[i], velocity[i]);
    if (wall == 0.0) continue;
    request[i] = std::clamp(request[i], -limit[j], limit[j]) + wall;
  }
}

}  // namespace teleop::control
