#pragma once
// The per-cycle part of a CiA 402 drive in cyclic synchronous torque mode, default mapping
// (docs/design.md): RPDO1 = controlword u16 + target torque i16; TPDO1 = statusword u16 + position
// actual i32; TPDO2 = velocity actual i32 + torque actual i16; TPDO3 (only on a drive that carries
// a configured input, issue 23) = digital inputs u32 (0x60FD). Everything here is noexcept and
// allocation-free: it runs in the 1 kHz cycle.
#include <cstdint>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/statusword.hpp"

namespace teleop::drivers::cia402 {

struct DriveFeedback {
  std::uint16_t statusword = 0;
  std::int32_t position_counts = 0;
  std::int32_t velocity = 0;                // 0x606C units
  std::int16_t torque_per_mille = 0;        // 0x6077
  std::uint32_t digital_inputs = 0;         // 0x60FD, as the last TPDO3 said
  bool status_fresh = false;                // TPDO1 arrived since begin_cycle()
  bool motion_fresh = false;                // TPDO2 arrived since begin_cycle()
  bool inputs_fresh = false;                // TPDO3 arrived since begin_cycle()
  std::int64_t status_ns = 0;               // receive time of the last TPDO1
  std::int64_t motion_ns = 0;               // receive time of the last TPDO2
  std::int64_t inputs_ns = 0;               // receive time of the last TPDO3
  bool ever_received = false;               // any TPDO1 since construction

  [[nodiscard]] bool fresh() const noexcept { return status_fresh && motion_fresh; }
  [[nodiscard]] DriveState state() const noexcept { return decode_statusword(statusword); }
};

enum class PdoFeed : std::uint8_t {
  not_for_us,  // another id
  status,      // TPDO1 decoded
  motion,      // TPDO2 decoded
  inputs,      // TPDO3 decoded
  malformed,   // on a TPDO id of this drive but the wrong size or flags (counted, ignored)
};

struct DrivePdoCounters {
  std::uint64_t status_frames = 0;
  std::uint64_t motion_frames = 0;
  std::uint64_t input_frames = 0;
  std::uint64_t malformed = 0;
  std::uint64_t duplicates = 0;  // a second TPDO1/2/3 within one cycle (the newer one wins)
};

class DrivePdo {
 public:
  explicit DrivePdo(canopen::NodeId node, const canopen::CobIds& ids = {}) noexcept;

  // Starts a cycle: the previous cycle's frames become stale.
  void begin_cycle() noexcept;
  [[nodiscard]] PdoFeed on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;
  // RPDO1 carrying `controlword` and `target_torque_per_mille`, applied by the drive at the next
  // SYNC.
  [[nodiscard]] CanFrame command_frame(std::uint16_t controlword,
                                       std::int16_t target_torque_per_mille) const noexcept;

  [[nodiscard]] const DriveFeedback& feedback() const noexcept { return feedback_; }
  [[nodiscard]] const DrivePdoCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const canopen::PdoMapping& tpdo1() const noexcept { return tpdo1_; }
  [[nodiscard]] const canopen::PdoMapping& tpdo2() const noexcept { return tpdo2_; }
  [[nodiscard]] const canopen::PdoMapping& tpdo3() const noexcept { return tpdo3_; }
  [[nodiscard]] const canopen::PdoMapping& rpdo1() const noexcept { return rpdo1_; }

 private:
  canopen::PdoMapping tpdo1_;
  canopen::PdoMapping tpdo2_;
  canopen::PdoMapping tpdo3_;
  canopen::PdoMapping rpdo1_;
  DriveFeedback feedback_{};
  DrivePdoCounters counters_{};
};

// The default mappings of docs/design.md ("CAN profile") for one node (also written by the optional mapping step).
[[nodiscard]] canopen::PdoMapping default_tpdo1(canopen::NodeId node,
                                                const canopen::CobIds& ids = {}) noexcept;
[[nodiscard]] canopen::PdoMapping default_tpdo2(canopen::NodeId node,
                                                const canopen::CobIds& ids = {}) noexcept;
[[nodiscard]] canopen::PdoMapping default_tpdo3(canopen::NodeId node,
                                                const canopen::CobIds& ids = {}) noexcept;
[[nodiscard]] canopen::PdoMapping default_rpdo1(canopen::NodeId node,
                                                const canopen::CobIds& ids = {}) noexcept;

}  // namespace teleop::drivers::cia402
