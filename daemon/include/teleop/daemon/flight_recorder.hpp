#pragma once
// The flight recorder (docs/design.md "The flight recorder"): the last N cycles as the cycle saw
// them, in memory allocated at start-up, so that a safe stop can be read cycle by cycle up to and
// including the one that saw its cause (`last-stop.csv`, flight_recorder_file.hpp).
//
// One writer, one reader, no lock. The cycle fills one row per period (begin_row, commit) while
// the recorder is `recording`; the row of the cycle that entered a safe stop is its last: commit
// then freezes it. A frozen recorder is the reader's (another thread): it reads rows() and writes
// the file, then release() hands the memory back to the cycle, which records again from empty.
// The cycle never waits: while frozen it records nothing and counts the cycles it missed.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "teleop/control/engage_gate.hpp"
#include "teleop/control/joint_vector.hpp"
#include "teleop/daemon/run_state.hpp"
#include "teleop/daemon/stop_cause.hpp"

namespace teleop::daemon {

// One cycle. Axes in the cycle's order: master axes, then slave axes (joint j of a side is its
// axis j); a side whose drives are on the peer's PC (a role) has none here.
struct FlightRow {
  static constexpr int kJoints = control::kMaxJoints;
  static constexpr int kAxes = 2 * kJoints;
  template <typename T>
  using Joints = std::array<T, kJoints>;

  std::uint64_t cycle = 0;   // as its telemetry sample's (1 for the first cycle)
  std::int64_t time_ns = 0;  // its wake-up
  RunState state = RunState::starting;  // at the cycle's end
  control::StationState station = control::StationState::disengaged;  // after the cycle's step
  std::uint8_t joints = 0;
  std::uint8_t master_axes = 0, slave_axes = 0;
  // Inputs: the measurements the controller was given (held samples at their last real value),
  // the velocities it used, and how many cycles each feedback has been missing (0 = fresh).
  Joints<double> master_position{}, slave_position{}, master_velocity{}, slave_velocity{}, force{};
  std::array<std::uint32_t, kAxes> held_cycles{};
  std::uint32_t force_held_cycles = 0;
  // The books (cumulative, J) and each joint's booked actuator work (the master's with its damper).
  double tank = 0.0, reclaimed = 0.0, damper_extracted = 0.0, injected_master = 0.0, injected_slave = 0.0;
  Joints<double> master_booked{}, slave_booked{};
  // Torques (SI): commanded this cycle (what its RPDOs carry; zero in a stop), and the drives'
  // torque actual (0x6077) as their feedback of this cycle reported it (NaN: no TPDO2 this cycle).
  Joints<double> master_torque{}, slave_torque{}, master_torque_actual{}, slave_torque_actual{};
  // The safety supervisor's facts: per axis, drive down and an EMCY that is not a warning; another
  // master's frames since running began; whether the controller stepped, and finite.
  std::array<bool, kAxes> drive_down{}, emergency{};
  std::uint64_t foreign_frames = 0;
  bool stepped = false, finite = true;
  // The cause this cycle stopped on (none in every row but a stop's), and its axis (-1: none).
  StopCause cause = StopCause::none;
  std::int8_t cause_axis = -1;
};

class FlightRecorder {
 public:
  // Allocates and touches all `capacity` rows now (start-up); capacity 0 records nothing.
  explicit FlightRecorder(std::size_t capacity);

  // Cycle thread. The row to fill this cycle, cleared; null while frozen (counted as missed).
  [[nodiscard]] FlightRow* begin_row() noexcept;
  // Cycle thread: keeps the row begin_row gave; a row with a cause freezes the recorder.
  void commit() noexcept;

  // Reader thread.
  [[nodiscard]] bool frozen() const noexcept { return state_.load(std::memory_order_acquire) == State::frozen; }
  // The rows kept, oldest first; only while frozen (else it returns none).
  struct Rows {
    const FlightRecorder* recorder = nullptr;
    std::size_t count = 0;
    [[nodiscard]] const FlightRow& operator[](std::size_t i) const noexcept;
    [[nodiscard]] std::size_t size() const noexcept { return count; }
  };
  [[nodiscard]] Rows rows() const noexcept;
  // Done reading: the cycle records again, from no rows.
  void release() noexcept;

  [[nodiscard]] std::size_t capacity() const noexcept { return rows_.size(); }
  // The wake-up of the first row ever recorded (time_s = 0 of the file), -1 before it; read it
  // while frozen.
  [[nodiscard]] std::int64_t origin_ns() const noexcept { return origin_ns_; }
  // Cycles not recorded because the recorder was frozen (any thread).
  [[nodiscard]] std::uint64_t missed() const noexcept { return missed_.load(std::memory_order_relaxed); }

 private:
  enum class State : std::uint8_t { recording, frozen };
  std::vector<FlightRow> rows_;
  std::size_t next_ = 0;   // the slot begin_row fills (cycle thread; the reader's once frozen)
  std::size_t count_ = 0;  // rows kept, at most capacity
  FlightRow* open_ = nullptr;
  std::int64_t origin_ns_ = -1;
  std::atomic<State> state_{State::recording};
  std::atomic<std::uint64_t> missed_{0};
};

}  // namespace teleop::daemon
