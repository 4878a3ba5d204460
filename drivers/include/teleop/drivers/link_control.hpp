#pragma once
// Control of a CAN network interface through libsocketcan (netlink): state, error counters,
// bitrate, automatic restart delay, restart after bus-off, up/down.
//
// NOT real-time: every call is a netlink round trip. Use it at start-up and from a supervision
// thread, never from the cycle (the cycle learns of bus-off from error frames).
// Every failure throws CanError naming the interface and the reason; EPERM is reported as a
// missing CAP_NET_ADMIN. libsocketcan itself prints some diagnostics to stderr.
#include <cstdint>
#include <string>
#include <string_view>

#include "teleop/drivers/can_error.hpp"

namespace teleop::drivers {

enum class LinkState : std::uint8_t {
  error_active,   // both error counters below 96
  error_warning,  // a counter at 96 or more
  error_passive,  // a counter at 128 or more: the node may no longer signal errors actively
  bus_off,        // transmit counter past 255: the controller has left the bus
  stopped,        // the interface is down
  sleeping,
};

[[nodiscard]] std::string_view to_string(LinkState state) noexcept;

struct ErrorCounters {
  std::uint16_t tx = 0;
  std::uint16_t rx = 0;
};

class LinkControl {
 public:
  // Checks that the interface exists and is a CAN interface (so that up()/down() can never
  // touch, say, eth0). Throws CanError: "can1: no such interface", "eth0: not a CAN interface".
  explicit LinkControl(std::string interface);

  [[nodiscard]] const std::string& interface() const noexcept { return interface_; }

  [[nodiscard]] LinkState state() const;
  [[nodiscard]] ErrorCounters error_counters() const;  // can_get_berr_counter
  [[nodiscard]] bool is_up() const;                    // IFF_UP

  [[nodiscard]] std::uint32_t bitrate() const;
  void set_bitrate(std::uint32_t bits_per_second);  // the interface must be down
  // Delay before the kernel restarts the controller after bus-off; 0 = only restart().
  [[nodiscard]] std::uint32_t restart_ms() const;
  void set_restart_ms(std::uint32_t milliseconds);

  void restart();  // can_do_restart: leave bus-off now (only valid in bus-off)
  void up();       // can_do_start
  void down();     // can_do_stop

  // The wording of a failure, exposed so that it is tested without CAN hardware.
  [[nodiscard]] static std::string describe_failure(std::string_view action, int error_number);

 private:
  std::string interface_;
};

}  // namespace teleop::drivers
