#pragma once
// EMCY consumer of one node (CiA 301 0x080 + node): keeps its last emergency, so that a fault
// report can say what the drive said, and counts those reporting an error. noexcept and
// allocation-free; describe() is start-up only.
#include <cstdint>
#include <optional>
#include <string>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

// What on_frame() did with a frame.
enum class EmcyFeed : std::uint8_t {
  not_emcy,    // not an EMCY (a malformed one on this node's id is counted)
  other_node,  // a valid EMCY of another node
  received,    // this node's: see last()
};

struct EmcyCounters {
  std::uint64_t received = 0;     // this node's EMCYs
  std::uint64_t errors = 0;       // of them, those with an error (error reset 0x0000 not counted)
  std::uint64_t other_nodes = 0;  // valid EMCYs of other nodes
  std::uint64_t malformed = 0;    // frames on the node's EMCY COB-ID that do not decode
};

class EmcyConsumer {
 public:
  explicit EmcyConsumer(NodeId node, const CobIds& ids = {}) noexcept : node_(node), ids_(ids) {}

  [[nodiscard]] EmcyFeed on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;
  // Forgets the last EMCY (not the counters).
  void reset() noexcept { last_.reset(); }

  [[nodiscard]] const std::optional<Emcy>& last() const noexcept { return last_; }
  [[nodiscard]] std::int64_t last_ns() const noexcept { return last_ns_; }  // valid with last()
  [[nodiscard]] const EmcyCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] NodeId node() const noexcept { return node_; }

 private:
  NodeId node_;
  CobIds ids_;
  std::optional<Emcy> last_;
  std::int64_t last_ns_ = 0;
  EmcyCounters counters_{};
};

// "EMCY 0x2310 continuous over-current (error register 0x03, vendor 01 02 03 04 05)".
[[nodiscard]] std::string describe(const Emcy& emcy);

}  // namespace teleop::drivers::canopen
