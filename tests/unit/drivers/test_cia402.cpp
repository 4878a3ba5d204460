// CiA 402 drive client against the emulator's drive (sim::DriveNode over a MemoryBus,
// cia402_bench.hpp): start-up to operation enabled and back, quick stop, fault reset, and every
// failure path with the message it must produce.
// (Above 500 lines: every path of the client against one emulated drive.)
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "cia402_bench.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers::cia402 {
namespace {

using canopen::NmtCommand;
using testing::Bench;  // one bus, any number of clients and emulated drives (cia402_bench.hpp)
using testing::DriveLog;
constexpr std::int64_t kMs = 1'000'000;

CanFrame frame(std::uint32_t id, std::vector<std::uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  f.size = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) f.data[i] = bytes[i];
  return f;
}

DriveConfig config_for(canopen::NodeId node, std::string name = {}) {
  DriveConfig config;
  config.node = node;
  config.name = std::move(name);
  config.heartbeat_producer_ms = 100;
  config.heartbeat_timeout_ns = 300 * kMs;
  return config;
}

// on_frame says what it did: the caller counts the frames nobody took (garbage), so a frame
// with this node's id in its low bits but on no service of it must not count as taken.
TEST(Cia402Drive, OnFrameSaysWhetherTheFrameWasThisNodes) {
  DriveClient client(config_for(3));
  EXPECT_EQ(client.on_frame(frame(0x703, {0x7F}), 0), DriveFeed::taken);       // its heartbeat
  EXPECT_EQ(client.on_frame(frame(0x704, {0x7F}), 0), DriveFeed::not_for_us);  // node 4's
  EXPECT_EQ(client.on_frame(frame(0x083, {0x10, 0x23, 0x01, 0, 0, 0, 0, 0}), 0), DriveFeed::taken);  // its EMCY
  EXPECT_EQ(client.counters().emergencies, 1u);
  EXPECT_EQ(client.on_frame(frame(0x183, {0x37, 0x02, 0, 0, 0, 0}), 0), DriveFeed::rejected);  // TPDO1 before NMT start
  EXPECT_EQ(client.on_frame(frame(0x683, {1, 2, 3}), 0), DriveFeed::not_for_us);  // node id in the low bits only
}

