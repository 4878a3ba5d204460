#include "teleop/sim/experiments.hpp"

#include "teleop/sim/energy_audit.hpp"
#include "teleop/sim/reclaim_audit.hpp"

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
  EnergyAudit audit(plant);
  double force_error_sq = 0.0, tracking_sq = 0.0;
  long model_binding = 0;

  for (long k = 0; k <= steps; ++k) {
    for (int i = 0; i < joints; ++i) {
      m.master_position[i] = master_encoder.measure(plant.master_position()[i]);
      m.slave_position[i] = slave_encoder.measure(plant.slave_position()[i]);
    }
    m.interaction_force = plant.interaction_force();
    if (controller.step(m) != control::StepStatus::ok) ++summary.non_finite_steps;
    const auto& out = controller.output();
    model_binding += out.model_bound_binding;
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

    audit.observe(plant, energy);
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
  summary.max_reclaim_excess_J = audit.max_reclaim_excess_J();
  summary.max_energy_created_J = audit.max_energy_created_J();
  summary.friction_dissipated_J = plant.energy().slave_friction();
  summary.reclaimed_J = energy.reclaimed;
  summary.damper_energy_J = energy.damper_extracted;
  summary.rms_force_error_N = std::sqrt(force_error_sq / samples);
  summary.rms_tracking_error_m = std::sqrt(tracking_sq / samples);
  summary.tank_min_J = energy.tank_min;
  summary.tank_final_J = energy.tank;
  summary.injected_master_J = energy.injected_master;
  summary.injected_slave_J = energy.injected_slave;
  summary.model_bound_active_fraction = static_cast<double>(model_binding) / (samples * joints);
  return summary;
}

std::vector<Fig4Result> run_fig4(const Fig4Setup& setup, std::uint64_t seed, const Fig4Observer& observe) {
  const std::vector<EstimatorKind>& kinds = setup.estimators;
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

double credit_latency(const std::vector<double>& time_s, const std::vector<double>& dissipated,
                      const std::vector<double>& reclaimed) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = std::min({time_s.size(), dissipated.size(), reclaimed.size()});
  if (n < 2) return nan;
  const std::size_t half = n / 2;
  const double dissipated_late = dissipated[n - 1] - dissipated[half];
  const double reclaimed_late = reclaimed[n - 1] - reclaimed[half];
  if (!(dissipated_late > 0.0) || !(reclaimed_late > 0.0)) return nan;
  const double rho = reclaimed_late / dissipated_late;
  auto first_reaching = [&](const std::vector<double>& curve, double scale, double level) -> double {
    for (std::size_t k = 0; k < n; ++k) {
      if (scale * curve[k] >= level) return time_s[k];
    }
    return nan;
  };
  double sum = 0.0;
  int levels = 0;
  for (int i = 1; i <= 9; ++i) {
    const double level = 0.1 * i * reclaimed[n - 1];
    const double delay = first_reaching(reclaimed, 1.0, level) - first_reaching(dissipated, rho, level);
    if (std::isfinite(delay)) {
      sum += delay;
      ++levels;
    }
  }
  return levels > 0 ? sum / levels : nan;
}

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The estimator of slave joint 0 on the prescribed sinusoid (Fig. 4's set-up): its friction model
// is the truth and its noise model the encoder; per sample, the physical and the credited energy.
ClosedLoopSummary open_loop_run(const ControllerParameters& c, double amplitude, double omega, double duration_s,
                                std::uint64_t seed, std::vector<double>& time_s, std::vector<double>& dissipated,
                                std::vector<double>& reclaimed) {
  Fig4Setup setup;
  setup.amplitude = amplitude;
  setup.omega = omega;
  setup.duration_s = duration_s;
  setup.period_s = c.period_s;
  setup.friction = c.slave_friction[0];
  setup.windowed = c.estimator;
  setup.estimators = {c.estimator.kind};
  ClosedLoopSummary summary;
  ReclaimAudit audit;
  (void)run_fig4(setup, seed, [&](const Fig4Sample& x) {
    const double physical = x.physical_coulomb + x.physical_viscous;
    const double credited = x.compensated[0].total();
    audit.observe(credited, physical);
    time_s.push_back(x.time_s);
    dissipated.push_back(physical);
    reclaimed.push_back(credited);
  });
  summary.duration_s = duration_s;
  summary.max_reclaim_excess_J = audit.max_excess_J();
  summary.friction_dissipated_J = dissipated.empty() ? 0.0 : dissipated.back();
  summary.reclaimed_J = reclaimed.empty() ? 0.0 : reclaimed.back();
  return summary;
}

}  // namespace

