#include "teleop/drivers/canopen/heartbeat.hpp"

namespace teleop::drivers::canopen {

void HeartbeatConsumer::monitor(std::int64_t timeout_ns, std::int64_t now_ns) noexcept {
  status_.monitored = true;
  status_.lost = false;
  status_.timeout_ns = timeout_ns < 0 ? 0 : timeout_ns;
  status_.last_ns = now_ns;
}

HeartbeatEvent HeartbeatConsumer::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  const auto hb = decode_heartbeat(frame, ids_);
  if (!hb) {
    const auto own_id = static_cast<std::uint32_t>(ids_.heartbeat_base) + node_;
    if (!frame.extended && !frame.error && frame.id == own_id) ++counters_.malformed;
    return {};
  }
  if (hb->node != node_) {
    ++counters_.other_nodes;
    return {HeartbeatEventKind::other_node, hb->node, hb->state, hb->state};
  }
  ++counters_.heartbeats;
  HeartbeatEvent event{HeartbeatEventKind::heartbeat, hb->node, hb->state, status_.state};
  if (hb->state == NmtState::boot_up) {
    event.kind = HeartbeatEventKind::boot_up;
    ++counters_.boot_ups;
  } else {
    if (status_.lost) {
      event.kind = HeartbeatEventKind::recovered;
    } else if (status_.heard && hb->state != status_.state) {
      event.kind = HeartbeatEventKind::state_changed;
    }
    status_.lost = false;
    status_.last_ns = now_ns;
  }
  status_.heard = true;
  status_.state = hb->state;
  return event;
}

bool HeartbeatConsumer::poll(std::int64_t now_ns) noexcept {
  if (status_.monitored && !status_.lost && status_.timeout_ns > 0 &&
      now_ns - status_.last_ns > status_.timeout_ns) {
    status_.lost = true;
    ++counters_.losses;
  }
  return status_.lost;
}

}  // namespace teleop::drivers::canopen
