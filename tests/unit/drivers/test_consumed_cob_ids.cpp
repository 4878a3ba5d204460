// consumed_cob_ids() of DriveClient and ForceSensorClient: the ids a receiver routes to the client
// (the daemon's FeedbackCollector). Pinned for the default bases, and checked against on_frame()
// itself for custom ones: no frame on an id outside the list is acted on, and every id in the list
// has a frame that is.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "frame_shapes.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::drivers {
namespace {

// Shifted bases, none overlapping for nodes up to 127.
canopen::CobIds custom_ids() {
  canopen::CobIds ids;
  ids.emcy_base = 0x040;
  ids.tpdo_base = {0x1C0, 0x2C0, 0x3C0, 0x4C0};
  ids.sdo_response_base = 0x5C0;
  ids.heartbeat_base = 0x740;
  return ids;
}

cia402::DriveConfig drive_config(canopen::NodeId node, const canopen::CobIds& ids) {
  cia402::DriveConfig config;
  config.node = node;
  config.name = "axis";
  config.cob_ids = ids;
  return config;
}

ForceSensorConfig sensor_config(canopen::NodeId node, const canopen::CobIds& ids) {
  ForceSensorConfig config;
  config.node = node;
  config.cob_ids = ids;
  config.axes = 3;  // i32: two TPDOs
  config.raw_type = ForceRawType::i32;
  config.first_tpdo = 2;
  return config;
}

std::vector<CanFrame> shapes_on(std::uint32_t id) { return test::frame_shapes_on(id, 0x10); }

template <typename Ids>
bool contains(const Ids& ids, std::uint32_t id) {
  return std::find(ids.begin(), ids.end(), id) != ids.end();
}

TEST(ConsumedCobIds, DriveListsHeartbeatEmcySdoResponseAndItsTpdos) {
  const cia402::DriveClient client(drive_config(3, {}));
  const std::array<std::uint16_t, 6> expected{0x703, 0x083, 0x583, 0x183, 0x283, 0x383};
  EXPECT_EQ(client.consumed_cob_ids(), expected);
  const cia402::DriveClient custom(drive_config(3, custom_ids()));
  const std::array<std::uint16_t, 6> shifted{0x743, 0x043, 0x5C3, 0x1C3, 0x2C3, 0x3C3};
  EXPECT_EQ(custom.consumed_cob_ids(), shifted);
}

TEST(ConsumedCobIds, ForceSensorListsItsHeartbeatAndEachOfItsTpdos) {
  const ForceSensorClient sensor(sensor_config(0x20, {}));
  const auto ids = sensor.consumed_cob_ids();
  EXPECT_EQ(std::vector<std::uint16_t>(ids.begin(), ids.end()), (std::vector<std::uint16_t>{0x720, 0x2A0, 0x3A0}));
  ForceSensorConfig one = sensor_config(0x20, {});
  one.axes = 1;
  one.first_tpdo = 1;
  const auto single = ForceSensorClient(one).consumed_cob_ids();  // a temporary's list is a value
  EXPECT_EQ(std::vector<std::uint16_t>(single.begin(), single.end()), (std::vector<std::uint16_t>{0x720, 0x1A0}));
}

TEST(ConsumedCobIds, DriveActsOnExactlyTheListedIds) {
  for (const canopen::CobIds& ids : {canopen::CobIds{}, custom_ids()}) {
    cia402::DriveClient client(drive_config(3, ids));
    const auto listed = client.consumed_cob_ids();
    for (std::uint32_t id = 0; id < 0x800; ++id) {
      bool acted = false;
      for (const CanFrame& f : shapes_on(id)) acted = client.on_frame(f, 0) != cia402::DriveFeed::not_for_us || acted;
      EXPECT_EQ(acted, contains(listed, id)) << std::hex << "COB-ID 0x" << id;
    }
  }
}

TEST(ConsumedCobIds, ForceSensorActsOnExactlyTheListedIds) {
  for (const canopen::CobIds& ids : {canopen::CobIds{}, custom_ids()}) {
    ForceSensorClient sensor(sensor_config(0x20, ids));
    const auto listed = sensor.consumed_cob_ids();
    for (std::uint32_t id = 0; id < 0x800; ++id) {
      bool acted = false;
      for (const CanFrame& f : shapes_on(id)) acted = sensor.on_frame(f, 0) != ForceFeed::not_for_us || acted;
      EXPECT_EQ(acted, contains(listed, id)) << std::hex << "COB-ID 0x" << id;
    }
  }
}

}  // namespace
}  // namespace teleop::drivers
