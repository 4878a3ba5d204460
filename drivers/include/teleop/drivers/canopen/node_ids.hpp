#pragma once
// The two uniqueness rules of a CANopen bus (CiA 301), each stated once:
// - Node ids are unique per bus: a node's id fixes its COB-IDs (heartbeat, EMCY, SDO, PDOs), so
//   two devices on one id and one bus answer each other's frames (find_node_clash). The config
//   reader reports a clash with the file's locations, the device emulator with its axis names
//   (for a setup built by hand).
// - COB-IDs are unique per bus: one identifier, one object (cob_claims_of_node and
//   cob_claims_of_bus say which identifiers a node and the bus master use, find_cob_clash which
//   pair repeats one). With the default bases and unique node ids no two objects meet; custom
//   bases can put two on one id. The config reader reports a clash with the file's locations,
//   the daemon's FeedbackCollector with its clients' names (for a setup built by hand).
// Header-only, constexpr and noexcept.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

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

// ---- COB-IDs ----------------------------------------------------------------------------------

// The objects that take a COB-ID: the bus's (NMT, SYNC, sent by the master) and a node's.
enum class CobObject : std::uint8_t {
  nmt,
  sync,
  emcy,
  tpdo1,
  tpdo2,
  tpdo3,
  tpdo4,
  rpdo1,
  rpdo2,
  rpdo3,
  rpdo4,
  sdo_request,
  sdo_response,
  heartbeat,
};

[[nodiscard]] constexpr std::string_view cob_object_name(CobObject object) noexcept {
  switch (object) {
    case CobObject::nmt: return "NMT";
    case CobObject::sync: return "SYNC";
    case CobObject::emcy: return "EMCY";
    case CobObject::tpdo1: return "TPDO1";
    case CobObject::tpdo2: return "TPDO2";
    case CobObject::tpdo3: return "TPDO3";
    case CobObject::tpdo4: return "TPDO4";
    case CobObject::rpdo1: return "RPDO1";
    case CobObject::rpdo2: return "RPDO2";
    case CobObject::rpdo3: return "RPDO3";
    case CobObject::rpdo4: return "RPDO4";
    case CobObject::sdo_request: return "SDO request";
    case CobObject::sdo_response: return "SDO response";
    case CobObject::heartbeat: return "heartbeat";
  }
  return "?";
}

// The identifier of `object` of node `node` under `ids`: base + node, NMT and SYNC the bus's own
// (the node is ignored). Wider than 11 bits when a base is too high: the caller's to refuse.
[[nodiscard]] constexpr std::uint32_t cob_id_of(CobObject object, NodeId node, const CobIds& ids) noexcept {
  const auto index = static_cast<std::size_t>(object);
  switch (object) {
    case CobObject::nmt: return ids.nmt;
    case CobObject::sync: return ids.sync;
    case CobObject::emcy: return std::uint32_t{ids.emcy_base} + node;
    case CobObject::tpdo1:
    case CobObject::tpdo2:
    case CobObject::tpdo3:
    case CobObject::tpdo4:
      return std::uint32_t{ids.tpdo_base[index - static_cast<std::size_t>(CobObject::tpdo1)]} + node;
    case CobObject::rpdo1:
    case CobObject::rpdo2:
    case CobObject::rpdo3:
    case CobObject::rpdo4:
      return std::uint32_t{ids.rpdo_base[index - static_cast<std::size_t>(CobObject::rpdo1)]} + node;
    case CobObject::sdo_request: return std::uint32_t{ids.sdo_request_base} + node;
    case CobObject::sdo_response: return std::uint32_t{ids.sdo_response_base} + node;
    case CobObject::heartbeat: return std::uint32_t{ids.heartbeat_base} + node;
  }
  return 0;
}

// One object's identifier on `bus`; `owner` is the caller's (an index that names who holds it).
struct CobClaim {
  std::size_t bus = 0;
  std::size_t owner = 0;
  CobObject object = CobObject::nmt;
  std::uint32_t id = 0;
  bool operator==(const CobClaim&) const = default;
};

// Every object a node (a device) has on `bus`: EMCY, TPDOn and RPDOn in pairs, SDO request and
// response, heartbeat, in that order (the order a clash is reported in).
[[nodiscard]] constexpr std::array<CobClaim, 12> cob_claims_of_node(std::size_t bus, std::size_t owner, NodeId node,
                                                                    const CobIds& ids) noexcept {
  constexpr std::array<CobObject, 12> objects{
      CobObject::emcy,  CobObject::tpdo1, CobObject::rpdo1,       CobObject::tpdo2,
      CobObject::rpdo2, CobObject::tpdo3, CobObject::rpdo3,       CobObject::tpdo4,
      CobObject::rpdo4, CobObject::sdo_request, CobObject::sdo_response, CobObject::heartbeat};
  std::array<CobClaim, 12> claims{};
  for (std::size_t i = 0; i < objects.size(); ++i) claims[i] = {bus, owner, objects[i], cob_id_of(objects[i], node, ids)};
  return claims;
}

// The bus's own objects, which its master sends: NMT, SYNC.
[[nodiscard]] constexpr std::array<CobClaim, 2> cob_claims_of_bus(std::size_t bus, std::size_t owner,
                                                                  const CobIds& ids) noexcept {
  return {CobClaim{bus, owner, CobObject::nmt, ids.nmt}, CobClaim{bus, owner, CobObject::sync, ids.sync}};
}

// Two claims of one identifier on one bus, as indices into the claims: first < second.
struct CobClash {
  std::size_t first = 0;
  std::size_t second = 0;
  bool operator==(const CobClash&) const = default;
};

// The clash whose later claim comes first, with the earliest claim it repeats; none when every
// identifier is unique on its bus. Any two claims clash, of one owner too (its TPDO1 on its
// RPDO1's id). Quadratic: a bus carries at most 127 nodes of 12 objects each, checked at start-up.
[[nodiscard]] constexpr std::optional<CobClash> find_cob_clash(std::span<const CobClaim> claims) noexcept {
  for (std::size_t second = 1; second < claims.size(); ++second) {
    for (std::size_t first = 0; first < second; ++first) {
      if (claims[first].bus == claims[second].bus && claims[first].id == claims[second].id) {
        return CobClash{first, second};
      }
    }
  }
  return std::nullopt;
}

}  // namespace teleop::drivers::canopen
