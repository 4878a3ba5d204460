#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "teleop/drivers/bus_load.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers {
namespace {

// Hand-computed: 47 + 8n + floor((34 + 8n - 1) / 4).
static_assert(worst_case_frame_bits(0, CanIdFormat::standard_11bit) == 47 + 0 + 33 / 4);   // 55
static_assert(worst_case_frame_bits(8, CanIdFormat::standard_11bit) == 47 + 64 + 97 / 4);  // 135

TEST(WorstCaseFrameBits, StandardIdMatchesTheStuffingFormula) {
  EXPECT_EQ(worst_case_frame_bits(0, CanIdFormat::standard_11bit), 55U);   // SYNC, NMT-less RTR
  EXPECT_EQ(worst_case_frame_bits(2, CanIdFormat::standard_11bit), 75U);   // 47+16+floor(49/4)
  EXPECT_EQ(worst_case_frame_bits(4, CanIdFormat::standard_11bit), 95U);   // 47+32+floor(65/4)
  EXPECT_EQ(worst_case_frame_bits(6, CanIdFormat::standard_11bit), 115U);  // 47+48+floor(81/4)
  EXPECT_EQ(worst_case_frame_bits(8, CanIdFormat::standard_11bit), 135U);  // 47+64+floor(97/4)
}

TEST(WorstCaseFrameBits, ExtendedIdMatchesTheStuffingFormula) {
  EXPECT_EQ(worst_case_frame_bits(0, CanIdFormat::extended_29bit), 80U);   // 67+0+floor(53/4)
  EXPECT_EQ(worst_case_frame_bits(8, CanIdFormat::extended_29bit), 160U);  // 67+64+floor(117/4)
}

// SYNC plus, per axis, TPDO1 (statusword + position, 6 bytes), TPDO2 (velocity + torque,
// 6 bytes) and RPDO1 (controlword + target torque, 4 bytes): docs/design.md's default mapping.
BusLoadInput axes_on_bus(std::uint32_t axes, double rate_hz, std::uint32_t bitrate) {
  BusLoadInput input;
  input.bus_name = "can0";
  input.cycle_rate_hz = rate_hz;
  input.bitrate = bitrate;
  input.limit_fraction = 0.7;
  input.frames = {{0, 1}, {6, axes}, {6, axes}, {4, axes}};
  return input;
}

TEST(CheckBusLoad, AcceptsALoadWithinTheLimitAndSaysHowMuchIsSpare) {
  // 55 + 1 * (115 + 115 + 95) = 380 bits; at 1 kHz 380 kbit/s = 38 % of 1 Mbit/s.
  const BusLoadReport report = check_bus_load(axes_on_bus(1, 1000.0, 1'000'000));
  EXPECT_EQ(report.bits_per_cycle, 380U);
  EXPECT_DOUBLE_EQ(report.bits_per_second, 380'000.0);
  EXPECT_DOUBLE_EQ(report.load_fraction, 0.38);
  EXPECT_TRUE(report.ok);
  EXPECT_EQ(report.message,
            "can0: 380 bits per cycle at 1000 Hz = 380 kbit/s = 38 % of 1 Mbit/s, "
            "within the 70 % limit (32.0 points spare)");
}

TEST(CheckBusLoad, RefusesALoadJustOverTheLimitAndSaysByHowMuch) {
  // 55 + 2 * 325 = 705 bits -> 70.5 %.
  const BusLoadReport report = check_bus_load(axes_on_bus(2, 1000.0, 1'000'000));
  EXPECT_EQ(report.bits_per_cycle, 705U);
  EXPECT_FALSE(report.ok);
  EXPECT_EQ(report.message,
            "can0: 705 bits per cycle at 1000 Hz = 705 kbit/s = 70.5 % of 1 Mbit/s, "
            "over the 70 % limit by 0.5 points");
}

TEST(CheckBusLoad, RefusesFourAxesAtOneKilohertz) {
  // 55 + 4 * 325 = 1355 bits -> 135.5 % of 1 Mbit/s.
  const BusLoadReport report = check_bus_load(axes_on_bus(4, 1000.0, 1'000'000));
  EXPECT_EQ(report.bits_per_cycle, 1355U);
  EXPECT_FALSE(report.ok);
  EXPECT_EQ(report.message,
            "can0: 1355 bits per cycle at 1000 Hz = 1.355 Mbit/s = 135.5 % of 1 Mbit/s, "
            "over the 70 % limit by 65.5 points");
}

TEST(CheckBusLoad, ScalesWithRateAndBitrate) {
  // 380 bits at 250 Hz = 95 kbit/s = 19 % of 500 kbit/s.
  const BusLoadReport report = check_bus_load(axes_on_bus(1, 250.0, 500'000));
  EXPECT_DOUBLE_EQ(report.bits_per_second, 95'000.0);
  EXPECT_DOUBLE_EQ(report.load_fraction, 0.19);
  EXPECT_TRUE(report.ok);
  EXPECT_EQ(report.message,
            "can0: 380 bits per cycle at 250 Hz = 95 kbit/s = 19 % of 500 kbit/s, "
            "within the 70 % limit (51.0 points spare)");
}

TEST(CheckBusLoad, CountsExtendedFramesAndRepeats) {
  BusLoadInput input;
  input.bus_name = "can1";
  input.frames = {{8, 3, CanIdFormat::extended_29bit}, {8, 1}};
  const BusLoadReport report = check_bus_load(input);
  EXPECT_EQ(report.bits_per_cycle, 3U * 160U + 135U);  // 615
  EXPECT_TRUE(report.ok);
}

TEST(CheckBusLoad, ALoadExactlyAtTheLimitIsAccepted) {
  BusLoadInput input;
  input.bus_name = "can0";
  input.frames = {{8, 1}};  // 135 bits
  input.cycle_rate_hz = 1000.0;
  input.bitrate = 135'000;
  input.limit_fraction = 1.0;
  const BusLoadReport report = check_bus_load(input);
  EXPECT_TRUE(report.ok);
  EXPECT_EQ(report.message,
            "can0: 135 bits per cycle at 1000 Hz = 135 kbit/s = 100 % of 135 kbit/s, "
            "within the 100 % limit (0.0 points spare)");
}

void expect_invalid(const BusLoadInput& input, const std::string& expected) {
  try {
    (void)check_bus_load(input);
    ADD_FAILURE() << "expected a parameter Error: " << expected;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_EQ(std::string(e.what()), expected);
  }
}

TEST(CheckBusLoad, RejectsInputsThatDescribeNoBus) {
  BusLoadInput input = axes_on_bus(1, 1000.0, 1'000'000);
  input.bitrate = 0;
  expect_invalid(input, "can0: bus load check: bitrate is 0");

  input = axes_on_bus(1, 0.0, 1'000'000);
  expect_invalid(input, "can0: bus load check: cycle rate 0 Hz is not positive");

  input = axes_on_bus(1, 1000.0, 1'000'000);
  input.limit_fraction = 1.5;
  expect_invalid(input, "can0: bus load check: limit 1.5 is outside (0, 1]");

  input = axes_on_bus(1, 1000.0, 1'000'000);
  input.frames.push_back({9, 1});
  expect_invalid(input,
                 "can0: bus load check: frame 4 has 9 data bytes, a classic CAN frame carries "
                 "at most 8");
}

}  // namespace
}  // namespace teleop::drivers
