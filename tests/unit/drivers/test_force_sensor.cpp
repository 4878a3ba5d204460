// Force-sensor client: raw i16/i32 per axis over one or more TPDOs -> SI.
#include <gtest/gtest.h>

#include <vector>

#include "teleop/drivers/force_sensor.hpp"

namespace teleop::drivers {
namespace {

CanFrame frame_of(std::uint32_t id, std::vector<std::uint8_t> bytes) {
  CanFrame frame;
  frame.id = id;
  frame.size = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) frame.data[i] = bytes[i];
  return frame;
}

TEST(ForceSensor, SingleAxisI32WithScaleAndOffset) {
  ForceSensorConfig config;
  config.node = 0x20;
  config.axes = 1;
  config.raw_type = ForceRawType::i32;
  config.scale[0] = 0.001;  // mN per count
  config.offset[0] = -0.5;
  ForceSensorClient sensor(config);
  EXPECT_EQ(sensor.cob_id(0), 0x1A0U);
  sensor.begin_cycle();
  EXPECT_EQ(sensor.on_frame(frame_of(0x1A0, {0x88, 0x13, 0x00, 0x00}), 7),
            ForceFeed::updated);  // 5000
  EXPECT_TRUE(sensor.sample().fresh);
  EXPECT_EQ(sensor.sample().raw[0], 5000);
  EXPECT_DOUBLE_EQ(sensor.sample().force[0], 4.5);
  EXPECT_EQ(sensor.on_frame(frame_of(0x1A0, {0x18, 0xFC, 0xFF, 0xFF}), 8),
            ForceFeed::updated);  // -1000
  EXPECT_DOUBLE_EQ(sensor.sample().force[0], -1.5);
  EXPECT_EQ(sensor.sample().received_ns, 8);
  EXPECT_EQ(sensor.on_frame(frame_of(0x1A0, {0x18, 0xFC}), 9), ForceFeed::malformed);
  EXPECT_EQ(sensor.on_frame(frame_of(0x1A1, {0x18, 0xFC, 0xFF, 0xFF}), 9), ForceFeed::not_for_us);
  EXPECT_EQ(sensor.on_frame(frame_of(0x720, {0x00}), 9), ForceFeed::state);       // its boot-up
  EXPECT_EQ(sensor.on_frame(frame_of(0x720, {0x05}), 9), ForceFeed::state);       // its heartbeat
  EXPECT_EQ(sensor.on_frame(frame_of(0x721, {0x05}), 9), ForceFeed::not_for_us);  // another node's
  EXPECT_DOUBLE_EQ(sensor.sample().force[0], -1.5);
  EXPECT_EQ(sensor.counters().malformed, 1U);
  sensor.begin_cycle();
  EXPECT_FALSE(sensor.sample().fresh);
  sensor.begin_cycle();
  EXPECT_EQ(sensor.sample().cycles_without_update, 1U);
}

TEST(ForceSensor, ThreeAxesI32SpanTwoTpdosAndFreshNeedsBoth) {
  ForceSensorConfig config;
  config.node = 0x21;
  config.axes = 3;
  config.raw_type = ForceRawType::i32;
  config.first_tpdo = 2;
  config.scale = {0.01, 0.02, 0.5, 1, 1, 1};
  ForceSensorClient sensor(config);
  ASSERT_EQ(sensor.frame_count(), 2U);
  EXPECT_EQ(sensor.cob_id(0), 0x2A1U);
  EXPECT_EQ(sensor.cob_id(1), 0x3A1U);
  sensor.begin_cycle();
  EXPECT_EQ(sensor.on_frame(frame_of(0x2A1, {100, 0, 0, 0, 0x9C, 0xFF, 0xFF, 0xFF}), 1),
            ForceFeed::updated);
  EXPECT_FALSE(sensor.sample().fresh);
  EXPECT_EQ(sensor.on_frame(frame_of(0x3A1, {0x04, 0, 0, 0, 0}), 2),
            ForceFeed::malformed);  // 5 bytes
  EXPECT_EQ(sensor.on_frame(frame_of(0x3A1, {0x04, 0, 0, 0}), 2), ForceFeed::updated);
  EXPECT_TRUE(sensor.sample().fresh);
  EXPECT_DOUBLE_EQ(sensor.sample().force[0], 1.0);
  EXPECT_DOUBLE_EQ(sensor.sample().force[1], -2.0);
  EXPECT_DOUBLE_EQ(sensor.sample().force[2], 2.0);
}

TEST(ForceSensor, I16AxesPackFourPerFrame) {
  ForceSensorConfig config;
  config.node = 0x22;
  config.axes = 2;
  config.raw_type = ForceRawType::i16;
  config.scale = {0.1, 0.1, 1, 1, 1, 1};
  config.offset = {1.0, 0, 0, 0, 0, 0};
  ForceSensorClient sensor(config);
  ASSERT_EQ(sensor.frame_count(), 1U);
  sensor.begin_cycle();
  EXPECT_EQ(sensor.on_frame(frame_of(0x1A2, {0x00, 0x80, 0xFF, 0x7F}), 1), ForceFeed::updated);
  EXPECT_DOUBLE_EQ(sensor.sample().force[0], -32768 * 0.1 + 1.0);
  EXPECT_DOUBLE_EQ(sensor.sample().force[1], 32767 * 0.1);
}

TEST(ForceSensor, RejectsImpossibleConfigurations) {
  ForceSensorConfig config;
  config.node = 0x22;
  config.axes = 6;
  config.raw_type = ForceRawType::i32;
  config.first_tpdo = 3;  // 6 i32 axes need 3 TPDOs: 3, 4, 5
  try {
    ForceSensorClient sensor(config);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "force sensor node 34: 6 axes need 3 TPDOs starting at TPDO3, beyond TPDO4");
  }
  config.first_tpdo = 1;
  config.scale[4] = 0;
  EXPECT_THROW({ ForceSensorClient sensor(config); }, std::invalid_argument);
  config = {};
  EXPECT_THROW({ ForceSensorClient sensor(config); }, std::invalid_argument);  // node 0
}

}  // namespace
}  // namespace teleop::drivers
