#pragma once
// What the emulated devices are (paper §V, Table I, and friction beyond it): plain structs and
// their validation, the `sim:` section of a configuration. The configuration owns them; the
// simulator (vcan-sim: teleop/sim/plant_model.hpp) has the physics of them and links no part of
// config's reading but these.
#include <optional>
#include <string>

namespace teleop::config {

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
  // Hard end stops (the slave only: the master is a position source): a stiff spring past min and
  // past max, conservative (in the energy books as slave_end_stop).
  bool end_stops = false;
  double end_stop_min = 0.0;        // m
  double end_stop_max = 0.0;        // m, > min
  double end_stop_stiffness = 0.0;  // N/m, > 0
  // Gravity on the joint: a force amplitude sin(q + phase) (a revolute joint with q in rad, its arm
  // horizontal where q + phase = ±pi/2); conservative like the offset, in slave_conservative too.
  double gravity_amplitude = 0.0;  // N or N·m
  double gravity_phase = 0.0;      // rad
  // The offset and gravity together: the conservative force at q.
  [[nodiscard]] double conservative_force(double q) const noexcept;
  // Where the joint is at time 0 (the master's motion is this plus the user's sine): the two
  // sides may start apart, as a station does before it engages.
  double initial_position = 0.0;  // m or rad

  void validate(const std::string& name) const;  // name: "sim.slave"; throws control::ParameterError

  friend bool operator==(const DeviceModel&, const DeviceModel&) = default;
};

struct WallModel {
  bool enabled = true;
  double position = -0.2;   // q_w, m
  double stiffness = 20.0;  // k_pe, N/m
  double damping = 100.0;   // k_de, N·s/m²  (force k_de |p| p')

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

}  // namespace teleop::config
