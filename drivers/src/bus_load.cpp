#include "teleop/drivers/bus_load.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "teleop/error.hpp"

namespace teleop::drivers {

namespace {

// Up to three decimals, trailing zeros removed: 1000 -> "1000", 812.5 -> "812.5".
std::string trimmed(double value) {
  char text[48];
  std::snprintf(text, sizeof text, "%.3f", value);
  std::string out(text);
  while (!out.empty() && out.back() == '0') out.pop_back();
  if (!out.empty() && out.back() == '.') out.pop_back();
  return out;
}

std::string one_decimal(double value) {
  char text[48];
  std::snprintf(text, sizeof text, "%.1f", value);
  return text;
}

// 1000000 -> "1 Mbit/s", 812000 -> "812 kbit/s", 500 -> "500 bit/s".
std::string bit_rate_text(double bits_per_second) {
  if (bits_per_second >= 1e6) return trimmed(bits_per_second / 1e6) + " Mbit/s";
  if (bits_per_second >= 1e3) return trimmed(bits_per_second / 1e3) + " kbit/s";
  return trimmed(bits_per_second) + " bit/s";
}

std::string percent_text(double fraction) {
  // Whole percentages print without a decimal ("70 %"), others with one ("81.2 %").
  const double percent = fraction * 100.0;
  const double rounded = std::round(percent * 10.0) / 10.0;
  return (rounded == std::floor(rounded) ? trimmed(rounded) : one_decimal(rounded)) + " %";
}

[[noreturn]] void refuse(const BusLoadInput& input, const std::string& why) {
  throw Error(ErrorKind::parameter, input.bus_name + ": bus load check: " + why);
}

}  // namespace

std::uint16_t can_crc15(std::span<const std::uint8_t> bits) noexcept {
  std::uint16_t crc = 0;
  for (const std::uint8_t bit : bits) {
    const bool feedback = ((crc >> 14) & 1U) != (bit & 1U);
    crc = static_cast<std::uint16_t>((crc << 1) & 0x7FFFU);
    if (feedback) crc ^= 0x4599U;
  }
  return crc;
}

std::uint32_t exact_frame_bits(const CanFrame& frame) noexcept {
  // Unstuffed SOF..data: at most 1 + 32 (29-bit arbitration) + 6 (control) + 64 bits.
  std::array<std::uint8_t, 128> bits{};
  std::size_t n = 0;
  const auto put = [&](std::uint32_t value, int width) {
    for (int i = width - 1; i >= 0; --i) bits[n++] = static_cast<std::uint8_t>((value >> i) & 1U);
  };
  const std::uint32_t size = frame.size > 8 ? 8U : frame.size;
  put(0, 1);  // SOF, dominant
  if (frame.extended) {
    put(frame.id >> 18, 11);  // base identifier
    put(1, 1);                // SRR, recessive
    put(1, 1);                // IDE: extended
    put(frame.id & 0x3FFFFU, 18);
    put(frame.remote ? 1 : 0, 1);  // RTR
    put(0, 2);                     // r1, r0
  } else {
    put(frame.id & 0x7FFU, 11);
    put(frame.remote ? 1 : 0, 1);  // RTR
    put(0, 2);                     // IDE (standard), r0
  }
  put(size, 4);  // DLC
  if (!frame.remote) {
    for (std::uint32_t i = 0; i < size; ++i) put(frame.data[i], 8);
  }
  const std::uint16_t crc = can_crc15(std::span<const std::uint8_t>(bits.data(), n));
  put(crc, 15);

  std::uint32_t stuffed = 0;
  std::uint8_t last = 2;
  int run = 0;
  for (std::size_t i = 0; i < n; ++i) {
    run = bits[i] == last ? run + 1 : 1;
    last = bits[i];
    ++stuffed;
    if (run == 5) {  // the complement goes in, and starts the next run
      ++stuffed;
      last = static_cast<std::uint8_t>(1U - last);
      run = 1;
    }
  }
  // CRC delimiter, ACK slot, ACK delimiter, 7 bits EOF, then the intermission.
  return stuffed + 1 + 2 + 7 + kIntermissionBits;
}

BusLoadReport check_bus_load(const BusLoadInput& input) {
  if (!(input.cycle_rate_hz > 0.0) || !std::isfinite(input.cycle_rate_hz)) {
    refuse(input, "cycle rate " + trimmed(input.cycle_rate_hz) + " Hz is not positive");
  }
  if (input.bitrate == 0) refuse(input, "bitrate is 0");
  if (!(input.limit_fraction > 0.0 && input.limit_fraction <= 1.0)) {
    refuse(input, "limit " + trimmed(input.limit_fraction) + " is outside (0, 1]");
  }

  BusLoadReport report;
  for (std::size_t i = 0; i < input.frames.size(); ++i) {
    const CyclicFrame& frame = input.frames[i];
    if (frame.data_bytes > 8) {
      refuse(input, "frame " + std::to_string(i) + " has " + std::to_string(frame.data_bytes) +
                        " data bytes, a classic CAN frame carries at most 8");
    }
    report.bits_per_cycle += std::uint64_t{worst_case_frame_bits(frame.data_bytes, frame.format)} *
                             frame.count_per_cycle;
  }
  report.bits_per_second = static_cast<double>(report.bits_per_cycle) * input.cycle_rate_hz;
  report.load_fraction = report.bits_per_second / static_cast<double>(input.bitrate);
  report.ok = report.load_fraction <= input.limit_fraction;

  std::string& m = report.message;
  m = input.bus_name + ": " + std::to_string(report.bits_per_cycle) + " bits per cycle at " +
      trimmed(input.cycle_rate_hz) + " Hz = " + bit_rate_text(report.bits_per_second) + " = " +
      percent_text(report.load_fraction) + " of " +
      bit_rate_text(static_cast<double>(input.bitrate));
  const double points = (report.load_fraction - input.limit_fraction) * 100.0;
  if (report.ok) {
    m += ", within the " + percent_text(input.limit_fraction) + " limit (" +
         one_decimal(std::max(0.0, -points)) + " points spare)";
  } else {
    m += ", over the " + percent_text(input.limit_fraction) + " limit by " + one_decimal(points) +
         " points";
  }
  return report;
}

}  // namespace teleop::drivers
