#pragma once
// The emulated drive's object dictionary (CiA 301 + CiA 402): ONE table of every entry with its
// data type, access, PDO-mappability and value limits. The SDO server (drive_node.cpp) decides
// existence, access, length and range from it; the EDS writer (drive_eds()) writes it. Values live
// in DriveNode (read_value()).
#include <cstdint>
#include <limits>
#include <span>

#include "teleop/drivers/canopen/eds.hpp"

namespace teleop::sim {

class DriveNode;

// Manufacturer objects of the emulated drive (0x2000-0x5FFF, its own; not CiA's).
inline constexpr std::uint16_t kInjectFaultIndex = 0x2001;  // U16 wo: inject a fault (EMCY code)
inline constexpr std::uint16_t kUserLabelIndex = 0x2002;    // VISIBLE_STRING rw: a label, as drives have

struct OdEntry {
  std::uint16_t index;
  std::uint8_t subindex;
  drivers::canopen::ObjectType object_type;  // of the object the entry belongs to
  drivers::canopen::DataType type;
  drivers::canopen::AccessType access;
  bool pdo_mappable;
  const char* name;         // ParameterName of the entry
  const char* object_name;  // ParameterName of its ARRAY/RECORD; nullptr for a VAR
  // Limits the server enforces (0x06090032 below, 0x06090031 above) and the EDS states; the
  // type's own range when not narrower (not written then).
  std::int64_t low = std::numeric_limits<std::int64_t>::min();
  std::int64_t high = std::numeric_limits<std::int64_t>::max();
  bool node_relative = false;  // the default depends on the node id: written as $NODEID+base
};

// The whole table, ascending by index then sub-index.
[[nodiscard]] std::span<const OdEntry> drive_dictionary() noexcept;
[[nodiscard]] const OdEntry* find_od_entry(std::uint16_t index, std::uint8_t subindex) noexcept;
[[nodiscard]] bool od_object_exists(std::uint16_t index) noexcept;
// An entry's limits, the type's range where the table leaves them open (integers only).
[[nodiscard]] std::int64_t od_low(const OdEntry& entry) noexcept;
[[nodiscard]] std::int64_t od_high(const OdEntry& entry) noexcept;

// The node's EDS (CiA 306): the table, DefaultValue = what the node holds now (call it on a node
// that has not run: its power-on values), identity and names in [DeviceInfo]. Allocates.
[[nodiscard]] drivers::canopen::EdsFile drive_eds(const DriveNode& node);

}  // namespace teleop::sim
