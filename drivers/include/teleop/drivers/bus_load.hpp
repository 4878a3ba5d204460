#pragma once
// Worst-case bus load of the cyclic traffic on one CAN bus, for the configuration check that
// refuses a bus which cannot carry its frames at the configured rate (docs/design.md "CAN profile").
// Start-up only (builds a message string).
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "teleop/drivers/can_frame.hpp"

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

// CAN's CRC-15 (polynomial 0x4599, initial 0) over `bits` (one bit per element, 0 or 1), as the
// transmitter computes it over SOF, arbitration, control and data fields before stuffing.
[[nodiscard]] std::uint16_t can_crc15(std::span<const std::uint8_t> bits) noexcept;

// The length on the wire of this classic frame, from its actual bit stream: SOF through the
// CRC-15 with a stuff bit after every five equal bits (stuff bits count towards the next run),
// then CRC delimiter, ACK slot and delimiter and EOF (fixed form, never stuffed), and the 3-bit
// intermission: the convention of worst_case_frame_bits(), which bounds it for every frame.
// Remote frames carry no data; a size above 8 is taken as 8. Real-time: no allocation.
[[nodiscard]] std::uint32_t exact_frame_bits(const CanFrame& frame) noexcept;

// The interframe space (intermission) that both functions above include.
inline constexpr std::uint32_t kIntermissionBits = 3;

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
