// The CiA 402 drive client's failure and identity messages in words (failure.hpp): made from a
// Failure record or a DeviceIdentity and the DriveConfig alone, so that they are tested without
// frames and formatted on any thread.
#include <cstdio>

#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/cia402/boot_plan.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/drivers/cia402/failure.hpp"

namespace teleop::drivers::cia402 {
namespace {

using canopen::NmtState;


std::string_view nmt_state_name(NmtState state) noexcept {
  switch (state) {
    case NmtState::boot_up:
      return "boot-up";
    case NmtState::stopped:
      return "stopped";
    case NmtState::operational:
      return "operational";
    case NmtState::pre_operational:
      return "pre-operational";
  }
  return "unknown";
}

long long to_ms(std::int64_t ns) noexcept { return static_cast<long long>(ns / 1'000'000); }

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08X", v);
  return buf;
}

}  // namespace

// The modes 0x6502 lists, in words.
std::string supported_modes_text(std::uint32_t modes) {
  static constexpr std::array<std::string_view, 11> kNames{
      "profile position (pp)", "velocity (vl)", "profile velocity (pv)", "profile torque (tq)", "",
      "homing (hm)", "interpolated position (ip)", "cyclic synchronous position (csp)",
      "cyclic synchronous velocity (csv)", "cyclic synchronous torque (cst)",
      "cyclic synchronous torque with commutation angle (cstca)"};
  std::string text;
  for (std::size_t bit = 0; bit < kNames.size(); ++bit) {
    if ((modes & (1U << bit)) == 0 || kNames[bit].empty()) continue;
    if (!text.empty()) text += ", ";
    text += kNames[bit];
  }
  if ((modes & 0xFFFF'0000U) != 0) text += std::string(text.empty() ? "" : ", ") + "manufacturer-specific modes";
  return text.empty() ? "none" : text;
}

std::string node_label(const DriveConfig& config) {
  std::string label = "node " + std::to_string(config.node);
  if (!config.name.empty()) label += " (" + config.name + ")";
  return label;
}

std::string_view identity_field_name(IdentityField field) noexcept {
  switch (field) {
    case IdentityField::vendor:
      return "vendor";
    case IdentityField::product:
      return "product";
    case IdentityField::revision:
      return "revision";
    case IdentityField::serial:
      return "serial";
  }
  return "unknown";
}

std::string_view step_name(DriveStep step) noexcept {
  switch (step) {
    case DriveStep::idle:
      return "idle";
    case DriveStep::reset_communication:
      return "NMT reset communication";
    case DriveStep::configure:
      return "SDO configuration";
    case DriveStep::nmt_start:
      return "NMT start";
    case DriveStep::fault_reset:
      return "fault reset";
    case DriveStep::shutdown:
      return "shutdown";
    case DriveStep::switch_on:
      return "switch on";
    case DriveStep::enable_operation:
      return "enable operation";
    case DriveStep::operation_enabled:
      return "operation enabled";
    case DriveStep::disable_operation:
      return "disable operation";
    case DriveStep::stopped:
      return "stopped";
    case DriveStep::quick_stop:
      return "quick stop";
    case DriveStep::quick_stopped:
      return "quick stopped";
    case DriveStep::disabled:
      return "disabled";
    case DriveStep::failed:
      return "failed";
  }
  return "unknown step";
}

std::string identity_text(const DriveConfig& config, const DeviceIdentity& id) {
  std::string text = node_label(config) + ": ";
  if (!id.device_type_read) return text + "device not checked (check_device off)";
  text += "device type " + hex32(id.device_type) + " (CiA 402)";
  if (id.supported_modes_read) text += ", supported modes " + supported_modes_text(id.supported_modes);
  for (std::size_t i = 0; i < kIdentityFields; ++i) {
    if (id.fields[i]) text += ", " + std::string(identity_field_name(static_cast<IdentityField>(i))) + " " + hex32(*id.fields[i]);
  }
  if (!id.supported_modes_read) {
    text += "; warning: no supported drive modes object 0x6502, the mode is checked only by the 0x6060 write";
  }
  if (!id.identity_read) {
    text += "; warning: no identity object 0x1018, so vendor, product, revision and serial are unknown";
  }
  return text;
}

std::string failure_text(const DriveConfig& config, const Failure& f) {
  const std::string step = std::string(step_name(f.step));
  char buf[160];
  if (f.reason == FailureReason::not_a_drive) {
    // The device answers CANopen but is something else (an I/O module, a sensor, a gateway).
    std::string text = node_label(config) + " is not a CiA 402 drive: ";
    if (!f.sdo.ok()) return text + "no device type: " + canopen::describe(f.sdo, config.sdo_timeout_ns);
    std::snprintf(buf, sizeof buf, "device type 0x%08X (profile %u in its low 16 bits, a drive has 402)",
                  f.sdo.value, f.sdo.value & canopen::device_profile_mask);
    return text + buf;
  }
  std::string text = node_label(config) + ": ";
  // What the step waited for, for the timeouts' messages.
  const auto target_text = [&]() -> std::string {
    switch (f.step) {
      case DriveStep::shutdown:
        return f.sequence == DriveSequence::shutdown ? "ready to switch on or lower" : "ready to switch on";
      case DriveStep::switch_on:
      case DriveStep::disable_operation:
        return "switched on";
      case DriveStep::enable_operation:
        return "operation enabled";
      case DriveStep::quick_stop:
        return "quick stop active";
      case DriveStep::fault_reset:
        return "fault cleared";
      default:
        return "the target state";
    }
  };
  const auto no_target_text = [&] {
    std::snprintf(buf, sizeof buf, "no '%s' within %lld ms after controlword 0x%04X (%s): ",
                  target_text().c_str(), to_ms(config.state_timeout_ns), unsigned{f.controlword},
                  step.c_str());
    return std::string(buf);
  };
  // An `sdo:` entry's failure names where it was configured.
  if (f.sdo_entry >= 0 && static_cast<std::size_t>(f.sdo_entry) < config.extra_sdo_writes.size()) {
    const std::string& origin = config.extra_sdo_writes[static_cast<std::size_t>(f.sdo_entry)].origin;
    text += "sdo entry " + std::to_string(f.sdo_entry) + (origin.empty() ? "" : " at " + origin) + ": ";
  }
  const auto statusword_text = [&] {
    std::snprintf(buf, sizeof buf, "statusword 0x%04X (%s)", unsigned{f.statusword},
                  std::string(state_name(decode_statusword(f.statusword))).c_str());
    return std::string(buf);
  };
  switch (f.reason) {
    case FailureReason::none:
      text += "failed";
      break;
    case FailureReason::no_boot_up:
      text += "no boot-up within " + std::to_string(to_ms(config.boot_up_timeout_ns)) +
              " ms after NMT reset communication";
      break;
    case FailureReason::sdo_abort:
    case FailureReason::sdo_timeout:
      text += canopen::describe(f.sdo, config.sdo_timeout_ns);
      if (f.reason == FailureReason::sdo_abort && f.sdo.index == object::rpdo_communication_of(1) &&
          f.sdo.subindex == canopen::sub::pdo_event_timer) {
        // Without it a stall of teleopd leaves the last torque acting until the next RPDO.
        text += ": the drive lacks RPDO deadline monitoring (0x1400:05 event timer), needed to bound "
                "a stall of teleopd (safety.drive_deadline_ms); its communication-error reaction 0x6007 "
                "would be the fallback, which teleopd does not implement";
      }
      break;
    case FailureReason::no_feedback:
      std::snprintf(buf, sizeof buf, "no statusword (TPDO1 0x%03X) within %lld ms ",
                    unsigned{default_tpdo1(config.node, config.cob_ids).cob_id}, to_ms(config.state_timeout_ns));
      text += buf;
      if (f.step == DriveStep::nmt_start) {
        text += "after NMT start";
      } else {
        std::snprintf(buf, sizeof buf, "during %s (controlword 0x%04X)", step.c_str(),
                      unsigned{f.controlword});
        text += buf;
      }
      break;
    case FailureReason::state_timeout:
      text += no_target_text();  // before statusword_text(), which reuses buf
      text += statusword_text();
      break;
    case FailureReason::voltage_missing:
      text += no_target_text();
      text += statusword_text();
      text += " shows voltage disabled (bit 4 clear): STO (safe torque off) is active or the power "
              "stage has no supply; release STO and power the drive";
      break;
    case FailureReason::not_remote:
      text += "not under network control: ";
      text += statusword_text();
      text += " has the remote bit 9 clear during " + step +
              ", so the drive ignores teleopd's controlwords; switch it to bus (CANopen) control";
      break;
    case FailureReason::not_a_drive:
      break;  // formatted above
    case FailureReason::mode_not_supported: {
      const int bit = supported_mode_bit(config.mode_of_operation);
      const std::string mode = bit >= 0 ? supported_modes_text(1U << static_cast<unsigned>(bit)) : "the mode";
      std::snprintf(buf, sizeof buf, "does not support %s (mode %d): 0x6502 supported drive modes is 0x%08X: ",
                    mode.c_str(), int{config.mode_of_operation}, f.sdo.value);
      text += buf;
      text += supported_modes_text(f.sdo.value);
      break;
    }
    case FailureReason::identity_mismatch: {
      const auto sub = static_cast<unsigned>(f.identity_field) + 1;
      std::snprintf(buf, sizeof buf, "identity %s (0x1018:%02X): expected 0x%08X, found ",
                    std::string(identity_field_name(f.identity_field)).c_str(), sub, f.identity_expected);
      text += buf;
      if (f.identity_found) {
        text += hex32(*f.identity_found);
      } else {
        std::snprintf(buf, sizeof buf, "none (the drive has no 0x1018:%02X)", sub);
        text += buf;
      }
      break;
    }
    case FailureReason::readback_mismatch:
      std::snprintf(buf, sizeof buf, "SDO write 0x%04X:%02X = %u was accepted but reads back %u",
                    unsigned{f.sdo.index}, unsigned{f.sdo.subindex},
                    f.sdo_entry >= 0 && static_cast<std::size_t>(f.sdo_entry) < config.extra_sdo_writes.size()
                        ? config.extra_sdo_writes[static_cast<std::size_t>(f.sdo_entry)].value
                        : 0U,
                    f.sdo.value);
      text += buf;
      break;
    case FailureReason::drive_fault:
      std::snprintf(buf, sizeof buf, "fault during %s (statusword 0x%04X)", step.c_str(),
                    unsigned{f.statusword});
      text += buf;
      break;
    case FailureReason::fault_not_cleared:
      std::snprintf(buf, sizeof buf,
                    "fault reset did not clear the fault within %lld ms (statusword 0x%04X)",
                    to_ms(config.state_timeout_ns), unsigned{f.statusword});
      text += buf;
      break;
    case FailureReason::heartbeat_lost:
      text += "heartbeat lost during " + step + ": none within " +
              std::to_string(to_ms(heartbeat_timeout_of(config))) + " ms";
      if (f.last_nmt_state)
        text += " (last NMT state " + std::string(nmt_state_name(*f.last_nmt_state)) + ")";
      break;
    case FailureReason::unexpected_boot_up:
      text += "unexpected boot-up during " + step + ": the node reset";
      break;
    case FailureReason::unexpected_nmt_state:
      text += "heartbeat reports NMT state " +
              std::string(f.last_nmt_state ? nmt_state_name(*f.last_nmt_state) : "unknown") +
              " during " + step + ", expected operational";
      break;
    case FailureReason::unexpected_state:
      text += "left operation enabled: ";
      text += statusword_text();
      break;
  }
  if (f.error_code) {
    std::snprintf(buf, sizeof buf, "; error code (0x603F) 0x%04X ", unsigned{*f.error_code});
    text += buf + std::string(canopen::emcy_text(*f.error_code));
  }
  if (f.last_emcy && f.last_emcy->error_code != 0) {
    text += "; last " + canopen::describe(*f.last_emcy);
  }
  return text;
}


}  // namespace teleop::drivers::cia402
