// FeedbackCollector's routing table (docs/design.md "The route of one sample"): every COB-ID a
// client consumes reaches that client and no other, a frame on any other id reaches nobody and
// is counted as ignored, two clients on one id are a start-up error naming both, and collect()
// still allocates nothing.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "frame_shapes.hpp"
#include "allocation_counter.hpp"
#include "teleop/daemon/feedback_collector.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/error_frame.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {
namespace {

using drivers::CanFrame;
using drivers::ForceSensorClient;
using drivers::cia402::DriveClient;

class FixedClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() const noexcept override { return 0; }
};

struct Events final : FeedbackCollector::Events {
  void on_bus_off(std::int64_t /*ns*/) noexcept override {}
};

drivers::MemoryEndpointOptions endpoint(const char* name) {
  drivers::MemoryEndpointOptions o;
  o.name = name;
  return o;
}

drivers::cia402::DriveConfig drive_config(drivers::canopen::NodeId node, const char* name,
                                          const drivers::canopen::CobIds& ids = {}) {
  drivers::cia402::DriveConfig c;
  c.node = node;
  c.name = name;
  c.cob_ids = ids;
  return c;
}

drivers::ForceSensorConfig sensor_config(const drivers::canopen::CobIds& ids = {}) {
  drivers::ForceSensorConfig c;
  c.node = 0x20;
  c.cob_ids = ids;
  c.axes = 3;  // i32: TPDO1 and TPDO2
  c.raw_type = drivers::ForceRawType::i32;
  return c;
}

// One simulated bus: the daemon's endpoint and the devices'.
struct Wire {
  drivers::MemoryBus bus;
  drivers::CanBus& daemon_side = bus.add_endpoint(endpoint("daemon"));
  drivers::CanBus& devices = bus.add_endpoint(endpoint("devices"));
};

// Bus 0 ("sim0"): drives node 1 and node 2 and the force sensor (node 0x20); bus 1 ("sim1"): a
// drive with node 1 again (same ids, other bus).
struct Bench {
  Bench() {
    for (std::size_t b = 0; b < 2; ++b) {
      wires.push_back(std::make_unique<Wire>());
      ports.push_back(BusPort{&wires.back()->daemon_side, b == 0 ? "sim0" : "sim1", true});
    }
    drives.push_back(std::make_unique<DriveClient>(drive_config(1, "master axis 0")));
    drives.push_back(std::make_unique<DriveClient>(drive_config(2, "slave axis 0")));
    drives.push_back(std::make_unique<DriveClient>(drive_config(1, "master axis 1")));
    sensor.emplace(sensor_config());
    collector.emplace(ports, drivers::canopen::CobIds{}, clock, nullptr);
    for (std::size_t i = 0; i < drives.size(); ++i) collector->add_drive(*drives[i], bus_of_drive[i], false);
    collector->set_force_sensor(*sensor, 0);
  }

  // The client on `bus` that lists `id`: a drive's index, drives.size() for the sensor, or none.
  [[nodiscard]] std::optional<std::size_t> owner(std::size_t bus, std::uint32_t id) const {
    std::optional<std::size_t> found;
    for (std::size_t i = 0; i < drives.size(); ++i) {
      if (bus_of_drive[i] != bus) continue;
      for (const std::uint16_t listed : drives[i]->consumed_cob_ids()) {
        if (listed == id) found = i;
      }
    }
    if (bus == 0) {
      for (const std::uint16_t listed : sensor->consumed_cob_ids()) {
        if (listed == id) found = drives.size();
      }
    }
    return found;
  }

  // A drive's RPDO1 on `bus`: only another master sends it (counted foreign, like its SYNC).
  [[nodiscard]] bool our_command(std::size_t bus, std::uint32_t id) const {
    for (std::size_t i = 0; i < drives.size(); ++i) {
      if (bus_of_drive[i] == bus && drives[i]->cyclic().rpdo1().cob_id == id) return true;
    }
    return false;
  }

