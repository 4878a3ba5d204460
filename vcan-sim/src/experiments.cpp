#include "teleop/sim/experiments.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace teleop::sim {

using control::BilateralController;
using control::ControllerParameters;
using control::EstimatorKind;
using control::FrictionEnergyEstimator;
using control::Measurements;

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) noexcept {
  // splitmix64 of (seed, stream): neighbouring seeds give unrelated noise sequences.
  std::uint64_t z = seed * 0x9E3779B97F4A7C15ULL + (stream + 1) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

ClosedLoopSummary run_closed_loop(const ControllerParameters& params, const PlantModel& plant_model,
                                  double duration_s, std::uint64_t seed, const ClosedLoopObserver& observe) {
  BilateralController controller(params);
  Plant plant(plant_model);
  Encoder master_encoder(plant_model.encoder, derive_seed(seed, 0));
  Encoder slave_encoder(plant_model.encoder, derive_seed(seed, 1));
  const int joints = params.joints;
  const long steps = std::lround(duration_s / params.period_s);

  // Torques reach the plant `actuation_delay_periods` after they were computed, as over CANopen:
  // `applied_*` act during the coming period, `commanded_*` were computed at the last sample.
  JointVector applied_master = JointVector::Zero(joints), applied_slave = JointVector::Zero(joints);
  JointVector commanded_master = applied_master, commanded_slave = applied_slave;
  Measurements m;
  m.master_position.setZero(joints);
  m.slave_position.setZero(joints);
  ClosedLoopSummary summary;
  summary.max_reclaim_excess_J = -std::numeric_limits<double>::infinity();
  double force_error_sq = 0.0, tracking_sq = 0.0;

  for (long k = 0; k <= steps; ++k) {
    for (int i = 0; i < joints; ++i) {
      m.master_position[i] = master_encoder.measure(plant.master_position()[i]);
      m.slave_position[i] = slave_encoder.measure(plant.slave_position()[i]);
    }
    m.interaction_force = plant.interaction_force();
    if (controller.step(m) != control::StepStatus::ok) ++summary.non_finite_steps;
    const auto& out = controller.output();
    const auto& energy = controller.energy();
    if (params.actuation_delay_periods == 0) {
      applied_master = out.master_torque;
      applied_slave = out.slave_torque;
    } else {
      applied_master = commanded_master;
      applied_slave = commanded_slave;
    }
    commanded_master = out.master_torque;
    commanded_slave = out.slave_torque;
    const double dissipated = plant.energy().slave_friction();

    summary.max_reclaim_excess_J = std::max(summary.max_reclaim_excess_J, energy.reclaimed - dissipated);
    const double force_error = applied_master[0] - m.interaction_force[0];
    force_error_sq += force_error * force_error;
    const double tracking = plant.master_position()[0] - plant.slave_position()[0];
    tracking_sq += tracking * tracking;

    if (observe) {
      observe(ClosedLoopSample{
          .time_s = plant.time(),
          .master_position = plant.master_position()[0],
          .slave_position = plant.slave_position()[0],
          .master_measured = m.master_position[0],
          .slave_measured = m.slave_position[0],
          .environment_force = m.interaction_force[0],
          .master_torque = applied_master[0],
          .slave_torque = applied_slave[0],
          .tank = energy.tank,
          .damping = out.damping,
          .torque_scale = out.torque_scale,
          .friction_dissipated = dissipated,
          .reclaimed = energy.reclaimed,
          .damper_extracted = energy.damper_extracted,
          .injected_master = energy.injected_master,
          .injected_slave = energy.injected_slave,
      });
    }
    if (k < steps) plant.advance(applied_master, applied_slave, params.period_s);
  }

  const auto& energy = controller.energy();
  const double samples = static_cast<double>(steps + 1);
  summary.duration_s = plant.time();
  summary.friction_dissipated_J = plant.energy().slave_friction();
  summary.reclaimed_J = energy.reclaimed;
  summary.damper_energy_J = energy.damper_extracted;
  summary.rms_force_error_N = std::sqrt(force_error_sq / samples);
  summary.rms_tracking_error_m = std::sqrt(tracking_sq / samples);
  summary.tank_min_J = energy.tank_min;
  summary.tank_final_J = energy.tank;
  summary.injected_master_J = energy.injected_master;
  summary.injected_slave_J = energy.injected_slave;
  return summary;
}

std::vector<Fig4Result> run_fig4(const Fig4Setup& setup, std::uint64_t seed, const Fig4Observer& observe) {
  const std::vector<EstimatorKind> kinds{EstimatorKind::none, EstimatorKind::paper, EstimatorKind::exact,
                                         EstimatorKind::windowed};
  std::vector<FrictionEnergyEstimator> estimators;
  for (auto kind : kinds) {
    control::EstimatorSettings settings = setup.windowed;
    settings.kind = kind;
    estimators.emplace_back(setup.friction, settings, setup.period_s, std::string(to_string(kind)));
  }
  std::vector<Fig4Result> results;
  for (auto kind : kinds) results.push_back(Fig4Result{.kind = kind, .coulomb = {}, .viscous = {}});

  Encoder encoder(EncoderModel{.quantization_step = setup.friction.quantization_step,
                               .noise_sigma = setup.friction.noise_sigma},
                  derive_seed(seed, 0));
  const long steps = std::lround(setup.duration_s / setup.period_s);
  constexpr int kSubsteps = 100;  // for the physical integrals between samples
  const double h = setup.period_s / kSubsteps;
  auto velocity = [&](double t) { return setup.amplitude * setup.omega * std::cos(setup.omega * t); };
  double physical_coulomb = 0.0, physical_viscous = 0.0;

  Fig4Sample sample;
  sample.uncompensated.resize(kinds.size());
  sample.compensated.resize(kinds.size());
  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * setup.period_s;
    if (k > 0) {
      for (int j = 0; j < kSubsteps; ++j) {  // midpoint rule
        const double v = velocity(t - setup.period_s + (j + 0.5) * h);
        physical_coulomb += setup.friction.coulomb * std::abs(v) * h;
        physical_viscous += setup.friction.viscous * v * v * h;
      }
    }
    const double position = setup.amplitude * std::sin(setup.omega * t);
    const double measured = encoder.measure(position);
    for (std::size_t e = 0; e < estimators.size(); ++e) {
      (void)estimators[e].update(measured);
      const auto& comp = estimators[e].credited();  // what the tank is given
      auto& r = results[e];
      r.coulomb.max_excess_J = std::max(r.coulomb.max_excess_J, comp.coulomb - physical_coulomb);
      r.viscous.max_excess_J = std::max(r.viscous.max_excess_J, comp.viscous - physical_viscous);
      sample.uncompensated[e] = estimators[e].uncompensated();
      sample.compensated[e] = comp;
    }
    if (observe) {
      sample.time_s = t;
      sample.position = position;
      sample.measured = measured;
      sample.physical_coulomb = physical_coulomb;
      sample.physical_viscous = physical_viscous;
      observe(sample);
    }
  }
  for (std::size_t e = 0; e < estimators.size(); ++e) {
    auto& r = results[e];
    r.coulomb.physical_J = physical_coulomb;
    r.viscous.physical_J = physical_viscous;
    r.coulomb.uncompensated_J = estimators[e].uncompensated().coulomb;
    r.viscous.uncompensated_J = estimators[e].uncompensated().viscous;
    r.coulomb.compensated_J = estimators[e].credited().coulomb;
    r.viscous.compensated_J = estimators[e].credited().viscous;
  }
  return results;
}

