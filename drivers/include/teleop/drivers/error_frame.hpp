#pragma once
// SocketCAN error frames (linux/can/error.h): the kernel reports controller trouble as a frame
// with CAN_ERR_FLAG set, the error classes as bits of the id and the details in the data bytes.
// A CanBus hands them over as CanFrame{error = true, id = class mask}. This header turns such a
// frame into named flags and a short text, and builds one (for the in-memory bus and tests).
// Everything here is noexcept and allocation-free: it may run in the cycle.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

#include "teleop/drivers/can_frame.hpp"

namespace teleop::drivers {

struct ErrorFrameInfo {
  // Error classes (bits of the frame id).
  bool tx_timeout = false;            // CAN_ERR_TX_TIMEOUT, reported by the netdevice driver
  bool lost_arbitration = false;      // CAN_ERR_LOSTARB, bit position in lost_arbitration_bit
  bool controller_problem = false;    // CAN_ERR_CRTL, details in the controller_* flags below
  bool protocol_violation = false;    // CAN_ERR_PROT, details in protocol_type/location
  bool transceiver_problem = false;   // CAN_ERR_TRX, details in transceiver_status
  bool no_ack = false;                // CAN_ERR_ACK: nobody acknowledged our frame
  bool bus_off = false;               // CAN_ERR_BUSOFF: the controller left the bus
  bool bus_error = false;             // CAN_ERR_BUSERROR
  bool restarted = false;             // CAN_ERR_RESTARTED: back on the bus after bus-off
  bool counters_valid = false;        // CAN_ERR_CNT: tx/rx_error_counter are meaningful
  std::uint32_t unknown_classes = 0;  // class bits this decoder does not name (kept for round trip)

  // Controller status (data[1], meaningful with controller_problem).
  bool rx_overflow = false;
  bool tx_overflow = false;
  bool rx_warning = false;  // receive error counter reached 96
  bool tx_warning = false;  // transmit error counter reached 96
  bool rx_passive = false;  // receive error counter reached 128
  bool tx_passive = false;  // transmit error counter reached 128
  bool back_to_error_active = false;

  std::uint8_t lost_arbitration_bit = 0;  // data[0], 0 = unspecified
  std::uint8_t protocol_type = 0;         // data[2], CAN_ERR_PROT_* bits
  std::uint8_t protocol_location = 0;     // data[3], CAN_ERR_PROT_LOC_*
  std::uint8_t transceiver_status = 0;    // data[4], CAN_ERR_TRX_*
  std::uint8_t tx_error_counter = 0;      // data[6]
  std::uint8_t rx_error_counter = 0;      // data[7]

  [[nodiscard]] constexpr bool error_warning() const noexcept { return rx_warning || tx_warning; }
  [[nodiscard]] constexpr bool error_passive() const noexcept { return rx_passive || tx_passive; }

  friend bool operator==(const ErrorFrameInfo&, const ErrorFrameInfo&) = default;
};

// Decodes an error frame; std::nullopt when `frame.error` is false. Bytes missing from a short
// frame read as zero.
[[nodiscard]] std::optional<ErrorFrameInfo> decode_error_frame(const CanFrame& frame) noexcept;

// Builds the frame the kernel would deliver for `info` (8 data bytes, CAN_ERR_DLC).
// decode_error_frame(build_error_frame(info)) == info.
[[nodiscard]] CanFrame build_error_frame(const ErrorFrameInfo& info) noexcept;

// The two frames a controller reports around a bus-off, as the kernel's can-dev layer does.
[[nodiscard]] CanFrame make_bus_off_error_frame() noexcept;
[[nodiscard]] CanFrame make_restarted_error_frame() noexcept;

// A short, fixed-capacity text ("bus-off; controller: tx-passive; tec=130 rec=0") that can be
// produced in the cycle and handed to the telemetry ring by value.
struct ErrorText {
  static constexpr std::size_t kCapacity = 384;
  std::array<char, kCapacity> chars{};
  std::size_t size = 0;

  [[nodiscard]] std::string_view view() const noexcept { return {chars.data(), size}; }
};

[[nodiscard]] ErrorText describe(const ErrorFrameInfo& info) noexcept;

}  // namespace teleop::drivers
