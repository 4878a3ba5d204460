#pragma once
// SDO client for expedited (1..4 bytes) and segmented (up to kMaxData bytes) transfers to one
// server node: a non-blocking state machine driven by the caller. start_*() returns the request
// frame to send, on_frame() takes every received frame, poll() returns the next frame to send
// (the next segment request of a segmented transfer, an abort) and checks the timeout, which
// restarts at every step of a segmented transfer. One transfer at a time (CiA 301 allows one per
// SDO channel). An upload follows the server: expedited or segmented, whichever it answers.
// noexcept and allocation-free; describe() formats a message at the start-up boundary.
#include <array>
#include <cstdint>
#include <span>
#include <optional>
#include <string>
#include <string_view>

#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

enum class SdoTransferKind : std::uint8_t { download, upload };

enum class SdoStatus : std::uint8_t {
  idle,         // nothing started yet
  in_progress,  // request sent, waiting for the response
  done,         // confirmed (download) or value received (upload)
  aborted,      // the server aborted: abort_code says why
  timed_out,    // no matching response before the deadline; the client sent an abort 0x05040000
};

struct SdoResult {
  SdoStatus status = SdoStatus::idle;
  SdoTransferKind kind = SdoTransferKind::download;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t value = 0;  // written value (download) or received value (upload), first 4 bytes
  std::uint8_t size = 0;    // expedited: bytes written, or bytes the server indicated (0 = not
                            // indicated); segmented: 0
  std::uint32_t abort_code = 0;
  bool segmented = false;   // the transfer used segments
  std::uint32_t length = 0; // bytes transferred (both kinds; SdoClient::data() holds them)
  [[nodiscard]] std::string_view abort_text() const noexcept { return sdo_abort_text(abort_code); }
  [[nodiscard]] bool ok() const noexcept { return status == SdoStatus::done; }
};

// What on_frame() did with a frame.
enum class SdoFeed : std::uint8_t {
  not_for_us,  // not an SDO response for this client's node (or not an SDO frame at all)
  ignored,     // an SDO response for this node that did not match the transfer (counted)
  completed,   // finished the transfer: see result() (and poll() for an abort to send)
  progressed,  // a step of a segmented transfer: poll() returns the next frame to send
};

struct SdoClientCounters {
  std::uint64_t unexpected_responses =
      0;  // this node's channel: wrong index/sub/specifier, or idle
  std::uint64_t other_node_responses = 0;  // well-formed SDO responses from other nodes
  std::uint64_t malformed_responses =
      0;  // frames on this node's response COB-ID that do not decode
  std::uint64_t timeouts = 0;
  std::uint64_t aborts_received = 0;
};

class SdoClient {
 public:
  static constexpr std::int64_t kDefaultTimeoutNs = 100'000'000;  // 100 ms
  static constexpr std::size_t kMaxData = 256;  // longest segmented transfer (strings, domains)

  explicit SdoClient(NodeId server, const CobIds& ids = {},
                     std::int64_t timeout_ns = kDefaultTimeoutNs) noexcept;

  // Start a transfer; the returned frame must be sent. nullopt if a transfer is in progress.
  // size: 1, 2 or 4 (3 allowed); values wider than size are truncated.
  [[nodiscard]] std::optional<CanFrame> start_download(std::uint16_t index, std::uint8_t subindex,
                                                       std::uint32_t value, std::uint8_t size,
                                                       std::int64_t now_ns) noexcept;
  [[nodiscard]] std::optional<CanFrame> start_upload(std::uint16_t index, std::uint8_t subindex,
                                                     std::int64_t now_ns) noexcept;
  // Writes `data` (1..kMaxData bytes): expedited when it fits in 4 bytes unless `segmented`,
  // otherwise segmented. nullopt if a transfer is in progress or the size is 0 or > kMaxData.
  [[nodiscard]] std::optional<CanFrame> start_download_data(std::uint16_t index, std::uint8_t subindex,
                                                            std::span<const std::uint8_t> data,
                                                            std::int64_t now_ns,
                                                            bool segmented = false) noexcept;

  [[nodiscard]] SdoFeed on_frame(const CanFrame& frame) noexcept;

  // The frame to send now: the next step of a segmented transfer, the abort of a transfer the
  // client gave up (toggle bit 0x05030000, too much data 0x05040005, length mismatch 0x06070010),
  // or, at the deadline, the abort 0x05040000 of a transfer that timed out; otherwise nullopt.
  [[nodiscard]] std::optional<CanFrame> poll(std::int64_t now_ns) noexcept;
  // Gives up on the transfer in progress as if it had timed out; returns the abort frame to send.
  [[nodiscard]] std::optional<CanFrame> cancel() noexcept;

  [[nodiscard]] SdoStatus status() const noexcept { return result_.status; }
  [[nodiscard]] bool busy() const noexcept { return result_.status == SdoStatus::in_progress; }
  [[nodiscard]] const SdoResult& result() const noexcept { return result_; }
  [[nodiscard]] const SdoClientCounters& counters() const noexcept { return counters_; }
  // The bytes of the last transfer (result().length of them): uploaded, or written.
  [[nodiscard]] std::span<const std::uint8_t> data() const noexcept {
    return {buffer_.data(), result_.length};
  }
  // data() as text (VISIBLE_STRING), up to the first NUL.
  [[nodiscard]] std::string_view text() const noexcept;
  [[nodiscard]] NodeId server() const noexcept { return server_; }
  [[nodiscard]] std::int64_t timeout_ns() const noexcept { return timeout_ns_; }

 private:
  NodeId server_;
  CobIds ids_;
  std::int64_t timeout_ns_;
  std::int64_t deadline_ns_ = 0;
  // Ends the transfer as aborted by this client with `code`; the abort frame goes out at poll().
  void abort_transfer(std::uint32_t code) noexcept;
  [[nodiscard]] SdoFeed on_segment(const SdoMessage& msg) noexcept;
  void queue_next_segment() noexcept;

  SdoResult result_{};
  SdoClientCounters counters_{};
  std::array<std::uint8_t, kMaxData> buffer_{};
  std::uint32_t expected_length_ = 0;  // segmented: bytes the server indicated (0 = not indicated)
  std::uint32_t offset_ = 0;           // segmented: bytes sent (download)
  bool in_segments_ = false;           // segmented: past the initiate
  bool toggle_ = false;                // toggle of the next segment
  std::optional<CanFrame> pending_;    // what poll() returns next
};

// "SDO write 0x6060:00 = 10 refused: abort 0x06090030 value range of parameter exceeded",
// segmented: "SDO read 0x1008:00 = 29 bytes", "SDO write 0x2100:00 (12 bytes) done",
// "SDO read 0x6076:00 timed out after 100 ms", "SDO write 0x1017:00 = 100 done". Start-up only.
[[nodiscard]] std::string describe(const SdoResult& result, std::int64_t timeout_ns = 0);

// CLOCK_MONOTONIC in nanoseconds, the clock of CanBus deadlines and frame timestamps.
[[nodiscard]] std::int64_t monotonic_now_ns() noexcept;

}  // namespace teleop::drivers::canopen
