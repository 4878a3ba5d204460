#pragma once
// Device physics of the paper's §V (eq. 23–25), integrated well above the control rate with the
// actuator torques held over each control period (zero-order hold, as a drive applies them).
//   master: position source, q_m(t) = A sin(omega t) (the user of eq. 24 moves it; the user's force
//           is whatever that takes);
//   slave:  m_s q'' = tau_e + tau_rs + f_o + g sin(q + phi) - F_c(q', q) sgn(q') - b_vs q', with stick–slip
//           friction; F_c is b_cs unless the optional friction terms of plant_model.hpp are set;
//   environment: soft viscoelastic wall at q_w (eq. 25);
//   end stops (sim.slave.end_stops): a stiff spring past the slave's travel, when configured.
// Each joint is an independent copy of this 1-DOF setup. The plant keeps the physically exact
// energy books that the controller's estimates are judged against.
#include <cstdint>
#include <random>
#include <string>

#include "teleop/control/joint_vector.hpp"
#include "teleop/sim/plant_model.hpp"

namespace teleop::sim {

using control::JointVector;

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
  double slave_end_stop = 0.0;      // work done by the slave's end stops: -(their spring's energy)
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
  // slave_actuator + environment + slave_conservative + slave_end_stop - slave_friction(), up to
  // integration error.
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