  // What each client shows of the frames it got: counters, decoded values, step.
  [[nodiscard]] std::vector<std::vector<std::int64_t>> digests() const {
    std::vector<std::vector<std::int64_t>> all;
    for (const auto& d : drives) {
      const auto& c = d->counters();
      const auto& sdo = d->sdo().counters();
      const auto& pdo = d->cyclic().counters();
      const auto& fb = d->cyclic().feedback();
      const auto emcy = d->last_emcy();
      all.push_back({static_cast<std::int64_t>(c.frames_ignored), static_cast<std::int64_t>(c.emergencies),
                     static_cast<std::int64_t>(sdo.unexpected_responses),
                     static_cast<std::int64_t>(sdo.other_node_responses),
                     static_cast<std::int64_t>(sdo.malformed_responses),
                     static_cast<std::int64_t>(sdo.aborts_received), static_cast<std::int64_t>(pdo.status_frames),
                     static_cast<std::int64_t>(pdo.motion_frames), static_cast<std::int64_t>(pdo.malformed),
                     static_cast<std::int64_t>(pdo.duplicates), fb.statusword, fb.position_counts, fb.velocity,
                     fb.torque_per_mille, emcy ? emcy->error_code : -1, static_cast<std::int64_t>(d->step())});
    }
    const auto& sc = sensor->counters();
    std::vector<std::int64_t> s{static_cast<std::int64_t>(sc.frames), static_cast<std::int64_t>(sc.malformed),
                                sensor->sample().received_ns};
    for (const std::int32_t raw : sensor->sample().raw) s.push_back(raw);
    all.push_back(s);
    return all;
  }

  void deliver(std::size_t bus, const CanFrame& f, std::int64_t ns) {
    wires[bus]->bus.set_time_ns(ns);
    ASSERT_EQ(wires[bus]->devices.send(f), drivers::SendStatus::sent);
    collector->collect(ns, events);
  }

  std::vector<std::unique_ptr<Wire>> wires;
  std::vector<BusPort> ports;
  FixedClock clock;
  std::vector<std::unique_ptr<DriveClient>> drives;
  std::vector<std::size_t> bus_of_drive{0, 0, 1};
  std::optional<ForceSensorClient> sensor;
  std::optional<FeedbackCollector> collector;
  Events events;
};

std::vector<CanFrame> shapes_on(std::uint32_t id) { return test::frame_shapes_on(id, static_cast<std::uint8_t>(id)); }

std::string hex(std::uint32_t id) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%03X", id);
  return text;
}

TEST(FrameRouting, EveryRegisteredCobIdReachesItsClientOnlyAndOthersNobody) {
  Bench b;
  b.collector->begin_cycle(0);
  std::int64_t now = 0;
  std::size_t registered = 0;
  for (std::size_t bus = 0; bus < 2; ++bus) {
    for (std::uint32_t id = 0; id < 0x800; ++id) {
      const auto owner = b.owner(bus, id);
      const bool sync = id == drivers::canopen::CobIds{}.sync;
      const bool command = b.our_command(bus, id);
      if (owner) ++registered;
      bool reached = false;
      for (const CanFrame& f : shapes_on(id)) {
        const auto before = b.digests();
        const std::uint64_t ignored = b.collector->counts().ignored;
        b.deliver(bus, f, ++now);
        const auto after = b.digests();
        const bool taken = b.collector->counts().ignored == ignored;
        for (std::size_t k = 0; k < after.size(); ++k) {
          if (owner && k == *owner) {
            reached = reached || taken || after[k] != before[k];
          } else {
            EXPECT_EQ(after[k], before[k]) << "bus " << bus << " " << hex(id) << " size " << int{f.size}
                                           << " reached client " << k;
          }
        }
        if (!owner) {
          const bool foreign = (sync && f.size <= 1) || command;
          EXPECT_EQ(taken, foreign) << "bus " << bus << " " << hex(id) << " size " << int{f.size};
        }
      }
      if (owner) {
        EXPECT_TRUE(reached) << "bus " << bus << " " << hex(id) << " never reached client " << *owner;
      }
    }
  }
  EXPECT_EQ(registered, 6u + 6u + 3u + 6u);  // two drives and the sensor on sim0, one drive on sim1
  EXPECT_EQ(b.collector->counts().received, 2u * 0x800u * shapes_on(0).size());
  // Another master's frames: each SYNC shape of at most one byte on both buses, and every shape
  // on the three RPDO1s.
  std::uint64_t sync_shapes = 0;
  for (const CanFrame& f : shapes_on(drivers::canopen::CobIds{}.sync)) sync_shapes += f.size <= 1 ? 1 : 0;
  EXPECT_EQ(b.collector->counts().foreign, 2 * sync_shapes + 3 * shapes_on(0x201).size());
}