TEST(Cia402Drive, StartsUpToOperationEnabledAndBack) {
  Bench bench;
  DriveConfig config = config_for(3, "slave axis 0");
  config.consumer_heartbeat_node = 0x7F;
  config.consumer_heartbeat_ms = 150;
  DriveClient& client = bench.add(config);
  sim::DriveNode& node = bench.drive();
  const DriveLog& drive = bench.log();

  ASSERT_TRUE(client.begin_startup(bench.now));
  EXPECT_EQ(client.step(), DriveStep::reset_communication);
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_FALSE(client.failed());
  EXPECT_EQ(client.failure_message(), "");

  ASSERT_EQ(drive.nmt_received.size(), 2U);
  EXPECT_EQ(drive.nmt_received[0], NmtCommand::reset_communication);
  EXPECT_EQ(drive.nmt_received[1], NmtCommand::start);
  ASSERT_EQ(drive.sdo_writes.size(), 3U);
  EXPECT_EQ(drive.sdo_writes[0].index, 0x6060);
  EXPECT_EQ(drive.sdo_writes[0].size, 1);
  EXPECT_EQ(drive.sdo_writes[0].value, 10U);
  EXPECT_EQ(drive.sdo_writes[1].index, 0x1017);
  EXPECT_EQ(drive.sdo_writes[1].size, 2);
  EXPECT_EQ(drive.sdo_writes[1].value, 100U);
  EXPECT_EQ(drive.sdo_writes[2].index, 0x1016);
  EXPECT_EQ(drive.sdo_writes[2].subindex, 1);
  EXPECT_EQ(drive.sdo_writes[2].size, 4);
  EXPECT_EQ(drive.sdo_writes[2].value, 0x007F0096U);
  EXPECT_EQ(drive.controlwords_applied, (std::vector<std::uint16_t>{0x06, 0x07, 0x0F}));
  EXPECT_EQ(node.drive_state(), DriveState::operation_enabled);
  EXPECT_EQ(node.consumer_heartbeat(), 0x007F0096U);
  EXPECT_EQ(client.cyclic().feedback().statusword, 0x0237);
  EXPECT_EQ(client.cyclic().feedback().position_counts, testing::kBenchPosition);

  // Operation: the caller's cycle owns RPDO1; the client sends nothing by itself.
  for (int i = 0; i < 50; ++i) {
    client.cyclic().begin_cycle();
    bench.cycle();
    EXPECT_TRUE(client.cyclic().feedback().fresh());
    bench.deliver_to_drives(client.cyclic().command_frame(controlword::enable_operation, 250));
  }
  EXPECT_EQ(node.target_torque_per_mille(), 250);
  EXPECT_EQ(node.applied_torque_per_mille(), 250);
  EXPECT_EQ(client.step(), DriveStep::operation_enabled);
  EXPECT_EQ(client.cyclic().feedback().velocity, testing::kBenchVelocity);
  EXPECT_EQ(client.cyclic().feedback().torque_per_mille, 250);

  // Back: disable operation -> switched on -> shutdown -> ready -> NMT stop.
  ASSERT_TRUE(client.begin_shutdown(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::stopped);
  // Down to ready to switch on (the controlwords below), then NMT stop, which switches the
  // emulated drive's power stage off.
  EXPECT_EQ(drive.nmt_received.back(), NmtCommand::stop);
  EXPECT_EQ(node.nmt_state(), canopen::NmtState::stopped);
  EXPECT_EQ(node.drive_state(), DriveState::switch_on_disabled);
  EXPECT_EQ(node.target_torque_per_mille(), 0);  // the client's own RPDOs carry zero torque
  EXPECT_EQ(drive.controlwords_applied, (std::vector<std::uint16_t>{0x06, 0x07, 0x0F, 0x07, 0x06}));
  EXPECT_EQ(client.counters().outbox_overflows, 0U);

  // And it can start again from stopped.
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
}

TEST(Cia402Drive, WritesTheDefaultPdoMappingWhenAsked) {
  Bench bench;
  DriveConfig config = config_for(5);
  config.write_pdo_mapping = true;
  DriveClient& client = bench.add(config);
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  const auto& w = bench.log().sdo_writes;
  ASSERT_EQ(w.size(), 2U + 7U + 7U + 7U);
  struct Expected {
    std::uint16_t index;
    std::uint8_t sub;
    std::uint32_t value;
    std::uint8_t size;
  };
  const std::vector<Expected> expected{
      {0x6060, 0, 10, 1},         {0x1017, 0, 100, 2},        {0x1800, 1, 0x80000185, 4},
      {0x1A00, 0, 0, 1},          {0x1A00, 1, 0x60410010, 4}, {0x1A00, 2, 0x60640020, 4},
      {0x1A00, 0, 2, 1},          {0x1800, 2, 1, 1},          {0x1800, 1, 0x185, 4},
      {0x1801, 1, 0x80000285, 4}, {0x1A01, 0, 0, 1},          {0x1A01, 1, 0x606C0020, 4},
      {0x1A01, 2, 0x60770010, 4}, {0x1A01, 0, 2, 1},          {0x1801, 2, 1, 1},
      {0x1801, 1, 0x285, 4},      {0x1400, 1, 0x80000205, 4}, {0x1600, 0, 0, 1},
      {0x1600, 1, 0x60400010, 4}, {0x1600, 2, 0x60710010, 4}, {0x1600, 0, 2, 1},
      {0x1400, 2, 1, 1},          {0x1400, 1, 0x205, 4}};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(w[i].index, expected[i].index) << i;
    EXPECT_EQ(w[i].subindex, expected[i].sub) << i;
    EXPECT_EQ(w[i].value, expected[i].value) << i;
    EXPECT_EQ(w[i].size, expected[i].size) << i;
  }
}

// A drive whose velocity nobody reads gets no TPDO2: the mapping step writes 0x1801:01 with its
// valid bit (31) set and maps nothing, and the emulated drive then sends TPDO1 only. With TPDO2
// wanted (the positive control), the same drive sends both.
TEST(Cia402Drive, DisablesTpdo2ThroughItsValidBitWhenNotWanted) {
  for (const bool wanted : {false, true}) {
    Bench bench;
    DriveConfig config = config_for(5);
    config.write_pdo_mapping = true;
    config.tpdo2 = wanted;
    DriveClient& client = bench.add(config);
    ASSERT_TRUE(client.begin_startup(bench.now));
    bench.run_until_idle();
    ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
    int tpdo2_mapping_writes = 0;
    bool disabled = false;
    for (const auto& w : bench.log().sdo_writes) {
      tpdo2_mapping_writes += w.index == 0x1A01 ? 1 : 0;
      disabled = disabled || (w.index == 0x1801 && w.subindex == 1 && w.value == 0x80000285);
    }
    EXPECT_EQ(tpdo2_mapping_writes, wanted ? 4 : 0) << wanted;
    EXPECT_TRUE(disabled) << wanted;  // written invalid first when mapped, and left so when not
    EXPECT_EQ(bench.object(0, 0x1801, 1), wanted ? 0x285U : 0x80000285U);
    const auto before = client.cyclic().counters();
    bench.run_operating(10);
    const auto after = client.cyclic().counters();
    EXPECT_EQ(after.status_frames - before.status_frames, 10U) << wanted;
    EXPECT_EQ(after.motion_frames - before.motion_frames, wanted ? 10U : 0U) << wanted;
  }
}

