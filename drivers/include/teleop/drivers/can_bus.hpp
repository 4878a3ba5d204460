#pragma once
// The transport seam: everything above it (CANopen, CiA 402, the daemon's cycle) talks to a CanBus,
// so the same code runs over SocketCAN, over the in-memory bus in tests, and over the embedded
// simulation. All calls are real-time safe: noexcept, no allocation, no blocking beyond the
// deadline given.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "teleop/drivers/can_frame.hpp"

namespace teleop::drivers {

enum class SendStatus : std::uint8_t {
  sent,        // handed to the kernel / the bus
  would_block, // the transmit queue stayed full for the whole retry budget (counted)
  failed,      // interface down, bus-off, or another error (counted)
};

enum class ReceiveStatus : std::uint8_t {
  frame,    // `out` holds a frame (possibly an error frame: out.frame.error)
  timeout,  // the deadline passed with nothing received
  failed,   // the bus reported an error other than a timeout (counted)
};

struct BusCounters {
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_received = 0;
  std::uint64_t error_frames = 0;
  std::uint64_t send_retries = 0;     // ENOBUFS/EAGAIN retried
  std::uint64_t send_failures = 0;
  std::uint64_t receive_failures = 0;
  std::uint64_t send_would_block = 0;  // sends that ended in SendStatus::would_block
  std::uint64_t frames_dropped = 0;    // receive queue overflow (kernel or in-memory queue)
};

class CanBus {
 public:
  virtual ~CanBus() = default;

  // Real-time: non-blocking send.
  [[nodiscard]] virtual SendStatus send(const CanFrame& frame) noexcept = 0;
  // Real-time: waits for one frame until the absolute CLOCK_MONOTONIC deadline (nanoseconds).
  // A deadline in the past polls once without waiting.
  [[nodiscard]] virtual ReceiveStatus receive(ReceivedFrame& out, std::int64_t deadline_ns) noexcept = 0;
  // Real-time: takes up to out.size() frames that are already queued, without waiting.
  [[nodiscard]] virtual std::size_t receive_batch(std::span<ReceivedFrame> out) noexcept = 0;

  [[nodiscard]] virtual BusCounters counters() const noexcept = 0;
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
};

}  // namespace teleop::drivers
