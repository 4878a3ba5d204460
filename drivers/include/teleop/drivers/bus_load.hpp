#pragma once
// Worst-case bus load of the cyclic traffic on one CAN bus, for the configuration check that
// refuses a bus which cannot carry its frames at the configured rate (docs/design.md "CAN profile").
// Start-up only (builds a message string).
#include <cstdint>
#include <string>
#include <vector>

namespace teleop::drivers {

enum class CanIdFormat : std::uint8_t { standard_11bit, extended_29bit };

// Worst-case length on the wire of a classic data frame, stuff bits included:
//   11-bit id: 47 + 8n + floor((34 + 8n - 1) / 4)
//   29-bit id: 67 + 8n + floor((54 + 8n - 1) / 4)
// (the fixed bits, the data, and one stuff bit per four bits of the stuffed region after the
// first). n is clamped to 8.
[[nodiscard]] constexpr std::uint32_t worst_case_frame_bits(std::uint32_t data_bytes,
                                                            CanIdFormat format) noexcept {
  const std::uint32_t n = data_bytes > 8 ? 8 : data_bytes;
  if (format == CanIdFormat::standard_11bit) return 47 + 8 * n + (34 + 8 * n - 1) / 4;
  return 67 + 8 * n + (54 + 8 * n - 1) / 4;
}

struct CyclicFrame {
  std::uint32_t data_bytes = 8;  // 0..8
  std::uint32_t count_per_cycle = 1;
  CanIdFormat format = CanIdFormat::standard_11bit;
  const char* label = "";  // what the frame is ("SYNC", "TPDO1", ...), for the configuration summary
};

struct BusLoadInput {
  std::string bus_name;  // names the bus in the message
  std::vector<CyclicFrame> frames;
  double cycle_rate_hz = 1000.0;
  std::uint32_t bitrate = 1'000'000;  // bit/s
  double limit_fraction = 0.7;        // refuse above this share of the bitrate
};

struct BusLoadReport {
  std::uint64_t bits_per_cycle = 0;
  double bits_per_second = 0.0;
  double load_fraction = 0.0;
  bool ok = false;  // load_fraction <= limit_fraction
  // "can0: 812 bits per cycle at 1000 Hz = 812 kbit/s = 81.2 % of 1 Mbit/s, over the 70 %
  // limit by 11.2 points" (or "..., within the 70 % limit (29.4 points spare)").
  std::string message;
};

// Throws a parameter Error for inputs that describe no bus (rate or bitrate not positive,
// more than 8 data bytes, a limit outside (0, 1]); the message names the bus and the value.
[[nodiscard]] BusLoadReport check_bus_load(const BusLoadInput& input);

}  // namespace teleop::drivers
