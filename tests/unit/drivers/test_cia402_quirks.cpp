// The drive client against real drives' conformance gaps and quirks (issue 12): what it talks to
// is checked at boot (0x1000, 0x6502, 0x1018), `sdo:` entries are written and read back, and the
// quirks are tolerated or refused with a message that names the cause.
#include <gtest/gtest.h>

#include <string>

#include "cia402_bench.hpp"
#include "teleop/drivers/cia402/drive.hpp"

namespace teleop::drivers::cia402 {
namespace {

using testing::Bench;
using testing::FakeDrive;
using testing::kBenchMs;

constexpr std::uint32_t key(std::uint16_t index, std::uint8_t sub) { return (std::uint32_t{index} << 8) | sub; }
constexpr std::uint32_t kServoDrive = 0x0002'0192;
constexpr std::uint32_t kModesPpPvCspCsvCst = 0x0000'0385;  // bits 0, 2, 7, 8, 9

DriveConfig checked_config(canopen::NodeId node = 1, std::string name = "master axis 0") {
  DriveConfig c;
  c.node = node;
  c.name = std::move(name);
  c.heartbeat_producer_ms = 100;
  c.heartbeat_timeout_ns = 300 * kBenchMs;
  c.check_device = true;
  return c;
}

// A conforming CiA 402 drive's check objects.
void give_drive_objects(FakeDrive& d) {
  d.objects[key(0x1000, 0)] = kServoDrive;
  d.objects[key(0x6502, 0)] = kModesPpPvCspCsvCst;
  d.objects[key(0x1018, 1)] = 0x0000'00FB;
  d.objects[key(0x1018, 2)] = 0x6305'0000;
  d.objects[key(0x1018, 3)] = 0x0170'0000;
  d.objects[key(0x1018, 4)] = 0x0012'3456;
}

bool wrote(const FakeDrive& d, std::uint16_t index) {
  for (const auto& w : d.sdo_writes) {
    if (w.index == index) return true;
  }
  return false;
}

// ---- what it talks to ----------------------------------------------------------------------------

TEST(Cia402Conformance, ChecksAndIdentityOfAConformingDrive) {
  Bench bench;
  DriveClient& client = bench.add(checked_config());
  give_drive_objects(bench.drive());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  const DeviceIdentity& id = client.identity();
  EXPECT_TRUE(id.identity_read);
  EXPECT_EQ(id.fields[0], 0xFBU);
  EXPECT_EQ(id.fields[3], 0x123456U);
  EXPECT_EQ(DriveClient::describe_identity(client.config(), id),
            "node 1 (master axis 0): device type 0x00020192 (CiA 402), supported modes profile position (pp), "
            "profile velocity (pv), cyclic synchronous position (csp), cyclic synchronous velocity (csv), cyclic "
            "synchronous torque (cst), vendor 0x000000FB, product 0x63050000, revision 0x01700000, serial "
            "0x00123456");
}

TEST(Cia402Conformance, RefusesADeviceThatIsNotADriveByNameAndValue) {
  Bench bench;
  DriveClient& client = bench.add(checked_config());
  bench.drive().objects[key(0x1000, 0)] = 0x0000'0000;  // e.g. a CiA 401 I/O module says 0x0191
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_TRUE(client.failed());
  EXPECT_EQ(client.failure().reason, FailureReason::not_a_drive);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0) is not a CiA 402 drive: device type 0x00000000 (profile 0 in its low 16 "
            "bits, a drive has 402)");
  EXPECT_TRUE(bench.drive().sdo_writes.empty()) << "refused before any write (no 0x6060 abort first)";
}

TEST(Cia402Conformance, RefusesADeviceWithoutDeviceType) {
  Bench bench;
  DriveClient& client = bench.add(checked_config());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0) is not a CiA 402 drive: no device type: SDO read 0x1000:00 refused: abort "
            "0x06020000 object does not exist in the object dictionary");
}

TEST(Cia402Conformance, RefusesADriveWithoutCstListingItsModes) {
  Bench bench;
  DriveClient& client = bench.add(checked_config());
  give_drive_objects(bench.drive());
  bench.drive().objects[key(0x6502, 0)] = 0x0000'0085;  // pp, pv, csp
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::mode_not_supported);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): does not support cyclic synchronous torque (cst) (mode 10): 0x6502 supported "
            "drive modes is 0x00000085: profile position (pp), profile velocity (pv), cyclic synchronous position "
            "(csp)");
  EXPECT_FALSE(wrote(bench.drive(), 0x6060));
}

