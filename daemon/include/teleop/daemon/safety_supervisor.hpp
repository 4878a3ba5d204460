#pragma once
// The safety checks of a running cycle (docs/design.md "Configuration and safety"), as one pure
// function of the cycle's facts: no clock, no I/O, no state. The cycle gathers the facts, asks,
// and acts on the answer; the tests ask trigger by trigger.
//
// Order (the first that trips is the cause): each axis in turn (master axes, then slave axes) for
// a drive down, an EMCY that is not a warning, feedback missing too long; the force sensor's
// feedback; frames of another master; then, once the controller stepped: a non-finite value, the tank, and each joint in
// turn for the position error, the velocity and the hard limits (master before slave).
#include <array>
#include <cstdint>
#include <span>

#include "teleop/control/joint_vector.hpp"

#include "teleop/daemon/stop_cause.hpp"

namespace teleop::daemon {

// A joint's hard limit: its configured limits widened by the overtravel (devices.<side>.axes[].limits).
struct HardLimit {
  bool enabled = false;  // `limits: off` or none: unchecked
  double min = 0.0;      // min - overtravel
  double max = 0.0;      // max + overtravel
  [[nodiscard]] bool admits(double q) const noexcept { return !enabled || (q >= min && q <= max); }
  bool operator==(const HardLimit&) const = default;
};

// From safety.*; a limit of 0 is `off` (unchecked). The config reader keeps `off` apart from 0.
struct SafetyLimits {
  std::uint32_t max_missed_cycles = 3;  // feedback held at most this many cycles in a row
  double max_position_error = 0.0;      // |q_m - q_s| per joint, SI; 0 = off
  double max_velocity = 0.0;            // |v| per joint, SI/s; 0 = off
  double min_tank_energy = 0.0;         // J; below it is a violation
  // SYNCs and RPDOs of another master tolerated while running (logged), before a safe stop.
  std::uint32_t max_foreign_frames = 3;
  // Per joint: a position outside is a safe stop (StopCause::joint_limit).
  std::array<HardLimit, control::kMaxJoints> master_hard{};
  std::array<HardLimit, control::kMaxJoints> slave_hard{};
};

// One drive this cycle.
struct AxisSafetyFacts {
  bool drive_down = false;          // failed, or not in operation enabled
  bool emergency = false;           // a new EMCY whose class is not a warning
  std::uint32_t missed_cycles = 0;  // consecutive cycles without fresh feedback, this one included
};

// What the controller's step gave (positions are the measurements it was given).
struct StepSafetyFacts {
  bool finite = true;  // the step's status: no non-finite input or output
  double tank = 0.0;
  std::span<const double> master_position, slave_position;  // one per joint
  std::span<const double> master_velocity, slave_velocity;  // the velocities the controller used
  // What the slave tracks, per joint, in the slave's units: the scaled master position once
  // engaged (transparency.position_scale), the hold point or the align path before
  // (control/engage_gate.hpp). The position error is the slave's from it (empty: master_position).
  std::span<const double> slave_reference;
};

struct SafetyInputs {
  std::span<const AxisSafetyFacts> axes;  // master axes, then slave axes
  std::uint32_t force_missed_cycles = 0;  // the force sensor's, like a drive's; 0 without one
  std::uint64_t foreign_frames = 0;       // another master's SYNCs and RPDOs since running began
  const StepSafetyFacts* step = nullptr;  // null before the controller stepped
  SafetyLimits limits;
};

struct SafetyVerdict {
  StopCause cause = StopCause::none;
  int axis = -1;  // index into SafetyInputs::axes, -1 = none in particular (the sensor, the tank)
  [[nodiscard]] explicit operator bool() const noexcept { return cause != StopCause::none; }
  bool operator==(const SafetyVerdict&) const = default;
};

class SafetySupervisor {
 public:
  [[nodiscard]] static SafetyVerdict check(const SafetyInputs& in) noexcept;
};

}  // namespace teleop::daemon
