#pragma once
// Heartbeat consumer (CiA 301 NMT error control) for up to 127 nodes: last NMT state and time per
// node, loss after a per-node timeout, boot-up detection. Monitoring of a node starts with its
// first heartbeat (CiA 301) and re-arms after a boot-up, because a freshly booted node produces no
// heartbeat until its producer time 0x1017 is written. noexcept, allocation-free, fixed storage.
#include <array>
#include <cstdint>
#include <span>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

struct HeartbeatNodeStatus {
  bool monitored = false;              // monitor() was called for this node
  bool seen = false;                   // a heartbeat arrived since monitoring (re)started
  bool lost = false;                   // no heartbeat within timeout_ns of the previous one
  NmtState state = NmtState::boot_up;  // last reported state (valid once anything arrived)
  std::int64_t last_ns = 0;            // time of the last heartbeat or boot-up
  std::int64_t timeout_ns = 0;         // 0 = track the state only, never declare it lost
  std::uint32_t boot_ups = 0;
};

enum class HeartbeatEventKind : std::uint8_t {
  none,           // not a heartbeat frame of a monitored node
  heartbeat,      // same state as before
  state_changed,  // state differs from the previous heartbeat
  boot_up,        // the node (re)booted: state 0x00
  recovered,      // first heartbeat after the node had been declared lost
};

struct HeartbeatEvent {
  HeartbeatEventKind kind = HeartbeatEventKind::none;
  NodeId node = 0;
  NmtState state = NmtState::boot_up;
  NmtState previous = NmtState::boot_up;
};

struct HeartbeatCounters {
  std::uint64_t heartbeats = 0;   // accepted heartbeats and boot-ups
  std::uint64_t unmonitored = 0;  // valid heartbeats of nodes nobody monitors
  std::uint64_t malformed = 0;    // frames on 0x701..0x77F that do not decode
  std::uint64_t losses = 0;
};

class HeartbeatConsumer {
 public:
  explicit HeartbeatConsumer(const CobIds& ids = {}) noexcept : ids_(ids) {}

  // Starts (or restarts) monitoring `node`; clears seen/lost. Node 0 or > 127 is ignored.
  void monitor(NodeId node, std::int64_t timeout_ns) noexcept;
  void forget(NodeId node) noexcept;

  [[nodiscard]] HeartbeatEvent on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;

  // Declares nodes lost whose last heartbeat is older than their timeout. Writes the newly lost
  // nodes to `newly_lost` (as many as fit) and returns how many were declared lost in this call.
  [[nodiscard]] std::size_t poll(std::int64_t now_ns, std::span<NodeId> newly_lost) noexcept;

  [[nodiscard]] const HeartbeatNodeStatus& node(NodeId node) const noexcept;
  [[nodiscard]] const HeartbeatCounters& counters() const noexcept { return counters_; }

 private:
  CobIds ids_;
  std::array<HeartbeatNodeStatus, 128> nodes_{};  // index = node id; [0] stays unmonitored
  HeartbeatCounters counters_{};
};

}  // namespace teleop::drivers::canopen
