#pragma once
// Node ids are unique per bus (CiA 301): a node's id fixes its COB-IDs (heartbeat, EMCY, SDO,
// PDOs), so two devices on one id and one bus answer each other's frames. The one check of that
// rule: the config reader reports a clash with the file's locations, the device emulator with
// its axis names (for a setup built by hand). Header-only, constexpr and noexcept.
#include <cstddef>
#include <optional>
#include <span>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

// A device that takes `node` on `bus` (an index, or any number that tells the buses apart).
struct NodeClaim {
  std::size_t bus = 0;
  NodeId node = 0;
};

// Two claims of one node on one bus, as indices into the claims: first < second.
struct NodeClash {
  std::size_t first = 0;
  std::size_t second = 0;
  bool operator==(const NodeClash&) const = default;
};

// The clash whose later claim comes first, with the earliest claim it repeats; none when every
// node id is unique on its bus. Quadratic: a bus carries at most 127 nodes.
[[nodiscard]] constexpr std::optional<NodeClash> find_node_clash(std::span<const NodeClaim> claims) noexcept {
  for (std::size_t second = 1; second < claims.size(); ++second) {
    for (std::size_t first = 0; first < second; ++first) {
      if (claims[first].bus == claims[second].bus && claims[first].node == claims[second].node) {
        return NodeClash{first, second};
      }
    }
  }
  return std::nullopt;
}

}  // namespace teleop::drivers::canopen