TEST(Cia402Drive, NoBootUpFailsWithNodeAndStep) {
  Bench bench;
  DriveClient& client = bench.add(config_for(2));
  bench.drive().faults().boot_up = false;
  ASSERT_TRUE(client.begin_startup(bench.now));
  const int cycles = bench.run_until_idle();
  // The default boot-up timeout, owned by timeout_default (the config's default too).
  EXPECT_EQ(cycles, static_cast<int>(timeout_default::boot_ms) + 1);
  EXPECT_EQ(client.step(), DriveStep::failed);
  EXPECT_EQ(client.failure().step, DriveStep::reset_communication);
  EXPECT_EQ(client.failure().reason, FailureReason::no_boot_up);
  EXPECT_EQ(client.failure_message(),
            "node 2: no boot-up within 2000 ms after NMT reset communication");
  EXPECT_TRUE(bench.log().sdo_writes.empty());
}

TEST(Cia402Drive, SdoAbortFailsWithCodeAndName) {
  Bench bench;
  DriveClient& client = bench.add(config_for(3, "slave axis 0"));
  bench.drive().faults().abort_sdo_index = 0x6060;
  bench.drive().faults().abort_sdo_code = canopen::sdo_abort::value_range;
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::failed);
  EXPECT_EQ(client.failure().step, DriveStep::configure);
  EXPECT_EQ(client.failure().reason, FailureReason::sdo_abort);
  EXPECT_EQ(client.failure().sdo.abort_code, 0x06090030U);
  EXPECT_EQ(
      client.failure_message(),
      "node 3 (slave axis 0): SDO write 0x6060:00 = 10 refused: abort 0x06090030 value range of "
      "parameter exceeded");
  EXPECT_EQ(bench.log().nmt_received.size(), 1U);  // never started
}

// The RPDO deadline (safety.drive_deadline_ms) goes to RPDO1's event timer, 0x1400:05, an
// UNSIGNED16 in ms: after the default mapping when that is written too, before the extra writes.
TEST(Cia402Drive, WritesTheRpdoDeadlineToTheEventTimer) {
  for (const bool mapping : {false, true}) {
    Bench bench;
    DriveConfig config = config_for(5);
    config.rpdo_deadline_ms = 3;
    config.write_pdo_mapping = mapping;
    config.extra_sdo_writes.push_back({0x6072, 0, 700, 2});  // max torque
    DriveClient& client = bench.add(config);
    ASSERT_TRUE(client.begin_startup(bench.now));
    bench.run_until_idle();
    ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
    const auto& w = bench.log().sdo_writes;
    ASSERT_EQ(w.size(), 2U + (mapping ? 21U : 0U) + 2U) << mapping;
    const auto& deadline = w[w.size() - 2];
    EXPECT_EQ(deadline.index, 0x1400) << mapping;
    EXPECT_EQ(deadline.subindex, 5) << mapping;
    EXPECT_EQ(deadline.value, 3U) << mapping;
    EXPECT_EQ(deadline.size, 2) << mapping;
    EXPECT_EQ(w.back().index, 0x6072) << mapping;
    EXPECT_EQ(bench.object(0, 0x1400, 5), 3U);
  }
  // Not configured (0): not written.
  Bench bench;
  DriveClient& client = bench.add(config_for(5));
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  for (const auto& write : bench.log().sdo_writes) EXPECT_NE(write.index, 0x1400);
  EXPECT_EQ(client.step(), DriveStep::operation_enabled);
}

// A drive without the object: the start-up fails before NMT start, and the message names the
// drive and says what it lacks (the fallback, 0x6007, is not implemented).
TEST(Cia402Drive, DriveWithoutRpdoDeadlineMonitoringFailsTheStartUp) {
  Bench bench;
  DriveConfig config = config_for(3, "slave axis 0");
  config.rpdo_deadline_ms = 3;
  DriveClient& client = bench.add(config);
  bench.drive().faults().abort_sdo_index = 0x1400;
  bench.drive().faults().abort_sdo_code = canopen::sdo_abort::no_subindex;
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::failed);
  EXPECT_EQ(client.failure().step, DriveStep::configure);
  EXPECT_EQ(client.failure().reason, FailureReason::sdo_abort);
  EXPECT_EQ(client.failure().sdo.index, 0x1400);
  EXPECT_EQ(client.failure().sdo.subindex, 5);
  const std::string message = client.failure_message();
  EXPECT_EQ(message.rfind("node 3 (slave axis 0): SDO write 0x1400:05 = 3 refused: abort 0x06090011", 0), 0U)
      << message;
  EXPECT_NE(message.find("the drive lacks RPDO deadline monitoring (0x1400:05 event timer)"), std::string::npos)
      << message;
  EXPECT_NE(message.find("0x6007"), std::string::npos) << message;
  EXPECT_EQ(bench.log().nmt_received.size(), 1U);  // never started: no torque without the deadline
}

