#include "teleop/drivers/bus_load.hpp"

#include <algorithm>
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
