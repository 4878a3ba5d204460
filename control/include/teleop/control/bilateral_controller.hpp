#pragma once
// The two-layer bilateral controller of one master–slave pair, one call per control period:
// velocity estimation -> Transparency Layer -> friction reclaim -> Passivity Layer.
// The reclaim of a slave joint is the smaller of two lower bounds on what its friction
// dissipated: the friction model's (friction_estimator.hpp) and the joint's energy balance
// (energy_balance.hpp), credited as their running maximum.
// Construct (and validate) at start-up; step() is noexcept and allocation-free.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "teleop/control/energy_balance.hpp"
#include "teleop/control/engage_gate.hpp"
#include "teleop/control/friction_estimator.hpp"
#include "teleop/control/joint_walls.hpp"
#include "teleop/control/joint_vector.hpp"
#include "teleop/control/load_model.hpp"
#include "teleop/control/passivity_layer.hpp"
#include "teleop/control/transparency_layer.hpp"
#include "teleop/control/velocity_estimator.hpp"

namespace teleop::control {

struct EncoderNoise {
  double quantization_step = 0.0;  // m or rad
  double noise_sigma = 0.0;        // m or rad
  bool operator==(const EncoderNoise&) const = default;
};

// A drive's own velocity (use_drive_velocity) as its maker or a measurement bounds it: the noise
// sigma of the reported value and how far it lags the true velocity. Undeclared, the energy
// balance takes it to be as noisy as the estimator's fast path and as late as its slow path
// (nothing else is known of it), which weakens the bound on the reclaim.
struct DriveVelocityNoise {
  bool declared = false;
  double noise_sigma = 0.0;  // m/s or rad/s
  double lag_s = 0.0;
  void validate(const std::string& where) const;
  bool operator==(const DriveVelocityNoise&) const = default;
};

struct ControllerParameters {
  int joints = 1;
  double period_s = 1e-3;
  double velocity_cutoff_hz = 20.0;  // filtered differentiation, the fast path (velocity_estimator.hpp)
  double velocity_slow_cutoff_hz = 2.0;  // its slow path, two stages; 0 = the fast path alone
  // Periods between computing a torque and its taking effect: 1 for CANopen CST, where the drives
  // apply an RPDO at the next SYNC (see passivity_layer.hpp); 0 for a direct actuator.
  int actuation_delay_periods = 1;
  TransparencyGains gains = TransparencyGains::uniform(1, 100.0, 10.0);
  TankSettings tank;
  EstimatorSettings estimator;
  std::array<FrictionModel, kMaxJoints> slave_friction{};  // first `joints` used
  // The energy balance bound per slave joint; mass 0 = none (the friction model alone).
  std::array<BalanceSettings, kMaxJoints> slave_balance{};
  // Per joint: the constant load (gravity, an offset) each side's feed-forward holds; the slave's
  // also enters its energy balance (load_model.hpp). None by default.
  std::array<LoadModel, kMaxJoints> master_load{};
  std::array<LoadModel, kMaxJoints> slave_load{};
  // Per slave joint whose drive reports the velocity used: what the balance takes its error to be.
  std::array<DriveVelocityNoise, kMaxJoints> slave_drive_velocity{};
  // The drives' torque step and limit per joint (from the devices' config); continuous and
  // unlimited by default (teleop-sim, where nothing quantizes).
  Actuators actuators;
  // The master's encoders (the slave's are in slave_friction): the torque limiter bounds what
  // measurement error can book (displacement_error_bound()).
  std::array<EncoderNoise, kMaxJoints> master_encoder{};
  bool master_encoder_from_slave = true;  // not configured: taken as the slave's (said at --check-config)
  // How long a commanded torque can act if teleopd stalls, and how far the joints can move
  // meanwhile: the limiter keeps that in reserve (docs/design.md "Stalls").
  StallBounds stall;
  // Soft walls at each side's joint limits (joint_walls.hpp); none by default.
  JointWalls master_walls{};
  JointWalls slave_walls{};
  // The station's align rule and the master's damping while not engaged (engage_gate.hpp).
  AlignSettings align;

