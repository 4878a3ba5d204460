#include "teleop/drivers/error_frame.hpp"

#include <linux/can.h>
#include <linux/can/error.h>

#include <algorithm>
#include <cstdio>

namespace teleop::drivers {

namespace {

constexpr std::uint32_t kNamedClasses = CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL |
                                        CAN_ERR_PROT | CAN_ERR_TRX | CAN_ERR_ACK | CAN_ERR_BUSOFF |
                                        CAN_ERR_BUSERROR | CAN_ERR_RESTARTED | CAN_ERR_CNT;

constexpr bool has(std::uint32_t bits, std::uint32_t flag) noexcept { return (bits & flag) != 0; }

// Appends to a fixed buffer, silently truncating: the text is diagnostic, never parsed.
class TextWriter {
 public:
  explicit TextWriter(ErrorText& text) noexcept : text_(text) {}

  void append(std::string_view piece) noexcept {
    const std::size_t room = text_.chars.size() - text_.size;
    const std::size_t n = std::min(room, piece.size());
    std::copy_n(piece.data(), n, text_.chars.data() + text_.size);
    text_.size += n;
  }
  template <typename... Args>
  void format(const char* pattern, Args... args) noexcept {
    std::array<char, 48> scratch{};
    const int written = std::snprintf(scratch.data(), scratch.size(), pattern, args...);
    if (written > 0) {
      append({scratch.data(), std::min(static_cast<std::size_t>(written), scratch.size() - 1)});
    }
  }
  // Separates the parts of the description with "; ".
  void begin_part() noexcept {
    if (text_.size > 0) append("; ");
  }

