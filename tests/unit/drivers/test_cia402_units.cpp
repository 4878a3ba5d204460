// Counts <-> SI and per-mille torque conversions against hand-computed values.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "teleop/drivers/cia402/units.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers::cia402 {
namespace {

AxisUnits example_axis() {
  AxisUnits units;
  units.counts_per_unit = 4096.0 / (2 * std::numbers::pi);  // 4096 counts per motor turn
  units.gear_ratio = 10.0;                                  // 10 motor turns per joint turn
  units.rated_torque_mnm = 500.0;                           // 0.5 N·m motor
  units.torque_limit_per_mille = 800;
  return units;
}

TEST(Cia402Units, PositionAndVelocity) {
  const UnitConverter c(example_axis());
  EXPECT_NEAR(c.position(40960), 2 * std::numbers::pi, 1e-12);  // one joint turn
  EXPECT_NEAR(c.position(-10240), -std::numbers::pi / 2, 1e-12);
  EXPECT_EQ(c.counts(2 * std::numbers::pi), 40960);
  EXPECT_EQ(c.counts(std::numeric_limits<double>::quiet_NaN()), 0);
  EXPECT_EQ(c.counts(1e12), std::numeric_limits<std::int32_t>::max());
  EXPECT_NEAR(c.velocity(4096), 2 * std::numbers::pi / 10, 1e-12);  // counts/s default
  AxisUnits rpm = example_axis();
  rpm.velocity_counts_per_unit = 60.0 / (2 * std::numbers::pi);  // 0x606C in rpm
  EXPECT_NEAR(UnitConverter(rpm).velocity(600), 2 * std::numbers::pi,
              1e-12);  // 600 rpm motor = 1 joint rev/s
}

// The inverse of velocity(), as an emulated drive reports 0x606C: nearest count, saturated.
TEST(Cia402Units, VelocityActualIsTheNearestCountOfAJointVelocity) {
  const UnitConverter c(example_axis());
  EXPECT_EQ(c.velocity_actual(2 * std::numbers::pi / 10), 4096);  // 0.1 joint rev/s = 1 motor rev/s
  EXPECT_EQ(c.velocity_actual(-2 * std::numbers::pi / 10), -4096);
  for (std::int32_t counts = -200'000; counts <= 200'000; counts += 7) {
    ASSERT_EQ(c.velocity_actual(c.velocity(counts)), counts) << counts;
  }
  AxisUnits plain;
  plain.counts_per_unit = 1e7;  // counts per m, as the emulator's tests
  plain.rated_torque_mnm = 1000;
  const UnitConverter linear(plain);
  EXPECT_EQ(linear.velocity_actual(0.05), 500'000);
  EXPECT_EQ(linear.velocity_actual(0.12345678951), 1'234'568);
  AxisUnits quarter = plain;
  quarter.counts_per_unit = 4;  // exact products: 0.625 m/s is 2.5 counts/s
  EXPECT_EQ(UnitConverter(quarter).velocity_actual(0.625), 3);  // halves away from zero
  EXPECT_EQ(UnitConverter(quarter).velocity_actual(-0.625), -3);
  EXPECT_EQ(UnitConverter(quarter).velocity_actual(0.6), 2);
  EXPECT_EQ(linear.velocity_actual(1e3), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(linear.velocity_actual(-1e3), std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ(linear.velocity_actual(std::numeric_limits<double>::infinity()), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(linear.velocity_actual(std::numeric_limits<double>::quiet_NaN()), 0);
  AxisUnits rpm = example_axis();
  rpm.velocity_counts_per_unit = 60.0 / (2 * std::numbers::pi);  // 0x606C in rpm
  EXPECT_EQ(UnitConverter(rpm).velocity_actual(2 * std::numbers::pi), 600);  // 1 joint rev/s
  rpm.gear_ratio = -10.0;
  EXPECT_EQ(UnitConverter(rpm).velocity_actual(2 * std::numbers::pi), -600);
}

TEST(Cia402Units, DisplacementAcrossTheI32Wrap) {
  const UnitConverter c(example_axis());
  const double per_count = 2 * std::numbers::pi / 40960;
  EXPECT_NEAR(c.displacement(std::numeric_limits<std::int32_t>::min(),
                             std::numeric_limits<std::int32_t>::max()),
              per_count, 1e-15);
  EXPECT_NEAR(c.displacement(100, 140), -40 * per_count, 1e-15);
}

TEST(Cia402Units, TorquePerMille) {
  const UnitConverter c(example_axis());
  // 1 ‰ of 0.5 N·m = 0.5 mN·m at the motor, 5 mN·m at the joint.
  EXPECT_NEAR(c.torque(1000), 5.0, 1e-12);
  EXPECT_NEAR(c.torque(-200), -1.0, 1e-12);
  auto cmd = c.torque_command(1.0);
  EXPECT_EQ(cmd.per_mille, 200);
  EXPECT_EQ(cmd.status, TorqueConversion::exact);
  cmd = c.torque_command(1.0026);  // 200.52 ‰ rounds to 201
  EXPECT_EQ(cmd.per_mille, 201);
  cmd = c.torque_command(4.0);  // exactly the 800 ‰ limit
  EXPECT_EQ(cmd.per_mille, 800);
  EXPECT_EQ(cmd.status, TorqueConversion::exact);
  cmd = c.torque_command(4.01);
  EXPECT_EQ(cmd.per_mille, 800);
  EXPECT_EQ(cmd.status, TorqueConversion::saturated);
  cmd = c.torque_command(-1e9);
  EXPECT_EQ(cmd.per_mille, -800);
  EXPECT_EQ(cmd.status, TorqueConversion::saturated);
  cmd = c.torque_command(std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(cmd.per_mille, 0);
  EXPECT_EQ(cmd.status, TorqueConversion::not_finite);
  cmd = c.torque_command(std::numeric_limits<double>::infinity());
  EXPECT_EQ(cmd.status, TorqueConversion::not_finite);
  EXPECT_NEAR(c.torque_limit(), 4.0, 1e-12);
}

// A drive whose 0x6076 was written applies its per mille of the new value; with the configured
// value it is torque(per_mille), to the bit.
TEST(Cia402Units, TorqueOfTheDrivesCurrentRatedTorque) {
  const UnitConverter c(example_axis());
  for (int per_mille = -1000; per_mille <= 1000; ++per_mille) {
    const auto value = static_cast<std::int16_t>(per_mille);
    ASSERT_EQ(c.torque(value, 500), c.torque(value)) << per_mille;
  }
  EXPECT_NEAR(c.torque(1000, 1000), 10.0, 1e-12);  // 1 N·m motor, gear 10
  EXPECT_NEAR(c.torque(-200, 250), -0.5, 1e-12);
  AxisUnits reversed = example_axis();
  reversed.gear_ratio = -1.0;
  EXPECT_NEAR(UnitConverter(reversed).torque(100, 500), -0.05, 1e-12);
}

TEST(Cia402Units, I16RangeAndReversedAxis) {
  AxisUnits units = example_axis();
  units.torque_limit_per_mille = 32767;
  units.gear_ratio = -1.0;
  const UnitConverter c(units);
  auto cmd = c.torque_command(-1e6);  // reversed: a negative joint torque is a positive motor one
  EXPECT_EQ(cmd.per_mille, 32767);
  EXPECT_EQ(cmd.status, TorqueConversion::saturated);
  EXPECT_NEAR(c.torque(100), -0.05, 1e-12);
  EXPECT_LT(c.position(100), 0.0);
}

TEST(Cia402Units, RejectsBadParametersByName) {
  AxisUnits units = example_axis();
  units.counts_per_unit = 0;
  EXPECT_THROW({ UnitConverter c(units); }, Error);
  units = example_axis();
  units.rated_torque_mnm = -5;
  try {
    UnitConverter c(units);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_NE(std::string(e.what()).find("rated_torque_mnm = -5"), std::string::npos) << e.what();
  }
  units = example_axis();
  units.torque_limit_per_mille = 40000;
  EXPECT_THROW({ UnitConverter c(units); }, Error);
  units = example_axis();
  units.gear_ratio = 0;
  EXPECT_THROW({ UnitConverter c(units); }, Error);
}

}  // namespace
}  // namespace teleop::drivers::cia402