  // The paper's §V / Table I setup (N = 1).
  static ControllerParameters paper_table1();
  // Throws ParameterError naming the parameter, the value and what was expected.
  void validate() const;
  bool operator==(const ControllerParameters&) const = default;
};

// The partition of ControllerParameters, stated once: `base` with the fields that a running
// controller may take from `tunables` (the transparency gains, the tank and damper settings but
// its initial energy, the slave's friction and noise models). Every other field is fixed, a new
// one included: it needs a restart until it is named here.
[[nodiscard]] ControllerParameters with_tunables_of(const ControllerParameters& base,
                                                    const ControllerParameters& tunables);

// The parameters a running controller cannot take (they size or shape its state: a new controller
// is needed), named by their configuration keys: those that differ between a and b. The one list
// for BilateralController::check_retune and the config's reload.
[[nodiscard]] std::vector<std::string> fixed_parameter_changes(const ControllerParameters& a,
                                                               const ControllerParameters& b);

// Each joint's position noise as white noise (sqrt(sigma² + step²)), for the velocity estimates'
// error bounds: the master's encoders, and the slave's (in slave_friction).
[[nodiscard]] std::array<double, kMaxJoints> master_position_sigma(const ControllerParameters& p);
[[nodiscard]] std::array<double, kMaxJoints> slave_position_sigma(const ControllerParameters& p);

// Each joint's actuator torque limit (the walls clamp the request they act on to it).
[[nodiscard]] std::array<double, kMaxJoints> torque_limits(const std::array<ActuatorModel, kMaxJoints>& side) noexcept;

// Per joint: the drive's own velocity is used (use_drive_velocity).
using DriveVelocityMask = std::array<bool, kMaxJoints>;
using CommandLateMask = std::array<bool, kMaxJoints>;

// Adds each joint's load compensation at `position` to `torque` (real-time).
void add_load_compensation(const std::array<LoadModel, kMaxJoints>& load, const JointVector& position,
                           JointVector& torque) noexcept;

// Per joint of one side: is this sample real, and whose velocity to use.
struct SideSample {
  // Held: this joint's feedback missed this period and its position is the last real one. Every
  // estimator waits for the next real sample and lets it span the whole time since the last
  // (joint_motion.hpp: a held sample followed by a catch-up would otherwise read as 0 then 2 dq:
  // a velocity spike, a friction claim of (2 dq)^2 for 2 dq^2, and work booked with the wrong
  // torque).
  HeldMask held{};
  // The drive reports this joint's velocity (velocity actual): used instead of differentiation.
  DriveVelocityMask drive_velocity{};
  // The command sent last period is not known to have reached its drive before this SYNC: the
  // drive may go on with the torque before it for the coming period; the books take the worse
  // of the two (docs/design.md "The timed bus").
  CommandLateMask command_late{};
};

// The drive's velocity for the joints that use it, the estimate for the others; the drive's must
// be finite where it is used (reported_finite), the others are never read.
void choose_velocity(const JointVector& estimate, const JointVector& reported, const DriveVelocityMask& use_reported,
                     JointVector& out) noexcept;
[[nodiscard]] bool reported_finite(const JointVector& reported, const DriveVelocityMask& use_reported) noexcept;

struct Measurements {
  JointVector master_position;
  JointVector slave_position;
  JointVector interaction_force;  // measured at the slave
  // Drive-reported velocities, read for the joints whose SideSample::drive_velocity is set.
  JointVector master_velocity;
  JointVector slave_velocity;
  SideSample master;
  SideSample slave;
  int periods_elapsed = 1;  // control periods since the previous step (more after an overrun)
};

enum class StepStatus : std::uint8_t { ok, non_finite_input, non_finite_output };

struct ControlOutput {
  JointVector master_torque;
  JointVector slave_torque;
  JointVector master_velocity;  // the velocities used
  JointVector slave_velocity;
  double damping = 0.0;
  double torque_scale = 1.0;
  double reclaimed_this_step = 0.0;
  int saturated = 0;
  int model_bound_binding = 0;  // joints whose friction-model bound was the smaller one this step  // joints whose torque this step was clamped to its actuator's limit
};

// The slave's friction reclaim: per joint the running maximum of the smaller of the two lower
// bounds (friction model, energy balance). One implementation for the local controller and the
// slave side of a master–slave pair on two PCs (side_controller.hpp).
class SlaveReclaim {
 public:
  explicit SlaveReclaim(const ControllerParameters& params);  // validated parameters

