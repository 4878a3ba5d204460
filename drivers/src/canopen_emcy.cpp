#include <cstdio>

#include "teleop/drivers/canopen/emcy.hpp"

namespace teleop::drivers::canopen {

std::optional<Emcy> EmcyConsumer::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  const auto emcy = decode_emcy(frame, ids_);
  if (!emcy) {
    const bool in_range = !frame.extended && frame.id > ids_.emcy_base &&
                          frame.id <= static_cast<std::uint32_t>(ids_.emcy_base) + 127U;
    if (in_range) ++counters_.malformed;
    return std::nullopt;
  }
  ++counters_.received;
  EmcyNodeStatus& status = nodes_[emcy->node];
  status.any = true;
  status.active = emcy->error_code != 0x0000;
  status.last = *emcy;
  status.last_ns = now_ns;
  ++status.count;
  return emcy;
}

const EmcyNodeStatus& EmcyConsumer::node(NodeId node) const noexcept {
  return nodes_[node & 0x7FU];
}

std::string describe(const Emcy& emcy) {
  char head[96];
  std::snprintf(head, sizeof head, "EMCY 0x%04X ", unsigned{emcy.error_code});
  char tail[96];
  std::snprintf(tail, sizeof tail, " (error register 0x%02X, vendor %02X %02X %02X %02X %02X)",
                unsigned{emcy.error_register}, unsigned{emcy.vendor[0]}, unsigned{emcy.vendor[1]},
                unsigned{emcy.vendor[2]}, unsigned{emcy.vendor[3]}, unsigned{emcy.vendor[4]});
  return head + std::string(emcy_text(emcy.error_code)) + tail;
}

}  // namespace teleop::drivers::canopen
