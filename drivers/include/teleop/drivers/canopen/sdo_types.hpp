#pragma once
// The names of the integer types an SDO value can have by the project's short names (u16) and
// CiA 301's (UNSIGNED16): one table, for an axis's `sdo:` entries (config) and `teleopd sdo`.
// At most 4 bytes: what an expedited transfer carries.
#include <span>
#include <string>
#include <string_view>

#include "teleop/drivers/canopen/eds.hpp"

namespace teleop::drivers::canopen {

struct SdoTypeName {
  std::string_view brief;  // "u16"
  std::string_view cia;    // "UNSIGNED16"
  DataType type;
};

// bool, i8, i16, i32, u8, u16, u32, in that order.
[[nodiscard]] std::span<const SdoTypeName> sdo_integer_types() noexcept;
// By either name; nullptr when it is none of them.
[[nodiscard]] const SdoTypeName* find_sdo_integer_type(std::string_view name) noexcept;
// "bool (BOOLEAN), i8 (INTEGER8), ..., u32 (UNSIGNED32)": for messages.
[[nodiscard]] std::string sdo_integer_type_names();

}  // namespace teleop::drivers::canopen
