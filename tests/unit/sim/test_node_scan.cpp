// The bus scan (drivers/canopen/node_scan.hpp) against the emulated devices of paper-sim.yaml over
// a MemoryBus, in virtual time: the emulator knows what each node is, the scan must say the same.
#include <gtest/gtest.h>

#include <array>
#include <memory>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/canopen/node_scan.hpp"
#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"

namespace {

using namespace teleop;
using drivers::canopen::NmtState;
using drivers::canopen::NodeReport;
namespace object = drivers::canopen::object;

constexpr std::int64_t kMs = 1'000'000;

// paper-sim's emulated drives, the slave with a real drive's identity.
sim::EmulatorSetup paper_setup() {
  sim::EmulatorSetup setup = sim::emulator_setup(config::load_teleopd_config(TELEOP_CONFIG_EXAMPLES_DIR "/paper-sim.yaml"));
  setup.slave[0].identity = {0xFB, 0x63050000, 0x00020001, 1234};
  return setup;
}

class ScanBench {
 public:
  explicit ScanBench(const sim::EmulatorSetup& setup)
      : tool_(bus_.add_endpoint(named("tool"))) {
    std::array<drivers::CanBus*, 1> buses{&bus_.add_endpoint(named("devices"))};
    emulator_ = std::make_unique<sim::DeviceEmulator>(setup, buses);
  }
  sim::DeviceEmulator& emulator() { return *emulator_; }
  drivers::CanBus& tool() { return tool_; }
  std::int64_t now() const { return now_; }
  // Runs the emulator a millisecond at a time until `until`, handing its frames to `on_frame`.
  template <typename OnFrame>
  void run_until(std::int64_t until, OnFrame&& on_frame) {
    while (now_ < until) {
      now_ += kMs;
      bus_.set_time_ns(now_);
      emulator_->poll(now_);
      drivers::ReceivedFrame rx;
      while (tool_.receive(rx, 0) == drivers::ReceiveStatus::frame) on_frame(rx.frame);
    }
  }
  std::vector<NodeReport> scan(const drivers::canopen::NodeScanOptions& options = {}) {
    drivers::canopen::NodeScan scan(options);
    scan.start(now_);
    const std::int64_t limit = now_ + 60'000 * kMs;
    while (!scan.done() && now_ < limit) {
      while (const auto frame = scan.take_frame()) EXPECT_EQ(tool_.send(*frame), drivers::SendStatus::sent);
      run_until(now_ + kMs, [&](const drivers::CanFrame& f) { scan.on_frame(f, now_); });
      scan.poll(now_);
    }
    EXPECT_TRUE(scan.done()) << "the scan did not end within a minute of virtual time";
    return scan.reports();
  }