// The frames the daemon's clean bus carries are each taken by their client (none ignored), the
// known garbage (a node's id in the low bits of no service of it) by nobody.
TEST(FrameRouting, ServicesOfEachClientAreTakenGarbageIsNot) {
  Bench b;
  b.collector->begin_cycle(0);
  namespace co = drivers::canopen;
  b.deliver(0, co::encode_heartbeat({1, co::NmtState::pre_operational}), 1);
  b.deliver(0, co::encode_heartbeat({0x20, co::NmtState::operational}), 2);
  b.deliver(0, co::encode_emcy({2, 0x2310, 0x03, {}}), 3);
  b.deliver(1, co::encode_emcy({1, 0x3210, 0x05, {}}), 4);
  CanFrame tpdo2 = co::encode_pdo(b.drives[0]->cyclic().tpdo2(), std::vector<std::int64_t>{1234, 56});
  b.deliver(0, tpdo2, 5);
  CanFrame force = co::encode_pdo(b.sensor->tpdo(1), std::vector<std::int64_t>{-7});
  b.deliver(0, force, 6);
  CanFrame sync;
  sync.id = 0x080;
  b.deliver(1, sync, 7);
  EXPECT_EQ(b.collector->counts().ignored, 0u);
  EXPECT_EQ(b.drives[1]->last_emcy()->error_code, 0x2310);
  EXPECT_EQ(b.drives[2]->last_emcy()->error_code, 0x3210);
  EXPECT_FALSE(b.drives[0]->last_emcy());
  EXPECT_EQ(b.drives[0]->cyclic().feedback().velocity, 1234);
  EXPECT_EQ(b.drives[2]->cyclic().counters().motion_frames, 0u);  // node 1 on the other bus
  EXPECT_EQ(b.sensor->sample().raw[2], -7);
  CanFrame garbage;
  garbage.id = 0x681;  // node 1 in the low bits, SDO request range: nobody's
  garbage.size = 3;
  b.deliver(0, garbage, 8);
  b.deliver(0, tpdo2, 9);  // node 1's TPDO2 again: taken (a duplicate, the newer one wins)
  tpdo2.id = 0x282;        // node 2's TPDO2, but on bus 1: nobody there
  b.deliver(1, tpdo2, 10);
  EXPECT_EQ(b.collector->counts().ignored, 2u);
  EXPECT_EQ(b.collector->counts().received, 10u);
  EXPECT_EQ(b.collector->counts().foreign, 1u);  // the SYNC: another master's
  b.deliver(0, b.drives[1]->cyclic().command_frame(0x000F, 100), 11);  // an RPDO1 to node 2
  EXPECT_EQ(b.collector->counts().foreign, 2u);
  EXPECT_EQ(b.collector->counts().ignored, 2u);
}

