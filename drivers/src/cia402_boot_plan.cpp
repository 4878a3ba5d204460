// The CiA 402 start-up's SDO plan (boot_plan.hpp): the configuration's validation, the transfers it
// gives, and what each transfer's result means. Pure: no frames, no clock.
#include <cstdio>

#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/cia402/boot_plan.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers::cia402 {
namespace {

namespace sub = canopen::sub;

[[noreturn]] void invalid(const DriveConfig& config, const std::string& what) {
  throw Error(ErrorKind::parameter, "drive " + node_label(config) + ": " + what);
}

long long to_ms(std::int64_t ns) noexcept { return static_cast<long long>(ns / 1'000'000); }

std::uint32_t size_mask(std::uint8_t size) noexcept {
  return size >= 4 ? 0xFFFF'FFFFU : (std::uint32_t{1} << (8U * size)) - 1U;
}

void add_write(std::vector<SdoWrite>& writes, std::uint16_t index, std::uint8_t sub,
               std::uint32_t value, std::uint8_t size) {
  SdoWrite w;
  w.index = index;
  w.subindex = sub;
  w.value = value;
  w.size = size;
  writes.push_back(w);
}

// The client's own writes, in order; `sdo:` entries come after these.
void append_mapping_writes(std::vector<SdoWrite>& writes, std::uint16_t communication,
                           std::uint16_t mapping_object, const canopen::PdoMapping& mapping) {
  const std::uint32_t cob_id = mapping.cob_id;
  // CiA 301 order: disable the PDO, clear the mapping, map, set the count, type, re-enable.
  add_write(writes, communication, sub::pdo_cob_id, cob_id | canopen::pdo_invalid, 4);
  add_write(writes, mapping_object, sub::count, 0, 1);
  for (std::uint8_t i = 0; i < mapping.count; ++i) {
    const canopen::PdoEntry& entry = mapping.entries[i];
    const std::uint32_t value = (static_cast<std::uint32_t>(entry.index) << 16U) |
                                (static_cast<std::uint32_t>(entry.subindex) << 8U) | entry.bits;
    add_write(writes, mapping_object, static_cast<std::uint8_t>(i + 1), value, 4);
  }
  add_write(writes, mapping_object, sub::count, mapping.count, 1);
  add_write(writes, communication, sub::pdo_transmission_type, canopen::transmission_synchronous, 1);
  add_write(writes, communication, sub::pdo_cob_id, cob_id, 4);
}

void validate(const DriveConfig& config) {
  if (config.node < 1 || config.node > 127) invalid(config, "node id must be 1..127");
  if (config.boot_up_timeout_ns <= 0) invalid(config, "boot_up_timeout must be > 0");
  if (config.sdo_timeout_ns <= 0) invalid(config, "sdo_timeout must be > 0");
  if (config.state_timeout_ns <= 0) invalid(config, "state_timeout must be > 0");
  const std::int64_t producer_ns = std::int64_t{config.heartbeat_producer_ms} * 1'000'000;
  const std::int64_t heartbeat_timeout_ns = heartbeat_timeout_of(config);
  if (producer_ns > 0 && heartbeat_timeout_ns <= producer_ns) {
    invalid(config, "heartbeat_timeout (" + std::to_string(to_ms(heartbeat_timeout_ns)) +
                        " ms) must exceed the producer time (" +
                        std::to_string(config.heartbeat_producer_ms) + " ms)");
  }
  if (config.consumer_heartbeat_node > 127) invalid(config, "consumer_heartbeat_node must be 0..127");
  if (config.consumer_heartbeat_node != 0 && config.consumer_heartbeat_ms == 0) {
    invalid(config, "consumer_heartbeat_ms must be > 0 when consumer_heartbeat_node is set");
  }
}

}  // namespace

std::size_t BootPlan::write_count() const noexcept {
  std::size_t n = 0;
  for (const BootTransfer& t : transfers) n += t.kind == BootKind::write ? 1 : 0;
  return n;
}

