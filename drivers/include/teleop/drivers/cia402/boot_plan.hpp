#pragma once
// The start-up's SDO plan of one CiA 402 drive, as data: which objects the configuration step
// reads (the device check: 0x1000, 0x6502, 0x1018:1-4), writes (mode, heartbeats, the optional
// PDO mapping, the RPDO1 deadline, the axis's `sdo:` entries) and reads back, in order, built from
// the DriveConfig alone by make_boot_plan(); and what each transfer's result means
// (check_boot_result()). Pure: no frames, no clock. The client (drive.hpp) walks the plan.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/cia402/drive_config.hpp"
#include "teleop/drivers/cia402/failure.hpp"

namespace teleop::drivers::cia402 {

// At most this many writes (the client's own and the `sdo:` entries) in one start-up.
inline constexpr std::size_t kMaxSdoWrites = 40;
// Reads before the writes (0x1000, 0x6502, 0x1018:1-4) and a read-back per `sdo:` entry.
inline constexpr std::size_t kMaxBootTransfers = 2 * kMaxSdoWrites + 6;

// One SDO transfer of the configuration step: a check read, a write, or a write's read-back.
enum class BootKind : std::uint8_t { device_type, supported_modes, identity, write, read_back };

struct BootTransfer {
  BootKind kind = BootKind::write;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t value = 0;  // write, read_back: the value written (and expected back)
  std::uint8_t size = 0;    // write, read_back: 1, 2 or 4 bytes
  int entry = -1;           // index into DriveConfig::extra_sdo_writes, -1 = the client's own
  bool operator==(const BootTransfer&) const = default;
};

struct BootPlan {
  std::vector<BootTransfer> transfers;  // in order; at most kMaxBootTransfers
  [[nodiscard]] std::size_t size() const noexcept { return transfers.size(); }
  // How many of the transfers are SDO writes (reads and read-backs excluded).
  [[nodiscard]] std::size_t write_count() const noexcept;
  bool operator==(const BootPlan&) const = default;
};

// Validates the configuration (throws a parameter Error naming the node and the field, as the
// client's constructor does) and returns its plan.
[[nodiscard]] BootPlan make_boot_plan(const DriveConfig& config);

// The longest a start-up of `config` (with its `plan`) may take before the client itself has
// succeeded or failed, derived from the plan: the boot-up (boot_up_timeout), each SDO transfer of
// the plan and the 0x603F read after a fault (sdo_timeout each), each step that waits for a
// statusword (NMT start, each fault reset attempt, shutdown, switch on, enable operation:
// state_timeout each), and one state timeout more of room for the periods between the steps.
// teleopd's start-up deadline (the longest of its drives': they start in parallel).
[[nodiscard]] std::int64_t startup_budget_ns(const DriveConfig& config, const BootPlan& plan) noexcept;

// 0x6502's bit of a mode of operation (CiA 402: bit n-1 for modes 1..11); -1: no bit.
[[nodiscard]] constexpr int supported_mode_bit(std::int8_t mode) noexcept {
  return mode >= 1 && mode <= 11 ? mode - 1 : -1;
}

// What one finished transfer of the plan means for the start-up.
struct BootResult {
  FailureReason failure = FailureReason::none;           // none: go on with the next transfer
  IdentityField identity_field = IdentityField::vendor;  // failure == identity_mismatch
  std::size_t skip = 0;            // transfers after this one to skip (the rest of 0x1018)
  bool monitor_heartbeat = false;  // the producer time is written: the node heartbeats from now
};

// Checks the result of `transfer` (the plan's, for `config`) and records what a check read found
// in `identity`.
[[nodiscard]] BootResult check_boot_result(const DriveConfig& config, const BootTransfer& transfer,
                                           const canopen::SdoResult& result,
                                           DeviceIdentity& identity) noexcept;

}  // namespace teleop::drivers::cia402
