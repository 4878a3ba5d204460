#pragma once
// Passivity Layer (paper §II, Fig. 2–3) for the ideal local channel: master and slave share one
// energy tank. Every period it
//   1. books the work the actuators did during the last period, tau(k-1)·Δq(k) (eq. 2), at master
//      and slave (eq. 3), and the friction energy reclaimed at the slave (Fig. 3, eq. 21);
//   2. runs the modulated damper (eq. 1) on the master when the tank is below H_d;
//   3. with limit_torques, scales the torques so that the most the books can take for them (the
//      predicted displacement with a margin, plus the measurement error of a displacement) cannot
//      take the tank below zero (the paper's example ran without it; docs/design.md "The limiter").
// Actuation delay: over CANopen a torque computed at SYNC k is applied from SYNC k+1 on (the
// drives latch RPDOs at the next SYNC), so the work booked at k+2 belongs to the command of k.
// Pairing each displacement with the torque really applied during it is what keeps the books
// exact; it also makes that torque independent of the noise in the displacement, whereas pairing
// it with a command computed from the same noisy sample books the noise's power, K·sigma^2 per
// period for a position gain K, as actuator work.
// Energies are seen from the tank: "injected" is what the tank gave to a device.
#include <array>
#include <limits>
#include <string>

#include "teleop/control/joint_motion.hpp"
#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

// What a joint's drive can apply, joint side: a command is rounded to the nearest step (1 per
// mille of the rated torque over CiA 402) and clamped to the limit. The passivity layer books a
// torque as realize() makes it, which is exactly what the drive is sent and applies: booking the
// request instead credits the tank with the work of a clamped torque that never acted.
struct ActuatorModel {
  double torque_step = 0.0;  // > 0; 0 = continuous (no drive: teleop-sim)
  double torque_limit = std::numeric_limits<double>::infinity();  // > 0

  // Real-time. Non-finite in: 0.
  [[nodiscard]] double realize(double torque) const noexcept;
  void validate(const std::string& where) const;
  bool operator==(const ActuatorModel&) const = default;
};

// A torque sent to a drive acts until the next one arrives, or, if teleopd stalls, until the drive's
// RPDO deadline monitoring (CiA 301, 0x1400:05) cuts it off. The limiter reserves what a torque
// could draw over period + deadline, with the joint's velocity known to within its estimate's
// noise plus what max_acceleration adds over that time (max_velocity bounds it when the
// acceleration is not known).
struct StallBounds {
  double drive_deadline_s = 0.0;  // 0: a command acts one period only (teleop-sim: no stalls)
  double max_velocity = 0.0;      // m/s or rad/s, every joint; 0 = unknown
  double max_acceleration = 0.0;  // m/s² or rad/s², every joint (the user's hand at the master); 0 = unknown
  void validate(const std::string& where = "safety") const;
  bool operator==(const StallBounds&) const = default;
};

struct TankSettings {
  // H(0), J. The paper starts empty; teleopd starts with a little, because the first damper
  // strokes are booked with encoder noise (about |tau|·3 sigma per period, ~1 mJ with Table I)
  // and from an empty tank that noise alone would dip below zero. Passivity then holds with
  // respect to this initial storage: energy out <= energy in + initial_energy.
  double initial_energy = 0.01;
  double desired_energy = 0.1;  // H_d, J
  double damper_gain = 100.0;   // alpha
  bool limit_torques = true;
  // The predicted work of a period is multiplied by this before it is compared with the tank, as
  // the displacement of the coming period is only predicted (from the velocity estimate).
  double prediction_margin = 2.0;
  // d(k) of eq. 1 is capped here, N·s/m; 0 = alpha·H_d (the damping of an empty tank).
  double max_damping = 0.0;

  void validate(const std::string& where = "passivity") const;
  bool operator==(const TankSettings&) const = default;
};

