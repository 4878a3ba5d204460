#include "teleop/drivers/canopen/heartbeat.hpp"

namespace teleop::drivers::canopen {
namespace {
constexpr bool valid_node(NodeId node) noexcept { return node >= 1 && node <= 127; }
}  // namespace

void HeartbeatConsumer::monitor(NodeId node, std::int64_t timeout_ns) noexcept {
  if (!valid_node(node)) return;
  HeartbeatNodeStatus& status = nodes_[node];
  status.monitored = true;
  status.seen = false;
  status.lost = false;
  status.timeout_ns = timeout_ns < 0 ? 0 : timeout_ns;
}

void HeartbeatConsumer::forget(NodeId node) noexcept {
  if (valid_node(node)) nodes_[node] = HeartbeatNodeStatus{};
}

HeartbeatEvent HeartbeatConsumer::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  const auto hb = decode_heartbeat(frame, ids_);
  if (!hb) {
    const bool in_range = !frame.extended && frame.id > ids_.heartbeat_base &&
                          frame.id <= static_cast<std::uint32_t>(ids_.heartbeat_base) + 127U;
    if (in_range) ++counters_.malformed;
    return {};
  }
  HeartbeatNodeStatus& status = nodes_[hb->node];
  if (!status.monitored) {
    ++counters_.unmonitored;
    return {};
  }
  ++counters_.heartbeats;
  HeartbeatEvent event{HeartbeatEventKind::heartbeat, hb->node, hb->state, status.state};
  status.last_ns = now_ns;
  if (hb->state == NmtState::boot_up) {
    event.kind = HeartbeatEventKind::boot_up;
    ++status.boot_ups;
    status.seen = false;  // re-arm: wait for the first real heartbeat
    status.lost = false;
  } else {
    if (status.lost) {
      event.kind = HeartbeatEventKind::recovered;
    } else if (status.seen && hb->state != status.state) {
      event.kind = HeartbeatEventKind::state_changed;
    }
    status.seen = true;
    status.lost = false;
  }
  status.state = hb->state;
  return event;
}

std::size_t HeartbeatConsumer::poll(std::int64_t now_ns, std::span<NodeId> newly_lost) noexcept {
  std::size_t lost_now = 0;
  for (std::size_t id = 1; id < nodes_.size(); ++id) {
    HeartbeatNodeStatus& status = nodes_[id];
    if (!status.monitored || !status.seen || status.lost || status.timeout_ns == 0) continue;
    if (now_ns - status.last_ns <= status.timeout_ns) continue;
    status.lost = true;
    ++counters_.losses;
    if (lost_now < newly_lost.size()) newly_lost[lost_now] = static_cast<NodeId>(id);
    ++lost_now;
  }
  return lost_now;
}

const HeartbeatNodeStatus& HeartbeatConsumer::node(NodeId node) const noexcept {
  return nodes_[node & 0x7FU];
}

}  // namespace teleop::drivers::canopen
