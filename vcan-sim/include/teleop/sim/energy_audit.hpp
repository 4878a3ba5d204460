#pragma once
// The passivity promise judged on the plant's truth, one implementation for every rig: teleop-sim's
// experiments, the daemon's integration tests and teleopd's embedded emulator (the run summary's
// energy_created_J and max_reclaim_excess_J).
//
// Energy created. What the devices delivered at their ports, the master actuator's work (to the
// user: the master is a position source) less the wall's work on the slave (to the environment),
// plus what the slave holds now (its kinetic energy; less the work of its conservative offset
// force and of its end stops, i.e. plus their potential energy), less what was stored at the start (the tank's initial
// energy, the slave's kinetic energy) and less the energy the tank received net from a peer
// (received - sent: the exchange's books; no physical energy crosses a network). The teleoperator
// is passive while this stays <= 0; it is about -tank, the tank's energy not yet spent. Over a
// window it is the difference of two values, to be compared with the tank at the window's start.
// With role master or slave a plant holds one side's drives; the pair's energy created is at
// most the sum of the sides' (a record arrives only after it was sent), docs/design.md "Roles".
//
// Reclaim excess (ReclaimAudit): the friction energy credited beyond what the slave's friction
// really dissipated; above 0 the books created energy, whatever the tank shows.
#include <algorithm>
#include <limits>

#include "teleop/control/passivity_layer.hpp"
#include "teleop/sim/plant.hpp"
#include "teleop/sim/reclaim_audit.hpp"

namespace teleop::sim {

// The energy the devices of `plant` put out at their ports beyond what it holds now (the slave's
// kinetic and potential energy), J, since the plant started: the plant's truth, no books.
[[nodiscard]] inline double energy_delivered_net(const Plant& plant) noexcept {
  const PlantEnergy& p = plant.energy();
  return p.master_actuator - p.environment + plant.slave_kinetic_energy() - p.slave_conservative - p.slave_end_stop;
}

// Energy created now (above), with `stored_at_start_J` what the tank and the slave held at the start
// and `net_received_J` the tank's received - sent.
[[nodiscard]] inline double energy_created(const Plant& plant, double stored_at_start_J,
                                           double net_received_J = 0.0) noexcept {
  return energy_delivered_net(plant) - stored_at_start_J - net_received_J;
}

class EnergyAudit {
 public:
  // At the start: the plant's kinetic energy is read now; the tank's initial energy is the books'
  // (EnergyBookkeeping::initial: with a role each side's tank starts with half the configured).
  explicit EnergyAudit(const Plant& plant) noexcept : initial_kinetic_J_(plant.slave_kinetic_energy()) {}

  // After each step (real-time safe). `reached_plant`: this step's controller output reached the
  // plant's drives (a running cycle), so its reclaim is compared with the friction dissipated.
  void observe(const Plant& plant, const control::EnergyBookkeeping& books, bool reached_plant = true) noexcept {
    initial_tank_J_ = books.initial;
    last_created_J_ = energy_created(plant, stored_at_start_J(), books.received - books.sent);
    max_created_J_ = std::max(max_created_J_, last_created_J_);
    if (reached_plant) reclaim_.observe(books.reclaimed, plant.energy().slave_friction());
  }

  // What the tank and the slave held at the start (the tank's as of the last observation).
  [[nodiscard]] double stored_at_start_J() const noexcept { return initial_tank_J_ + initial_kinetic_J_; }
  // Energy created at the last observation, and the most over all of them (-infinity before one).
  [[nodiscard]] double energy_created_J() const noexcept { return last_created_J_; }
  [[nodiscard]] double max_energy_created_J() const noexcept { return max_created_J_; }
  // Max over the observations that reached the plant of reclaimed - physically dissipated.
  [[nodiscard]] double max_reclaim_excess_J() const noexcept { return reclaim_.max_excess_J(); }

 private:
  double initial_kinetic_J_;
  double initial_tank_J_ = 0.0;
  double last_created_J_ = -std::numeric_limits<double>::infinity();
  double max_created_J_ = -std::numeric_limits<double>::infinity();
  ReclaimAudit reclaim_;
};

}  // namespace teleop::sim