std::vector<SweepCase> run_sweep(const ControllerParameters& controller, const PlantModel& plant,
                                 const SweepSetup& setup, std::uint64_t first_seed) {
  std::vector<SweepCase> cases;
  std::vector<double> time_s, dissipated, reclaimed;
  for (double amplitude : setup.amplitudes) {
    for (double omega : setup.omegas) {
      for (EstimatorKind kind : setup.estimators) {
        ControllerParameters c = controller;
        c.estimator.kind = kind;
        PlantModel p = plant;
        p.user = UserMotion{.amplitude = amplitude, .omega = omega};
        SweepCase sc{.amplitude_m = amplitude, .omega_rad_s = omega, .estimator = kind, .seeds = setup.seeds,
                     .reclaim_ratio = 0.0, .reclaim_ratio_min = std::numeric_limits<double>::infinity(),
                     .reclaim_ratio_median = 0.0, .max_excess_J = -std::numeric_limits<double>::infinity(),
                     .friction_dissipated_J = 0.0, .credit_latency_s = 0.0, .damper_energy_J = 0.0,
                     .tank_min_J = std::numeric_limits<double>::infinity()};
        std::vector<double> ratios, latencies;
        for (int s = 0; s < setup.seeds; ++s) {
          time_s.clear();
          dissipated.clear();
          reclaimed.clear();
          const auto seed = first_seed + static_cast<std::uint64_t>(s);
          if (setup.open_loop) {
            const auto r = open_loop_run(c, amplitude, omega, setup.duration_s, seed, time_s, dissipated, reclaimed);
            sc.reclaim_ratio += r.reclaim_ratio() / setup.seeds;
            sc.reclaim_ratio_min = std::min(sc.reclaim_ratio_min, r.reclaim_ratio());
            sc.max_excess_J = std::max(sc.max_excess_J, r.max_reclaim_excess_J);
            sc.friction_dissipated_J += r.friction_dissipated_J / setup.seeds;
            ratios.push_back(r.reclaim_ratio());
            const double latency = credit_latency(time_s, dissipated, reclaimed);
            if (std::isfinite(latency)) latencies.push_back(latency);
            continue;
          }
          const auto r = run_closed_loop(c, p, setup.duration_s, first_seed + static_cast<std::uint64_t>(s),
                                         [&](const ClosedLoopSample& x) {
                                           time_s.push_back(x.time_s);
                                           dissipated.push_back(x.friction_dissipated);
                                           reclaimed.push_back(x.reclaimed);
                                         });
          sc.reclaim_ratio += r.reclaim_ratio() / setup.seeds;
          sc.reclaim_ratio_min = std::min(sc.reclaim_ratio_min, r.reclaim_ratio());
          sc.max_excess_J = std::max(sc.max_excess_J, r.max_reclaim_excess_J);
          sc.friction_dissipated_J += r.friction_dissipated_J / setup.seeds;
          sc.damper_energy_J += r.damper_energy_J / setup.seeds;
          sc.tank_min_J = std::min(sc.tank_min_J, r.tank_min_J);
          ratios.push_back(r.reclaim_ratio());
          const double latency = credit_latency(time_s, dissipated, reclaimed);
          if (std::isfinite(latency)) latencies.push_back(latency);
        }
        sc.reclaim_ratio_median = median(ratios);
        sc.credit_latency_s = median(latencies);
        if (setup.open_loop) sc.damper_energy_J = sc.tank_min_J = std::numeric_limits<double>::quiet_NaN();
        cases.push_back(sc);
      }
    }
  }
  return cases;
}

std::vector<MismatchPlant> mismatch_plants(const PlantModel& table1) {
  PlantModel stribeck = table1;
  stribeck.slave.stribeck_breakaway = 1.5 * table1.slave.coulomb;
  stribeck.slave.stribeck_velocity = 0.01;
  PlantModel asymmetric = table1;
  asymmetric.slave.coulomb = 0.1;
  asymmetric.slave.coulomb_negative = 0.06;
  return {{"table1", table1}, {"stribeck", stribeck}, {"asymmetric", asymmetric}};
}

std::vector<MismatchCase> run_mismatch(const ControllerParameters& controller, const std::vector<MismatchPlant>& plants,
                                       const MismatchSetup& setup, std::uint64_t first_seed) {
  std::vector<MismatchCase> cases;
  for (const auto& [name, plant] : plants) {
    for (double ratio : setup.ratios) {
      ControllerParameters c = controller;
      for (int j = 0; j < c.joints; ++j) {
        auto& f = c.slave_friction[static_cast<std::size_t>(j)];
        f.coulomb = ratio * plant.slave.coulomb;
        f.viscous = ratio * plant.slave.viscous;
      }
      std::vector<double> ratios;
      MismatchCase mc{.plant = name, .ratio = ratio, .seeds = setup.seeds, .reclaim_ratio_min = 0.0,
                      .reclaim_ratio_median = 0.0, .max_excess_J = -std::numeric_limits<double>::infinity(),
                      .model_bound_active_fraction = 0.0};
      for (int s = 0; s < setup.seeds; ++s) {
        const auto r = run_closed_loop(c, plant, setup.duration_s, first_seed + static_cast<std::uint64_t>(s));
        ratios.push_back(r.reclaim_ratio());
        mc.max_excess_J = std::max(mc.max_excess_J, r.max_reclaim_excess_J);
        mc.model_bound_active_fraction += r.model_bound_active_fraction / setup.seeds;
      }
      std::sort(ratios.begin(), ratios.end());
      const std::size_t n = ratios.size();
      mc.reclaim_ratio_min = ratios.front();
      mc.reclaim_ratio_median = n % 2 == 1 ? ratios[n / 2] : 0.5 * (ratios[n / 2 - 1] + ratios[n / 2]);
      cases.push_back(mc);
    }
  }
  return cases;
}

}  // namespace teleop::sim

