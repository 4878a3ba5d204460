// The drive client against real drives' conformance gaps and quirks (issue 12): what it talks to
// is checked at boot (0x1000, 0x6502, 0x1018), `sdo:` entries are written and read back, and the
// quirks are tolerated or refused with a message that names the cause. The drive is the emulator's
// (sim::DriveNode over a MemoryBus, cia402_bench.hpp), its quirks those of sim/drive_quirks.hpp.
#include <gtest/gtest.h>

#include <string>

#include "cia402_bench.hpp"
#include "teleop/drivers/cia402/drive.hpp"

namespace teleop::drivers::cia402 {
namespace {

using testing::Bench;
using testing::kBenchMs;

DriveConfig checked_config(canopen::NodeId node = 1, std::string name = "master axis 0") {
  DriveConfig c;
  c.node = node;
  c.name = std::move(name);
  c.heartbeat_producer_ms = 100;
  c.heartbeat_timeout_ns = 300 * kBenchMs;
  c.check_device = true;
  return c;
}

// A conforming CiA 402 drive: a servo drive (0x1000 0x00020192) with CST in 0x6502 and this
// identity (the emulator's defaults but for the identity).
sim::DriveNodeOptions drive_options(sim::DriveQuirks quirks = {}) {
  sim::DriveNodeOptions o;
  o.identity = {0x0000'00FB, 0x6305'0000, 0x0170'0000, 0x0012'3456};
  o.quirks = quirks;
  return o;
}

bool wrote(const testing::DriveLog& d, std::uint16_t index) {
  for (const auto& w : d.sdo_writes) {
    if (w.index == index) return true;
  }
  return false;
}

// ---- what it talks to ----------------------------------------------------------------------------

TEST(Cia402Conformance, ChecksAndIdentityOfAConformingDrive) {
  Bench bench;
  DriveClient& client = bench.add(checked_config(), drive_options());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  const DeviceIdentity& id = client.identity();
  EXPECT_TRUE(id.identity_read);
  EXPECT_EQ(id.fields[0], 0xFBU);
  EXPECT_EQ(id.fields[3], 0x123456U);
  EXPECT_EQ(DriveClient::describe_identity(client.config(), id),
            "node 1 (master axis 0): device type 0x00020192 (CiA 402), supported modes cyclic synchronous torque "
            "(cst), vendor 0x000000FB, product 0x63050000, revision 0x01700000, serial 0x00123456");
}

TEST(Cia402Conformance, RefusesADeviceThatIsNotADriveByNameAndValue) {
  Bench bench;
  sim::DriveNodeOptions not_a_drive = drive_options();
  not_a_drive.device_type = 0x0000'0000;  // e.g. a CiA 401 I/O module says 0x0191
  DriveClient& client = bench.add(checked_config(), not_a_drive);
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_TRUE(client.failed());
  EXPECT_EQ(client.failure().reason, FailureReason::not_a_drive);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0) is not a CiA 402 drive: device type 0x00000000 (profile 0 in its low 16 "
            "bits, a drive has 402)");
  EXPECT_TRUE(bench.log().sdo_writes.empty()) << "refused before any write (no 0x6060 abort first)";
}

TEST(Cia402Conformance, RefusesADeviceWithoutDeviceType) {
  Bench bench;
  DriveClient& client = bench.add(checked_config(), drive_options());
  bench.drive().faults().missing_objects = {0x1000};
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0) is not a CiA 402 drive: no device type: SDO read 0x1000:00 refused: abort "
            "0x06020000 object does not exist in the object dictionary");
}

TEST(Cia402Conformance, RefusesADriveWithoutCstListingItsModes) {
  Bench bench;
  DriveClient& client = bench.add(checked_config(), drive_options({.no_cst = true}));  // csp, csv
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::mode_not_supported);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): does not support cyclic synchronous torque (cst) (mode 10): 0x6502 supported "
            "drive modes is 0x00000180: cyclic synchronous position (csp), cyclic synchronous velocity (csv)");
  EXPECT_FALSE(wrote(bench.log(), 0x6060));
}