 private:
  static drivers::MemoryEndpointOptions named(const char* name) {
    drivers::MemoryEndpointOptions o;
    o.name = name;
    o.queue_capacity = 1024;
    return o;
  }
  drivers::MemoryBus bus_;
  drivers::MemoryBus::Endpoint& tool_;
  std::unique_ptr<sim::DeviceEmulator> emulator_;
  std::int64_t now_ = 0;
};

const NodeReport* find(const std::vector<NodeReport>& reports, int node) {
  for (const auto& r : reports) {
    if (r.node == node) return &r;
  }
  return nullptr;
}

TEST(NodeScan, ListsWhatTheEmulatorIsAndNothingElse) {
  const sim::EmulatorSetup setup = paper_setup();
  ScanBench bench(setup);
  const auto reports = bench.scan();
  // Two drives and the force sensor; every other id of 1..127 is silent.
  ASSERT_EQ(reports.size(), 3U);
  const sim::DriveNode& slave = bench.emulator().slave_drive(0);
  const sim::DriveNode& master = bench.emulator().master_drive(0);
  for (const sim::DriveNode* drive : {&master, &slave}) {
    const NodeReport* r = find(reports, drive->node());
    ASSERT_NE(r, nullptr) << "node " << int{drive->node()};
    EXPECT_TRUE(r->answered_sdo);
    ASSERT_TRUE(r->device_type.ok());
    EXPECT_EQ(r->device_type.result.value, drive->options().device_type);
    ASSERT_TRUE(r->supported_modes.ok());
    EXPECT_EQ(r->supported_modes.result.value, sim::DriveNode::kModeBitCst);  // no quirk: CST alone
    EXPECT_EQ(r->name.text, drive->options().device_name);
    EXPECT_TRUE(r->name.result.segmented);  // 29 bytes: a segmented upload
    EXPECT_EQ(r->identity[0].result.value, drive->options().identity.vendor);
    EXPECT_EQ(r->identity[1].result.value, drive->options().identity.product);
    EXPECT_EQ(r->identity[2].result.value, drive->options().identity.revision);
    EXPECT_EQ(r->identity[3].result.value, drive->options().identity.serial.value_or(drive->node()));
    // The emulator boots when first polled (during the scan): its boot-up gives the state.
    EXPECT_TRUE(r->boot_up_heard);
    EXPECT_EQ(r->nmt_state, NmtState::pre_operational);
  }
  EXPECT_EQ(find(reports, slave.node())->identity[0].result.value, 0xFBU);
  // The force sensor has no dictionary: it answers 0x1000 with an abort, and is there.
  const NodeReport* sensor = find(reports, setup.force_sensor->sensor.node);
  ASSERT_NE(sensor, nullptr);
  EXPECT_TRUE(sensor->answered_sdo);
  EXPECT_EQ(sensor->device_type.result.abort_code, drivers::canopen::sdo_abort::no_object);
  // 0x1018:1 missing: 2-4 were not asked.
  EXPECT_EQ(sensor->identity[1].result.status, drivers::canopen::SdoStatus::idle);
}

TEST(NodeScan, ParallelTransfersAreNotSlowerThanTheTimeoutsNeed) {
  // 124 absent ids at 16 in flight: 8 rounds of the 100 ms timeout, plus the three nodes' reads.
  ScanBench bench(paper_setup());
  const std::int64_t start = bench.now();
  drivers::canopen::NodeScanOptions options;
  const auto reports = bench.scan(options);
  EXPECT_EQ(reports.size(), 3U);
  EXPECT_LE(bench.now() - start, 9 * options.sdo_timeout_ns);
  // One at a time it takes the 124 timeouts one after another (the control of the bound above).
  ScanBench serial(paper_setup());
  options.max_in_flight = 1;
  const std::int64_t serial_start = serial.now();
  EXPECT_EQ(serial.scan(options).size(), 3U);
  EXPECT_GE(serial.now() - serial_start, 124 * options.sdo_timeout_ns);
}

TEST(NodeScan, AStoppedNodeIsListedByItsHeartbeatAndItsStateIsTheHeartbeats) {
  const sim::EmulatorSetup setup = paper_setup();
  ScanBench bench(setup);
  bench.run_until(10 * kMs, [](const drivers::CanFrame&) {});
  // The master drive heartbeats every 50 ms; the slave is stopped (NMT), heartbeating every 20 ms.
  const auto master = bench.emulator().master_drive(0).node();
  const auto slave = bench.emulator().slave_drive(0).node();
  drivers::canopen::SdoClient to_master(master), to_slave(slave);
  auto write = [&](drivers::canopen::SdoClient& client, std::uint32_t ms) {
    ASSERT_EQ(bench.tool().send(*client.start_download(object::producer_heartbeat_time, 0, ms, 2, bench.now())),
              drivers::SendStatus::sent);
    bench.run_until(bench.now() + 5 * kMs, [&](const drivers::CanFrame& f) { (void)client.on_frame(f); });
    ASSERT_TRUE(client.result().ok()) << describe(client.result());
  };
  write(to_master, 50);
  write(to_slave, 20);
  ASSERT_EQ(bench.tool().send(drivers::canopen::encode_nmt({drivers::canopen::NmtCommand::stop, slave})),
            drivers::SendStatus::sent);
  bench.run_until(bench.now() + 5 * kMs, [](const drivers::CanFrame&) {});
  const auto reports = bench.scan();
  const NodeReport* m = find(reports, master);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->nmt_state, NmtState::pre_operational);
  EXPECT_FALSE(m->boot_up_heard);  // booted before the scan: the state is its heartbeat's
  EXPECT_EQ(m->heartbeat_time.result.value, 50U);
  const NodeReport* s = find(reports, slave);
  ASSERT_NE(s, nullptr) << "a stopped node that heartbeats must be listed";
  EXPECT_FALSE(s->answered_sdo);  // NMT stopped: no SDO
  EXPECT_EQ(s->nmt_state, NmtState::stopped);
  EXPECT_GT(s->heartbeats, 0U);
}

}  // namespace
