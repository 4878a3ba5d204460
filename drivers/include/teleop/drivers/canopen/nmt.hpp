#pragma once
// NMT master helpers (thin): send one NMT command over a bus. Real-time safe.
#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

// node 0 addresses all nodes.
[[nodiscard]] inline SendStatus send_nmt(CanBus& bus, NmtCommand command, NodeId node,
                                         const CobIds& ids = {}) noexcept {
  return bus.send(encode_nmt({command, node}, ids));
}

}  // namespace teleop::drivers::canopen
