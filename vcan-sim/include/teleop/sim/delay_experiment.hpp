#pragma once
// Master and slave on two PCs, offline (issue 14; T-RO 2011): the §V scenario with a master-side
// and a slave-side controller (control/side_controller.hpp), each with its own tank, joined by
// four seeded channels (channel_model.hpp): state both ways and energy both ways, each with a
// constant delay, jitter, loss and the reordering jitter implies.
// The verdict is the plants' ground truth, not the tanks' books: energy_created_J is the most,
// over time, that the user and the environment have received beyond what they put in plus the
// energy stored at the start (both tanks' initial energy and the slave's kinetic energy):
//   master_actuator(t) - environment(t) - stored(0),
// the master being a position source (its actuator's work goes to the user's hand) and the
// environment's work on the slave the negative of what it receives.
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include "teleop/control/bilateral_controller.hpp"
#include "teleop/control/energy_exchange.hpp"
#include "teleop/sim/plant.hpp"

namespace teleop::sim {

struct DelayLink {
  double round_trip_ms = 0.0;  // each direction delays by half of it (plus one control period:
                               // a record sent at a sample is read at the receiver's next one)
  double jitter = 0.0;         // fraction of the delay
  double loss = 0.0;           // probability, every channel
};

struct DelayOptions {
  double duration_s = 20.0;
  // Downhill towards the lower tank (energy_exchange.hpp), the same policy on both sides.
  control::ExchangeSettings master_exchange{};
  control::ExchangeSettings slave_exchange{};
  double duplicate = 0.0;  // probability of a second copy of a packet, every channel
  // The harness checking itself: every delivered energy record gets a fresh sequence number, as
  // if the receivers had no dedupe. With duplicates the physics must then show created energy.
  bool bypass_energy_dedupe = false;
  // The harness checking the hints: if finite, every delivered energy record reports this tank
  // level instead of the sender's (0: each side believes the other empty and sends all the
  // policy allows; a large one: nobody sends). Transparency may suffer, passivity must not.
  double forged_level_J = std::numeric_limits<double>::quiet_NaN();
};

struct DelayRun {
  double tank_min_master_J = 0.0;
  double tank_min_slave_J = 0.0;
  double energy_created_J = 0.0;      // ground truth, maximised over time (above)
  double rms_force_error_N = 0.0;     // master actuator force minus environment force, same instant
  double rms_position_error_m = 0.0;  // master minus slave position, same instant
  double sent_master_J = 0.0, sent_slave_J = 0.0;          // taken out of each tank to send
  double received_master_J = 0.0, received_slave_J = 0.0;  // credited to each tank
  double reclaimed_J = 0.0;        // slave
  double damper_energy_J = 0.0;    // master
  double mean_remote_age_s = 0.0;  // age of the remote state each Transparency Layer used, both sides
  long duplicates_dropped = 0;     // energy records the receivers' dedupe refused
  long energy_reordered = 0;       // energy records delivered after a later one
  long non_finite_steps = 0;
};

// One sample of a run, after both sides' steps (joint 0).
struct DelaySample {
  double time_s;
  double master_position, slave_position;  // true
  double environment_force, master_torque, slave_torque;  // the torques applied during the coming period
  double tank_master, tank_slave;
  double damping;
  double torque_scale_master, torque_scale_slave;
};
using DelayObserver = std::function<void(const DelaySample&)>;

[[nodiscard]] DelayRun run_delay_once(const control::ControllerParameters& controller, const PlantModel& plant,
                                      const DelayLink& link, const DelayOptions& options, std::uint64_t seed,
                                      const DelayObserver& observe = {});

struct DelaySetup {
  std::vector<double> round_trip_ms{0.0, 10.0, 50.0, 200.0};
  std::vector<double> jitters{0.0, 0.2};
  std::vector<double> losses{0.0, 0.01, 0.05, 0.2};
  int seeds = 5;
  DelayOptions options;
};

struct DelayCase {
  DelayLink link;
  int seeds = 0;
  double tank_min_master_J = 0.0;     // min over seeds
  double tank_min_slave_J = 0.0;      // min over seeds
  double energy_created_J = 0.0;      // max over seeds
  double rms_force_error_N = 0.0;     // mean over seeds
  double rms_position_error_m = 0.0;  // mean over seeds
  double mean_remote_age_s = 0.0;     // mean over seeds
};

// The cases in the order delay, jitter, loss (loss varying fastest); seeds first_seed, +1, ...
[[nodiscard]] std::vector<DelayCase> run_delay(const control::ControllerParameters& controller,
                                               const PlantModel& plant, const DelaySetup& setup,
                                               std::uint64_t first_seed);

}  // namespace teleop::sim
