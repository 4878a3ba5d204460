#pragma once
// What answers on a CANopen bus (`teleopd scan`), as a state machine driven by the caller: frames
// in (on_frame), frames out (take_frame), time given (poll). No clock, no bus, no blocking.
//
// How it scans (CiA 301 practice; the master only reads, it writes nothing and sends no NMT):
//   - an SDO upload of 0x1000 (device type, mandatory in every CANopen device) to each node id of
//     the range, several at a time (each node has its own SDO COB-IDs, so the transfers do not
//     meet), each with a short timeout; a node that answers, with the value or with an abort,
//     is there;
//   - of a node that answered: 0x1018:1-4 (identity; 2-4 skipped when sub 1 is missing), 0x1008
//     (name, segmented), 0x6502 (supported drive modes) and 0x1017 (producer heartbeat time), one
//     after another on that node's channel;
//   - every heartbeat and boot-up heard meanwhile gives its node's NMT state; a node whose 0x1017
//     says it heartbeats and that was not heard yet is waited for one and a half periods (at most
//     heartbeat_wait_max_ns). A node heard only by its heartbeat (SDO silent: NMT stopped serves
//     no SDO) is listed too. A node that neither answers nor heartbeats is not listed.
// Not real-time: it allocates (start-up tooling).
#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "teleop/drivers/can_frame.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"

namespace teleop::drivers::canopen {

struct NodeScanOptions {
  CobIds cob_ids{};
  NodeId first = 1;
  NodeId last = 127;
  std::int64_t sdo_timeout_ns = 100'000'000;       // each SDO transfer
  std::size_t max_in_flight = 16;                   // nodes with a transfer outstanding at once
  std::int64_t heartbeat_wait_max_ns = 2'000'000'000;  // the longest wait for a heartbeat
};

// One object as the scan read it: its result (done, aborted, timed out; idle = not read) and,
// for a segmented read, its text.
struct ScannedObject {
  SdoResult result{};
  std::string text;  // VISIBLE_STRING objects (0x1008), up to the first NUL
  [[nodiscard]] bool ok() const noexcept { return result.ok(); }
};

struct NodeReport {
  NodeId node = 0;
  bool answered_sdo = false;           // 0x1000 answered (a value or an abort)
  std::optional<NmtState> nmt_state;   // the last heartbeat's state (boot-up: pre-operational)
  bool boot_up_heard = false;
  std::uint64_t heartbeats = 0;        // heartbeats and boot-ups heard
  ScannedObject device_type;                 // 0x1000
  std::array<ScannedObject, 4> identity{};   // 0x1018:1-4
  ScannedObject name;                        // 0x1008
  ScannedObject supported_modes;             // 0x6502
  ScannedObject heartbeat_time;              // 0x1017 (ms)
};

class NodeScan {
 public:
  explicit NodeScan(const NodeScanOptions& options = {});

  // Begins at now_ns; the first requests are in take_frame().
  void start(std::int64_t now_ns);
  // Every frame received on the bus.
  void on_frame(const CanFrame& frame, std::int64_t now_ns);
  // Timeouts, the next steps; call after on_frame() and whenever next_deadline_ns() is reached.
  void poll(std::int64_t now_ns);
  // The next frame to send, or nullopt. A frame the bus did not take goes back with requeue().
  [[nodiscard]] std::optional<CanFrame> take_frame();
  void requeue(const CanFrame& frame) { outbox_.push_front(frame); }

  [[nodiscard]] bool done() const noexcept;
  // When poll() must run next at the latest (a timeout or the end of a heartbeat wait).
  [[nodiscard]] std::int64_t next_deadline_ns() const noexcept;
  // The nodes that answered or heartbeat, by node id; complete once done().
  [[nodiscard]] std::vector<NodeReport> reports() const;
  [[nodiscard]] std::size_t probed() const noexcept { return static_cast<std::size_t>(options_.last - options_.first + 1); }

 private:
  enum class Phase : std::uint8_t { waiting, reading, heartbeat_wait, finished };
  struct Node {
    NodeId id = 0;
    Phase phase = Phase::waiting;
    std::size_t step = 0;  // index into the read list
    std::int64_t wait_until_ns = 0;
    SdoClient client;
    NodeReport report;
    explicit Node(NodeId node, const NodeScanOptions& options);
  };
  void begin_read(Node& node, std::int64_t now_ns);
  void finish_read(Node& node, std::int64_t now_ns);
  void admit(std::int64_t now_ns);
  [[nodiscard]] ScannedObject& slot(Node& node, std::size_t step);

  NodeScanOptions options_;
  std::vector<Node> nodes_;  // first..last
  std::size_t next_to_admit_ = 0;
  std::size_t in_flight_ = 0;
  std::deque<CanFrame> outbox_;
  bool started_ = false;
};

}  // namespace teleop::drivers::canopen