BootPlan make_boot_plan(const DriveConfig& config) {
  validate(config);
  BootPlan plan;
  auto& boot = plan.transfers;
  if (config.check_device) {
    if (supported_mode_bit(config.mode_of_operation) < 0) {
      invalid(config, "mode_of_operation " + std::to_string(config.mode_of_operation) +
                          " has no bit in 0x6502 to check");
    }
    boot.push_back({BootKind::device_type, object::device_type, 0, 0, 0, -1});
    boot.push_back({BootKind::supported_modes, object::supported_drive_modes, 0, 0, 0, -1});
    for (std::uint8_t s = sub::identity_vendor; s <= sub::identity_serial; ++s) {
      boot.push_back({BootKind::identity, object::identity, s, 0, 0, -1});
    }
  } else if (config.identity.any()) {
    invalid(config, "an identity to check needs check_device");
  }
  std::vector<SdoWrite> writes;
  add_write(writes, object::modes_of_operation, 0, static_cast<std::uint8_t>(config.mode_of_operation), 1);
  add_write(writes, object::producer_heartbeat_time, 0, config.heartbeat_producer_ms, 2);
  if (config.consumer_heartbeat_node != 0) {
    add_write(writes, object::consumer_heartbeat_time, 1,
              (std::uint32_t{config.consumer_heartbeat_node} << 16U) | config.consumer_heartbeat_ms, 4);
  }
  if (config.write_pdo_mapping) {
    append_mapping_writes(writes, object::tpdo_communication_of(1), object::tpdo_mapping_of(1), default_tpdo1(config.node, config.cob_ids));
    if (config.tpdo2) {
      append_mapping_writes(writes, object::tpdo_communication_of(2), object::tpdo_mapping_of(2), default_tpdo2(config.node, config.cob_ids));
    } else {
      add_write(writes, object::tpdo_communication_of(2), sub::pdo_cob_id,
                default_tpdo2(config.node, config.cob_ids).cob_id | canopen::pdo_invalid, 4);
    }
    if (config.tpdo3) {
      append_mapping_writes(writes, object::tpdo_communication_of(3), object::tpdo_mapping_of(3), default_tpdo3(config.node, config.cob_ids));
    }
    append_mapping_writes(writes, object::rpdo_communication_of(1), object::rpdo_mapping_of(1), default_rpdo1(config.node, config.cob_ids));
  }
  if (config.rpdo_deadline_ms != 0) {
    // After the mapping (which disables and re-enables RPDO1): the event timer may be written
    // while the PDO is valid, and monitoring starts with the next RPDO1 the drive receives.
    add_write(writes, object::rpdo_communication_of(1), sub::pdo_event_timer, config.rpdo_deadline_ms, 2);
  }
  const std::size_t own_writes = writes.size();
  for (const SdoWrite& extra : config.extra_sdo_writes) {
    if (extra.size < 1 || extra.size > 4) {
      char object[32];
      std::snprintf(object, sizeof object, "0x%04X:%02X", unsigned{extra.index},
                    unsigned{extra.subindex});
      invalid(config, std::string("extra SDO write ") + object + ": size must be 1..4 bytes");
    }
    writes.push_back(extra);
  }
  if (writes.size() > kMaxSdoWrites) {
    invalid(config, std::to_string(writes.size()) + " SDO writes, at most " +
                        std::to_string(kMaxSdoWrites) + " fit");
  }
  for (std::size_t i = 0; i < writes.size(); ++i) {
    const SdoWrite& w = writes[i];
    const int entry = i < own_writes ? -1 : static_cast<int>(i - own_writes);
    boot.push_back({BootKind::write, w.index, w.subindex, w.value, w.size, entry});
    // A drive may accept a write and keep another value (clamped, or a read-only mirror):
    // every `sdo:` entry is read back.
    if (entry >= 0) boot.push_back({BootKind::read_back, w.index, w.subindex, w.value, w.size, entry});
  }
  return plan;
}

std::int64_t startup_budget_ns(const DriveConfig& config, const BootPlan& plan) noexcept {
  const auto sdo_transfers = static_cast<std::int64_t>(plan.size()) + 1;  // + the 0x603F read
  const std::int64_t state_steps = 1 + std::int64_t{config.fault_reset_attempts} + 3 + 1;  // + room
  return config.boot_up_timeout_ns + sdo_transfers * config.sdo_timeout_ns +
         state_steps * config.state_timeout_ns;
}

BootResult check_boot_result(const DriveConfig& config, const BootTransfer& t,
                             const canopen::SdoResult& r, DeviceIdentity& identity) noexcept {
  BootResult out;
  const auto failed = [&](FailureReason reason) {
    out.failure = reason;
    return out;
  };
  switch (t.kind) {
    case BootKind::device_type:
      // Mandatory in CiA 301: a node without it is no CANopen drive either.
      if (!r.ok()) return failed(FailureReason::not_a_drive);
      identity.device_type_read = true;
      identity.device_type = r.value;
      if ((r.value & canopen::device_profile_mask) != canopen::cia402_profile) return failed(FailureReason::not_a_drive);
      break;
    case BootKind::supported_modes:
      // Optional in CiA 402; without it the 0x6060 write is the only check (a warning).
      if (r.ok()) {
        identity.supported_modes_read = true;
        identity.supported_modes = r.value;
        const int bit = supported_mode_bit(config.mode_of_operation);
        if ((r.value & (1U << static_cast<unsigned>(bit))) == 0)
          return failed(FailureReason::mode_not_supported);
      }
      break;
    case BootKind::identity: {
      const auto field = static_cast<std::size_t>(t.subindex - 1);
      if (t.subindex == 1) identity.identity_read = r.ok();
      if (r.ok()) identity.fields[field] = r.value;
      const auto& expected = config.identity.fields[field];
      if (expected && identity.fields[field] != expected) {
        out.identity_field = static_cast<IdentityField>(field);
        return failed(FailureReason::identity_mismatch);
      }
      // Sub 1 (vendor) is mandatory: without it there is no 0x1018 to read further, but the
      // fields still expected are each a mismatch (expected, found none).
      if (t.subindex == 1 && !r.ok()) {
        for (std::size_t f = 1; f < kIdentityFields; ++f) {
          if (config.identity.fields[f]) {
            out.identity_field = static_cast<IdentityField>(f);
            return failed(FailureReason::identity_mismatch);
          }
        }
        out.skip = kIdentityFields - 1;
      }
      break;
    }
    case BootKind::write:
      if (!r.ok()) return failed(FailureReason::sdo_abort);
      // The node must heartbeat from now on.
      out.monitor_heartbeat = r.index == object::producer_heartbeat_time && config.heartbeat_producer_ms > 0;
      break;
    case BootKind::read_back:
      if (!r.ok()) return failed(FailureReason::sdo_abort);
      if ((r.value & size_mask(t.size)) != (t.value & size_mask(t.size)))
        return failed(FailureReason::readback_mismatch);
      break;
  }
  return out;
}

}  // namespace teleop::drivers::cia402
