#pragma once
// Where a CiA 402 drive client is (DriveStep, DriveSequence), why it failed (FailureReason,
// Failure), and the failure messages in words (drivers/src/cia402_failure_text.cpp): the text is
// made from a Failure record and the DriveConfig alone, so it is tested without frames.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/cia402/drive_config.hpp"

namespace teleop::drivers::cia402 {

enum class DriveStep : std::uint8_t {
  idle,                 // nothing started
  reset_communication,  // NMT reset communication sent, waiting for the boot-up
  configure,            // SDO writes
  nmt_start,            // NMT start sent, waiting for the first statusword (TPDO1)
  fault_reset,          // controlword 0x00, then 0x80, until the fault clears
  shutdown,             // 0x06, waiting for ready to switch on
  switch_on,            // 0x07, waiting for switched on
  enable_operation,     // 0x0F, waiting for operation enabled
  operation_enabled,    // resting: the caller's cycle owns RPDO1
  disable_operation,    // 0x07, waiting for switched on (way back; then shutdown, then NMT stop)
  stopped,              // resting: drive ready to switch on or lower, NMT stop sent
  quick_stop,           // 0x02, waiting for quick stop active or switch on disabled
  quick_stopped,        // resting
  disabled,             // resting: NMT operational, drive switch on disabled (after fault reset)
  failed,               // resting: see failure()
};

enum class DriveSequence : std::uint8_t {
  none,
  startup,
  enable,
  shutdown,
  quick_stop,
  fault_reset
};

enum class FailureReason : std::uint8_t {
  none,
  no_boot_up,            // no boot-up heartbeat within boot_up_timeout_ns
  sdo_abort,             // the drive refused an SDO write
  sdo_timeout,           // no SDO response within sdo_timeout_ns
  no_feedback,           // no statusword (TPDO1) within state_timeout_ns
  state_timeout,         // statusword did not reach the step's target within state_timeout_ns
  drive_fault,           // statusword reports fault / fault reaction active
  fault_not_cleared,     // fault reset did not clear the fault
  heartbeat_lost,        // no heartbeat within the heartbeat timeout
  unexpected_boot_up,    // the node rebooted in the middle of a sequence
  unexpected_nmt_state,  // heartbeat reports stopped / pre-operational after NMT start
  unexpected_state,      // the drive left operation enabled on its own (not a fault)
  not_a_drive,           // 0x1000 unreadable or not CiA 402 (failure.sdo holds the read)
  mode_not_supported,    // 0x6502 lacks the configured mode (failure.sdo.value: the modes)
  identity_mismatch,     // 0x1018 differs from the configured identity (identity_* below)
  readback_mismatch,     // an `sdo:` entry read back a different value (failure.sdo: the read)
  not_remote,            // statusword bit 9 (remote) clear: the drive ignores the bus
  voltage_missing,       // statusword bit 4 (voltage enabled) clear: STO low or no power stage
};

struct Failure {
  DriveStep step = DriveStep::idle;
  FailureReason reason = FailureReason::none;
  DriveSequence sequence = DriveSequence::none;
  canopen::SdoResult sdo{};      // sdo_abort / sdo_timeout
  std::uint16_t statusword = 0;  // last statusword (valid when have_statusword)
  bool have_statusword = false;
  std::uint16_t controlword = 0;  // last controlword sent
  std::int64_t waited_ns = 0;     // how long the step waited
  std::optional<canopen::Emcy> last_emcy;
  std::optional<canopen::NmtState> last_nmt_state;
  int sdo_entry = -1;  // the failing entry of DriveConfig::extra_sdo_writes, -1 = none
  std::optional<std::uint16_t> error_code;  // 0x603F, read after a fault at start-up
  IdentityField identity_field = IdentityField::vendor;  // identity_mismatch
  std::uint32_t identity_expected = 0;
  std::optional<std::uint32_t> identity_found;  // nullopt: the drive does not have it
};

[[nodiscard]] std::string_view step_name(DriveStep step) noexcept;

// "node 3 (slave axis 0): SDO write 0x6060:00 = 10 refused: abort 0x06090030 value range of
// parameter exceeded". Allocates: not for the cycle.
[[nodiscard]] std::string failure_text(const DriveConfig& config, const Failure& failure);
// "node 1 (master axis 0): device type 0x00020192 (CiA 402), supported modes cyclic synchronous
// torque (cst), vendor 0x000000FB, product ..., revision ..., serial ..." plus "; warning: ..."
// for each of 0x6502 and 0x1018 the drive lacks.
[[nodiscard]] std::string identity_text(const DriveConfig& config, const DeviceIdentity& identity);
// The modes a 0x6502 value lists, in words ("cyclic synchronous torque (cst), ..."; "none").
[[nodiscard]] std::string supported_modes_text(std::uint32_t modes);

}  // namespace teleop::drivers::cia402
