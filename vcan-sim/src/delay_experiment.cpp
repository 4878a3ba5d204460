#include "teleop/sim/delay_experiment.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "teleop/control/side_controller.hpp"
#include "teleop/sim/channel_model.hpp"
#include "teleop/sim/energy_audit.hpp"
#include "teleop/sim/experiments.hpp"

namespace teleop::sim {

using control::EnergyRecord;
using control::Side;
using control::SideController;
using control::SideMeasurements;
using control::StateRecord;

DelayRun run_delay_once(const control::ControllerParameters& params, const PlantModel& plant_model,
                        const DelayLink& link, const DelayOptions& options, std::uint64_t seed,
                        const DelayObserver& observe) {
  SideController master(Side::master, params, options.master_exchange);
  SideController slave(Side::slave, params, options.slave_exchange);
  Plant plant(plant_model);
  Encoder master_encoder(plant_model.encoder, derive_seed(seed, 0));
  Encoder slave_encoder(plant_model.encoder, derive_seed(seed, 1));
  const ChannelSettings channel{.delay_s = 0.5e-3 * link.round_trip_ms, .jitter = link.jitter, .loss = link.loss,
                                .duplicate = options.duplicate};
  Channel<StateRecord> state_to_slave(channel, derive_seed(seed, 2)), state_to_master(channel, derive_seed(seed, 3));
  Channel<EnergyRecord> energy_to_slave(channel, derive_seed(seed, 4)), energy_to_master(channel, derive_seed(seed, 5));

  const int joints = params.joints;
  const double T = params.period_s;
  const long steps = std::lround(options.duration_s / T);
  JointVector applied_master = JointVector::Zero(joints), applied_slave = JointVector::Zero(joints);
  JointVector commanded_master = applied_master, commanded_slave = applied_slave;
  SideMeasurements mm, ms;
  mm.position.setZero(joints);
  mm.interaction_force.setZero(joints);
  ms.position.setZero(joints);

  const double stored_at_start = master.energy().tank + slave.energy().tank + plant.slave_kinetic_energy();
  DelayRun run;
  run.energy_created_J = -std::numeric_limits<double>::infinity();
  double force_error_sq = 0.0, tracking_sq = 0.0, age_sum = 0.0;
  long ages = 0;
  std::uint64_t fresh_to_master = 0, fresh_to_slave = 0;  // bypass_energy_dedupe's sequence numbers

  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * T;
    state_to_master.deliver(t, [&](const StateRecord& r) { master.receive_state(r, t); });
    state_to_slave.deliver(t, [&](const StateRecord& r) { slave.receive_state(r, t); });
    const bool forge = std::isfinite(options.forged_level_J);
    energy_to_master.deliver(t, [&](EnergyRecord r) {
      if (options.bypass_energy_dedupe) r.sequence = fresh_to_master++;
      if (forge) r.sender_tank_J = options.forged_level_J;
      (void)master.receive_energy(r);
    });
    energy_to_slave.deliver(t, [&](EnergyRecord r) {
      if (options.bypass_energy_dedupe) r.sequence = fresh_to_slave++;
      if (forge) r.sender_tank_J = options.forged_level_J;
      (void)slave.receive_energy(r);
    });

    for (int i = 0; i < joints; ++i) {
      mm.position[i] = master_encoder.measure(plant.master_position()[i]);
      ms.position[i] = slave_encoder.measure(plant.slave_position()[i]);
    }
    ms.interaction_force = plant.interaction_force();
    const bool master_ok = master.step(mm, t) == control::StepStatus::ok;
    const bool slave_ok = slave.step(ms, t) == control::StepStatus::ok;
    run.non_finite_steps += (master_ok ? 0 : 1) + (slave_ok ? 0 : 1);
    for (const SideController* side : {&master, &slave}) {
      if (std::isfinite(side->output().remote_age_s)) {
        age_sum += side->output().remote_age_s;
        ++ages;
      }
    }
    if (master.output().sent) {
      state_to_slave.send(master.state_to_send(), t);
      energy_to_slave.send(master.energy_to_send(), t);
    }
    if (slave.output().sent) {
      state_to_master.send(slave.state_to_send(), t);
      energy_to_master.send(slave.energy_to_send(), t);
    }

    // Actuation delay as in run_closed_loop: a torque computed now acts from the next sample.
    if (params.actuation_delay_periods == 0) {
      applied_master = master.output().torque;
      applied_slave = slave.output().torque;
    } else {
      applied_master = commanded_master;
      applied_slave = commanded_slave;
    }
    commanded_master = master.output().torque;
    commanded_slave = slave.output().torque;

    const double force_error = applied_master[0] - ms.interaction_force[0];
    force_error_sq += force_error * force_error;
    const double tracking = plant.master_position()[0] - plant.slave_position()[0];
    tracking_sq += tracking * tracking;
    if (observe) {
      observe(DelaySample{.time_s = t,
                          .master_position = plant.master_position()[0],
                          .slave_position = plant.slave_position()[0],
                          .environment_force = ms.interaction_force[0],
                          .master_torque = applied_master[0],
                          .slave_torque = applied_slave[0],
                          .tank_master = master.energy().tank,
                          .tank_slave = slave.energy().tank,
                          .damping = master.output().damping,
                          .torque_scale_master = master.output().torque_scale,
                          .torque_scale_slave = slave.output().torque_scale});
    }
    if (k < steps) plant.advance(applied_master, applied_slave, T);
    // One plant, both sides' drives: the pair's figure, no net receipt (energy_audit.hpp).
    run.energy_created_J = std::max(run.energy_created_J, energy_created(plant, stored_at_start));
  }

