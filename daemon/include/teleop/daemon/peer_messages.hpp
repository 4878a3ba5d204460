#pragma once
// Role master or slave: the side controller's records (control/side_controller.hpp,
// control/energy_exchange.hpp) as the DDS link's messages (drivers/dds_link.hpp), both ways.
// Real-time: no allocation, no exception.
#include "teleop/control/energy_exchange.hpp"
#include "teleop/control/side_controller.hpp"
#include "teleop/drivers/dds_link.hpp"

namespace teleop::daemon {

// `master`: this teleopd's side. JointState's effort: from the slave its measured force (what the
// master's eq. 26 scales), from the master the force its Transparency Layer asks of the slave (for
// inspection).
void to_message(const control::StateRecord& r, bool master, int joints, drivers::StateMessage& m) noexcept;
// A message of another joint count gives a non-finite position, which the side controller refuses
// (and counts). `r`'s vectors are sized `joints`.
void from_message(const drivers::StateMessage& m, bool master, int joints, control::StateRecord& r) noexcept;

[[nodiscard]] inline drivers::EnergyMessage to_message(const control::EnergyRecord& e) noexcept {
  return drivers::EnergyMessage{.sequence = e.sequence, .quantum_J = e.quantum_J, .sender_tank_J = e.sender_tank_J,
                                .acknowledged = e.acknowledged};
}
[[nodiscard]] inline control::EnergyRecord from_message(const drivers::EnergyMessage& m) noexcept {
  return control::EnergyRecord{.sequence = m.sequence, .quantum_J = m.quantum_J, .sender_tank_J = m.sender_tank_J,
                               .acknowledged = m.acknowledged};
}

}  // namespace teleop::daemon
