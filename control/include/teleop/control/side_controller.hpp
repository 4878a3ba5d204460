#pragma once
// One side of a master–slave pair on two PCs (issue 14; Franken, Misra, Stramigioli, IEEE T-RO
// 27(4), 2011): the two-layer controller split per side, the sides joined only by a delayed,
// lossy channel. Each side
//   - runs the Transparency Layer (eq. 26) on the other side's latest state, whose age (now minus
//     its send time, clocks synchronised) is measured and reported;
//   - has its own tank and Passivity Layer for its own device only, with the limiter as today;
//   - exchanges energy with the other side's tank (energy_exchange.hpp): credited on arrival
//     once per sequence number, taken out when sent.
// The master side has the modulated damper (eq. 1: the user is where energy can be drawn); the
// slave side has none, and reclaims friction (SlaveReclaim, with the energy-balance guard) into
// its own tank. The two tanks are the local one split in halves (each starts with half of its
// initial energy; the master's damper aims at H_d/2 with gain 2·alpha), kept level by the
// downhill exchange. docs/design.md "Two tanks over a delayed channel".
// Not here (yet): held samples and drive-reported velocities (each side differentiates its own
// encoders), retune and restart.
// Construct (and validate) at start-up; everything else is noexcept and allocation-free.
#include <cstdint>
#include <limits>

#include "teleop/control/bilateral_controller.hpp"
#include "teleop/control/energy_exchange.hpp"

namespace teleop::control {

enum class Side : std::uint8_t { master, slave };

// One record of the state channel, one a period each way.
struct StateRecord {
  std::uint64_t sequence = 0;
  double send_time_s = 0.0;   // the sender's clock when sent
  JointVector position;       // the sender's measured positions
  JointVector velocity;       // its velocity estimates
  JointVector force;          // slave: the measured interaction force; master: zero (no sensor)
  // What the sender's Transparency Layer asks of the receiver's device: from the slave, eq. 26's
  // master force; from the master, the slave's PD on the delayed slave state, for inspection only
  // (the slave's PD runs at the slave, on its own fresh position).
  JointVector desired_force;
};

// The newest state by sequence number: a reordered (older) or repeated record is ignored.
class StateReceiver {
 public:
  // Real-time. Returns true if the record became the latest.
  bool receive(const StateRecord& record, double now_s) noexcept;
  [[nodiscard]] const StateRecord* latest() const noexcept { return have_ ? &latest_ : nullptr; }
  // Arrival minus send time of the latest record: the one-way delay as measured.
  [[nodiscard]] double delay_s() const noexcept { return delay_s_; }
  [[nodiscard]] long ignored() const noexcept { return ignored_; }

 private:
  bool have_ = false;
  StateRecord latest_;
  double delay_s_ = std::numeric_limits<double>::quiet_NaN();
  long ignored_ = 0;
};

struct SideMeasurements {
  JointVector position;           // this side's encoders
  JointVector interaction_force;  // slave: the force sensor; ignored at the master
  int periods_elapsed = 1;
  // Per joint: the feedback missed and `position` is the last real one (SideSample::held): the
  // motion, the velocity, the reclaim and the books wait for the next real sample.
  HeldMask held{};
  // Per joint: the drive reports its velocity (use_drive_velocity), used instead of the estimate;
  // `velocity` holds it (read for those joints only).
  DriveVelocityMask drive_velocity{};
  JointVector velocity;
};

struct SideOutput {
  JointVector torque;     // this side's device, to apply during the coming period
  JointVector velocity;   // the estimate used (blend)
  double damping = 0.0;   // master: d(k) of eq. 1
  double torque_scale = 1.0;
  double reclaimed_this_step = 0.0;  // slave
  // Now minus the send time of the remote state the Transparency Layer used; NaN before the first.
  double remote_age_s = std::numeric_limits<double>::quiet_NaN();
  int saturated = 0;
  bool sent = false;  // state_to_send() and energy_to_send() are this step's records
};

class SideController {
 public:
  // The side's part of `params` (joints, period, gains, tank, estimator, friction, encoders,
  // actuators, stall bounds); each side runs half of the local tank, the slave side without the
  // damper.
  SideController(Side side, const ControllerParameters& params, const ExchangeSettings& exchange);

