#pragma once
// The telemetry's record of one cycle (CycleSample, telemetry.hpp), filled by the cycle at its end
// (Teleoperation::publish). Real-time: no allocation, no exception.
#include <cstdint>

#include "teleop/control/bilateral_controller.hpp"
#include "teleop/daemon/cycle_controller.hpp"
#include "teleop/daemon/stall_account.hpp"
#include "teleop/daemon/telemetry.hpp"

namespace teleop::daemon {

// What the cycle measured (`m`, with a role the other side as the peer reported it), commanded
// and booked (the controller's tank and energy sums, its damping and torque scale).
void record_state(CycleSample& s, const control::Measurements& m, const control::JointVector& master_torque,
                  const control::JointVector& slave_torque, const CycleController& controller) noexcept;
// Its timing: the timeline, the stall (`accounted`: the cycle accounts for its own time), when the
// feedback arrived, the feedback missed and the periods skipped before it.
void record_timing(CycleSample& s, const CycleTimeline& timeline, const Stall& stall, bool accounted,
                   std::int64_t feedback_ns, std::uint16_t missed, std::uint16_t overrun) noexcept;

}  // namespace teleop::daemon