TEST(Cia402Drive, SdoTimeoutFailsAndAbortsTheTransfer) {
  Bench bench;
  DriveClient& client = bench.add(config_for(3));
  bench.drive().faults().silent_sdo_index = 0x1017;
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::failed);
  EXPECT_EQ(client.failure().reason, FailureReason::sdo_timeout);
  EXPECT_EQ(client.failure_message(),
            "node 3: SDO write 0x1017:00 = 100 timed out: no response within 100 ms");
  // The last frame the drive saw is the client's abort 0x05040000 for 0x1017:00.
  const CanFrame& last = bench.frames_to_drives().back();
  EXPECT_EQ(last.id, 0x603U);
  const std::vector<std::uint8_t> bytes(last.data.begin(), last.data.begin() + last.size);
  EXPECT_EQ(bytes, (std::vector<std::uint8_t>{0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}));
}

TEST(Cia402Drive, FaultDuringEnableNamesStepStatuswordAndEmcy) {
  Bench bench;
  DriveClient& client = bench.add(config_for(4));
  bench.drive().faults().fault_on_enable = true;
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::failed);
  EXPECT_EQ(client.failure().step, DriveStep::enable_operation);
  EXPECT_EQ(client.failure().reason, FailureReason::drive_fault);
  EXPECT_EQ(client.failure().statusword, 0x0218);
  EXPECT_EQ(
      client.failure_message(),
      "node 4: fault during enable operation (statusword 0x0218); error code (0x603F) 0x2310 continuous "
      "over-current; last EMCY 0x2310 continuous over-current (error register 0x03, vendor 00 00 00 00 00)");
  // Defined state: the client followed up with disable voltage and zero torque.
  bench.cycle();
  EXPECT_EQ(bench.log().controlwords_applied.back(), 0x0000);
  EXPECT_EQ(bench.drive().target_torque_per_mille(), 0);
}

TEST(Cia402Drive, HeartbeatLostInOperation) {
  Bench bench;
  DriveClient& client = bench.add(config_for(4));
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled);
  for (int i = 0; i < 150; ++i) bench.cycle();  // at least one heartbeat reports operational
  bench.drive().faults().heartbeat = false;  // stops producing now
  int cycles = 0;
  while (!client.failed() && cycles < 1000) {
    bench.cycle();
    ++cycles;
  }
  EXPECT_GE(cycles, 200);  // last heartbeat < 100 ms before the stop, timeout 300 ms
  EXPECT_LE(cycles, 302);
  EXPECT_EQ(client.failure().reason, FailureReason::heartbeat_lost);
  EXPECT_EQ(client.failure().step, DriveStep::operation_enabled);
  EXPECT_EQ(client.failure_message(),
            "node 4: heartbeat lost during operation enabled: none within 300 ms (last NMT state "
            "operational)");
}

TEST(Cia402Drive, HeartbeatNeverStartsAfterProducerWrite) {
  Bench bench;
  DriveClient& client = bench.add(config_for(6));
  bench.drive().faults().heartbeat = false;         // accepts 0x1017 but never produces
  bench.drive().faults().ignores_switch_on = true;  // keeps the start-up waiting long enough
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::heartbeat_lost);
  EXPECT_EQ(client.failure().step, DriveStep::switch_on);
  EXPECT_EQ(client.failure_message(),
            "node 6: heartbeat lost during switch on: none within 300 ms (last NMT state boot-up)");
}

TEST(Cia402Drive, StateTimeoutNamesTargetAndStatusword) {
  Bench bench;
  DriveConfig config = config_for(7, "master axis 1");
  config.heartbeat_producer_ms = 0;  // no heartbeat monitoring: the state timeout must fire
  DriveClient& client = bench.add(config);
  bench.drive().faults().ignores_switch_on = true;
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::state_timeout);
  EXPECT_EQ(client.failure_message(),
            "node 7 (master axis 1): no 'switched on' within 500 ms after controlword 0x0007 "
            "(switch on): "
            "statusword 0x0231 (ready to switch on)");
}

TEST(Cia402Drive, NoTpdoAfterNmtStart) {
  Bench bench;
  DriveClient& client = bench.add(config_for(8));
  bench.drive().faults().tpdos = false;
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::no_feedback);
  EXPECT_EQ(client.failure().step, DriveStep::nmt_start);
  EXPECT_EQ(client.failure_message(),
            "node 8: no statusword (TPDO1 0x188) within 500 ms after NMT start");
}

// A drive in fault from power-on (the emulator's fault_at_power_on quirk).
sim::DriveNodeOptions in_fault(bool clearable) {
  sim::DriveNodeOptions drive;
  drive.quirks.fault_at_power_on = 0x7121;
  drive.quirks.fault_clearable = clearable;
  return drive;
}

TEST(Cia402Drive, StartsInFaultResetsOnARisingEdgeThenEnables) {
  Bench bench;
  DriveClient& client = bench.add(config_for(9), in_fault(true));
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_EQ(bench.log().controlwords_applied,
            (std::vector<std::uint16_t>{0x00, 0x80, 0x06, 0x07, 0x0F}));
}

