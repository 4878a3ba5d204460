// The CiA 402 client's pure parts, without frames: the boot plan (make_boot_plan,
// check_boot_result), CiA 402's transition table (transitions.hpp) and a failure message made from
// a Failure record alone (failure_text).
#include <gtest/gtest.h>

#include <string>

#include "teleop/drivers/cia402/boot_plan.hpp"
#include "teleop/drivers/cia402/failure.hpp"
#include "teleop/drivers/cia402/transitions.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers::cia402 {
namespace {

constexpr std::int64_t kMs = 1'000'000;

DriveConfig config_for(canopen::NodeId node) {
  DriveConfig config;
  config.node = node;
  config.name = "slave axis 0";
  config.heartbeat_producer_ms = 100;
  return config;
}

BootTransfer write(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size,
                   int entry = -1) {
  return {BootKind::write, index, sub, value, size, entry};
}

canopen::SdoResult done(std::uint16_t index, std::uint8_t sub, std::uint32_t value) {
  canopen::SdoResult r;
  r.status = canopen::SdoStatus::done;
  r.index = index;
  r.subindex = sub;
  r.value = value;
  return r;
}

canopen::SdoResult aborted(std::uint16_t index, std::uint8_t sub) {
  canopen::SdoResult r;
  r.status = canopen::SdoStatus::aborted;
  r.index = index;
  r.subindex = sub;
  r.abort_code = canopen::sdo_abort::no_object;
  return r;
}

// ---- the boot plan -----------------------------------------------------------------------------

TEST(BootPlan, TheMinimalPlanWritesTheModeAndTheHeartbeat) {
  const BootPlan plan = make_boot_plan(config_for(3));
  const std::vector<BootTransfer> expected{write(0x6060, 0, 10, 1), write(0x1017, 0, 100, 2)};
  EXPECT_EQ(plan.transfers, expected);
  EXPECT_EQ(plan.write_count(), 2U);
}

TEST(BootPlan, TheDeviceCheckReadsBeforeAnyWrite) {
  DriveConfig config = config_for(3);
  config.check_device = true;
  const BootPlan plan = make_boot_plan(config);
  ASSERT_EQ(plan.size(), 8U);
  EXPECT_EQ(plan.transfers[0], (BootTransfer{BootKind::device_type, 0x1000, 0, 0, 0, -1}));
  EXPECT_EQ(plan.transfers[1], (BootTransfer{BootKind::supported_modes, 0x6502, 0, 0, 0, -1}));
  for (std::uint8_t sub = 1; sub <= 4; ++sub) {
    EXPECT_EQ(plan.transfers[1 + sub], (BootTransfer{BootKind::identity, 0x1018, sub, 0, 0, -1}));
  }
  EXPECT_EQ(plan.transfers[6].kind, BootKind::write);
  EXPECT_EQ(plan.write_count(), 2U);
}

TEST(BootPlan, ConsumerHeartbeatMappingDeadlineAndEntriesInOrder) {
  DriveConfig config = config_for(5);
  config.consumer_heartbeat_node = 9;
  config.consumer_heartbeat_ms = 250;
  config.write_pdo_mapping = true;
  config.rpdo_deadline_ms = 3;
  config.extra_sdo_writes.push_back({0x2000, 1, 7, 2, "lab.yaml:1:1"});
  const BootPlan plan = make_boot_plan(config);
  const auto& t = plan.transfers;
  // mode, producer, consumer, 3 × (disable, clear, entries, count, type, enable), deadline, entry
  // + its read-back.
  ASSERT_EQ(t.size(), 3U + 7U + 7U + 7U + 1U + 2U);
  EXPECT_EQ(t[2], write(0x1016, 1, (9U << 16U) | 250U, 4));
  // TPDO1: disabled (bit 31), mapping cleared, statusword and position actual, count, type 1, valid.
  EXPECT_EQ(t[3], write(0x1800, 1, 0x80000000U | (0x180U + 5U), 4));
  EXPECT_EQ(t[4], write(0x1A00, 0, 0, 1));
  EXPECT_EQ(t[5], write(0x1A00, 1, 0x60410010U, 4));
  EXPECT_EQ(t[6], write(0x1A00, 2, 0x60640020U, 4));
  EXPECT_EQ(t[7], write(0x1A00, 0, 2, 1));
  EXPECT_EQ(t[8], write(0x1800, 2, 1, 1));
  EXPECT_EQ(t[9], write(0x1800, 1, 0x180U + 5U, 4));
  EXPECT_EQ(t[10].index, 0x1801);
  EXPECT_EQ(t[17], write(0x1400, 1, 0x80000000U | (0x200U + 5U), 4));
  EXPECT_EQ(t[23], write(0x1400, 1, 0x200U + 5U, 4));
  // The deadline after the mapping that re-enables RPDO1.
  EXPECT_EQ(t[24], write(0x1400, 5, 3, 2));
  EXPECT_EQ(t[25], write(0x2000, 1, 7, 2, 0));
  EXPECT_EQ(t[26], (BootTransfer{BootKind::read_back, 0x2000, 1, 7, 2, 0}));
  EXPECT_EQ(plan.write_count(), 26U);
}

TEST(BootPlan, RefusesWhatDoesNotFit) {
  const auto message = [](const DriveConfig& config) {
    try {
      (void)make_boot_plan(config);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  DriveConfig config = config_for(3);
  config.extra_sdo_writes.push_back({0x2000, 1, 7, 5});
  EXPECT_EQ(message(config), "drive node 3 (slave axis 0): extra SDO write 0x2000:01: size must be 1..4 bytes");
  config = config_for(3);
  config.extra_sdo_writes.assign(kMaxSdoWrites - 1, SdoWrite{0x2000, 1, 7, 1});
  EXPECT_EQ(message(config), "drive node 3 (slave axis 0): 41 SDO writes, at most 40 fit");
  config = config_for(3);
  config.identity.fields[0] = 0xFB;
  EXPECT_EQ(message(config), "drive node 3 (slave axis 0): an identity to check needs check_device");
  config = config_for(3);
  config.check_device = true;
  config.mode_of_operation = 0;
  EXPECT_EQ(message(config), "drive node 3 (slave axis 0): mode_of_operation 0 has no bit in 0x6502 to check");
  config = config_for(0);
  EXPECT_EQ(message(config), "drive node 0 (slave axis 0): node id must be 1..127");
  config = config_for(3);
  config.heartbeat_timeout_ns = 100 * kMs;
  EXPECT_EQ(message(config),
            "drive node 3 (slave axis 0): heartbeat_timeout (100 ms) must exceed the producer time (100 ms)");
}

TEST(BootPlan, CheckOfEachResult) {
  DriveConfig config = config_for(3);
  config.check_device = true;
  const BootPlan plan = make_boot_plan(config);
  DeviceIdentity id;
  // 0x1000: a CiA 402 profile in the low 16 bits, else not a drive.
  EXPECT_EQ(check_boot_result(config, plan.transfers[0], done(0x1000, 0, 0x00020192), id).failure,
            FailureReason::none);
  EXPECT_TRUE(id.device_type_read);
  EXPECT_EQ(id.device_type, 0x00020192U);
  DeviceIdentity other;
  EXPECT_EQ(check_boot_result(config, plan.transfers[0], done(0x1000, 0, 0x00000191), other).failure,
            FailureReason::not_a_drive);
  EXPECT_EQ(check_boot_result(config, plan.transfers[0], aborted(0x1000, 0), other).failure,
            FailureReason::not_a_drive);
  // 0x6502: CST is bit 9; absent is a warning, not a failure.
  EXPECT_EQ(check_boot_result(config, plan.transfers[1], done(0x6502, 0, 1U << 7U), id).failure,
            FailureReason::mode_not_supported);
  DeviceIdentity no_modes;
  EXPECT_EQ(check_boot_result(config, plan.transfers[1], aborted(0x6502, 0), no_modes).failure,
            FailureReason::none);
  EXPECT_FALSE(no_modes.supported_modes_read);
  // 0x1018 absent: the other three subs are skipped, unless one is expected.
  const BootResult skipped = check_boot_result(config, plan.transfers[2], aborted(0x1018, 1), id);
  EXPECT_EQ(skipped.failure, FailureReason::none);
  EXPECT_EQ(skipped.skip, 3U);
  EXPECT_FALSE(id.identity_read);
  config.identity.fields[2] = 0x0102;
  const BootResult expected = check_boot_result(config, plan.transfers[2], aborted(0x1018, 1), id);
  EXPECT_EQ(expected.failure, FailureReason::identity_mismatch);
  EXPECT_EQ(expected.identity_field, IdentityField::revision);
  const BootResult differs = check_boot_result(config, plan.transfers[4], done(0x1018, 3, 0x0103), id);
  EXPECT_EQ(differs.failure, FailureReason::identity_mismatch);
  EXPECT_EQ(differs.identity_field, IdentityField::revision);
  // The producer time written: the heartbeat is monitored from now on.
  const BootTransfer producer = plan.transfers[7];
  ASSERT_EQ(producer.index, 0x1017);
  EXPECT_TRUE(check_boot_result(config, producer, done(0x1017, 0, 100), id).monitor_heartbeat);
  EXPECT_FALSE(check_boot_result(config, plan.transfers[6], done(0x6060, 0, 10), id).monitor_heartbeat);
  EXPECT_EQ(check_boot_result(config, producer, aborted(0x1017, 0), id).failure, FailureReason::sdo_abort);
  // A read-back compares the written size's bytes only.
  const BootTransfer read_back{BootKind::read_back, 0x2000, 1, 0x07, 1, 0};
  EXPECT_EQ(check_boot_result(config, read_back, done(0x2000, 1, 0xFF07), id).failure, FailureReason::none);
  EXPECT_EQ(check_boot_result(config, read_back, done(0x2000, 1, 0x08), id).failure,
            FailureReason::readback_mismatch);
}

TEST(BootPlan, TheStartUpBudgetIsDerivedFromThePlan) {
  DriveConfig config = config_for(3);
  config.boot_up_timeout_ns = 2000 * kMs;
  config.sdo_timeout_ns = 100 * kMs;
  config.state_timeout_ns = 500 * kMs;
  const BootPlan small = make_boot_plan(config);
  // boot + (2 writes + the 0x603F read) SDO + (NMT start, 1 fault reset, 3 power-up steps, room).
  EXPECT_EQ(startup_budget_ns(config, small), (2000 + 3 * 100 + 6 * 500) * kMs);
  config.check_device = true;
  config.write_pdo_mapping = true;
  const BootPlan large = make_boot_plan(config);
  EXPECT_EQ(startup_budget_ns(config, large) - startup_budget_ns(config, small),
            static_cast<std::int64_t>(large.size() - small.size()) * 100 * kMs);
  DriveConfig retries = config;
  retries.fault_reset_attempts = 3;
  EXPECT_EQ(startup_budget_ns(retries, large) - startup_budget_ns(config, large), 2 * 500 * kMs);
}

TEST(TimeoutDefaults, OneOwner) {
  const DriveConfig config;
  EXPECT_EQ(config.boot_up_timeout_ns, std::int64_t{timeout_default::boot_ms} * kMs);
  EXPECT_EQ(config.sdo_timeout_ns, std::int64_t{timeout_default::sdo_ms} * kMs);
  EXPECT_EQ(config.state_timeout_ns, std::int64_t{timeout_default::state_ms} * kMs);
}

// ---- the transition table ----------------------------------------------------------------------

TEST(TransitionTable, KeyedByNumber) {
  for (std::size_t i = 0; i < kTransitions.size(); ++i) {
    EXPECT_EQ(kTransitions[i].number, i);
    EXPECT_EQ(&transition(static_cast<std::uint8_t>(i)), &kTransitions[i]);
  }
  static_assert(transition(4).from == DriveState::switched_on);
  static_assert(transition(4).to == DriveState::operation_enabled);
  static_assert(transition(12).controlword == controlword::disable_voltage);
}

TEST(TransitionTable, EachCommandIsTheControlwordOfItsTransition) {
  for (const Transition& t : kTransitions) {
    if (t.trigger != TransitionTrigger::command) continue;
    EXPECT_NE(t.commands & command_bit(decode_controlword(t.controlword)), 0) << int{t.number};
    // Its states are ones the statusword can report.
    EXPECT_EQ(decode_statusword(encode_statusword(t.from)), t.from) << int{t.number};
    EXPECT_EQ(decode_statusword(encode_statusword(t.to)), t.to) << int{t.number};
  }
}

TEST(TransitionTable, AtMostOneCommandedTransitionPerStateAndCommand) {
  const std::array<std::uint16_t, 5> words{controlword::disable_voltage, controlword::quick_stop,
                                           controlword::shutdown, controlword::switch_on,
                                           controlword::enable_operation};
  for (const StatusPattern& p : kStatusPatterns) {
    for (const std::uint16_t cw : words) {
      int matches = 0;
      for (const Transition& t : kTransitions) {
        matches += t.trigger == TransitionTrigger::command && t.from == p.state &&
                   (t.commands & command_bit(decode_controlword(cw))) != 0;
      }
      EXPECT_LE(matches, 1) << state_name(p.state) << " " << cw;
    }
  }
}

TEST(TransitionTable, CommandedTransitions) {
  const auto number = [](DriveState from, std::uint16_t previous, std::uint16_t cw) {
    const auto t = commanded_transition(from, previous, cw);
    return t ? int{t->number} : -1;
  };
  EXPECT_EQ(number(DriveState::switch_on_disabled, 0, controlword::shutdown), 2);
  EXPECT_EQ(number(DriveState::ready_to_switch_on, 0, controlword::switch_on), 3);
  EXPECT_EQ(number(DriveState::ready_to_switch_on, 0, controlword::enable_operation), 3);
  EXPECT_EQ(number(DriveState::switched_on, 0, controlword::enable_operation), 4);
  EXPECT_EQ(number(DriveState::operation_enabled, 0, controlword::disable_operation), 5);
  EXPECT_EQ(number(DriveState::switched_on, 0, controlword::shutdown), 6);
  EXPECT_EQ(number(DriveState::ready_to_switch_on, 0, controlword::quick_stop), 7);
  EXPECT_EQ(number(DriveState::operation_enabled, 0, controlword::shutdown), 8);
  EXPECT_EQ(number(DriveState::operation_enabled, 0, controlword::disable_voltage), 9);
  EXPECT_EQ(number(DriveState::switched_on, 0, controlword::quick_stop), 10);
  EXPECT_EQ(number(DriveState::operation_enabled, 0, controlword::quick_stop), 11);
  EXPECT_EQ(number(DriveState::quick_stop_active, 0, controlword::disable_voltage), 12);
  EXPECT_EQ(number(DriveState::quick_stop_active, 0, controlword::enable_operation), 16);
  EXPECT_EQ(number(DriveState::quick_stop_active, 0, controlword::shutdown), -1);
  EXPECT_EQ(number(DriveState::switch_on_disabled, 0, controlword::enable_operation), -1);
  // Fault reset: the rising edge of bit 7 only, and only in fault.
  EXPECT_EQ(number(DriveState::fault, controlword::disable_voltage, controlword::fault_reset), 15);
  EXPECT_EQ(number(DriveState::fault, controlword::fault_reset, controlword::fault_reset), -1);
  EXPECT_EQ(number(DriveState::fault, 0, controlword::shutdown), -1);
}

// ---- a failure message from the record alone ---------------------------------------------------

TEST(FailureText, MadeFromTheRecordAndTheConfig) {
  DriveConfig config = config_for(3);
  config.state_timeout_ns = 250 * kMs;
  Failure f;
  f.step = DriveStep::switch_on;
  f.reason = FailureReason::state_timeout;
  f.sequence = DriveSequence::startup;
  f.controlword = controlword::switch_on;
  f.statusword = encode_statusword(DriveState::ready_to_switch_on, statusword_bit::remote);
  f.have_statusword = true;
  EXPECT_EQ(failure_text(config, f),
            "node 3 (slave axis 0): no 'switched on' within 250 ms after controlword 0x0007 (switch on): "
            "statusword 0x0221 (ready to switch on)");
  EXPECT_EQ(step_name(DriveStep::configure), "SDO configuration");
  EXPECT_EQ(supported_modes_text(1U << 9U), "cyclic synchronous torque (cst)");
}

}  // namespace
}  // namespace teleop::drivers::cia402
