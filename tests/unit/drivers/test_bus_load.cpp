#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "teleop/drivers/memory_bus.hpp"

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

std::vector<std::uint8_t> bits_of(const std::string& bytes) {
  std::vector<std::uint8_t> bits;
  for (const char c : bytes) {
    for (int i = 7; i >= 0; --i) bits.push_back(static_cast<std::uint8_t>((static_cast<unsigned char>(c) >> i) & 1U));
  }
  return bits;
}

// The CRC catalogue's check value of CRC-15/CAN: "123456789" -> 0x059E.
TEST(ExactFrameBits, Crc15MatchesTheCataloguesCheckValue) {
  EXPECT_EQ(can_crc15(bits_of("123456789")), 0x059EU);
  EXPECT_EQ(can_crc15(bits_of("")), 0U);
}

// Id 0, no data: 34 dominant bits from SOF to CRC (the CRC of zeros is zero), a stuff bit after
// each five: 34 + 6, plus delimiter, ACK, EOF (10) and intermission (3) = 53.
TEST(ExactFrameBits, AllDominantFrameByHand) {
  CanFrame frame;
  EXPECT_EQ(exact_frame_bits(frame), 53U);
}

// A SYNC (0x080, no data), by hand: 0 00010000000 0 0 0 0000, CRC over those 19 bits.
TEST(ExactFrameBits, SyncFrameByHand) {
  CanFrame sync;
  sync.id = 0x080;
  const std::vector<std::uint8_t> head{0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  std::vector<std::uint8_t> stream = head;
  const std::uint16_t crc = can_crc15(head);
  for (int i = 14; i >= 0; --i) stream.push_back(static_cast<std::uint8_t>((crc >> i) & 1U));
  // Stuff by the rule, independently of the implementation's loop.
  std::size_t stuffed = 0;
  int run = 0;
  int last = -1;
  for (const std::uint8_t b : stream) {
    run = b == last ? run + 1 : 1;
    last = b;
    ++stuffed;
    if (run == 5) {
      ++stuffed;
      last = 1 - last;
      run = 1;
    }
  }
  EXPECT_EQ(exact_frame_bits(sync), stuffed + 13);
  EXPECT_LT(exact_frame_bits(sync), worst_case_frame_bits(0, CanIdFormat::standard_11bit));
}

// Positive control: eight equal bytes stuff more than alternating ones, and the remote frame of
// the same DLC carries no data.
TEST(ExactFrameBits, EqualBitsStuffMoreThanAlternatingOnes) {
  CanFrame zeros;
  zeros.id = 0x181;
  zeros.size = 8;
  CanFrame alternating = zeros;
  alternating.data.fill(0x55);
  EXPECT_GT(exact_frame_bits(zeros), exact_frame_bits(alternating) + 8);
  CanFrame remote = zeros;
  remote.remote = true;
  EXPECT_LT(exact_frame_bits(remote), exact_frame_bits(alternating) - 60);
}

// The worst-case formula bounds every frame of a random sample, and no frame is shorter than its
// unstuffed bits.
TEST(ExactFrameBits, WorstCaseFormulaBoundsARandomSample) {
  SplitMix64 random(7);
  std::uint32_t tightest = 1000;
  for (int i = 0; i < 20000; ++i) {
    CanFrame frame;
    const std::uint64_t draw = random.next();
    frame.extended = (draw & 1U) != 0;
    frame.id = static_cast<std::uint32_t>((draw >> 1) & (frame.extended ? 0x1FFF'FFFFU : 0x7FFU));
    frame.size = static_cast<std::uint8_t>((draw >> 40) % 9);
    // Bias half the sample towards runs of equal bits, where stuffing is dense.
    const bool runs = ((draw >> 50) & 1U) != 0;
    const std::uint64_t data = random.next();
    for (std::size_t b = 0; b < frame.size; ++b) {
      frame.data[b] = runs ? static_cast<std::uint8_t>((data >> b) & 1U ? 0xFF : 0x00) : static_cast<std::uint8_t>(data >> (8 * b));
    }
    const auto format = frame.extended ? CanIdFormat::extended_29bit : CanIdFormat::standard_11bit;
    const std::uint32_t exact = exact_frame_bits(frame);
    const std::uint32_t worst = worst_case_frame_bits(frame.size, format);
    ASSERT_LE(exact, worst) << "id " << frame.id << " size " << int{frame.size};
    ASSERT_GE(exact, (frame.extended ? 67U : 47U) + 8U * frame.size);
    tightest = std::min(tightest, worst - exact);
  }
  EXPECT_LE(tightest, 3U);  // the bound is nearly reached by some frame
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
