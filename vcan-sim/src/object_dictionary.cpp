// The emulated drive's object dictionary table and its EDS. CiA 301 (communication profile),
// CiA 402 (drive profile) and one manufacturer object; the defaults of the PDO objects are the
// default mapping of docs/design.md.
#include "teleop/sim/object_dictionary.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <string>

#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/sim/drive_node.hpp"

namespace teleop::sim {
namespace {

using drivers::canopen::AccessType;
using drivers::canopen::DataType;
using drivers::canopen::ObjectType;
constexpr auto VAR = ObjectType::var;
constexpr auto ARR = ObjectType::array;
constexpr auto REC = ObjectType::record;
constexpr auto U8 = DataType::unsigned8;
constexpr auto U16 = DataType::unsigned16;
constexpr auto U32 = DataType::unsigned32;
constexpr auto I8 = DataType::integer8;
constexpr auto I16 = DataType::integer16;
constexpr auto I32 = DataType::integer32;
constexpr auto STR = DataType::visible_string;
constexpr auto RO = AccessType::ro;
constexpr auto WO = AccessType::wo;
constexpr auto RW = AccessType::rw;
constexpr auto RWW = AccessType::rww;
constexpr auto CONST = AccessType::const_;
constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();

namespace obj = drivers::canopen::object;

constexpr const char* kSub0 = "Highest sub-index supported";

// clang-format off
constexpr OdEntry kDictionary[] = {
    // ---- CiA 301 communication profile
    {obj::device_type, 0, VAR, U32, RO, false, "Device type", nullptr},
    {obj::error_register, 0, VAR, U8, RO, true, "Error register", nullptr},
    {obj::device_name, 0, VAR, STR, CONST, false, "Manufacturer device name", nullptr},
    {obj::hardware_version, 0, VAR, STR, CONST, false, "Manufacturer hardware version", nullptr},
    {obj::software_version, 0, VAR, STR, CONST, false, "Manufacturer software version", nullptr},
    {obj::consumer_heartbeat_time, 0, ARR, U8, CONST, false, kSub0, "Consumer heartbeat time"},
    {obj::consumer_heartbeat_time, 1, ARR, U32, RW, false, "Consumer heartbeat time 1", "Consumer heartbeat time"},
    {obj::producer_heartbeat_time, 0, VAR, U16, RW, false, "Producer heartbeat time", nullptr},
    {obj::identity, 0, REC, U8, CONST, false, kSub0, "Identity object"},
    {obj::identity, 1, REC, U32, RO, false, "Vendor-ID", "Identity object"},
    {obj::identity, 2, REC, U32, RO, false, "Product code", "Identity object"},
    {obj::identity, 3, REC, U32, RO, false, "Revision number", "Identity object"},
    {obj::identity, 4, REC, U32, RO, false, "Serial number", "Identity object"},
    // ---- PDO communication and mapping (RPDO1, TPDO1, TPDO2, TPDO3)
    {obj::rpdo_communication_of(1), 0, REC, U8, CONST, false, kSub0, "RPDO1 communication parameter"},
    {obj::rpdo_communication_of(1), 1, REC, U32, RW, false, "COB-ID used by RPDO", "RPDO1 communication parameter", kMin, kMax, true},
    {obj::rpdo_communication_of(1), 2, REC, U8, RW, false, "Transmission type", "RPDO1 communication parameter"},
    {obj::rpdo_communication_of(1), 5, REC, U16, RW, false, "Event timer", "RPDO1 communication parameter"},
    {obj::rpdo_mapping_of(1), 0, REC, U8, RW, false, "Number of mapped objects", "RPDO1 mapping parameter", 0, 2},
    {obj::rpdo_mapping_of(1), 1, REC, U32, RW, false, "Mapping entry 1", "RPDO1 mapping parameter"},
    {obj::rpdo_mapping_of(1), 2, REC, U32, RW, false, "Mapping entry 2", "RPDO1 mapping parameter"},
    {obj::tpdo_communication_of(1), 0, REC, U8, CONST, false, kSub0, "TPDO1 communication parameter"},
    {obj::tpdo_communication_of(1), 1, REC, U32, RW, false, "COB-ID used by TPDO", "TPDO1 communication parameter", kMin, kMax, true},
    {obj::tpdo_communication_of(1), 2, REC, U8, RW, false, "Transmission type", "TPDO1 communication parameter"},
    {obj::tpdo_communication_of(2), 0, REC, U8, CONST, false, kSub0, "TPDO2 communication parameter"},
    {obj::tpdo_communication_of(2), 1, REC, U32, RW, false, "COB-ID used by TPDO", "TPDO2 communication parameter", kMin, kMax, true},
    {obj::tpdo_communication_of(2), 2, REC, U8, RW, false, "Transmission type", "TPDO2 communication parameter"},
    {obj::tpdo_communication_of(3), 0, REC, U8, CONST, false, kSub0, "TPDO3 communication parameter"},
    {obj::tpdo_communication_of(3), 1, REC, U32, RW, false, "COB-ID used by TPDO", "TPDO3 communication parameter", kMin, kMax, true},
    {obj::tpdo_communication_of(3), 2, REC, U8, RW, false, "Transmission type", "TPDO3 communication parameter"},
    {obj::tpdo_mapping_of(1), 0, REC, U8, RW, false, "Number of mapped objects", "TPDO1 mapping parameter", 0, 2},
    {obj::tpdo_mapping_of(1), 1, REC, U32, RW, false, "Mapping entry 1", "TPDO1 mapping parameter"},
    {obj::tpdo_mapping_of(1), 2, REC, U32, RW, false, "Mapping entry 2", "TPDO1 mapping parameter"},
    {obj::tpdo_mapping_of(2), 0, REC, U8, RW, false, "Number of mapped objects", "TPDO2 mapping parameter", 0, 2},
    {obj::tpdo_mapping_of(2), 1, REC, U32, RW, false, "Mapping entry 1", "TPDO2 mapping parameter"},
    {obj::tpdo_mapping_of(2), 2, REC, U32, RW, false, "Mapping entry 2", "TPDO2 mapping parameter"},
    {obj::tpdo_mapping_of(3), 0, REC, U8, RW, false, "Number of mapped objects", "TPDO3 mapping parameter", 0, 1},
    {obj::tpdo_mapping_of(3), 1, REC, U32, RW, false, "Mapping entry 1", "TPDO3 mapping parameter"},
    // ---- manufacturer specific: a command object (write only) and a writable string (a segmented
    // download), as many vendors have
    {kInjectFaultIndex, 0, VAR, U16, WO, false, "Emulator: inject fault (EMCY code)", nullptr, drivers::canopen::emcy_first_error_code, 0xFFFF},
    {kUserLabelIndex, 0, VAR, STR, RW, false, "Emulator: user label", nullptr},
    // ---- CiA 402 drive profile
    {obj::error_code, 0, VAR, U16, RO, true, "Error code", nullptr},
    {obj::controlword, 0, VAR, U16, RWW, true, "Controlword", nullptr},
    {obj::statusword, 0, VAR, U16, RO, true, "Statusword", nullptr},
    {obj::modes_of_operation, 0, VAR, I8, RW, true, "Modes of operation", nullptr},
    {obj::modes_of_operation_display, 0, VAR, I8, RO, true, "Modes of operation display", nullptr},
    {obj::position_actual, 0, VAR, I32, RO, true, "Position actual value", nullptr},
    {obj::velocity_actual, 0, VAR, I32, RO, true, "Velocity actual value", nullptr},
    {obj::target_torque, 0, VAR, I16, RWW, true, "Target torque", nullptr},
    // INTEGER16 torques: a limit above 0x7FFF means nothing.
    {obj::max_torque, 0, VAR, U16, RW, true, "Max torque", nullptr, 0, 0x7FFF},
    {obj::rated_torque, 0, VAR, U32, RW, false, "Motor rated torque", nullptr, 1, kMax},
    {obj::torque_actual, 0, VAR, I16, RO, true, "Torque actual value", nullptr},
    {obj::digital_inputs, 0, VAR, U32, RO, true, "Digital inputs", nullptr},
    {obj::supported_drive_modes, 0, VAR, U32, RO, false, "Supported drive modes", nullptr},
};
// clang-format on

}  // namespace

std::span<const OdEntry> drive_dictionary() noexcept { return kDictionary; }

const OdEntry* find_od_entry(std::uint16_t index, std::uint8_t subindex) noexcept {
  for (const OdEntry& entry : kDictionary) {
    if (entry.index == index && entry.subindex == subindex) return &entry;
  }
  return nullptr;
}

bool od_object_exists(std::uint16_t index) noexcept {
  return std::any_of(std::begin(kDictionary), std::end(kDictionary),
                     [index](const OdEntry& entry) { return entry.index == index; });
}

std::int64_t od_low(const OdEntry& entry) noexcept {
  return std::max(entry.low, drivers::canopen::data_type_min(entry.type).value_or(kMin));
}

std::int64_t od_high(const OdEntry& entry) noexcept {
  return std::min(entry.high, drivers::canopen::data_type_max(entry.type).value_or(kMax));
}

drivers::canopen::EdsFile drive_eds(const DriveNode& node) {
  namespace co = drivers::canopen;
  const DriveNodeOptions& options = node.options();
  co::EdsFile eds;
  const std::string file_name = "node-" + std::to_string(options.node) + ".eds";
  eds.source = file_name;
  eds.file_info.file_name = file_name;
  eds.file_info.description = "teleop-vcan-sim emulated CiA 402 drive, node " + std::to_string(options.node);
  eds.file_info.created_by = "teleop-vcan-sim";
  eds.device_info.vendor_name = "teleopd emulator";
  eds.device_info.product_name = options.device_name;
  eds.device_info.vendor_number = options.identity.vendor;
  eds.device_info.product_number = options.identity.product;
  eds.device_info.revision_number = options.identity.revision;
  eds.device_info.nr_of_rx_pdo = 1;
  eds.device_info.nr_of_tx_pdo = 2;
  eds.device_info.baud_rates_kbit = {125, 250, 500, 1000};
  std::array<std::uint8_t, DriveNode::kMaxValueBytes> bytes{};
  for (const OdEntry& entry : kDictionary) {
    if (eds.objects.empty() || eds.objects.back().index != entry.index) {
      co::EdsObject object;
      object.index = entry.index;
      object.object_type = entry.object_type;
      object.name = entry.object_name != nullptr ? entry.object_name : entry.name;
      eds.objects.push_back(std::move(object));
    }
    co::EdsObject& object = eds.objects.back();
    co::EdsEntry e;
    e.index = entry.index;
    e.subindex = entry.subindex;
    e.name = entry.name;
    e.object_type = ObjectType::var;  // a VAR, or one sub-index of an ARRAY/RECORD
    e.data_type = entry.type;
    e.access = entry.access;
    e.pdo_mapping = entry.pdo_mappable;
    const std::size_t n = node.read_value(entry, bytes);
    if (!co::access_readable(entry.access)) {
      // A write-only entry has no value to state; its limits still apply.
      if (entry.low != kMin) e.low_limit = entry.low;
      if (entry.high != kMax && entry.high < co::data_type_max(entry.type).value_or(kMax)) e.high_limit = entry.high;
    } else if (entry.type == DataType::visible_string) {
      e.default_value.assign(reinterpret_cast<const char*>(bytes.data()), n);
    } else {
      std::uint64_t raw = 0;
      for (std::size_t i = 0; i < n; ++i) raw |= std::uint64_t{bytes[i]} << (8U * i);
      char text[32];
      if (entry.node_relative) {
        std::snprintf(text, sizeof text, "$NODEID+0x%llX",
                      static_cast<unsigned long long>(raw - options.node));
      } else if (co::data_type_is_signed(entry.type)) {
        const std::uint64_t sign = std::uint64_t{1} << (8U * n - 1U);
        std::snprintf(text, sizeof text, "%lld", static_cast<long long>((raw ^ sign) - sign));
      } else {
        std::snprintf(text, sizeof text, "0x%llX", static_cast<unsigned long long>(raw));
      }
      e.default_value = text;
      if (entry.low != kMin && entry.low > co::data_type_min(entry.type).value_or(kMin)) e.low_limit = entry.low;
      if (entry.high != kMax && entry.high < co::data_type_max(entry.type).value_or(kMax)) e.high_limit = entry.high;
    }
    object.entries.push_back(std::move(e));
  }
  for (co::EdsObject& object : eds.objects) {
    object.sub_number = object.object_type == ObjectType::var ? 0 : static_cast<std::uint8_t>(object.entries.size());
  }
  return eds;
}

}  // namespace teleop::sim