TEST(Cia402Conformance, DriveWithoutSupportedModesOrIdentityStartsWithWarnings) {
  Bench bench;
  DriveClient& client = bench.add(checked_config(), drive_options());
  bench.drive().faults().missing_objects = {0x6502, 0x1018};
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_FALSE(client.identity().identity_read);
  EXPECT_EQ(DriveClient::describe_identity(client.config(), client.identity()),
            "node 1 (master axis 0): device type 0x00020192 (CiA 402); warning: no supported drive modes object "
            "0x6502, the mode is checked only by the 0x6060 write; warning: no identity object 0x1018, so vendor, "
            "product, revision and serial are unknown");
}

TEST(Cia402Conformance, IdentityMismatchNamesFieldExpectedAndFound) {
  Bench bench;
  DriveConfig config = checked_config();
  config.identity.fields[0] = 0xFB;          // vendor: matches
  config.identity.fields[1] = 0x6305'0001;   // product: differs
  DriveClient& client = bench.add(config, drive_options());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::identity_mismatch);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): identity product (0x1018:02): expected 0x63050001, found 0x63050000");
  EXPECT_TRUE(bench.log().sdo_writes.empty());
}

TEST(Cia402Conformance, ExpectedIdentityOfADriveWithoutIt) {
  Bench bench;
  DriveConfig config = checked_config();
  config.identity.fields[3] = 42;  // serial only
  DriveClient& client = bench.add(config, drive_options());
  bench.drive().faults().missing_objects = {0x6502, 0x1018};
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): identity serial (0x1018:04): expected 0x0000002A, found none (the drive has "
            "no 0x1018:04)");
}

TEST(Cia402Conformance, MatchingPartialIdentityStarts) {
  Bench bench;
  DriveConfig config = checked_config();
  config.identity.fields[0] = 0xFB;
  config.identity.fields[2] = 0x0170'0000;
  DriveClient& client = bench.add(config, drive_options());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
}

// ---- boot configuration (`sdo:`) -------------------------------------------------------------------

SdoWrite entry(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size, int line) {
  SdoWrite w;
  w.index = index;
  w.subindex = sub;
  w.value = value;
  w.size = size;
  w.origin = "lab.yaml:" + std::to_string(line) + ":11 (devices.master.axes[0].sdo)";
  return w;
}

TEST(Cia402BootConfiguration, EntriesWrittenInOrderAfterTheMappingEachReadBack) {
  Bench bench;
  DriveConfig config = checked_config();
  config.write_pdo_mapping = true;
  config.rpdo_deadline_ms = 3;
  // Max torque (UNSIGNED16) and motor rated torque (UNSIGNED32), both read-write.
  config.extra_sdo_writes = {entry(0x6072, 0, 0x1234, 2, 30), entry(0x6076, 0, 0xFFFF'FFF6, 4, 31)};
  DriveClient& client = bench.add(config, drive_options());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  const auto& writes = bench.log().sdo_writes;
  ASSERT_GE(writes.size(), 3U);
  // Last of all, after the mapping and the RPDO deadline: the two entries, in order.
  EXPECT_EQ(writes[writes.size() - 3].index, 0x1400);
  EXPECT_EQ(writes[writes.size() - 2].index, 0x6072);
  EXPECT_EQ(writes[writes.size() - 1].index, 0x6076);
  EXPECT_EQ(writes.back().value, 0xFFFF'FFF6U);
  EXPECT_EQ(bench.drive().max_torque_per_mille(), 0x1234);
  EXPECT_EQ(bench.drive().rated_torque_mnm(), 0xFFFF'FFF6U);
  // Each entry was read back (an upload request for it reached the drive after its write).
  int uploads = 0;
  for (const CanFrame& f : bench.frames_to_drives()) {
    const auto sdo = canopen::decode_sdo(f);
    if (sdo && sdo->to_server && sdo->message.kind == canopen::SdoKind::upload_request &&
        (sdo->message.index == 0x6072 || sdo->message.index == 0x6076))
      ++uploads;
  }
  EXPECT_EQ(uploads, 2);
}

TEST(Cia402BootConfiguration, AbortNamesTheEntrysLineObjectAndAbortInWords) {
  Bench bench;
  DriveConfig config = checked_config();
  // 0x6072 is an INTEGER16 limit: the emulated drive refuses 0x8000 as too high.
  config.extra_sdo_writes = {entry(0x6076, 0, 5, 4, 30), entry(0x6072, 0, 0x8000, 2, 31)};
  DriveClient& client = bench.add(config, drive_options());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::sdo_abort);
  EXPECT_EQ(client.failure().sdo_entry, 1);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): sdo entry 1 at lab.yaml:31:11 (devices.master.axes[0].sdo): SDO write "
            "0x6072:00 = 32768 refused: abort 0x06090031 value of parameter written too high");
}

TEST(Cia402BootConfiguration, ValueTheDriveDidNotKeepIsRefused) {
  Bench bench;
  DriveConfig config = checked_config();
  config.extra_sdo_writes = {entry(0x6072, 0, 5000, 2, 30)};
  DriveClient& client = bench.add(config, drive_options());
  bench.drive().faults().keeps_sdo_index = 0x6072;  // clamped by the drive without an abort
  bench.drive().faults().keeps_sdo_value = 4000;
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::readback_mismatch);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): sdo entry 0 at lab.yaml:30:11 (devices.master.axes[0].sdo): SDO write "
            "0x6072:00 = 5000 was accepted but reads back 4000");
}