TEST(Cia402Drive, StickyFaultIsReported) {
  Bench bench;
  DriveClient& client = bench.add(config_for(9), in_fault(false));
  bench.drive().faults().missing_objects = {0x603F};  // no error code to read: the EMCY says it
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.failure().reason, FailureReason::fault_not_cleared);
  EXPECT_EQ(client.failure().step, DriveStep::fault_reset);
  EXPECT_EQ(client.failure_message(),
            "node 9: fault reset did not clear the fault within 500 ms (statusword 0x0218); last EMCY 0x7121 "
            "motor blocked (error register 0x01, vendor 00 00 00 00 00)");
}

TEST(Cia402Drive, QuickStopThenEnableAgain) {
  Bench bench;
  DriveClient& client = bench.add(config_for(10));
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled);
  ASSERT_TRUE(client.begin_quick_stop(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::quick_stopped);
  EXPECT_EQ(bench.drive().drive_state(), DriveState::quick_stop_active);
  EXPECT_EQ(bench.log().controlwords_applied.back(), 0x02);
  // Quick stop active is left through disable voltage, then the usual 0x06 -> 0x07 -> 0x0F.
  ASSERT_TRUE(client.begin_enable(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
  EXPECT_EQ(bench.log().controlwords_applied,
            (std::vector<std::uint16_t>{0x06, 0x07, 0x0F, 0x02, 0x00, 0x06, 0x07, 0x0F}));
}

TEST(Cia402Drive, FaultInOperationThenFaultReset) {
  Bench bench;
  DriveClient& client = bench.add(config_for(11));
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.run_until_idle();
  ASSERT_EQ(client.step(), DriveStep::operation_enabled);
  bench.drive().inject_fault(0x2310, bench.now);
  bench.cycle();
  bench.cycle();
  EXPECT_EQ(client.failure().reason, FailureReason::drive_fault);
  EXPECT_EQ(client.failure().step, DriveStep::operation_enabled);
  EXPECT_NE(
      client.failure_message().find("node 11: fault during operation enabled (statusword 0x0218)"),
      std::string::npos);
  ASSERT_TRUE(client.begin_fault_reset(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::disabled);
  EXPECT_EQ(bench.drive().drive_state(), DriveState::switch_on_disabled);
  ASSERT_TRUE(client.begin_enable(bench.now));
  bench.run_until_idle();
  EXPECT_EQ(client.step(), DriveStep::operation_enabled) << client.failure_message();
}

TEST(Cia402Drive, UnexpectedBootUpDuringConfiguration) {
  Bench bench;
  DriveClient& client = bench.add(config_for(12));
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.cycle();  // NMT reset communication out
  bench.cycle();  // boot-up in, first SDO out and answered
  ASSERT_EQ(client.step(), DriveStep::configure);
  client.on_frame(canopen::encode_heartbeat({12, canopen::NmtState::boot_up}), bench.now);
  EXPECT_EQ(client.failure().reason, FailureReason::unexpected_boot_up);
  EXPECT_EQ(client.failure_message(),
            "node 12: unexpected boot-up during SDO configuration: the node reset");
}

TEST(Cia402Drive, SequencesRefusedWhereTheyMakeNoSense) {
  Bench bench;
  DriveClient& client = bench.add(config_for(13));
  EXPECT_FALSE(client.begin_shutdown(0));
  EXPECT_FALSE(client.begin_quick_stop(0));
  EXPECT_FALSE(client.begin_fault_reset(0));
  EXPECT_FALSE(client.begin_enable(0));
  ASSERT_TRUE(client.begin_startup(0));
  EXPECT_FALSE(client.begin_startup(0));
  EXPECT_EQ(client.step(), DriveStep::reset_communication);
}

TEST(Cia402Drive, ManyDrivesStartInParallelAndFailuresStayPerNode) {
  Bench bench;
  bench.add(config_for(1, "master axis 0"));
  bench.add(config_for(2, "master axis 1"));
  bench.add(config_for(3, "slave axis 0"));
  bench.add(config_for(4, "slave axis 1"));
  bench.drive(2).faults().abort_sdo_index = 0x6060;
  bench.drive(2).faults().abort_sdo_code = canopen::sdo_abort::value_range;
  for (std::size_t i = 0; i < bench.size(); ++i) ASSERT_TRUE(bench.client(i).begin_startup(bench.now));
  const int cycles = bench.run_until_idle();
  EXPECT_LT(cycles, 20);  // in parallel: a handful of periods, not four sequential start-ups
  EXPECT_EQ(bench.client(0).step(), DriveStep::operation_enabled);
  EXPECT_EQ(bench.client(1).step(), DriveStep::operation_enabled);
  EXPECT_EQ(bench.client(2).step(), DriveStep::failed);
  EXPECT_EQ(bench.client(3).step(), DriveStep::operation_enabled);
  EXPECT_EQ(
      bench.client(2).failure_message(),
      "node 3 (slave axis 0): SDO write 0x6060:00 = 10 refused: abort 0x06090030 value range of "
      "parameter exceeded");
}

TEST(Cia402Drive, MalformedAndForeignFramesAreCountedAndIgnored) {
  Bench bench;
  DriveClient& client = bench.add(config_for(3));
  bench.drive().faults().silent_sdo_index = 0x6060;  // park the client in the configuration step
  ASSERT_TRUE(client.begin_startup(bench.now));
  bench.cycle();
  bench.cycle();
  ASSERT_EQ(client.step(), DriveStep::configure);
  const auto before = client.counters().frames_ignored;
  // A response for another object, a short SDO, a TPDO before NMT start, a short TPDO1.
  client.on_frame(
      canopen::encode_sdo({canopen::SdoKind::download_response, 3, 0x1017, 0, 0, 0, 0}, false),
      bench.now);
  CanFrame short_sdo =
      canopen::encode_sdo({canopen::SdoKind::download_response, 3, 0x6060, 0, 0, 0, 0}, false);
  short_sdo.size = 5;
  client.on_frame(short_sdo, bench.now);
  const std::array<std::int64_t, 2> tpdo{0x0237, 5};
  client.on_frame(canopen::encode_pdo(default_tpdo1(3), tpdo), bench.now);
  CanFrame short_tpdo = canopen::encode_pdo(default_tpdo1(3), tpdo);
  short_tpdo.size = 3;
  client.on_frame(short_tpdo, bench.now);
  // Other nodes' traffic and unknown ids are not even counted as ours.
  client.on_frame(canopen::encode_heartbeat({4, canopen::NmtState::boot_up}), bench.now);
  CanFrame unknown;
  unknown.id = 0x7FF;
  unknown.size = 8;
  client.on_frame(unknown, bench.now);
  EXPECT_EQ(client.counters().frames_ignored - before, 4U);
  EXPECT_EQ(client.sdo().counters().unexpected_responses, 1U);
  EXPECT_EQ(client.sdo().counters().malformed_responses, 1U);
  EXPECT_EQ(client.step(), DriveStep::configure);
  EXPECT_TRUE(client.sdo().busy());
}

TEST(Cia402Drive, ConfigurationErrorsNameNodeAndField) {
  DriveConfig config = config_for(0);
  EXPECT_THROW({ DriveClient c(config); }, Error);
  config = config_for(3, "slave axis 0");
  config.heartbeat_timeout_ns = 50 * kMs;
  try {
    DriveClient c(config);
    FAIL() << "expected a parameter Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_STREQ(e.what(),
                 "drive node 3 (slave axis 0): heartbeat_timeout (50 ms) must exceed the producer "
                 "time (100 ms)");
  }
  config = config_for(3);
  config.extra_sdo_writes.push_back({0x2000, 1, 5, 8});
  try {
    DriveClient c(config);
    FAIL() << "expected a parameter Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_STREQ(e.what(), "drive node 3: extra SDO write 0x2000:01: size must be 1..4 bytes");
  }
}

// ---- statusword / controlword ------------------------------------------------------------------

TEST(Cia402Statusword, DecodesEveryStateWithItsMask) {
  EXPECT_EQ(decode_statusword(0x0000), DriveState::not_ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0020), DriveState::not_ready_to_switch_on);  // bit 5 don't care
  EXPECT_EQ(decode_statusword(0x0040), DriveState::switch_on_disabled);
  EXPECT_EQ(decode_statusword(0x0260), DriveState::switch_on_disabled);
  EXPECT_EQ(decode_statusword(0x0021), DriveState::ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0231), DriveState::ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0023), DriveState::switched_on);
  EXPECT_EQ(decode_statusword(0x0027), DriveState::operation_enabled);
  EXPECT_EQ(decode_statusword(0x1637), DriveState::operation_enabled);
  EXPECT_EQ(decode_statusword(0x0007), DriveState::quick_stop_active);
  EXPECT_EQ(decode_statusword(0x000F), DriveState::fault_reaction_active);
  EXPECT_EQ(decode_statusword(0x002F), DriveState::fault_reaction_active);
  EXPECT_EQ(decode_statusword(0x0008), DriveState::fault);
  EXPECT_EQ(decode_statusword(0x0028), DriveState::fault);
  EXPECT_EQ(decode_statusword(0x0001), DriveState::unknown);
  EXPECT_EQ(decode_statusword(0x0061), DriveState::unknown);
  EXPECT_TRUE(is_fault(DriveState::fault));
  EXPECT_TRUE(is_fault(DriveState::fault_reaction_active));
  EXPECT_FALSE(is_fault(DriveState::quick_stop_active));
  EXPECT_EQ(state_name(DriveState::operation_enabled), "operation enabled");
}

