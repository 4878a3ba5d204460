#pragma once
// Every CANopen object the project uses, named once (issue 24, "one owner per object"): the
// indices, sub-indices, bits and values of CiA 301 and CiA 402 that the drivers, the config check,
// the emulator and the daemon read, write or check. Nothing else writes an object index as a
// literal: tests/layering/check_object_literals.py fails on one outside this file (SDO abort and
// EMCY codes stay in the codec's tables, codec.hpp).
#include <cstdint>

namespace teleop::drivers::canopen {

namespace object {
// --- CiA 301 communication profile area (0x1000-0x1FFF) ---
inline constexpr std::uint16_t device_type = 0x1000;       // low 16 bits: the device profile
inline constexpr std::uint16_t error_register = 0x1001;
inline constexpr std::uint16_t device_name = 0x1008;       // manufacturer device name
inline constexpr std::uint16_t hardware_version = 0x1009;  // manufacturer hardware version
inline constexpr std::uint16_t software_version = 0x100A;  // manufacturer software version
inline constexpr std::uint16_t consumer_heartbeat_time = 0x1016;
inline constexpr std::uint16_t producer_heartbeat_time = 0x1017;
inline constexpr std::uint16_t identity = 0x1018;  // subs 1-4: vendor, product, revision, serial
// PDO parameters: PDO n (1-based) is base + n - 1.
inline constexpr std::uint16_t rpdo_communication = 0x1400;
inline constexpr std::uint16_t rpdo_mapping = 0x1600;
inline constexpr std::uint16_t tpdo_communication = 0x1800;
inline constexpr std::uint16_t tpdo_mapping = 0x1A00;
inline constexpr std::uint16_t pdo_parameters_first = rpdo_communication;  // 0x1400-0x1BFF
inline constexpr std::uint16_t pdo_parameters_last = 0x1BFF;
inline constexpr std::uint16_t communication_area_first = device_type;  // the area's first index
inline constexpr std::uint16_t manufacturer_area_first = 0x2000;        // manufacturer-specific
[[nodiscard]] constexpr std::uint16_t rpdo_communication_of(unsigned n) noexcept {
  return static_cast<std::uint16_t>(rpdo_communication + n - 1);
}
[[nodiscard]] constexpr std::uint16_t rpdo_mapping_of(unsigned n) noexcept {
  return static_cast<std::uint16_t>(rpdo_mapping + n - 1);
}
[[nodiscard]] constexpr std::uint16_t tpdo_communication_of(unsigned n) noexcept {
  return static_cast<std::uint16_t>(tpdo_communication + n - 1);
}
[[nodiscard]] constexpr std::uint16_t tpdo_mapping_of(unsigned n) noexcept {
  return static_cast<std::uint16_t>(tpdo_mapping + n - 1);
}

// --- CiA 402 drive profile area (0x6000-0x6FFF) ---
inline constexpr std::uint16_t error_code = 0x603F;
inline constexpr std::uint16_t controlword = 0x6040;
inline constexpr std::uint16_t statusword = 0x6041;
inline constexpr std::uint16_t modes_of_operation = 0x6060;
inline constexpr std::uint16_t modes_of_operation_display = 0x6061;
inline constexpr std::uint16_t position_actual = 0x6064;
inline constexpr std::uint16_t velocity_actual = 0x606C;
inline constexpr std::uint16_t target_torque = 0x6071;
inline constexpr std::uint16_t max_torque = 0x6072;
inline constexpr std::uint16_t rated_torque = 0x6076;
inline constexpr std::uint16_t torque_actual = 0x6077;
inline constexpr std::uint16_t digital_inputs = 0x60FD;  // u32, a bit per input (CiA 402: 16..31 vendor's)
inline constexpr std::uint16_t supported_drive_modes = 0x6502;
}  // namespace object

// Sub-indices.
namespace sub {
inline constexpr std::uint8_t count = 0;          // highest sub-index / number of mapped objects
inline constexpr std::uint8_t pdo_cob_id = 1;     // PDO communication: COB-ID (bit 31: pdo_invalid)
inline constexpr std::uint8_t pdo_transmission_type = 2;
inline constexpr std::uint8_t pdo_event_timer = 5;  // for an RPDO: deadline monitoring (ms)
inline constexpr std::uint8_t consumer_heartbeat_1 = 1;
inline constexpr std::uint8_t identity_vendor = 1;  // 0x1018:1-4
inline constexpr std::uint8_t identity_product = 2;
inline constexpr std::uint8_t identity_revision = 3;
inline constexpr std::uint8_t identity_serial = 4;
}  // namespace sub

// Bits and values.
inline constexpr std::uint32_t pdo_invalid = 0x8000'0000U;  // bit 31 of a PDO COB-ID: PDO disabled
inline constexpr std::uint8_t transmission_synchronous = 1;  // a PDO's transmission type: every SYNC
inline constexpr std::uint32_t device_profile_mask = 0xFFFFU;  // 0x1000's low 16 bits
inline constexpr std::uint32_t cia402_profile = 0x0192;        // ... of a CiA 402 drive (402)
// The lowest EMCY error code of an error (0x00xx: error reset or no error).
inline constexpr std::uint16_t emcy_first_error_code = 0x1000;

}  // namespace teleop::drivers::canopen
