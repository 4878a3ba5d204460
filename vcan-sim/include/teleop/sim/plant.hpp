#pragma once
// Device physics of the paper's §V (eq. 23–25), integrated well above the control rate with the
// actuator torques held over each control period (zero-order hold, as a drive applies them).
//   master: position source, q_m(t) = A sin(omega t) (the user of eq. 24 moves it; the user's force
//           is whatever that takes);
//   slave:  m_s q'' = tau_e + tau_rs + f_o - F_c(q', q) sgn(q') - b_vs q', with stick–slip
//           friction; F_c is b_cs unless the optional friction terms below are set;
//   environment: soft viscoelastic wall at q_w (eq. 25).
// Each joint is an independent copy of this 1-DOF setup. The plant keeps the physically exact
// energy books that the controller's estimates are judged against.
#include <cstdint>
#include <optional>
#include <random>
#include <string>

#include "teleop/control/joint_vector.hpp"

namespace teleop::sim {

using control::JointVector;

// The optional terms default to off, which is exactly the plain Coulomb + viscous model. The master
// is a position source: none of its friction or offset changes anything measured (its actuator's
// work is torque times the prescribed path), so they are accepted there and ignored.
struct DeviceModel {
  double mass = 0.1;     // kg
  double coulomb = 0.0;  // N; for negative velocity too unless coulomb_negative is set
  double viscous = 0.0;  // N·s/m
  // Stribeck: F_c(v) = coulomb + (breakaway - coulomb) exp(-|v| / stribeck_velocity); the static
  // friction (sticking test) is the breakaway force. 0 = no Stribeck effect.
  double stribeck_breakaway = 0.0;  // N, >= coulomb when set
  double stribeck_velocity = 0.0;   // m/s, > 0 when breakaway is set
  // Coulomb friction for negative velocity; unset (nullopt, not 0: 0 is a valid friction) = coulomb.
  // The negative-side breakaway is breakaway·coulomb_negative/coulomb, so the Stribeck peak keeps
  // its ratio to the sliding friction on both sides (hence coulomb > 0 is needed with both set).
  std::optional<double> coulomb_negative = std::nullopt;  // N
  // Position-dependent friction (cogging, a rough track): F_c += amplitude sin(2 pi q / period),
  // floored at 0 since friction only opposes motion.
  double ripple_amplitude = 0.0;  // N (0 = none)
  double ripple_period = 0.0;     // m, > 0 when amplitude is set
  // A constant force on the joint, like gravity: conservative, not friction (it stores and returns
  // potential energy); in the energy books as slave_conservative.
  double offset = 0.0;  // N

  // The Coulomb-type friction magnitude, N, for motion in `direction` (+1 or -1) at velocity v and
  // position q; at v = 0 it is the static friction. Never negative.
  [[nodiscard]] double coulomb_magnitude(double direction, double v, double q) const noexcept;
  void validate(const std::string& name) const;  // name: "sim.slave"; throws control::ParameterError

  friend bool operator==(const DeviceModel&, const DeviceModel&) = default;
};

struct WallModel {
  bool enabled = true;
  double position = -0.2;   // q_w, m
  double stiffness = 20.0;  // k_pe, N/m
  double damping = 100.0;   // k_de, N·s/m²  (force k_de |p| p')

  // Force of the wall on the slave at position q, velocity v (eq. 25).
  [[nodiscard]] double force(double q, double v) const noexcept;
  bool operator==(const WallModel&) const = default;
};

struct UserMotion {
  double amplitude = 0.25;  // A, m
  double omega = 1.0;       // rad/s
  bool operator==(const UserMotion&) const = default;
};

struct EncoderModel {
  double quantization_step = 9.58e-5;  // Delta_SZ, m (0 = none)
  double noise_sigma = 5e-4;           // sigma of AWGN, m (0 = none)
  bool operator==(const EncoderModel&) const = default;
};

struct PlantModel {
  int joints = 1;
  DeviceModel master{.mass = 0.1, .coulomb = 0.0, .viscous = 0.1};  // Table I: m_m, b_vm
  DeviceModel slave{.mass = 0.1, .coulomb = 0.1, .viscous = 2.0};   // m_s, b_cs, b_vs
  WallModel wall;
  UserMotion user;
  EncoderModel encoder;
  int substeps = 20;  // integration steps per control period

  static PlantModel paper_table1() { return {}; }
  void validate() const;  // throws control::ParameterError naming the field
  // Every field: a reload compares whole models, so a new field cannot be forgotten there.
  bool operator==(const PlantModel&) const = default;
};

// Encoder: quantization with step Delta_SZ (towards minus infinity), then AWGN. Seeded.
class Encoder {
 public:
  Encoder(const EncoderModel& model, std::uint64_t seed);
  [[nodiscard]] double measure(double position) noexcept;

 private:
  EncoderModel model_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_;
};

// Physically exact energy books of the plant, cumulative since start, J.
struct PlantEnergy {
  double slave_coulomb = 0.0;  // dissipated by the slave's Coulomb-type friction (Stribeck, ripple too)
  double slave_viscous = 0.0;  // dissipated by the slave's viscous friction
  double master_actuator = 0.0;  // work done by the master's actuator
  double slave_actuator = 0.0;   // work done by the slave's actuator
  double environment = 0.0;      // work done by the wall on the slave
  double slave_conservative = 0.0;  // work done by the slave's offset force: -(its potential energy)
  [[nodiscard]] double slave_friction() const noexcept { return slave_coulomb + slave_viscous; }
};

class Plant {
 public:
  explicit Plant(const PlantModel& model);

  // Advances by one control period with the torques held; time goes on by period_s.
  void advance(const JointVector& master_torque, const JointVector& slave_torque, double period_s) noexcept;

  [[nodiscard]] double time() const noexcept { return time_; }
  [[nodiscard]] const JointVector& master_position() const noexcept { return qm_; }
  [[nodiscard]] const JointVector& master_velocity() const noexcept { return vm_; }
  [[nodiscard]] const JointVector& slave_position() const noexcept { return qs_; }
  [[nodiscard]] const JointVector& slave_velocity() const noexcept { return vs_; }
  // What a force sensor between slave and environment reports now: the wall's force on the slave.
  [[nodiscard]] JointVector interaction_force() const noexcept;
  [[nodiscard]] const PlantEnergy& energy() const noexcept { return energy_; }
  // ½ m v² of the slave, summed over the joints, J. With the books: kinetic(t) - kinetic(0) =
  // slave_actuator + environment + slave_conservative - slave_friction(), up to integration error.
  [[nodiscard]] double slave_kinetic_energy() const noexcept;
  [[nodiscard]] const PlantModel& model() const noexcept { return model_; }

 private:
  void set_master_motion(double t) noexcept;

  PlantModel model_;
  double time_ = 0.0;
  JointVector qm_, vm_, qs_, vs_;
  PlantEnergy energy_;
};

}  // namespace teleop::sim