TEST(Cia402Statusword, ControlwordValues) {
  EXPECT_EQ(controlword::shutdown, 0x06);
  EXPECT_EQ(controlword::switch_on, 0x07);
  EXPECT_EQ(controlword::enable_operation, 0x0F);
  EXPECT_EQ(controlword::disable_voltage, 0x00);
  EXPECT_EQ(controlword::quick_stop, 0x02);
  EXPECT_EQ(controlword::disable_operation, 0x07);
  EXPECT_EQ(controlword::fault_reset, 0x80);
}

// CiA 402's statusword table, with the "don't care" bits 0: what the device side encodes.
TEST(Cia402Statusword, EncodesEveryStateBitExactAndDecodesItBack) {
  struct Row {
    DriveState state;
    std::uint16_t bits;
  };
  const Row table[] = {
      {DriveState::not_ready_to_switch_on, 0x0000}, {DriveState::switch_on_disabled, 0x0040},
      {DriveState::ready_to_switch_on, 0x0021},     {DriveState::switched_on, 0x0023},
      {DriveState::operation_enabled, 0x0027},      {DriveState::quick_stop_active, 0x0007},
      {DriveState::fault_reaction_active, 0x000F},  {DriveState::fault, 0x0008},
  };
  for (const Row& row : table) {
    SCOPED_TRACE(std::string(state_name(row.state)));
    EXPECT_EQ(encode_statusword(row.state), row.bits);
    EXPECT_EQ(decode_statusword(row.bits), row.state);
    // Flags land as given and never change the state; bits of the state's mask in them are ignored.
    for (std::uint32_t flags = 0; flags <= 0xFFFF; ++flags) {
      const std::uint16_t word = encode_statusword(row.state, static_cast<std::uint16_t>(flags));
      ASSERT_EQ(word & 0x6FU, row.bits);
      ASSERT_EQ(word & ~0x6FU, flags & ~0x6FU);
      ASSERT_EQ(decode_statusword(word), row.state);
    }
  }
  EXPECT_EQ(encode_statusword(DriveState::unknown), 0x0008);  // no pattern of its own: fault
  EXPECT_EQ(encode_statusword(DriveState::operation_enabled,
                              statusword_bit::remote | statusword_bit::voltage_enabled),
            0x0237);
  EXPECT_EQ(encode_statusword(DriveState::ready_to_switch_on, 0xFFFF), 0xFFB1);
}

