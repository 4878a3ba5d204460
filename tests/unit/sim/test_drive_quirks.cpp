// The emulator's quirks of real drives (sim.drives[].quirks): each changes what the drive does,
// observed on the bus (statusword, SDO answers, boot-up, EMCY) and, off, does not.
#include <gtest/gtest.h>

#include <vector>

#include "sdo_bench.hpp"

namespace teleop::sim {
namespace {

using drivers::cia402::DriveState;
using testing::SdoBench;
namespace co = drivers::canopen;

constexpr co::NodeId kNode = 4;
constexpr std::int64_t kMs = 1'000'000;

DriveNodeOptions with(const DriveQuirks& quirks) {
  DriveNodeOptions o;
  o.node = kNode;
  o.quirks = quirks;
  o.sync_timeout_ns = 0;  // no SYNC here: the monitor would fault the drive it enables
  return o;
}

// CST, NMT operational, then shutdown / switch on / enable operation by SDO.
void enable(SdoBench& bench) {
  ASSERT_TRUE(bench.write(0x6060, 0, 10, 1).ok());
  (void)bench.to_node(co::encode_nmt({co::NmtCommand::start, kNode}));
  for (const std::uint32_t cw : {0x06U, 0x07U, 0x0FU}) ASSERT_TRUE(bench.write(0x6040, 0, cw, 2).ok());
}

std::uint16_t statusword(SdoBench& bench) {
  const co::SdoResult& r = bench.read(0x6041, 0);
  EXPECT_TRUE(r.ok());
  return static_cast<std::uint16_t>(r.value);
}

void syncs(SdoBench& bench, int n) {
  for (int i = 0; i < n; ++i) bench.node().on_sync(bench.now());
}

TEST(DriveQuirks, WarningToggles) {
  SdoBench bench(with({.warning_toggle = true}));
  syncs(bench, 63);
  EXPECT_EQ(statusword(bench) & 0x0080U, 0U);
  syncs(bench, 1);
  EXPECT_NE(statusword(bench) & 0x0080U, 0U);
  syncs(bench, 64);
  EXPECT_EQ(statusword(bench) & 0x0080U, 0U);
  SdoBench plain(with({}));
  syncs(plain, 64);
  EXPECT_EQ(statusword(plain) & 0x0080U, 0U);
}

TEST(DriveQuirks, ManufacturerBits) {
  SdoBench bench(with({.manufacturer_bits = true}));
  EXPECT_EQ(statusword(bench) & 0xC100U, 0xC000U);
  syncs(bench, 32);
  EXPECT_EQ(statusword(bench) & 0xC100U, 0xC100U);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);  // the state is unchanged
  EXPECT_EQ(drivers::cia402::decode_statusword(statusword(bench)), DriveState::switch_on_disabled);
}

TEST(DriveQuirks, TargetReachedAndInternalLimitWhileEnabled) {
  SdoBench bench(with({.target_reached = true, .internal_limit = true}));
  EXPECT_EQ(statusword(bench) & 0x0C00U, 0U);
  enable(bench);
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  EXPECT_EQ(statusword(bench) & 0x0C00U, 0x0C00U);
  SdoBench plain(with({}));
  enable(plain);
  EXPECT_EQ(statusword(plain) & 0x0C00U, 0U);  // no clamp, no quirk: neither bit
}

TEST(DriveQuirks, SlowTransitionsShowLate) {
  SdoBench bench(with({.slow_transitions_ms = 50}));
  ASSERT_TRUE(bench.write(0x6060, 0, 10, 1).ok());
  (void)bench.to_node(co::encode_nmt({co::NmtCommand::start, kNode}));
  const std::int64_t t0 = bench.now();
  ASSERT_TRUE(bench.write(0x6040, 0, 0x06, 2).ok());  // shutdown at t0
  bench.node().poll(t0 + 49 * kMs);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  bench.node().poll(t0 + 50 * kMs);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  // Repeating the command (an RPDO every cycle) does not restart the time; the next one does.
  bench.now() = t0 + 60 * kMs;
  ASSERT_TRUE(bench.write(0x6040, 0, 0x0F, 2).ok());  // switch on + enable (3 + 4)
  const std::int64_t t1 = t0 + 60 * kMs;
  bench.now() = t1 + 20 * kMs;
  ASSERT_TRUE(bench.write(0x6040, 0, 0x0F, 2).ok());
  bench.node().poll(t1 + 49 * kMs);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.node().poll(t1 + 51 * kMs);
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
}

TEST(DriveQuirks, FaultAtPowerOnStaysUnlessClearable) {
  SdoBench bench(with({.fault_at_power_on = 0x7305}));
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  EXPECT_EQ(bench.node().last_emcy_code(), 0x7305);  // announced after the boot-up
  EXPECT_EQ(bench.node().counters().emcys_sent, 1U);
  EXPECT_EQ(bench.read(0x603F, 0).value, 0x7305U);
  ASSERT_TRUE(bench.write(0x6040, 0, 0x00, 2).ok());
  ASSERT_TRUE(bench.write(0x6040, 0, 0x80, 2).ok());  // fault reset edge
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  EXPECT_EQ(bench.node().counters().emcys_sent, 2U);  // the cause is still there
  EXPECT_EQ(bench.read(0x603F, 0).value, 0x7305U);

  SdoBench clearable(with({.fault_at_power_on = 0x7305, .fault_clearable = true}));
  ASSERT_TRUE(clearable.write(0x6040, 0, 0x80, 2).ok());
  EXPECT_EQ(clearable.node().drive_state(), DriveState::switch_on_disabled);
  EXPECT_EQ(clearable.read(0x603F, 0).value, 0U);
  // A reset node brings it back: the fault is the drive's, not the session's.
  (void)clearable.to_node(co::encode_nmt({co::NmtCommand::reset_node, kNode}));
  EXPECT_EQ(clearable.node().drive_state(), DriveState::fault);
}

TEST(DriveQuirks, RemoteClearIgnoresTheControlword) {
  SdoBench bench(with({.remote_clear = true}));
  EXPECT_EQ(statusword(bench) & 0x0200U, 0U);
  ASSERT_TRUE(bench.write(0x6060, 0, 10, 1).ok());
  ASSERT_TRUE(bench.write(0x6040, 0, 0x06, 2).ok());  // accepted by SDO, ignored by the drive
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  EXPECT_EQ(bench.node().counters().commands_refused, 1U);
  SdoBench plain(with({}));
  EXPECT_NE(statusword(plain) & 0x0200U, 0U);
}

TEST(DriveQuirks, VoltageMissingRefusesShutdown) {
  SdoBench bench(with({.voltage_missing = true}));
  ASSERT_TRUE(bench.write(0x6060, 0, 10, 1).ok());
  ASSERT_TRUE(bench.write(0x6040, 0, 0x06, 2).ok());
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  EXPECT_EQ(statusword(bench) & 0x0010U, 0U);  // voltage enabled clear
  EXPECT_EQ(drivers::cia402::decode_statusword(statusword(bench)), DriveState::switch_on_disabled);
  SdoBench plain(with({}));
  ASSERT_TRUE(plain.write(0x6040, 0, 0x06, 2).ok());
  EXPECT_EQ(plain.node().drive_state(), DriveState::ready_to_switch_on);
  EXPECT_NE(statusword(plain) & 0x0010U, 0U);
}

TEST(DriveQuirks, LateBootUp) {
  SdoBench bench(with({.late_boot_ms = 300}));
  EXPECT_EQ(bench.node().nmt_state(), co::NmtState::boot_up);
  // Initialising: no answer to SDO.
  EXPECT_TRUE(bench.to_node(co::encode_sdo({co::SdoKind::upload_request, kNode, 0x1000, 0}, true)).empty());
  bench.node().poll(299 * kMs);
  EXPECT_TRUE(bench.frames().empty());
  bench.node().poll(300 * kMs);
  const std::vector<drivers::CanFrame> frames = bench.frames();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].id, 0x700U + kNode);
  EXPECT_EQ(frames[0].data[0], 0x00);
  EXPECT_EQ(bench.node().nmt_state(), co::NmtState::pre_operational);
  EXPECT_TRUE(bench.read(0x1000, 0).ok());
  // A reset communication waits again.
  (void)bench.to_node(co::encode_nmt({co::NmtCommand::reset_communication, kNode}));
  EXPECT_EQ(bench.node().nmt_state(), co::NmtState::boot_up);
}

TEST(DriveQuirks, NoCst) {
  SdoBench bench(with({.no_cst = true}));
  EXPECT_EQ(bench.read(0x6502, 0).value, (1U << 7U) | (1U << 8U));
  EXPECT_EQ(bench.write(0x6060, 0, 10, 1).abort_code, 0x06090030U);
  SdoBench plain(with({}));
  EXPECT_EQ(plain.read(0x6502, 0).value, 1U << 9U);
}

}  // namespace
}  // namespace teleop::sim