// Cumulative energy balance since start. Invariant (checked by the tests):
//   tank = initial + damper_extracted + reclaimed + received - sent - injected_master - injected_slave.
// received and sent stay 0 with one shared tank (local); with a tank per side they are the
// energy exchanged with the other side's tank (energy_exchange.hpp).
struct EnergyBookkeeping {
  double initial = 0.0;           // the tank's energy at the start
  double tank = 0.0;
  double injected_master = 0.0;   // work of the master's transparency torques (damper excluded)
  double injected_slave = 0.0;    // work of the slave's torques
  double damper_extracted = 0.0;  // energy the modulated damper took from the user
  double reclaimed = 0.0;         // friction energy moved into the tank
  double received = 0.0;          // energy credited from the other side's tank
  double sent = 0.0;              // energy taken out to send to the other side's tank
  double tank_min = 0.0;
  // Per joint, the actuator work the tank paid for (the master's damper included): what sums to
  // injected_master - damper_extracted and to injected_slave, for the flight recorder.
  std::array<double, kMaxJoints> booked_master{}, booked_slave{};
};

struct PassivityInput {
  // What each joint moved since its last real sample (MotionTracker). While a joint's sample is
  // held nothing is booked for it; the catch-up books the whole displacement with the torque in
  // effect, plus the most the held periods' other torques could have done differently.
  const JointMotion* master_motion;
  const JointMotion* slave_motion;
  // Estimates the limiter predicts the coming displacement from: little lag (their errors are
  // MeasurementErrors' velocity errors).
  const JointVector* master_velocity;
  const JointVector* slave_velocity;
  const JointVector* master_request;   // transparency layer's desired torques
  const JointVector* slave_request;
  double reclaimed_energy;             // friction energy reclaimed at this sample
  // The master's velocity the damper acts on: the quiet estimate (less torque jitter, which
  // would random-walk the books); null = master_velocity.
  const JointVector* damper_velocity = nullptr;
  // Per joint: the command of the last step is not known to have reached its drive before this
  // sample's SYNC (a late RPDO), so the drive may keep the torque in effect before it for the
  // coming period: both are booked as possible, the worse counting. Null = every command on
  // time (docs/design.md "The timed bus").
  const std::array<bool, kMaxJoints>* master_late = nullptr;
  const std::array<bool, kMaxJoints>* slave_late = nullptr;
};

struct PassivityOutput {
  JointVector master_torque;  // to apply during the coming period, as the drives realize them
  JointVector slave_torque;
  double damping = 0.0;       // d(k) of eq. 1
  double torque_scale = 1.0;  // 1 = unlimited; < 1 when the tank limited the torques
  int saturated = 0;          // joints whose torque was clamped to its actuator's limit
};

struct Actuators {
  std::array<ActuatorModel, kMaxJoints> master{};  // first `joints` used
  std::array<ActuatorModel, kMaxJoints> slave{};
  bool operator==(const Actuators&) const = default;
};

// The largest error of one measured displacement (the difference of two samples), m or rad: five
// standard deviations of the difference of two samples' white noise, plus one quantization step.
// The books can take |tau| times this more (or less) than the motion did.
[[nodiscard]] double displacement_error_bound(double noise_sigma, double quantization_step) noexcept;

struct MeasurementErrors {
  std::array<double, kMaxJoints> master{};  // displacement_error_bound() per joint; 0 = exact
  std::array<double, kMaxJoints> slave{};
  // How far each predicting velocity (PassivityInput) can be off: five standard deviations of its
  // noise plus its lag behind the stall bounds' max_acceleration (for the stall reserve).
  std::array<double, kMaxJoints> master_velocity{};
  std::array<double, kMaxJoints> slave_velocity{};
};

class PassivityLayer {
 public:
  // actuation_delay_periods: 1 over CANopen CST (see above), 0 when a command acts at once.
  PassivityLayer(int joints, double period_s, const TankSettings& settings, int actuation_delay_periods,
                 const Actuators& actuators = {}, const MeasurementErrors& errors = {},
                 const StallBounds& stall = {});

  // Real-time. Nothing is booked before the motions carry a displacement.
  [[nodiscard]] const PassivityOutput& step(const PassivityInput& in) noexcept;