  const double samples = static_cast<double>(steps + 1);
  run.tank_min_master_J = master.energy().tank_min;
  run.tank_min_slave_J = slave.energy().tank_min;
  run.rms_force_error_N = std::sqrt(force_error_sq / samples);
  run.rms_position_error_m = std::sqrt(tracking_sq / samples);
  run.sent_master_J = master.energy().sent;
  run.sent_slave_J = slave.energy().sent;
  run.received_master_J = master.energy().received;
  run.received_slave_J = slave.energy().received;
  run.reclaimed_J = slave.energy().reclaimed;
  run.damper_energy_J = master.energy().damper_extracted;
  run.mean_remote_age_s = ages > 0 ? age_sum / static_cast<double>(ages) : std::numeric_limits<double>::quiet_NaN();
  run.duplicates_dropped = master.energy_receiver().counts().duplicates + slave.energy_receiver().counts().duplicates;
  run.energy_reordered = energy_to_master.reordered() + energy_to_slave.reordered();
  return run;
}

std::vector<DelayCase> run_delay(const control::ControllerParameters& controller, const PlantModel& plant,
                                 const DelaySetup& setup, std::uint64_t first_seed) {
  std::vector<DelayCase> cases;
  for (double rtt : setup.round_trip_ms) {
    for (double jitter : setup.jitters) {
      for (double loss : setup.losses) {
        DelayCase c{.link = {.round_trip_ms = rtt, .jitter = jitter, .loss = loss}, .seeds = setup.seeds};
        c.tank_min_master_J = c.tank_min_slave_J = std::numeric_limits<double>::infinity();
        c.energy_created_J = -std::numeric_limits<double>::infinity();
        for (int s = 0; s < setup.seeds; ++s) {
          const auto seed = first_seed + static_cast<std::uint64_t>(s);
          const DelayRun r = run_delay_once(controller, plant, c.link, setup.options, seed);
          c.tank_min_master_J = std::min(c.tank_min_master_J, r.tank_min_master_J);
          c.tank_min_slave_J = std::min(c.tank_min_slave_J, r.tank_min_slave_J);
          c.energy_created_J = std::max(c.energy_created_J, r.energy_created_J);
          c.rms_force_error_N += r.rms_force_error_N / setup.seeds;
          c.rms_position_error_m += r.rms_position_error_m / setup.seeds;
          c.mean_remote_age_s += r.mean_remote_age_s / setup.seeds;
        }
        cases.push_back(c);
      }
    }
  }
  return cases;
}

}  // namespace teleop::sim