TEST(Cia402Conformance, DriveWithoutSupportedModesOrIdentityStartsWithWarnings) {
  Bench bench;
  DriveClient& client = bench.add(checked_config());
  bench.drive().objects[key(0x1000, 0)] = kServoDrive;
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
  DriveClient& client = bench.add(config);
  give_drive_objects(bench.drive());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::identity_mismatch);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): identity product (0x1018:02): expected 0x63050001, found 0x63050000");
  EXPECT_TRUE(bench.drive().sdo_writes.empty());
}

TEST(Cia402Conformance, ExpectedIdentityOfADriveWithoutIt) {
  Bench bench;
  DriveConfig config = checked_config();
  config.identity.fields[3] = 42;  // serial only
  DriveClient& client = bench.add(config);
  bench.drive().objects[key(0x1000, 0)] = kServoDrive;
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
  DriveClient& client = bench.add(config);
  give_drive_objects(bench.drive());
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
  config.extra_sdo_writes = {entry(0x2100, 1, 0x1234, 2, 30), entry(0x2101, 0, 0xFFFF'FFF6, 4, 31)};
  DriveClient& client = bench.add(config);
  give_drive_objects(bench.drive());
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  const auto& writes = bench.drive().sdo_writes;
  ASSERT_GE(writes.size(), 3U);
  // Last of all, after the mapping and the RPDO deadline: the two entries, in order.
  EXPECT_EQ(writes[writes.size() - 3].index, 0x1400);
  EXPECT_EQ(writes[writes.size() - 2].index, 0x2100);
  EXPECT_EQ(writes[writes.size() - 1].index, 0x2101);
  EXPECT_EQ(writes.back().value, 0xFFFF'FFF6U);
  // Each entry was read back (an upload request for it reached the drive after its write).
  int uploads = 0;
  for (const CanFrame& f : bench.drive().frames_received) {
    const auto sdo = canopen::decode_sdo(f);
    if (sdo && sdo->to_server && sdo->message.kind == canopen::SdoKind::upload_request &&
        (sdo->message.index == 0x2100 || sdo->message.index == 0x2101))
      ++uploads;
  }
  EXPECT_EQ(uploads, 2);
}

TEST(Cia402BootConfiguration, AbortNamesTheEntrysLineObjectAndAbortInWords) {
  Bench bench;
  DriveConfig config = checked_config();
  config.extra_sdo_writes = {entry(0x2100, 1, 5, 2, 30), entry(0x2101, 3, 900, 2, 31)};
  DriveClient& client = bench.add(config);
  give_drive_objects(bench.drive());
  bench.drive().abort_write = {{0x2101, canopen::sdo_abort::value_too_high}};
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::sdo_abort);
  EXPECT_EQ(client.failure().sdo_entry, 1);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): sdo entry 1 at lab.yaml:31:11 (devices.master.axes[0].sdo): SDO write "
            "0x2101:03 = 900 refused: abort 0x06090031 value of parameter written too high");
}

TEST(Cia402BootConfiguration, ValueTheDriveDidNotKeepIsRefused) {
  Bench bench;
  DriveConfig config = checked_config();
  config.extra_sdo_writes = {entry(0x2100, 1, 5000, 2, 30)};
  DriveClient& client = bench.add(config);
  give_drive_objects(bench.drive());
  bench.drive().keeps_value = {{0x2100, 4000}};  // clamped by the drive without an abort
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::readback_mismatch);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): sdo entry 0 at lab.yaml:30:11 (devices.master.axes[0].sdo): SDO write "
            "0x2100:01 = 5000 was accepted but reads back 4000");
}

// ---- quirks ------------------------------------------------------------------------------------------

DriveClient& started(Bench& bench, DriveConfig config = checked_config()) {
  DriveClient& client = bench.add(std::move(config));
  give_drive_objects(bench.drive());
  EXPECT_TRUE(client.begin_startup(bench.now));
  return client;
}

TEST(Cia402Quirks, StatusBitsThatAreNoFailuresAreToleratedWhileRunning) {
  Bench bench;
  DriveClient& client = started(bench);
  // Warning (7), manufacturer (8, 14, 15), target reached (10), internal limit (11): all toggling.
  bench.drive().toggling_bits = 0x0080 | 0x0100 | 0x4000 | 0x8000 | 0x0400 | 0x0800;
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
  bench.drive().power = FakeDrive::Power::quick_stop_active;  // e.g. its quick stop input
  bench.run_operating(3);
  EXPECT_EQ(client.failure().reason, FailureReason::unexpected_state);
  EXPECT_EQ(client.failure_message(), "node 1 (master axis 0): left operation enabled: statusword 0x0217 (quick stop active)");
}

