// FeedbackCollector: the one freshness rule (a sample is fresh only if it arrived after this
// cycle's SYNC), the counting of frames for nobody, and bus-off, over a MemoryBus.
#include <gtest/gtest.h>

#include <vector>

#include "teleop/daemon/feedback_collector.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/error_frame.hpp"
#include "teleop/drivers/memory_bus.hpp"

namespace teleop::daemon {
namespace {

class FixedClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() const noexcept override { return now; }
  std::int64_t now = 0;
};

struct Events final : FeedbackCollector::Events {
  void on_bus_off(std::int64_t ns) noexcept override { bus_off_ns.push_back(ns); }
  std::vector<std::int64_t> bus_off_ns;
};

drivers::CanFrame force_frame(std::uint32_t id) {
  drivers::CanFrame f;
  f.id = id;
  f.size = 4;
  f.data[0] = 0x10;  // 16 counts
  return f;
}

drivers::MemoryEndpointOptions endpoint(const char* name) {
  drivers::MemoryEndpointOptions o;
  o.name = name;
  return o;
}

// One bus, a one-axis force sensor (node 0x20, TPDO1 0x1A0), no drives.
struct Bench {
  Bench() : daemon_side(bus.add_endpoint(endpoint("daemon"))), devices(bus.add_endpoint(endpoint("devices"))) {
    ports.push_back(BusPort{&daemon_side, "sim0", true});
    sensor_config.node = 0x20;
    sensor_config.axes = 1;
    sensor_config.raw_type = drivers::ForceRawType::i32;
    sensor.emplace(sensor_config);
    collector.emplace(ports, drivers::canopen::CobIds{}, clock, nullptr);
    collector->set_force_sensor(*sensor, 0);
  }
  void device_sends_at(std::int64_t ns, const drivers::CanFrame& f) {
    bus.set_time_ns(ns);
    ASSERT_EQ(devices.send(f), drivers::SendStatus::sent);
  }

