// Counts <-> SI and per-mille torque conversions against hand-computed values.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "teleop/drivers/cia402/units.hpp"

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
  EXPECT_THROW({ UnitConverter c(units); }, std::invalid_argument);
  units = example_axis();
  units.rated_torque_mnm = -5;
  try {
    UnitConverter c(units);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("rated_torque_mnm = -5"), std::string::npos) << e.what();
  }
  units = example_axis();
  units.torque_limit_per_mille = 40000;
  EXPECT_THROW({ UnitConverter c(units); }, std::invalid_argument);
  units = example_axis();
  units.gear_ratio = 0;
  EXPECT_THROW({ UnitConverter c(units); }, std::invalid_argument);
}

}  // namespace
}  // namespace teleop::drivers::cia402
