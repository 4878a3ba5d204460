#pragma once
// The seam between the cycle's orchestrator (Teleoperation) and the controller it runs, one
// implementation per mode (docs/design.md "The route of one sample", step 7):
//   PairCycle        role local: both sides here, control::BilateralController (pair_cycle.hpp);
//   SideCycle        role master or slave: this side here, control::SideController, the other
//                    side over a PeerLink (side_cycle.hpp);
//   CalibrationCycle teleopd calibrate: a calibration controller per axis, in place of either
//                    (calibration_cycle.hpp).
// Teleoperation gathers the cycle's measurements (held samples included), calls step(), weighs
// the step's safety facts with the SafetySupervisor and, when they pass, commands the torques the
// step returned. The controller knows nothing of CAN, drives, run states or stops.
//
// Real-time after construction: every call but the constructors is noexcept and allocation-free.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>

#include "teleop/control/bilateral_controller.hpp"
#include "teleop/control/joint_vector.hpp"
#include "teleop/daemon/safety_supervisor.hpp"

namespace teleop::daemon {

// The tracking figures (CycleTotals, joint 0) a running cycle of this controller adds.
enum class Tracking : std::uint8_t { none, position, position_and_force };

// What one step gives the orchestrator.
struct CycleStep {
  // For SafetySupervisor::check: the spans point into the measurements given to step() or into
  // the controller's own storage, valid until its next step.
  StepSafetyFacts facts;
  bool check_position_error = true;  // false: the sides move apart on purpose (calibration)
  // The torques to command once the checks pass (SI, realized as the drives apply them); null: no
  // drive of that side is commanded by this controller.
  const control::JointVector* master_torque = nullptr;
  const control::JointVector* slave_torque = nullptr;
  std::uint64_t saturated = 0;  // torques clamped to their actuator's limit this step
  Tracking tracking = Tracking::none;
};

// A joint vector as the span StepSafetyFacts holds.
[[nodiscard]] inline std::span<const double> joint_values(const control::JointVector& v) noexcept {
  return {v.data(), static_cast<std::size_t>(v.size())};
}

class CycleController {
 public:
  virtual ~CycleController() = default;
  // One control period on this cycle's measurements (periods_elapsed set). A controller whose
  // other side is remote writes that side in `m` as the peer last reported it (telemetry and the
  // checks read it).
  [[nodiscard]] virtual CycleStep step(control::Measurements& m) noexcept = 0;
  // The checks passed and this step's torques went out (the records to the peer, a calibration's
  // progress).
  virtual void after_send() noexcept {}
  // Zero torque from now on (a safe stop, or a start held at zero): nothing applied, none booked.
  virtual void zero_torques() noexcept = 0;
  // Running begins again after a stop, at a new position reference.
  virtual void restart() noexcept = 0;
  // After restart(), one teleopd driving both sides with reference.mode relative: the sides start
  // together, so the station engages at once (control/engage_gate.hpp). Nothing by default.
  virtual void start_together() noexcept {}
  // The operator's engage request, and the station's state (control/engage_gate.hpp); a
  // controller without a station (calibration) is always engaged.
  virtual void request_engage(bool /*engage*/) noexcept {}
  // The operator's clutch (control/engage_gate.hpp). Only the pair (one teleopd) has one: the side
  // controllers of two PCs do not carry it over the peer link yet.
  virtual void request_clutch(bool /*clutch*/) noexcept {}
  [[nodiscard]] virtual control::StationState station_state() const noexcept { return control::StationState::engaged; }
  // New tunables, already checked (Teleoperation::post_retune).
  virtual void apply_checked_retune(const control::ControllerParameters& params) noexcept = 0;
  // The energy balance's bound on the force sensor's error at `joint`, after a tare (real-time).
  virtual void set_force_error(int /*joint*/, double /*error*/) noexcept {}
  // This teleopd's tank and its books, and the telemetry's damping and torque scale.
  [[nodiscard]] virtual const control::EnergyBookkeeping& energy() const noexcept = 0;
  [[nodiscard]] virtual double damping() const noexcept = 0;
  [[nodiscard]] virtual double torque_scale() const noexcept = 0;
  // For the telemetry's live view: the tank's set point H_d in effect, and the bound the slave's
  // friction reclaim is held under (the energy balance's, summed over the joints). NaN where this
  // controller has none.
  [[nodiscard]] virtual double desired_energy() const noexcept { return std::numeric_limits<double>::quiet_NaN(); }
  [[nodiscard]] virtual double reclaim_bound() const noexcept { return std::numeric_limits<double>::quiet_NaN(); }
};

}  // namespace teleop::daemon
