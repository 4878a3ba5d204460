#pragma once
// What one CiA 402 drive client is configured with (DriveConfig) and what its start-up reads of the
// drive (DeviceIdentity): plain values, shared by the boot plan (boot_plan.hpp), the client
// (drive.hpp) and the failure messages (failure.hpp).
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/statusword.hpp"

namespace teleop::drivers::cia402 {

struct SdoWrite {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t value = 0;
  std::uint8_t size = 0;  // 1, 2 or 4 bytes
  // Where the entry was configured ("lab.yaml:31:9 (devices.master.axes[0].sdo[1])"), named by
  // every failure of it; empty for the client's own writes.
  std::string origin{};
  bool operator==(const SdoWrite&) const = default;
};

// CiA 301 0x1018 identity object, subs 1-4.
enum class IdentityField : std::uint8_t { vendor, product, revision, serial };
inline constexpr std::size_t kIdentityFields = 4;
[[nodiscard]] std::string_view identity_field_name(IdentityField field) noexcept;

// Identity values a lab expects of a drive (the axis's `identity:`); an empty field is not checked.
struct ExpectedIdentity {
  std::array<std::optional<std::uint32_t>, kIdentityFields> fields{};
  [[nodiscard]] bool any() const noexcept {
    for (const auto& f : fields) {
      if (f) return true;
    }
    return false;
  }
  bool operator==(const ExpectedIdentity&) const = default;
};

// What the start-up read from the drive before configuring it (check_device). Plain values: it
// is copied out of the cycle thread for the log and the calibration record.
struct DeviceIdentity {
  bool device_type_read = false;
  std::uint32_t device_type = 0;  // 0x1000; low 16 bits 0x0192 = CiA 402
  bool supported_modes_read = false;  // false: the drive has no 0x6502 (a warning)
  std::uint32_t supported_modes = 0;  // 0x6502; bit 9 = cyclic synchronous torque
  bool identity_read = false;         // false: the drive has no 0x1018 (a warning)
  std::array<std::optional<std::uint32_t>, kIdentityFields> fields{};  // subs 1-4 (2-4 optional)
  bool operator==(const DeviceIdentity&) const = default;
};

// The CANopen start-up timeouts' defaults, in ms: their one owner, for DriveConfig below and the
// config's `canopen` section (config::CanopenConfig) alike.
namespace timeout_default {
inline constexpr std::uint32_t boot_ms = 2000;   // NMT reset communication to the boot-up
inline constexpr std::uint32_t sdo_ms = 100;     // one SDO response
inline constexpr std::uint32_t state_ms = 500;   // one controlword step to its statusword
}  // namespace timeout_default

struct DriveConfig {
  canopen::NodeId node = 0;  // 1..127
  std::string name;          // e.g. "slave axis 0"; named in every message
  canopen::CobIds cob_ids{};
  std::int8_t mode_of_operation = kModeCyclicSynchronousTorque;
  std::uint16_t heartbeat_producer_ms = 100;    // written to 0x1017; 0 = no heartbeat monitoring
  std::int64_t heartbeat_timeout_ns = 0;        // 0 = 3 × heartbeat_producer_ms
  canopen::NodeId consumer_heartbeat_node = 0;  // 0x1016:01: the master's heartbeat node; 0 = skip
  std::uint16_t consumer_heartbeat_ms = 0;
  bool write_pdo_mapping = false;  // write the default TPDO1/TPDO2/RPDO1 mapping (type 1, sync)
  // TPDO2 (velocity and torque actual) wanted. With write_pdo_mapping and false, the mapping step
  // disables it instead (0x1801:01 bit 31, the COB-ID's valid bit): a frame nobody reads is off the bus.
  bool tpdo2 = true;
  // TPDO3 (0x60FD digital inputs) wanted: the drive carries a configured input (station.inputs).
  // With write_pdo_mapping the mapping step writes it; false leaves TPDO3 as the drive has it.
  bool tpdo3 = false;
  // RPDO1's event timer, 0x1400:05 (UNSIGNED16 ms). CiA 301: for an RPDO it is deadline
  // monitoring, so a drive that gets no RPDO1 for this long stops producing torque by itself
  // (a stall of the master is bounded in the drive). 0 = not written. A drive that aborts the
  // write lacks it, and the start-up fails: the fallback, the communication-error reaction 0x6007
  // (abort connection option code), is not implemented.
  std::uint16_t rpdo_deadline_ms = 0;
  std::vector<SdoWrite> extra_sdo_writes;  // vendor settings (`sdo:`), written last, each read back
  // Before any write: read 0x1000 (refuse a device that is not CiA 402), 0x6502 (refuse one
  // without mode_of_operation; absent: a warning) and 0x1018 (checked against `identity`;
  // absent: a warning). Off by default for hand-fed tests; teleopd always turns it on.
  bool check_device = false;
  ExpectedIdentity identity;
  std::int64_t boot_up_timeout_ns = std::int64_t{timeout_default::boot_ms} * 1'000'000;
  std::int64_t sdo_timeout_ns = std::int64_t{timeout_default::sdo_ms} * 1'000'000;
  std::int64_t state_timeout_ns = std::int64_t{timeout_default::state_ms} * 1'000'000;  // per controlword step
  std::uint32_t fault_reset_attempts = 1;       // during start-up, when the drive starts in fault
};

// The heartbeat timeout a configuration gives: its own, or three producer periods.
[[nodiscard]] inline std::int64_t heartbeat_timeout_of(const DriveConfig& config) noexcept {
  const std::int64_t producer_ns = static_cast<std::int64_t>(config.heartbeat_producer_ms) * 1'000'000;
  return config.heartbeat_timeout_ns > 0 ? config.heartbeat_timeout_ns : 3 * producer_ns;
}

// "node 3 (slave axis 0)", or "node 3" without a name: how every message names the drive.
[[nodiscard]] std::string node_label(const DriveConfig& config);

}  // namespace teleop::drivers::cia402