 private:
  ErrorText& text_;
};

}  // namespace

std::optional<ErrorFrameInfo> decode_error_frame(const CanFrame& frame) noexcept {
  if (!frame.error) return std::nullopt;
  const std::uint32_t classes = frame.id & CAN_ERR_MASK;
  const auto byte = [&frame](std::size_t index) -> std::uint8_t {
    return index < frame.size ? frame.data[index] : std::uint8_t{0};
  };

  ErrorFrameInfo info;
  info.tx_timeout = has(classes, CAN_ERR_TX_TIMEOUT);
  info.lost_arbitration = has(classes, CAN_ERR_LOSTARB);
  info.controller_problem = has(classes, CAN_ERR_CRTL);
  info.protocol_violation = has(classes, CAN_ERR_PROT);
  info.transceiver_problem = has(classes, CAN_ERR_TRX);
  info.no_ack = has(classes, CAN_ERR_ACK);
  info.bus_off = has(classes, CAN_ERR_BUSOFF);
  info.bus_error = has(classes, CAN_ERR_BUSERROR);
  info.restarted = has(classes, CAN_ERR_RESTARTED);
  info.counters_valid = has(classes, CAN_ERR_CNT);
  info.unknown_classes = classes & ~kNamedClasses;

  const std::uint8_t controller = byte(1);
  info.rx_overflow = has(controller, CAN_ERR_CRTL_RX_OVERFLOW);
  info.tx_overflow = has(controller, CAN_ERR_CRTL_TX_OVERFLOW);
  info.rx_warning = has(controller, CAN_ERR_CRTL_RX_WARNING);
  info.tx_warning = has(controller, CAN_ERR_CRTL_TX_WARNING);
  info.rx_passive = has(controller, CAN_ERR_CRTL_RX_PASSIVE);
  info.tx_passive = has(controller, CAN_ERR_CRTL_TX_PASSIVE);
  info.back_to_error_active = has(controller, CAN_ERR_CRTL_ACTIVE);

  info.lost_arbitration_bit = byte(0);
  info.protocol_type = byte(2);
  info.protocol_location = byte(3);
  info.transceiver_status = byte(4);
  info.tx_error_counter = byte(6);
  info.rx_error_counter = byte(7);
  return info;
}

CanFrame build_error_frame(const ErrorFrameInfo& info) noexcept {
  std::uint32_t classes = info.unknown_classes & ~kNamedClasses;
  const auto set_class = [&classes](bool on, std::uint32_t flag) {
    if (on) classes |= flag;
  };
  set_class(info.tx_timeout, CAN_ERR_TX_TIMEOUT);
  set_class(info.lost_arbitration, CAN_ERR_LOSTARB);
  set_class(info.controller_problem, CAN_ERR_CRTL);
  set_class(info.protocol_violation, CAN_ERR_PROT);
  set_class(info.transceiver_problem, CAN_ERR_TRX);
  set_class(info.no_ack, CAN_ERR_ACK);
  set_class(info.bus_off, CAN_ERR_BUSOFF);
  set_class(info.bus_error, CAN_ERR_BUSERROR);
  set_class(info.restarted, CAN_ERR_RESTARTED);
  set_class(info.counters_valid, CAN_ERR_CNT);

  std::uint8_t controller = 0;
  const auto set_bit = [&controller](bool on, unsigned flag) {
    if (on) controller = static_cast<std::uint8_t>(controller | flag);
  };
  set_bit(info.rx_overflow, CAN_ERR_CRTL_RX_OVERFLOW);
  set_bit(info.tx_overflow, CAN_ERR_CRTL_TX_OVERFLOW);
  set_bit(info.rx_warning, CAN_ERR_CRTL_RX_WARNING);
  set_bit(info.tx_warning, CAN_ERR_CRTL_TX_WARNING);
  set_bit(info.rx_passive, CAN_ERR_CRTL_RX_PASSIVE);
  set_bit(info.tx_passive, CAN_ERR_CRTL_TX_PASSIVE);
  set_bit(info.back_to_error_active, CAN_ERR_CRTL_ACTIVE);

  CanFrame frame;
  frame.error = true;
  frame.id = classes;
  frame.size = CAN_ERR_DLC;
  frame.data[0] = info.lost_arbitration_bit;
  frame.data[1] = controller;
  frame.data[2] = info.protocol_type;
  frame.data[3] = info.protocol_location;
  frame.data[4] = info.transceiver_status;
  frame.data[6] = info.tx_error_counter;
  frame.data[7] = info.rx_error_counter;
  return frame;
}

CanFrame make_bus_off_error_frame() noexcept {
  ErrorFrameInfo info;
  info.bus_off = true;
  return build_error_frame(info);
}

CanFrame make_restarted_error_frame() noexcept {
  ErrorFrameInfo info;
  info.restarted = true;
  return build_error_frame(info);
}

ErrorText describe(const ErrorFrameInfo& info) noexcept {
  ErrorText text;
  TextWriter out(text);
  // Most severe first: that is what a one-line log shows before it is cut.
  if (info.bus_off) {
    out.begin_part();
    out.append("bus-off");
  }
  if (info.restarted) {
    out.begin_part();
    out.append("restarted");
  }
  if (info.controller_problem) {
    out.begin_part();
    out.append("controller:");
    bool any = false;
    const auto flag = [&](bool on, std::string_view name) {
      if (!on) return;
      out.append(" ");
      out.append(name);
      any = true;
    };
    flag(info.tx_passive, "tx-passive");
    flag(info.rx_passive, "rx-passive");
    flag(info.tx_warning, "tx-warning");
    flag(info.rx_warning, "rx-warning");
    flag(info.rx_overflow, "rx-overflow");
    flag(info.tx_overflow, "tx-overflow");
    flag(info.back_to_error_active, "back-to-error-active");
    if (!any) out.append(" unspecified");
  }
  if (info.tx_timeout) {
    out.begin_part();
    out.append("tx-timeout");
  }
  if (info.no_ack) {
    out.begin_part();
    out.append("no-ack");
  }
  if (info.protocol_violation) {
    out.begin_part();
    out.format("protocol: type 0x%02x location 0x%02x", unsigned{info.protocol_type},
               unsigned{info.protocol_location});
  }
  if (info.transceiver_problem) {
    out.begin_part();
    out.format("transceiver: 0x%02x", unsigned{info.transceiver_status});
  }
  if (info.lost_arbitration) {
    out.begin_part();
    out.format("lost-arbitration at bit %u", unsigned{info.lost_arbitration_bit});
  }
  if (info.bus_error) {
    out.begin_part();
    out.append("bus-error");
  }
  if (info.unknown_classes != 0) {
    out.begin_part();
    out.format("unknown classes 0x%08x", static_cast<unsigned>(info.unknown_classes));
  }
  if (info.counters_valid) {
    out.begin_part();
    out.format("tec=%u rec=%u", unsigned{info.tx_error_counter}, unsigned{info.rx_error_counter});
  }
  if (text.size == 0) out.append("no error class");
  return text;
}

}  // namespace teleop::drivers