  [[nodiscard]] const EnergyBookkeeping& energy() const noexcept { return energy_; }
  [[nodiscard]] const TankSettings& settings() const noexcept { return settings_; }
  // Takes new tank settings between steps (reload); the tank level and the sums stay.
  void set_settings(const TankSettings& settings);
  void set_settings_unchecked(const TankSettings& settings) noexcept { settings_ = settings; }  // validated
  void set_measurement_errors(const MeasurementErrors& errors) noexcept { errors_ = errors; }
  // The slave torques that acted during the period ending at the next step()'s sample (the
  // ones that step() books): for the energy balance bound, read before step().
  [[nodiscard]] const JointVector& slave_torque_in_effect() const noexcept { return applied_slave_; }
  // Energy exchange with another tank (a tank per side, energy_exchange.hpp), between steps.
  // Real-time. Credits a quantum that has certainly arrived; ignores one that is not finite
  // and > 0. Returns what was credited.
  double credit_received(double quantum_J) noexcept;
  // Takes up to `quantum_J` out of the tank to send now, never more than the last step left
  // beyond what its limiter reserved for the torques in flight (spare_energy()): sending cannot
  // break the limiter's promise. Returns what was taken (>= 0).
  [[nodiscard]] double take_to_send(double quantum_J) noexcept;
  // What the tank holds beyond the limiter's reserve for the torques commanded and in effect
  // (all of it >= 0 without limit_torques), after the last step and the exchanges since.
  [[nodiscard]] double spare_energy() const noexcept { return spare_; }
  // Safe stop: nothing is applied any more, so nothing more is booked.
  void zero_applied_torques() noexcept;
  // A new start after a stop: zero torques and a new position reference; the tank and the sums
  // stay (energy is neither made nor lost by stopping).
  void restart() noexcept {
    zero_applied_torques();
    master_held_ = slave_held_ = {};
  }

 private:
  // The most the books can take for `torque` over the coming period (>= 0), or, with a drive
  // deadline, over period + deadline if teleopd stalls, whichever is more.
  [[nodiscard]] double worst_booking(double torque, double velocity, double displacement_error,
                                     double velocity_error) const noexcept;
  [[nodiscard]] bool may_draw(double torque, double velocity, double displacement_error,
                              double velocity_error) const noexcept;

  int joints_;
  double period_s_;
  int delay_;
  TankSettings settings_;
  Actuators actuators_;
  MeasurementErrors errors_;
  StallBounds stall_;
  // Per joint while its sample is held: the torques in effect meanwhile, not booked yet.
  struct HeldTorques {
    int periods = 0;  // spanned by the held samples; 0 = not held
    double min = 0.0, max = 0.0;
    double speed = 0.0;  // |velocity| + its error at the last real sample
    double reach = 0.0;  // the most the joint can have moved in each held period, summed
  };
  using HeldJoints = std::array<HeldTorques, kMaxJoints>;
  // The work of one joint's displacement over the period that just ended (or, after held
  // samples, over all of them), with the torque in effect now; see step().
  // [lo, hi]: the torques that may have acted (a late RPDO: the one sent and the one before);
  // `torque` is within it.
  [[nodiscard]] double booked_work(double torque, double lo, double hi, double displacement, int span,
                                   int held_periods, double speed, HeldTorques& held) const noexcept;
  // Sum over periods from+1 .. to since the last real sample of the most a joint moves in one:
  // (speed + max_acceleration·i·T)·T, capped at max_velocity·T; infinity if neither bound is known.
  [[nodiscard]] double reach(int from, int to, double speed) const noexcept;
  HeldJoints master_held_{}, slave_held_{};
  // The torques in effect during the period that just ended (transparency part and damper part at
  // the master), and, with a delay, those commanded but not yet in effect.
  JointVector applied_master_transparency_, applied_master_damper_, applied_slave_;
  JointVector pending_master_transparency_, pending_master_damper_, pending_slave_;
  // The range of torques that may be in effect (total at the master): one torque unless a late
  // command left the drive's choice open.
  std::array<double, kMaxJoints> master_lo_{}, master_hi_{}, slave_lo_{}, slave_hi_{};
  EnergyBookkeeping energy_;
  double spare_ = 0.0;  // see spare_energy()
  PassivityOutput out_;
};

}  // namespace teleop::control
