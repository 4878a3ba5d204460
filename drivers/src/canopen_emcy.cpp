#include <cstdio>

#include "teleop/drivers/canopen/emcy.hpp"

namespace teleop::drivers::canopen {

EmcyFeed EmcyConsumer::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  const auto emcy = decode_emcy(frame, ids_);
  if (!emcy) {
    const auto own_id = static_cast<std::uint32_t>(ids_.emcy_base) + node_;
    if (!frame.extended && !frame.error && frame.id == own_id) ++counters_.malformed;
    return EmcyFeed::not_emcy;
  }
  if (emcy->node != node_) {
    ++counters_.other_nodes;
    return EmcyFeed::other_node;
  }
  ++counters_.received;
  if (emcy->error_code != 0x0000) ++counters_.errors;
  last_ = *emcy;
  last_ns_ = now_ns;
  return EmcyFeed::received;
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