TEST(Cia402Quirks, SlowTransitionsWithinTheStateTimeout) {
  Bench bench;
  DriveConfig config = checked_config();
  config.state_timeout_ns = 500 * kBenchMs;
  DriveClient& client = started(bench, config);
  bench.drive().transition_delay_syncs = 450;  // each of the three steps takes ~450 ms
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_GT(bench.now, 3 * 450 * kBenchMs);
}

TEST(Cia402Quirks, TransitionSlowerThanTheStateTimeoutFails) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.drive().transition_delay_syncs = 600;
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::state_timeout);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): no 'ready to switch on' within 500 ms after controlword 0x0006 (shutdown): "
            "statusword 0x0250 (switch on disabled)");
}

TEST(Cia402Quirks, FaultAtPowerOnOneResetThenTheErrorCodeInWords) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.drive().power = FakeDrive::Power::fault;
  bench.drive().fault_sticky = true;
  bench.drive().objects[key(0x603F, 0)] = 0x7121;
  bench.run_until_idle();
  bench.cycle();  // the drive applies the last controlword at the next SYNC
  EXPECT_EQ(client.failure().reason, FailureReason::fault_not_cleared);
  EXPECT_EQ(client.failure().error_code, 0x7121);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): fault reset did not clear the fault within 500 ms (statusword 0x0218); error "
            "code (0x603F) 0x7121 motor blocked");
  // One attempt: one rising edge of bit 7, then the drive is left without power (0x00).
  int edges = 0;
  const auto& cws = bench.drive().controlwords_applied;
  for (std::size_t i = 0; i < cws.size(); ++i) {
    if (is_fault_reset_edge(i == 0 ? 0 : cws[i - 1], cws[i])) ++edges;
  }
  EXPECT_EQ(edges, 1);
  ASSERT_FALSE(cws.empty());
  EXPECT_EQ(cws.back(), controlword::disable_voltage);
}

TEST(Cia402Quirks, FaultAtPowerOnThatResetClearsStarts) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.drive().power = FakeDrive::Power::fault;
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
}

TEST(Cia402Quirks, RemoteBitClearIsNotUnderNetworkControl) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.drive().status_flags = statusword_bit::voltage_enabled;  // remote (bit 9) clear
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::not_remote);
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): not under network control: statusword 0x0031 (ready to switch on) has the "
            "remote bit 9 clear during shutdown, so the drive ignores teleopd's controlwords; switch it to bus "
            "(CANopen) control");
  EXPECT_FALSE(client.identity().fields[0] == std::nullopt);
}

TEST(Cia402Quirks, RemoteBitClearedWhileRunningFails) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  bench.drive().status_flags = statusword_bit::voltage_enabled;
  bench.run_operating(3);
  EXPECT_EQ(client.failure().reason, FailureReason::not_remote);
}

TEST(Cia402Quirks, VoltageMissingNamesStoNotATimeoutAlone) {
  Bench bench;
  DriveClient& client = started(bench);
  bench.drive().sto_active = true;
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
  DriveClient& client = started(bench);
  bench.drive().sto_active = true;
  for (int i = 0; i < 300; ++i) bench.cycle();
  ASSERT_TRUE(client.busy()) << client.failure_message();
  bench.drive().sto_active = false;  // STO released 300 ms into the shutdown step
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
}

TEST(Cia402Quirks, LateBootUpWithinTheBootTimeout) {
  Bench bench;
  DriveConfig config = checked_config();
  config.boot_up_timeout_ns = 2000 * kBenchMs;
  DriveClient& client = started(bench, config);
  bench.drive().boot_up_delay_ns = 1500 * kBenchMs;
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_GT(bench.now, 1500 * kBenchMs);
}

TEST(Cia402Quirks, BootUpLaterThanTheBootTimeoutFails) {
  Bench bench;
  DriveConfig config = checked_config();
  config.boot_up_timeout_ns = 2000 * kBenchMs;
  DriveClient& client = started(bench, config);
  bench.drive().boot_up_delay_ns = 2500 * kBenchMs;
  bench.run_until_idle();
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): no boot-up within 2000 ms after NMT reset communication");
}

}  // namespace
}  // namespace teleop::drivers::cia402
