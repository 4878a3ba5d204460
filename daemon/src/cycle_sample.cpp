#include "teleop/daemon/cycle_sample.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>

namespace teleop::daemon {

void record_state(CycleSample& s, const control::Measurements& m, const control::JointVector& master_torque,
                  const control::JointVector& slave_torque, const CycleController& controller) noexcept {
  const auto joints = static_cast<int>(m.master_position.size());
  s.joints = static_cast<std::uint8_t>(joints);
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    s.master_position[i] = m.master_position[j];
    s.slave_position[i] = m.slave_position[j];
    s.interaction_force[i] = m.interaction_force[j];
    s.master_torque[i] = master_torque[j];
    s.slave_torque[i] = slave_torque[j];
  }
  const auto& e = controller.energy();
  s.tank = e.tank;
  s.damping = controller.damping();
  s.torque_scale = controller.torque_scale();
  s.reclaimed = e.reclaimed;
  s.damper_extracted = e.damper_extracted;
  s.injected_master = e.injected_master;
  s.injected_slave = e.injected_slave;
  s.desired_energy = controller.desired_energy();
  s.reclaim_bound = controller.reclaim_bound();
}

void record_timing(CycleSample& s, const CycleTimeline& timeline, const Stall& stall, bool accounted,
                   std::int64_t feedback_ns, std::uint16_t missed, std::uint16_t overrun) noexcept {
  auto clamp32 = [](std::int64_t v) {
    return static_cast<std::int32_t>(std::clamp<std::int64_t>(v, INT32_MIN, INT32_MAX));
  };
  s.wakeup_latency_ns = clamp32(timeline.wake_ns - timeline.scheduled_ns);
  s.compute_ns = clamp32(timeline.end_ns - timeline.wake_ns);
  auto clamp16 = [](std::int64_t v) { return static_cast<std::int16_t>(std::clamp<std::int64_t>(v, 0, INT16_MAX)); };
  if (accounted && stall.cpu_ns >= 0) s.cpu_ns = clamp32(stall.cpu_ns);
  s.stall_owner = stall.owner;
  s.stall_ns = clamp32(stall.length_ns);
  s.stall_host_ns = clamp32(stall.host_ns);
  s.stall_teleopd_ns = clamp32(stall.teleopd_ns);
  s.stall_run_delay_ns = clamp32(stall.run_delay_ns);
  s.stall_woken_late_ns = clamp32(stall.woken_late_ns);
  s.stall_voluntary_switches = clamp16(stall.voluntary_switches);
  s.stall_involuntary_switches = clamp16(stall.involuntary_switches);
  s.feedback_arrival_ns = clamp32(feedback_ns);
  s.missed_feedback = missed;
  s.overrun_periods = overrun;
}

}  // namespace teleop::daemon