  drivers::MemoryBus bus;
  drivers::CanBus& daemon_side;
  drivers::CanBus& devices;
  std::vector<BusPort> ports;
  FixedClock clock;
  drivers::ForceSensorConfig sensor_config;
  std::optional<drivers::ForceSensorClient> sensor;
  std::optional<FeedbackCollector> collector;
  Events events;
};

TEST(FeedbackCollector, WithoutClientsEverythingIsFresh) {
  Bench b;
  FeedbackCollector empty(b.ports, drivers::canopen::CobIds{}, b.clock, nullptr);
  empty.begin_cycle(1000);
  EXPECT_TRUE(empty.force_fresh());
  EXPECT_TRUE(empty.all_fresh());
  EXPECT_EQ(empty.arrival_ns(), 0);
}

TEST(FeedbackCollector, ASampleAfterThisCyclesSyncIsFresh) {
  Bench b;
  b.collector->begin_cycle(1000);
  b.device_sends_at(1250, force_frame(0x1A0));
  b.collector->collect(1500, b.events);
  EXPECT_TRUE(b.collector->force_fresh());
  EXPECT_TRUE(b.collector->all_fresh());
  EXPECT_EQ(b.collector->arrival_ns(), 250);
  EXPECT_EQ(b.collector->counts().received, 1u);
  EXPECT_EQ(b.collector->counts().ignored, 0u);
}

TEST(FeedbackCollector, ALateAnswerToThePreviousSyncIsStale) {
  Bench b;
  b.device_sends_at(999, force_frame(0x1A0));  // answers the SYNC before, read in this cycle
  b.collector->begin_cycle(1000);
  b.collector->collect(1500, b.events);
  EXPECT_EQ(b.collector->counts().received, 1u);
  EXPECT_FALSE(b.collector->force_fresh());
  EXPECT_FALSE(b.collector->all_fresh());
  EXPECT_EQ(b.collector->arrival_ns(), -1);
}

// The same rule for a drive: its TPDO1 that answers the SYNC before but is read in this cycle is
// not this cycle's position. The axis counts a held cycle (safety.max_missed_cycles applies to it)
// and the cycle's feedback is incomplete; a TPDO1 after the next SYNC is fresh and ends the hold.
TEST(FeedbackCollector, ADrivesLateAnswerToThePreviousSyncIsStale) {
  Bench b;
  drivers::cia402::DriveConfig config;
  config.node = 1;
  config.name = "slave axis 0";
  drivers::cia402::DriveClient drive(config);
  b.collector->add_drive(drive, 0, /*use_drive_velocity=*/false);
  const auto tpdo1 = [&](std::int64_t counts) {
    return drivers::canopen::encode_pdo(drive.cyclic().tpdo1(), std::vector<std::int64_t>{0x0237, counts});
  };
  b.device_sends_at(999, tpdo1(10));           // late: answers the SYNC at 0
  b.device_sends_at(1200, force_frame(0x1A0));  // the sensor is on time
  b.collector->begin_cycle(1000);
  b.collector->collect(1500, b.events);
  EXPECT_EQ(drive.cyclic().counters().status_frames, 1u);  // read, but stale
  EXPECT_FALSE(b.collector->drive_fresh(0));
  EXPECT_FALSE(b.collector->all_fresh());
  EXPECT_EQ(b.collector->arrival_ns(), -1);
  EXPECT_EQ(b.collector->held_cycles(0), 1u);

  b.collector->begin_cycle(2000);
  b.device_sends_at(2100, tpdo1(11));
  b.device_sends_at(2250, force_frame(0x1A0));
  b.collector->collect(2500, b.events);
  EXPECT_TRUE(b.collector->drive_fresh(0));
  EXPECT_TRUE(b.collector->all_fresh());
  EXPECT_EQ(b.collector->arrival_ns(), 250);
  EXPECT_EQ(b.collector->held_cycles(0), 0u);
}

// A sensor whose TPDOs always answer the previous SYNC is missing in every cycle: the one counter
// grows (the safety limit applies to it, as to a drive), and a fresh sample resets it.
TEST(FeedbackCollector, CountsTheCyclesASampleHasBeenMissingLateOnesIncluded) {
  Bench b;
  for (std::int64_t k = 1; k <= 3; ++k) {
    b.device_sends_at(k * 1000 - 1, force_frame(0x1A0));  // late, every time
    b.collector->begin_cycle(k * 1000);
    b.collector->collect(k * 1000 + 500, b.events);
    EXPECT_EQ(b.collector->force_held_cycles(), static_cast<std::uint32_t>(k));
  }
  b.collector->begin_cycle(4000);
  b.device_sends_at(4100, force_frame(0x1A0));
  b.collector->collect(4500, b.events);
  EXPECT_EQ(b.collector->force_held_cycles(), 0u);
  b.collector->begin_cycle(5000);
  b.collector->collect(5500, b.events);
  EXPECT_EQ(b.collector->force_held_cycles(), 1u);
  b.collector->reset_held_cycles();  // a new start
  EXPECT_EQ(b.collector->force_held_cycles(), 0u);
}

TEST(FeedbackCollector, FramesForNobodyAreCountedAnotherMastersSyncsAsForeign) {
  Bench b;
  b.collector->begin_cycle(1000);
  drivers::CanFrame sync;
  sync.id = 0x080;
  b.device_sends_at(1100, sync);                // another master's SYNC (ours never come back)
  b.device_sends_at(1100, force_frame(0x1A5));  // nobody's
  b.collector->collect(1500, b.events);
  EXPECT_EQ(b.collector->counts().received, 2u);
  EXPECT_EQ(b.collector->counts().ignored, 1u);
  EXPECT_EQ(b.collector->counts().foreign, 1u);
}

TEST(FeedbackCollector, BusOffIsReportedWithItsTime) {
  Bench b;
  b.collector->begin_cycle(1000);
  b.device_sends_at(1200, drivers::make_bus_off_error_frame());
  b.collector->collect(1500, b.events);
  EXPECT_EQ(b.collector->counts().error_frames, 1u);
  ASSERT_EQ(b.events.bus_off_ns.size(), 1u);
  EXPECT_EQ(b.events.bus_off_ns[0], 1200);
}

// A bus-off frame lost in a full receive queue cannot be reported; the loss itself is counted.
TEST(FeedbackCollector, FramesTheBusDroppedUnreadAreCounted) {
  Bench b;
  EXPECT_EQ(b.collector->receive_drops(), 0u);
  const std::size_t capacity = endpoint("daemon").queue_capacity;
  for (std::size_t i = 0; i < capacity + 3; ++i) b.device_sends_at(1100, force_frame(0x1A5));
  EXPECT_EQ(b.collector->receive_drops(), 3u);
  b.collector->begin_cycle(1000);
  b.collector->collect(1500, b.events);
  EXPECT_EQ(b.collector->counts().received, capacity);
  EXPECT_EQ(b.collector->receive_drops(), 3u);
}

}  // namespace
}  // namespace teleop::daemon
