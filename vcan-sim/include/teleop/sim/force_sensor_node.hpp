#pragma once
// The emulated force-sensor node: sends the slave's interaction force as its TPDO(s) at every
// SYNC, in the raw format that drivers::ForceSensorClient reads (raw = (force - offset) / scale,
// rounded, saturated to i16/i32; axes packed in order over TPDOs from `first_tpdo` on).
//
// NMT: boot-up at power-on and after a reset, then self-starting into operational (as with
// CiA 301 object 0x1F80 bit 2: the daemon's force-sensor client does not start it); stop and
// enter pre-operational silence the TPDOs until the next start. No object dictionary: every SDO
// request is answered with abort 0x06020000.
//
// Real-time: after construction, noexcept and allocation-free.
#include <array>
#include <cstdint>

#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/force_sensor.hpp"
#include "teleop/sim/drive_node.hpp"

namespace teleop::sim {

struct ForceSensorNodeCounters {
  std::uint64_t frames_handled = 0;
  std::uint64_t malformed = 0;
  std::uint64_t unexpected = 0;
  std::uint64_t tpdos_sent = 0;
  std::uint64_t saturated = 0;  // a force outside the raw range (or not finite) was clamped
  std::uint64_t send_failures = 0;
};

class ForceSensorNode {
 public:
  // Validates like the client (a parameter Error naming the field).
  ForceSensorNode(drivers::CanBus& bus, const drivers::ForceSensorConfig& config);

  void power_on() noexcept;
  [[nodiscard]] FrameFeed on_frame(const drivers::CanFrame& frame) noexcept;
  // The force of `axis` (SI) to report at the next send_tpdos(); axes beyond config().axes are ignored.
  void set_force(std::size_t axis, double force) noexcept;
  // Sends the TPDO(s), in NMT operational only.
  void send_tpdos() noexcept;

  [[nodiscard]] std::int32_t raw(std::size_t axis) const noexcept { return raw_[axis]; }
  [[nodiscard]] drivers::canopen::NmtState nmt_state() const noexcept { return nmt_; }
  [[nodiscard]] std::size_t tpdo_count() const noexcept { return frame_count_; }
  [[nodiscard]] const drivers::ForceSensorConfig& config() const noexcept { return config_; }
  [[nodiscard]] const ForceSensorNodeCounters& counters() const noexcept { return counters_; }

 private:
  void send(const drivers::CanFrame& frame) noexcept;
  void boot() noexcept;

  drivers::CanBus& bus_;
  drivers::ForceSensorConfig config_;
  std::array<drivers::canopen::PdoMapping, 4> tpdos_{};
  std::size_t frame_count_ = 0;
  std::array<std::int32_t, drivers::ForceSensorConfig::kMaxAxes> raw_{};
  drivers::canopen::NmtState nmt_ = drivers::canopen::NmtState::boot_up;
  bool powered_ = false;
  ForceSensorNodeCounters counters_{};
};

}  // namespace teleop::sim
