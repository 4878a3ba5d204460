#include "teleop/daemon/pair_cycle.hpp"

namespace teleop::daemon {

CycleStep PairCycle::step(control::Measurements& m) noexcept {
  const bool finite = controller_.step(m) == control::StepStatus::ok;
  const auto& out = controller_.output();
  // The position error is the slave's from what it tracks: the master once engaged, the hold point
  // or the align path before (control/engage_gate.hpp).
  return CycleStep{.facts = {.finite = finite, .tank = controller_.energy().tank,
                             .master_position = joint_values(m.master_position),
                             .slave_position = joint_values(m.slave_position),
                             .master_velocity = joint_values(out.master_velocity),
                             .slave_velocity = joint_values(out.slave_velocity),
                             .slave_reference = joint_values(controller_.gate().reference())},
                   .master_torque = &out.master_torque,
                   .slave_torque = &out.slave_torque,
                   .saturated = static_cast<std::uint64_t>(out.saturated),
                   .tracking = Tracking::position_and_force};
}

double PairCycle::reclaim_bound() const noexcept {
  double sum = 0.0;
  for (int j = 0; j < controller_.joints(); ++j) sum += controller_.energy_balance(j).bound();
  return sum;
}

}  // namespace teleop::daemon
