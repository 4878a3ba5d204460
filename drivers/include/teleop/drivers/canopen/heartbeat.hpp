#pragma once
// Heartbeat consumer (CiA 301 NMT error control) of one node: its last NMT state, its boot-ups,
// and its loss when no heartbeat came within the timeout. The timeout runs from monitor() (call it
// once the node's producer time 0x1017 is confirmed: from then on it must produce), each heartbeat
// restarts it. A boot-up is reported but restarts nothing: the node lost its producer time with
// the reset, and whoever monitors it decides what a reboot means. noexcept, allocation-free.
#include <cstdint>
#include <optional>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

struct HeartbeatStatus {
  bool heard = false;                  // a heartbeat or boot-up arrived since reset()
  NmtState state = NmtState::boot_up;  // the last one reported (valid when heard)
  bool monitored = false;              // monitor() was called since reset(): the timeout runs
  bool lost = false;                   // monitored and no heartbeat within timeout_ns (poll())
  std::int64_t last_ns = 0;            // the last heartbeat (not boot-up), or monitor() if later
  std::int64_t timeout_ns = 0;

  [[nodiscard]] std::optional<NmtState> last_state() const noexcept {
    return heard ? std::optional<NmtState>(state) : std::nullopt;
  }
};

enum class HeartbeatEventKind : std::uint8_t {
  none,           // not a heartbeat frame (a malformed one on this node's id is counted)
  other_node,     // a valid heartbeat of another node
  heartbeat,      // same state as before
  state_changed,  // state differs from the previous heartbeat
  boot_up,        // the node (re)booted: state 0x00
  recovered,      // first heartbeat after the node had been declared lost
};

struct HeartbeatEvent {
  HeartbeatEventKind kind = HeartbeatEventKind::none;
  NodeId node = 0;
  NmtState state = NmtState::boot_up;
  NmtState previous = NmtState::boot_up;  // valid when the node had been heard before
};

struct HeartbeatCounters {
  std::uint64_t heartbeats = 0;   // accepted heartbeats and boot-ups of the node
  std::uint64_t boot_ups = 0;
  std::uint64_t other_nodes = 0;  // valid heartbeats of other nodes
  std::uint64_t malformed = 0;    // frames on the node's heartbeat COB-ID that do not decode
  std::uint64_t losses = 0;
};

class HeartbeatConsumer {
 public:
  explicit HeartbeatConsumer(NodeId node, const CobIds& ids = {}) noexcept
      : node_(node), ids_(ids) {}

  // Starts (or restarts) the timeout at now_ns; clears lost.
  void monitor(std::int64_t timeout_ns, std::int64_t now_ns) noexcept;
  // Forgets the status (not the counters): nothing heard, not monitored.
  void reset() noexcept { status_ = HeartbeatStatus{}; }

  [[nodiscard]] HeartbeatEvent on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;

  // Declares the node lost when monitored and its last heartbeat is more than the timeout old.
  // Returns whether it is lost (it stays so until its next heartbeat).
  [[nodiscard]] bool poll(std::int64_t now_ns) noexcept;

  [[nodiscard]] const HeartbeatStatus& status() const noexcept { return status_; }
  [[nodiscard]] const HeartbeatCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] NodeId node() const noexcept { return node_; }

 private:
  NodeId node_;
  CobIds ids_;
  HeartbeatStatus status_{};
  HeartbeatCounters counters_{};
};

}  // namespace teleop::drivers::canopen