// CiA 402's controlword table: every value of bits 0-3 (the others don't care) to its command.
TEST(Cia402Controlword, DecodesEveryCommandOfTheTable) {
  const ControlCommand by_low_nibble[16] = {
      ControlCommand::disable_voltage,  ControlCommand::disable_voltage,  // 0000, 0001
      ControlCommand::quick_stop,       ControlCommand::quick_stop,       // 0010, 0011
      ControlCommand::disable_voltage,  ControlCommand::disable_voltage,  // 0100, 0101
      ControlCommand::shutdown,         ControlCommand::switch_on,        // 0110, 0111
      ControlCommand::disable_voltage,  ControlCommand::disable_voltage,  // 1000, 1001
      ControlCommand::quick_stop,       ControlCommand::quick_stop,       // 1010, 1011
      ControlCommand::disable_voltage,  ControlCommand::disable_voltage,  // 1100, 1101
      ControlCommand::shutdown,         ControlCommand::enable_operation,  // 1110, 1111
  };
  for (std::uint32_t word = 0; word <= 0xFFFF; ++word) {
    ASSERT_EQ(decode_controlword(static_cast<std::uint16_t>(word)), by_low_nibble[word & 0x0FU])
        << "controlword 0x" << std::hex << word;
  }
  // The client's constants are the table's commands.
  EXPECT_EQ(decode_controlword(controlword::disable_voltage), ControlCommand::disable_voltage);
  EXPECT_EQ(decode_controlword(controlword::quick_stop), ControlCommand::quick_stop);
  EXPECT_EQ(decode_controlword(controlword::shutdown), ControlCommand::shutdown);
  EXPECT_EQ(decode_controlword(controlword::switch_on), ControlCommand::switch_on);
  EXPECT_EQ(decode_controlword(controlword::disable_operation), ControlCommand::switch_on);
  EXPECT_EQ(decode_controlword(controlword::enable_operation), ControlCommand::enable_operation);
  // Fault reset: the rising edge of bit 7 only.
  EXPECT_TRUE(is_fault_reset_edge(controlword::disable_voltage, controlword::fault_reset));
  EXPECT_TRUE(is_fault_reset_edge(0x000F, 0x008F));
  EXPECT_FALSE(is_fault_reset_edge(controlword::fault_reset, controlword::fault_reset));
  EXPECT_FALSE(is_fault_reset_edge(controlword::fault_reset, controlword::disable_voltage));
  EXPECT_FALSE(is_fault_reset_edge(0x0000, 0x007F));
}

// ---- cyclic ------------------------------------------------------------------------------------

TEST(Cia402Cyclic, CommandFrameBytes) {
  const DrivePdo pdo(3);
  const CanFrame frame = pdo.command_frame(0x000F, -1000);
  EXPECT_EQ(frame.id, 0x203U);
  ASSERT_EQ(frame.size, 4);
  EXPECT_EQ(frame.data[0], 0x0F);
  EXPECT_EQ(frame.data[1], 0x00);
  EXPECT_EQ(frame.data[2], 0x18);
  EXPECT_EQ(frame.data[3], 0xFC);
}

