#pragma once
// One CAN frame as it crosses a CanBus. Classic CAN today; the payload is sized for CAN FD so
// that adding FD later changes no interface.
#include <array>
#include <cstdint>
#include <span>

namespace teleop::drivers {

struct CanFrame {
  static constexpr std::size_t kClassicMaxData = 8;
  static constexpr std::size_t kFdMaxData = 64;

  std::uint32_t id = 0;        // 11-bit (or 29-bit when extended), no flag bits
  bool extended = false;       // 29-bit identifier
  bool remote = false;         // remote transmission request
  bool error = false;          // error frame: id holds the error class mask (linux/can/error.h)
  bool fd = false;             // reserved for CAN FD; always false for now
  std::uint8_t size = 0;       // number of data bytes
  std::array<std::uint8_t, kFdMaxData> data{};

  [[nodiscard]] std::span<const std::uint8_t> payload() const noexcept { return {data.data(), size}; }
};

// A received frame with the time it was taken off the wire (kernel timestamp where available),
// in CLOCK_MONOTONIC nanoseconds.
struct ReceivedFrame {
  CanFrame frame;
  std::int64_t timestamp_ns = 0;
  // Our own frame given back once it left the wire (CAN_RAW_RECV_OWN_MSGS, MSG_CONFIRM; the timed
  // MemoryBus's receive_own): timestamp_ns is then when it was sent.
  bool own = false;
};

}  // namespace teleop::drivers