  struct Update {
    double reclaimed = 0.0;       // to credit now, >= 0
    int model_bound_binding = 0;  // joints whose friction-model bound was the smaller one
  };
  // Real-time, before the passivity layer's step (acting: the torques it will book now).
  [[nodiscard]] Update update(const JointVector& slave_position, const JointMotion& slave_motion,
                              const JointVector& slave_velocity, const SideSample& slave,
                              const VelocityEstimator& velocity_estimator, const JointVector& acting,
                              const JointVector& interaction_force) noexcept;
  [[nodiscard]] const FrictionEnergyEstimator& friction_estimator(int joint) const noexcept {
    return friction_[static_cast<std::size_t>(joint)];
  }
  [[nodiscard]] const EnergyBalanceBound& energy_balance(int joint) const noexcept {
    return balance_[static_cast<std::size_t>(joint)];
  }
  [[nodiscard]] double credited(int joint) const noexcept { return credited_[static_cast<std::size_t>(joint)]; }
  void apply_checked_retune(const ControllerParameters& next) noexcept;  // friction models, encoders
  void restart() noexcept;
  // Real-time: the energy balance's bound on the force sensor's error at `joint` (after a tare).
  void set_force_error(int joint, double error) noexcept {
    balance_[static_cast<std::size_t>(joint)].set_force_error_unchecked(error);
  }

 private:
  int joints_;
  std::array<FrictionEnergyEstimator, kMaxJoints> friction_;
  std::array<EnergyBalanceBound, kMaxJoints> balance_;
  std::array<double, kMaxJoints> credited_{};
  std::array<DriveVelocityNoise, kMaxJoints> drive_velocity_{};
};

class BilateralController {
 public:
  explicit BilateralController(const ControllerParameters& params);

  // The limiter's bounds on the measurement error of one displacement and of a velocity estimate.
  [[nodiscard]] static MeasurementErrors measurement_errors(const ControllerParameters& params) noexcept;

  // Real-time. On a non-finite input or output the torques are zero and nothing is booked.
  [[nodiscard]] StepStatus step(const Measurements& in) noexcept;
  [[nodiscard]] const ControlOutput& output() const noexcept { return out_; }
  [[nodiscard]] const EnergyBookkeeping& energy() const noexcept { return passivity_.energy(); }
  [[nodiscard]] const FrictionEnergyEstimator& friction_estimator(int joint) const noexcept {
    return reclaim_.friction_estimator(joint);
  }
  [[nodiscard]] const EnergyBalanceBound& energy_balance(int joint) const noexcept {
    return reclaim_.energy_balance(joint);
  }
  // What has been reclaimed at a slave joint: the running maximum of the smaller bound.
  [[nodiscard]] double credited(int joint) const noexcept { return reclaim_.credited(joint); }
  [[nodiscard]] const ControllerParameters& parameters() const noexcept { return params_; }
  [[nodiscard]] int joints() const noexcept { return params_.joints; }

  // The tunables (friction, noise, gains, tank) between steps; validated first, and on error
  // nothing changes. Joint count, period and estimator kind need a new controller.
  void retune(const ControllerParameters& params);
  // The two halves of retune(): the check (throws ParameterError; any thread, not real-time) and
  // the change (real-time: no checks, no allocation; only for parameters that passed the check).
  static void check_retune(const ControllerParameters& current, const ControllerParameters& next);
  void apply_checked_retune(const ControllerParameters& next) noexcept;
  // Safe stop: the torques now applied are zero, so the energy balance books none.
  void zero_torques() noexcept;
  // Real-time: the force sensor's error bound in the energy balance of `joint` (after a tare).
  void set_force_error(int joint, double error) noexcept { reclaim_.set_force_error(joint, error); }
  // A new start after a stop (new position reference): estimators start over, the tank and the
  // energy sums stay, the station starts disengaged and aligns again. Real-time safe.
  void restart() noexcept;
  // The operator's engage request (engage_gate.hpp); real-time safe.
  void request_engage(bool engage) noexcept { gate_.request(engage); }
  // The operator's clutch (engage_gate.hpp): held, the slave holds and the master is free; let go,
  // the offset is re-based. Real-time safe.
  void request_clutch(bool clutch) noexcept { gate_.request_clutch(clutch); }
  // After restart(): both sides start together (engage_gate.hpp); real-time safe.
  void start_together() noexcept { gate_.start_together(); }
  [[nodiscard]] StationState station_state() const noexcept { return gate_.state(); }
  [[nodiscard]] const EngageGate& gate() const noexcept { return gate_; }

 private:
  ControllerParameters params_;
  MotionTracker master_motion_, slave_motion_;  // the one record of each joint's last real sample
  VelocityEstimator master_velocity_;
  VelocityEstimator slave_velocity_;
  TransparencyLayer transparency_;
  PassivityLayer passivity_;
  SlaveReclaim reclaim_;
  EngageGate gate_;
  JointVector predicting_master_velocity_, predicting_slave_velocity_;  // the limiter's (fast path)
  // The transparency force (or, not engaged, the master's damping) and the slave's PD, each plus
  // its side's load compensation and walls.
  JointVector master_request_, slave_request_;
  ControlOutput out_;
};

}  // namespace teleop::control
