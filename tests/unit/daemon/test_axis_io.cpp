// AxisIo: one axis between SI and its PDOs, and the sample it holds while feedback is missing.
#include <gtest/gtest.h>

#include "teleop/daemon/axis_io.hpp"

namespace teleop::daemon {
namespace {

drivers::cia402::AxisUnits plain_units() {
  drivers::cia402::AxisUnits u;
  u.counts_per_unit = 1000.0;  // counts per m
  u.rated_torque_mnm = 10'000;  // 10 N rated: 1 per mille is 10 mN
  return u;
}

drivers::cia402::DriveFeedback sample(std::int32_t counts, std::int32_t velocity = 0, std::int64_t at_ns = 0) {
  drivers::cia402::DriveFeedback fb;
  fb.position_counts = counts;
  fb.velocity = velocity;
  fb.status_ns = at_ns;
  return fb;
}

TEST(AxisIo, RelativePositionsStartAtZeroFromTheReference) {
  AxisIo io(plain_units(), /*relative=*/true, /*position_offset=*/5.0, /*use_drive_velocity=*/false);
  io.capture_reference(2000);
  EXPECT_EQ(io.sample().position, 0.0);
  EXPECT_DOUBLE_EQ(io.update(sample(2500), 0).position, 0.5);
}

TEST(AxisIo, AbsolutePositionsAddTheOffset) {
  AxisIo io(plain_units(), /*relative=*/false, /*position_offset=*/0.25, /*use_drive_velocity=*/false);
  io.capture_reference(1000);
  EXPECT_DOUBLE_EQ(io.sample().position, 1.25) << "held at the reference until the first sample";
  EXPECT_DOUBLE_EQ(io.update(sample(3000), 0).position, 3.25);
}

TEST(AxisIo, AHeldSampleIsTheLastRealOneWithTheCollectorsCount) {
  AxisIo io(plain_units(), true, 0.0, true);
  io.capture_reference(0);
  (void)io.update(sample(100, 2000, 7), 0);
  const JointSample& held = io.update(sample(900, 9000, 8), 2);  // a stale TPDO: not taken
  EXPECT_EQ(held.held_cycles, 2u);
  EXPECT_DOUBLE_EQ(held.position, 0.1);
  EXPECT_DOUBLE_EQ(held.velocity, 2.0);
  EXPECT_EQ(held.timestamp_ns, 7);
  EXPECT_EQ(io.update(sample(200, 0, 9), 0).held_cycles, 0u);
  (void)io.update(sample(200, 0, 9), 1);
  io.capture_reference(200);  // a new reference starts fresh, at rest
  EXPECT_EQ(io.sample().held_cycles, 0u);
  EXPECT_EQ(io.sample().velocity, 0.0);
}

TEST(AxisIo, TheDrivesVelocityOnlyWhenItIsUsed) {
  AxisIo differentiated(plain_units(), true, 0.0, false);
  EXPECT_EQ(differentiated.update(sample(0, 5000), 0).velocity, 0.0);
  EXPECT_FALSE(differentiated.sample().drive_velocity);
  AxisIo drive(plain_units(), true, 0.0, true);
  EXPECT_DOUBLE_EQ(drive.update(sample(0, 5000), 0).velocity, 5.0);
  EXPECT_TRUE(drive.sample().drive_velocity);
}

TEST(AxisIo, TorqueToPerMille) {
  AxisIo io(plain_units(), true, 0.0, false);
  const auto command = io.torque_command(1.23);
  EXPECT_EQ(command.per_mille, 123);
  EXPECT_EQ(command.status, drivers::cia402::TorqueConversion::exact);
}

}  // namespace
}  // namespace teleop::daemon
