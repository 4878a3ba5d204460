#pragma once
// The operator's station, engage and disengage (issue 23 §1): what the slave's PD tracks and
// whether the master feels the slave. Three states:
//   disengaged: the slave's reference is a fixed hold point (where the slave was when it
//               disengaged): the Transparency Layer's spring and damper hold it there; the master
//               feels no transparency force, only `master_damping` (0: free).
//   aligning:   the reference moves from where the slave is towards where the master is, no faster
//               than max_velocity, no harder than max_acceleration; the master still feels nothing.
//   engaged:    the reference is the master's target plus the clutch offset (0 until a clutch
//               release; eq. 26 as before): tracking.
//   clutched:   (from aligning or engaged) held as disengaged: the slave at the point where it was
//               clutched, the master free, so that the operator can move the master back (indexing).
//               On release the offset is re-based to hold point − target, so the reference goes on
//               from the hold point without a step, and aligning (nothing left, normally) resumes.
//               The offset lasts until a disengage or a restart; an engage aligns to the target.
// Aligning ends in engaged once every joint's master–reference offset is within `tolerance`; that
// last step of the reference is at most `tolerance`. The reference also never runs further ahead of
// the slave than the lead the PD needs at max_velocity (k_ds/k_ps · max_velocity + tolerance): a
// slave held back (by the tank's limiter, by friction) would otherwise be pulled on by a spring
// stretched beyond it and overtake the bound when the energy comes. Every torque these produce goes through the
// Passivity Layer like any other, so the tank books it (docs/design.md "Engage and align").
// Pure and allocation-free after construction; step() is noexcept.
#include <cstdint>
#include <string>

#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

enum class StationState : std::uint8_t { disengaged, aligning, engaged, clutched };
[[nodiscard]] const char* to_string(StationState s) noexcept;

struct AlignSettings {
  double max_velocity = 0.05;      // m/s or rad/s of the reference while aligning
  double max_acceleration = 0.5;   // m/s² or rad/s²
  double tolerance = 0.002;        // m or rad: tracking starts within this offset
  double master_damping = 0.0;     // N·s/m or N·m·s/rad on the master while not engaged
  void validate(const std::string& where = "station.align") const;  // throws ParameterError
  bool operator==(const AlignSettings&) const = default;
};

class EngageGate {
 public:
  EngageGate(int joints, const AlignSettings& settings);
  // The slave PD's gains set how far the reference may lead the slave (above); between steps.
  void set_gains(const JointVector& slave_stiffness, const JointVector& slave_damping) noexcept;

  // Whether the operator wants to be engaged; the gate aligns first. Real-time.
  void request(bool engage) noexcept { wanted_ = engage; }
  [[nodiscard]] bool requested() const noexcept { return wanted_; }
  // Whether the operator holds the clutch (teleopctl clutch, later a pedal). Acts only while
  // aligning or engaged; a disengage or a restart lets it go. Real-time.
  void request_clutch(bool clutch) noexcept { clutch_ = clutch; }
  [[nodiscard]] bool clutch_requested() const noexcept { return clutch_; }
  // The states the clutch acts in (clutched itself included: it stays).
  [[nodiscard]] static constexpr bool clutch_acts_in(StationState s) noexcept {
    return s == StationState::aligning || s == StationState::engaged || s == StationState::clutched;
  }
  // A new start (after a stop and enable, or the first): disengaged with the hold point and the
  // reference taken from the slave's next position, so that nothing steps. The request stays.
  void restart() noexcept {
    started_ = false;
    start_together_ = false;
    clutch_ = false;
    state_ = StationState::disengaged;
  }
  // After restart(): the two sides are known to start together (one teleopd with reference.mode
  // relative: both positions are 0 at the same instant, at rest), so the first step engages
  // without aligning, as a period of tracking would have moved the reference. Without it a master
  // already moving faster than max_velocity could never be caught.
  void start_together() noexcept { start_together_ = true; }

  // One period (dt: the time since the last step). `target` is where the master asks the slave to be
  // (TransparencyLayer::slave_target); the gate adds the clutch offset. Returns the slave's reference.
  const JointVector& step(const JointVector& target, const JointVector& slave_position, double dt) noexcept;

  [[nodiscard]] StationState state() const noexcept { return state_; }
  [[nodiscard]] bool engaged() const noexcept { return state_ == StationState::engaged; }
  [[nodiscard]] const JointVector& reference() const noexcept { return reference_; }
  [[nodiscard]] const JointVector& reference_velocity() const noexcept { return reference_velocity_; }
  // What the reference adds to the target since the last clutch release (the one place it lives).
  [[nodiscard]] const JointVector& offset() const noexcept { return offset_; }
  [[nodiscard]] const AlignSettings& settings() const noexcept { return settings_; }

 private:
  void hold_at(const JointVector& slave_position) noexcept;
  // Moves the reference one step towards the master under the velocity and acceleration bounds;
  // true when every joint is within the tolerance.
  bool align_step(const JointVector& goal, const JointVector& slave_position, double dt) noexcept;

  int joints_;
  AlignSettings settings_;
  bool wanted_ = true;  // engaged at start unless the station says otherwise (station.engage)
  bool started_ = false;
  bool start_together_ = false;
  bool clutch_ = false;
  StationState state_ = StationState::disengaged;
  JointVector reference_, reference_velocity_, max_lead_, offset_, goal_;
};

}  // namespace teleop::control
