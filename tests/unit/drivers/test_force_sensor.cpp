// Force-sensor client: raw i16/i32 per axis over one or more TPDOs -> SI.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <vector>

#include "teleop/drivers/force_sensor.hpp"
#include "teleop/error.hpp"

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

// The layout both sides use (the emulated sensor encodes with tpdo()): byte-exact per width.
TEST(ForceSensor, TpdoLayoutIsByteExactForBothWidths) {
  ForceSensorConfig config;
  config.node = 0x23;
  config.axes = 5;
  config.raw_type = ForceRawType::i16;  // four per frame: TPDO1 axes 0..3, TPDO2 axis 4
  ForceSensorClient narrow(config);
  ASSERT_EQ(narrow.frame_count(), 2U);
  EXPECT_EQ(narrow.tpdo(0).cob_id, 0x1A3U);
  EXPECT_EQ(narrow.tpdo(0).count, 4);
  EXPECT_EQ(narrow.tpdo(1).cob_id, 0x2A3U);
  EXPECT_EQ(narrow.tpdo(1).count, 1);
  const std::array<std::int64_t, 4> first{1, -1, 32767, -32768};
  const CanFrame a = canopen::encode_pdo(narrow.tpdo(0), first);
  ASSERT_EQ(a.size, 8);
  const std::vector<std::uint8_t> a_bytes(a.data.begin(), a.data.begin() + a.size);
  EXPECT_EQ(a_bytes, (std::vector<std::uint8_t>{0x01, 0x00, 0xFF, 0xFF, 0xFF, 0x7F, 0x00, 0x80}));
  const std::array<std::int64_t, 1> second{-2};
  const CanFrame b = canopen::encode_pdo(narrow.tpdo(1), second);
  ASSERT_EQ(b.size, 2);
  EXPECT_EQ(b.data[0], 0xFE);
  EXPECT_EQ(b.data[1], 0xFF);
  narrow.begin_cycle();
  EXPECT_EQ(narrow.on_frame(a, 1), ForceFeed::updated);
  EXPECT_EQ(narrow.on_frame(b, 2), ForceFeed::updated);
  EXPECT_TRUE(narrow.sample().fresh);
  EXPECT_EQ(narrow.sample().raw, (std::array<std::int32_t, 6>{1, -1, 32767, -32768, -2, 0}));

  config.axes = 3;
  config.raw_type = ForceRawType::i32;  // two per frame: TPDO1 axes 0..1, TPDO2 axis 2
  ForceSensorClient wide(config);
  ASSERT_EQ(wide.frame_count(), 2U);
  EXPECT_EQ(wide.tpdo(0).count, 2);
  EXPECT_EQ(wide.tpdo(1).count, 1);
  const std::array<std::int64_t, 2> pair{INT32_MIN, 0x12345678};
  const CanFrame c = canopen::encode_pdo(wide.tpdo(0), pair);
  ASSERT_EQ(c.size, 8);
  const std::vector<std::uint8_t> c_bytes(c.data.begin(), c.data.begin() + c.size);
  EXPECT_EQ(c_bytes, (std::vector<std::uint8_t>{0x00, 0x00, 0x00, 0x80, 0x78, 0x56, 0x34, 0x12}));
  wide.begin_cycle();
  EXPECT_EQ(wide.on_frame(c, 1), ForceFeed::updated);
  EXPECT_EQ(wide.on_frame(frame_of(0x2A3, {0xFF, 0xFF, 0xFF, 0x7F}), 2), ForceFeed::updated);
  EXPECT_EQ(wide.sample().raw[0], INT32_MIN);
  EXPECT_EQ(wide.sample().raw[1], 0x12345678);
  EXPECT_EQ(wide.sample().raw[2], INT32_MAX);
  // The mapping's exact size: an i16 frame on an i32 TPDO is malformed, and so are flags.
  EXPECT_EQ(wide.on_frame(frame_of(0x2A3, {0xFF, 0x7F}), 3), ForceFeed::malformed);
  CanFrame remote = frame_of(0x2A3, {0, 0, 0, 0});
  remote.remote = true;
  EXPECT_EQ(wide.on_frame(remote, 3), ForceFeed::malformed);
  CanFrame extended = frame_of(0x2A3, {0, 0, 0, 0});
  extended.extended = true;
  EXPECT_EQ(wide.on_frame(extended, 3), ForceFeed::not_for_us);
  EXPECT_EQ(wide.counters().malformed, 2U);
  EXPECT_EQ(wide.sample().raw[2], INT32_MAX);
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
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_STREQ(e.what(),
                 "force sensor node 34: 6 axes need 3 TPDOs starting at TPDO3, beyond TPDO4");
  }
  config.first_tpdo = 1;
  config.scale[4] = 0;
  EXPECT_THROW({ ForceSensorClient sensor(config); }, Error);
  config = {};
  EXPECT_THROW({ ForceSensorClient sensor(config); }, Error);  // node 0
}

}  // namespace
}  // namespace teleop::drivers