TEST(Cia402Cyclic, FeedbackAndFreshness) {
  DrivePdo pdo(3);
  pdo.begin_cycle();
  EXPECT_EQ(pdo.on_frame(frame(0x183, {0x37, 0x02, 0x15, 0xCD, 0x5B, 0x07}), 10), PdoFeed::status);
  EXPECT_TRUE(pdo.feedback().status_fresh);
  EXPECT_FALSE(pdo.feedback().fresh());
  EXPECT_EQ(pdo.on_frame(frame(0x283, {0xFE, 0xFF, 0xFF, 0xFF, 0x0C, 0xFE}), 11), PdoFeed::motion);
  EXPECT_TRUE(pdo.feedback().fresh());
  EXPECT_EQ(pdo.feedback().statusword, 0x0237);
  EXPECT_EQ(pdo.feedback().position_counts, 123456789);
  EXPECT_EQ(pdo.feedback().velocity, -2);
  EXPECT_EQ(pdo.feedback().torque_per_mille, -500);
  EXPECT_EQ(pdo.feedback().status_ns, 10);
  EXPECT_EQ(pdo.feedback().state(), DriveState::operation_enabled);

  EXPECT_EQ(pdo.on_frame(frame(0x183, {0x37, 0x02, 0x15}), 12), PdoFeed::malformed);
  EXPECT_EQ(pdo.on_frame(frame(0x184, {0x37, 0x02, 0x15, 0xCD, 0x5B, 0x07}), 12),
            PdoFeed::not_for_us);
  EXPECT_EQ(pdo.counters().malformed, 1U);
  EXPECT_EQ(pdo.feedback().position_counts, 123456789);  // unchanged by the malformed frame

  pdo.begin_cycle();
  EXPECT_FALSE(pdo.feedback().status_fresh);
  EXPECT_FALSE(pdo.feedback().motion_fresh);
  (void)pdo.on_frame(frame(0x183, {0x37, 0x02, 0, 0, 0, 0}), 13);
  (void)pdo.on_frame(frame(0x183, {0x37, 0x02, 0, 0, 0, 0}), 14);
  EXPECT_EQ(pdo.counters().duplicates, 1U);
}

// TPDO3 (0x380 + node): 0x60FD digital inputs, u32 little-endian; fresh in its own cycle only.
TEST(Cia402Cyclic, Tpdo3CarriesTheDigitalInputsWithItsOwnFreshness) {
  const canopen::PdoMapping t3 = default_tpdo3(3);
  EXPECT_EQ(t3.cob_id, 0x383U);
  ASSERT_EQ(t3.count, 1);
  EXPECT_EQ(t3.entries[0].index, canopen::object::digital_inputs);
  EXPECT_EQ(t3.entries[0].bits, 32);
  DrivePdo pdo(3);
  pdo.begin_cycle();
  EXPECT_EQ(pdo.on_frame(frame(0x383, {0x00, 0x00, 0x01, 0x80}), 20), PdoFeed::inputs);
  EXPECT_TRUE(pdo.feedback().inputs_fresh);
  EXPECT_EQ(pdo.feedback().digital_inputs, 0x80010000U);  // bits 16 and 31
  EXPECT_EQ(pdo.feedback().inputs_ns, 20);
  EXPECT_FALSE(pdo.feedback().status_fresh) << "TPDO3 is not the status";
  EXPECT_EQ(pdo.on_frame(frame(0x383, {0x00, 0x00, 0x01}), 21), PdoFeed::malformed);
  EXPECT_EQ(pdo.feedback().digital_inputs, 0x80010000U);
  EXPECT_EQ(pdo.counters().input_frames, 1U);
  pdo.begin_cycle();
  EXPECT_FALSE(pdo.feedback().inputs_fresh) << "last cycle's TPDO3 is stale";
  EXPECT_EQ(DrivePdo(4).on_frame(frame(0x383, {0, 0, 0, 0}), 22), PdoFeed::not_for_us);
}

// The boot plan maps TPDO3 only when asked (a drive that carries an input) and with write_pdo_mapping.
TEST(Cia402BootPlan, Tpdo3IsMappedOnlyOnADriveThatCarriesAnInput) {
  for (const bool wanted : {false, true}) {
    DriveConfig config;
    config.node = 5;
    config.write_pdo_mapping = true;
    config.tpdo3 = wanted;
    std::vector<std::uint32_t> entries;
    for (const BootTransfer& t : make_boot_plan(config).transfers) {
      if (t.index == canopen::object::tpdo_mapping_of(3) && t.subindex == 1) entries.push_back(t.value);
    }
    EXPECT_EQ(entries, wanted ? std::vector<std::uint32_t>{0x60FD0020U} : std::vector<std::uint32_t>{}) << wanted;
    config.write_pdo_mapping = false;
    for (const BootTransfer& t : make_boot_plan(config).transfers) EXPECT_NE(t.index, canopen::object::tpdo_mapping_of(3));
  }
}

}  // namespace
}  // namespace teleop::drivers::cia402
