#pragma once
// EMCY consumer: keeps the last emergency of each node (CiA 301 0x080 + node) so that a fault
// report can say what the drive said. noexcept and allocation-free; describe() is start-up only.
#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

struct EmcyNodeStatus {
  bool any = false;     // at least one EMCY received
  bool active = false;  // the last EMCY was an error (code != 0x0000 error reset)
  Emcy last{};
  std::int64_t last_ns = 0;
  std::uint32_t count = 0;
};

struct EmcyCounters {
  std::uint64_t received = 0;
  std::uint64_t malformed = 0;  // frames on 0x081..0x0FF that do not decode
};

class EmcyConsumer {
 public:
  explicit EmcyConsumer(const CobIds& ids = {}) noexcept : ids_(ids) {}

  // Returns the decoded EMCY when the frame is one; records it for its node.
  [[nodiscard]] std::optional<Emcy> on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;
  [[nodiscard]] const EmcyNodeStatus& node(NodeId node) const noexcept;
  [[nodiscard]] const EmcyCounters& counters() const noexcept { return counters_; }

 private:
  CobIds ids_;
  std::array<EmcyNodeStatus, 128> nodes_{};
  EmcyCounters counters_{};
};

// "EMCY 0x2310 continuous over-current (error register 0x03, vendor 01 02 03 04 05)".
[[nodiscard]] std::string describe(const Emcy& emcy);

}  // namespace teleop::drivers::canopen