// ---- quirks ------------------------------------------------------------------------------------------

DriveClient& started(Bench& bench, DriveConfig config = checked_config(), sim::DriveQuirks quirks = {}) {
  DriveClient& client = bench.add(std::move(config), drive_options(quirks));
  EXPECT_TRUE(client.begin_startup(bench.now));
  return client;
}

TEST(Cia402Quirks, StatusBitsThatAreNoFailuresAreToleratedWhileRunning) {
  Bench bench;
  // Warning (7) and manufacturer bit 8 toggling, manufacturer bits 14, 15, target reached (10),
  // internal limit (11) set.
  DriveClient& client = started(
      bench, checked_config(),
      {.warning_toggle = true, .manufacturer_bits = true, .target_reached = true, .internal_limit = true});
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  std::uint16_t seen = 0;
  for (int i = 0; i < 2000; ++i) {
    bench.run_operating(1);
    seen |= client.cyclic().feedback().statusword;
  }
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_EQ(seen & 0xCD80, 0xCD80) << "the bits did reach the client";
}

TEST(Cia402Quirks, QuickStopActiveWhileRunningIsAFailure) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  bench.drive().quick_stop_input(bench.now);  // e.g. a switch on the drive
  bench.run_operating(3);
  EXPECT_EQ(client.failure().reason, FailureReason::unexpected_state);
  EXPECT_EQ(client.failure_message(), "node 1 (master axis 0): left operation enabled: statusword 0x0217 (quick stop active)");
}

TEST(Cia402Quirks, SlowTransitionsWithinTheStateTimeout) {
  Bench bench;
  DriveConfig config = checked_config();
  config.state_timeout_ns = 500 * kBenchMs;
  DriveClient& client = started(bench, config, {.slow_transitions_ms = 450});  // each of the three steps
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_GT(bench.now, 3 * 450 * kBenchMs);
}

TEST(Cia402Quirks, TransitionSlowerThanTheStateTimeoutFails) {
  Bench bench;
  DriveClient& client = started(bench, checked_config(), {.slow_transitions_ms = 600});
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::state_timeout);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): no 'ready to switch on' within 500 ms after controlword 0x0006 (shutdown): "
            "statusword 0x0250 (switch on disabled)");
}