std::vector<SweepCase> run_sweep(const ControllerParameters& controller, const PlantModel& plant,
                                 const SweepSetup& setup, std::uint64_t first_seed) {
  std::vector<SweepCase> cases;
  for (double amplitude : setup.amplitudes) {
    for (double omega : setup.omegas) {
      for (EstimatorKind kind : setup.estimators) {
        ControllerParameters c = controller;
        c.estimator.kind = kind;
        PlantModel p = plant;
        p.user = UserMotion{.amplitude = amplitude, .omega = omega};
        SweepCase sc{.amplitude_m = amplitude, .omega_rad_s = omega, .estimator = kind, .seeds = setup.seeds,
                     .reclaim_ratio = 0.0, .reclaim_ratio_min = std::numeric_limits<double>::infinity(),
                     .max_excess_J = -std::numeric_limits<double>::infinity(), .friction_dissipated_J = 0.0};
        for (int s = 0; s < setup.seeds; ++s) {
          const auto r = run_closed_loop(c, p, setup.duration_s, first_seed + static_cast<std::uint64_t>(s));
          sc.reclaim_ratio += r.reclaim_ratio() / setup.seeds;
          sc.reclaim_ratio_min = std::min(sc.reclaim_ratio_min, r.reclaim_ratio());
          sc.max_excess_J = std::max(sc.max_excess_J, r.max_reclaim_excess_J);
          sc.friction_dissipated_J += r.friction_dissipated_J / setup.seeds;
        }
        cases.push_back(sc);
      }
    }
  }
  return cases;
}

}  // namespace teleop::sim
