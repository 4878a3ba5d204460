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

drivers::cia402::DriveFeedback sample(std::int32_t counts, std::int32_t velocity = 0) {
  drivers::cia402::DriveFeedback fb;
  fb.position_counts = counts;
  fb.velocity = velocity;
  return fb;
}

TEST(AxisIo, RelativePositionsStartAtZeroFromTheReference) {
  AxisIo io(plain_units(), /*relative=*/true, /*position_offset=*/5.0, /*use_drive_velocity=*/false);
  io.capture_reference(2000);
  EXPECT_EQ(io.position(), 0.0);
  io.take(sample(2500));
  EXPECT_DOUBLE_EQ(io.position(), 0.5);
}

TEST(AxisIo, AbsolutePositionsAddTheOffset) {
  AxisIo io(plain_units(), /*relative=*/false, /*position_offset=*/0.25, /*use_drive_velocity=*/false);
  io.capture_reference(1000);
  EXPECT_DOUBLE_EQ(io.position(), 1.25) << "held at the reference until the first sample";
  io.take(sample(3000));
  EXPECT_DOUBLE_EQ(io.position(), 3.25);
}

TEST(AxisIo, HoldKeepsTheLastSampleAndCountsTheCycles) {
  AxisIo io(plain_units(), true, 0.0, true);
  io.capture_reference(0);
  io.take(sample(100, 2000));
  EXPECT_EQ(io.held_cycles(), 0u);
  io.hold();
  io.hold();
  EXPECT_EQ(io.held_cycles(), 2u);
  EXPECT_DOUBLE_EQ(io.position(), 0.1);
  EXPECT_DOUBLE_EQ(io.velocity(), 2.0);
  io.take(sample(200, 0));
  EXPECT_EQ(io.held_cycles(), 0u);
  io.hold();
  io.capture_reference(200);  // a new reference starts fresh, at rest
  EXPECT_EQ(io.held_cycles(), 0u);
  EXPECT_EQ(io.velocity(), 0.0);
}

TEST(AxisIo, TheDrivesVelocityOnlyWhenItIsUsed) {
  AxisIo differentiated(plain_units(), true, 0.0, false);
  differentiated.take(sample(0, 5000));
  EXPECT_EQ(differentiated.velocity(), 0.0);
  EXPECT_FALSE(differentiated.use_drive_velocity());
  AxisIo drive(plain_units(), true, 0.0, true);
  drive.take(sample(0, 5000));
  EXPECT_DOUBLE_EQ(drive.velocity(), 5.0);
}

TEST(AxisIo, TorqueToPerMille) {
  AxisIo io(plain_units(), true, 0.0, false);
  const auto command = io.torque_command(1.23);
  EXPECT_EQ(command.per_mille, 123);
  EXPECT_EQ(command.status, drivers::cia402::TorqueConversion::exact);
}

}  // namespace
}  // namespace teleop::daemon