  // Real-time, as records arrive (between steps). A state record whose vectors are not one value
  // per joint, or not finite, is refused (counted): the Transparency Layer never sees it. True
  // when the record is the newest so far (taken); false when refused or older than one taken.
  bool receive_state(const StateRecord& record, double now_s) noexcept;
  double receive_energy(const EnergyRecord& record) noexcept { return energy_in_.receive(record, passivity_); }

  // Real-time, once a period: books the last period, runs the Transparency Layer on the latest
  // remote state, limits the torque to the tank, then takes out this period's energy quantum and
  // makes the records to send. On a non-finite input or output the torque is zero, nothing is
  // sent and (input) nothing is booked.
  [[nodiscard]] StepStatus step(const SideMeasurements& in, double now_s) noexcept;

  [[nodiscard]] const SideOutput& output() const noexcept { return out_; }
  [[nodiscard]] const StateRecord& state_to_send() const noexcept { return state_out_; }
  [[nodiscard]] const EnergyRecord& energy_to_send() const noexcept { return energy_out_; }
  [[nodiscard]] const EnergyBookkeeping& energy() const noexcept { return passivity_.energy(); }
  [[nodiscard]] const EnergyReceiver& energy_receiver() const noexcept { return energy_in_; }
  [[nodiscard]] const StateReceiver& state_receiver() const noexcept { return state_in_; }
  [[nodiscard]] long refused_states() const noexcept { return refused_states_; }
  [[nodiscard]] Side side() const noexcept { return side_; }
  // A reload's tunables (gains, tank, friction models, encoders), checked beforehand by
  // BilateralController::check_retune: this side's part of them, as at construction. Between
  // steps; the tank's level and sums stay. Each side retunes its own (systemctl reload on each PC).
  void apply_checked_retune(const ControllerParameters& next) noexcept;
  // Real-time, slave side: the force sensor's error bound in the energy balance (after a tare).
  void set_force_error(int joint, double error) noexcept { reclaim_.set_force_error(joint, error); }
  // Safe stop: no torque is applied any more, so none is booked.
  void zero_torques() noexcept;
  // A new start after a stop and enable (the positions' reference is kept: they stay continuous
  // for the peer). The motion and velocity estimates start over, so that a move while stopped is
  // not read as one period's displacement (a velocity spike); the tank and its sums stay; the
  // station starts disengaged and aligns again, so that the slave is never pulled to where the
  // master went meanwhile (engage_gate.hpp).
  void restart() noexcept;
  void request_engage(bool engage) noexcept { gate_.request(engage); }
  [[nodiscard]] StationState station_state() const noexcept { return gate_.state(); }
  [[nodiscard]] const EngageGate& gate() const noexcept { return gate_; }

 private:
  Side side_;
  int joints_;
  MotionTracker motion_;
  VelocityEstimator velocity_;
  TransparencyLayer transparency_;
  PassivityLayer passivity_;
  SlaveReclaim reclaim_;  // slave side only
  // Slave side: the slave's reference (the remote master once engaged). Master side: the same
  // rule run on its own position and the remote slave's, which says when the master may feel
  // the slave (each side derives it; nothing more crosses the channel).
  EngageGate gate_;
  double period_s_;
  double master_damping_;
  EnergySender sender_;
  EnergyReceiver energy_in_;
  StateReceiver state_in_;
  std::array<LoadModel, kMaxJoints> load_;  // this side's loads: their feed-forward joins the request
  JointMotion idle_;  // the other side's half of the passivity layer: nothing moves, nothing is booked
  JointVector zero_, request_, remote_request_;
  JointWalls walls_;                             // this side's (joint_walls.hpp)
  std::array<double, kMaxJoints> torque_limit_;  // this side's actuators'
  JointVector velocity_used_, predicting_;  // the drive's where reported, else the estimate's blend / fast path
  StateRecord state_out_;
  EnergyRecord energy_out_;
  std::uint64_t next_state_sequence_ = 0;
  long refused_states_ = 0;
  SideOutput out_;
};

}  // namespace teleop::control