TEST(Cia402Quirks, FaultAtPowerOnOneResetThenTheErrorCodeInWords) {
  Bench bench;
  DriveClient& client = started(bench, checked_config(), {.fault_at_power_on = 0x7121});
  bench.run_until_idle();
  bench.cycle();  // the drive applies the last controlword at the next SYNC
  EXPECT_EQ(client.failure().reason, FailureReason::fault_not_cleared);
  EXPECT_EQ(client.failure().error_code, 0x7121);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): fault reset did not clear the fault within 500 ms (statusword 0x0218); error "
            "code (0x603F) 0x7121 motor blocked; last EMCY 0x7121 motor blocked (error register 0x01, vendor 00 00 "
            "00 00 00)");
  // One attempt: one rising edge of bit 7, then the drive is left without power (0x00).
  int edges = 0;
  const auto& cws = bench.log().controlwords_applied;
  for (std::size_t i = 0; i < cws.size(); ++i) {
    if (is_fault_reset_edge(i == 0 ? 0 : cws[i - 1], cws[i])) ++edges;
  }
  EXPECT_EQ(edges, 1);
  ASSERT_FALSE(cws.empty());
  EXPECT_EQ(cws.back(), controlword::disable_voltage);
}

TEST(Cia402Quirks, FaultAtPowerOnThatResetClearsStarts) {
  Bench bench;
  DriveClient& client = started(bench, checked_config(), {.fault_at_power_on = 0x7121, .fault_clearable = true});
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
}

TEST(Cia402Quirks, RemoteBitClearIsNotUnderNetworkControl) {
  Bench bench;
  DriveClient& client = started(bench, checked_config(), {.remote_clear = true});  // local control
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::not_remote);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): not under network control: statusword 0x0050 (switch on disabled) has the "
            "remote bit 9 clear during shutdown, so the drive ignores teleopd's controlwords; switch it to bus "
            "(CANopen) control");
  EXPECT_FALSE(client.identity().fields[0] == std::nullopt);
}

TEST(Cia402Quirks, RemoteBitClearedWhileRunningFails) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  bench.drive().quirks().remote_clear = true;  // switched to local control while running
  bench.run_operating(3);
  EXPECT_EQ(client.failure().reason, FailureReason::not_remote);
}

TEST(Cia402Quirks, VoltageMissingNamesStoNotATimeoutAlone) {
  Bench bench;
  DriveClient& client = started(bench, checked_config(), {.voltage_missing = true});  // STO low
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::voltage_missing);
  const std::string message = client.failure_message();
  EXPECT_EQ(message,
            "node 1 (master axis 0): no 'ready to switch on' within 500 ms after controlword 0x0006 (shutdown): "
            "statusword 0x0240 (switch on disabled) shows voltage disabled (bit 4 clear): STO (safe torque off) is "
            "active or the power stage has no supply; release STO and power the drive");
  // It waited the state timeout for the voltage.
  EXPECT_GE(client.failure().waited_ns, 500 * kBenchMs);
}

TEST(Cia402Quirks, VoltageThatComesWithinTheStateTimeoutStarts) {
  Bench bench;
  DriveClient& client = started(bench, checked_config(), {.voltage_missing = true});
  for (int i = 0; i < 300; ++i) bench.cycle();
  ASSERT_TRUE(client.busy()) << client.failure_message();
  bench.drive().quirks().voltage_missing = false;  // STO released 300 ms into the shutdown step
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
}

TEST(Cia402Quirks, LateBootUpWithinTheBootTimeout) {
  Bench bench;
  DriveConfig config = checked_config();
  config.boot_up_timeout_ns = 2000 * kBenchMs;
  DriveClient& client = started(bench, config);
  bench.drive().quirks().late_boot_ms = 1500;  // the boot-up after the client's reset
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_GT(bench.now, 1500 * kBenchMs);
}

TEST(Cia402Quirks, BootUpLaterThanTheBootTimeoutFails) {
  Bench bench;
  DriveConfig config = checked_config();
  config.boot_up_timeout_ns = 2000 * kBenchMs;
  DriveClient& client = started(bench, config);
  bench.drive().quirks().late_boot_ms = 2500;
  bench.run_until_idle();
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): no boot-up within 2000 ms after NMT reset communication");
}

}  // namespace
}  // namespace teleop::drivers::cia402