// Custom COB-ID bases can put two objects on one id; the table refuses, naming both, and keeps
// what it had.
TEST(FrameRouting, TwoClientsOnOneCobIdAreAStartUpErrorNamingBoth) {
  drivers::canopen::CobIds ids;
  ids.heartbeat_base = 0x17F;  // node 2's heartbeat 0x181 is node 1's TPDO1
  Wire wire;
  const std::vector<BusPort> ports{BusPort{&wire.daemon_side, "sim0", true}};
  FixedClock clock;
  FeedbackCollector collector(ports, ids, clock, nullptr);
  DriveClient first(drive_config(1, "master axis 0", ids));
  DriveClient second(drive_config(2, "slave axis 0", ids));
  collector.add_drive(first, 0, false);
  try {
    collector.add_drive(second, 0, false);
    FAIL() << "the clash was not detected";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::usage);
    const std::string what = e.what();
    EXPECT_NE(what.find("0x181"), std::string::npos) << what;
    EXPECT_NE(what.find("bus sim0"), std::string::npos) << what;
    EXPECT_NE(what.find("node 1 (master axis 0)"), std::string::npos) << what;
    EXPECT_NE(what.find("node 2 (slave axis 0)"), std::string::npos) << what;
    EXPECT_NE(what.find("for both node 1 (master axis 0) TPDO1 and node 2 (slave axis 0) heartbeat"), std::string::npos)
        << what;
  }
  // Nothing of the refused drive entered the table: its TPDO1 (0x182) is nobody's.
  Events events;
  ASSERT_EQ(wire.devices.send(drivers::canopen::encode_pdo(second.cyclic().tpdo1(), std::vector<std::int64_t>{0, 0})),
            drivers::SendStatus::sent);
  collector.collect(0, events);
  EXPECT_EQ(collector.counts().ignored, 1u);
  EXPECT_EQ(second.cyclic().counters().status_frames, 0u);

  // A force sensor on a drive's id, and a client on the SYNC id.
  drivers::canopen::CobIds on_tpdo = {};
  on_tpdo.tpdo_base[0] = 0x161;  // the sensor's TPDO1, 0x161 + 0x20, is node 1's TPDO1 0x181
  FeedbackCollector plain(ports, {}, clock, nullptr);
  DriveClient node1(drive_config(1, "master axis 0"));
  plain.add_drive(node1, 0, false);
  ForceSensorClient sensor(sensor_config(on_tpdo));
  try {
    plain.set_force_sensor(sensor, 0);
    FAIL() << "the clash was not detected";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("node 1 (master axis 0) TPDO1 and force sensor node 32 TPDO1"), std::string::npos) << what;
  }
  drivers::canopen::CobIds on_sync;
  on_sync.emcy_base = 0x07F;  // node 1's EMCY on 0x080, the SYNC
  DriveClient emcy_on_sync(drive_config(1, "master axis 0", on_sync));
  FeedbackCollector another(ports, {}, clock, nullptr);
  try {
    another.add_drive(emcy_on_sync, 0, false);
    FAIL() << "the clash was not detected";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("both SYNC and node 1 (master axis 0) EMCY"), std::string::npos) << what;
  }
}

TEST(FrameRouting, CollectAllocatesNothing) {
  Bench b;
  std::int64_t now = 0;
  std::uint64_t allocations = 0;
  for (int round = 0; round < 20; ++round) {
    for (std::uint32_t k = 0; k < 200; ++k) {
      CanFrame f;
      f.id = (k * 37U + static_cast<std::uint32_t>(round)) % 0x800U;  // registered, SYNC and garbage
      f.size = static_cast<std::uint8_t>(k % 9);
      f.data[0] = k % 2 ? 0x05 : 0x60;
      f.extended = k % 50 == 0;
      ASSERT_EQ(b.wires[k % 2]->devices.send(k % 97 == 0 ? drivers::make_bus_off_error_frame() : f),
                drivers::SendStatus::sent);
    }
    now += 1000;
    testing::AllocationScope scope;
    b.collector->begin_cycle(now);
    b.collector->collect(now + 500, b.events);
    allocations += scope.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(b.collector->counts().received, 20u * 200u);
  EXPECT_GT(b.collector->counts().ignored, 0u);
}

}  // namespace
}  // namespace teleop::daemon
