#include "teleop/daemon/peer_messages.hpp"

#include <cmath>
#include <cstddef>
#include <limits>

namespace teleop::daemon {

void to_message(const control::StateRecord& r, bool master, int joints, drivers::StateMessage& m) noexcept {
  m.sequence = r.sequence;
  m.send_time_ns = std::llround(r.send_time_s * 1e9);
  m.joints = static_cast<std::uint8_t>(joints);
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    m.position[i] = r.position[j];
    m.velocity[i] = r.velocity[j];
    m.effort[i] = master ? r.desired_force[j] : r.force[j];
  }
}

void from_message(const drivers::StateMessage& m, bool master, int joints, control::StateRecord& r) noexcept {
  if (m.joints != joints) {
    r.position.setConstant(std::numeric_limits<double>::quiet_NaN());  // refused (counted) by the controller
  } else {
    for (int j = 0; j < joints; ++j) {
      const auto i = static_cast<std::size_t>(j);
      r.position[j] = m.position[i];
      r.velocity[j] = m.velocity[i];
      r.force[j] = master ? m.effort[i] : 0.0;  // the master has no sensor
      r.desired_force[j] = master ? 0.0 : m.effort[i];
    }
  }
  r.sequence = m.sequence;
  r.send_time_s = 1e-9 * static_cast<double>(m.send_time_ns);
}

}  // namespace teleop::daemon
