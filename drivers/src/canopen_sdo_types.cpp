#include "teleop/drivers/canopen/sdo_types.hpp"

namespace teleop::drivers::canopen {
namespace {

constexpr SdoTypeName kTypes[] = {
    {"bool", "BOOLEAN", DataType::boolean},     {"i8", "INTEGER8", DataType::integer8},
    {"i16", "INTEGER16", DataType::integer16},  {"i32", "INTEGER32", DataType::integer32},
    {"u8", "UNSIGNED8", DataType::unsigned8},   {"u16", "UNSIGNED16", DataType::unsigned16},
    {"u32", "UNSIGNED32", DataType::unsigned32},
};

}  // namespace

std::span<const SdoTypeName> sdo_integer_types() noexcept { return kTypes; }

const SdoTypeName* find_sdo_integer_type(std::string_view name) noexcept {
  for (const auto& t : kTypes) {
    if (name == t.brief || name == t.cia) return &t;
  }
  return nullptr;
}

std::string sdo_integer_type_names() {
  std::string out;
  for (const auto& t : kTypes) {
    out += std::string(out.empty() ? "" : ", ") + std::string(t.brief) + " (" + std::string(t.cia) + ")";
  }
  return out;
}

}  // namespace teleop::drivers::canopen
