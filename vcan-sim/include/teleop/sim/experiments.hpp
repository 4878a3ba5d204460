#pragma once
// The paper's experiments, offline and faster than real time, deterministic for a seed:
//   fig4:  open-loop friction energy estimation on a prescribed sinusoid (paper Fig. 4);
//   sec5:  the closed loop of §V (Table I): controller + plant + encoders;
//   sweep: Monte Carlo of the closed loop (or of the friction estimator alone, open loop) over
//          motion amplitude, frequency and seeds;
//   mismatch: the closed loop with the friction configured wrong (configured ÷ true ratio), on
//             plants whose friction the model does not describe (Stribeck, asymmetric).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "teleop/control/bilateral_controller.hpp"
#include "teleop/sim/plant.hpp"

namespace teleop::sim {

// Derives independent, reproducible seeds for the encoders of one run.
[[nodiscard]] std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) noexcept;

// ---- closed loop (§V) ------------------------------------------------------------------------
struct ClosedLoopSample {
  double time_s;
  double master_position, slave_position;                    // true (joint 0)
  double master_measured, slave_measured;                    // encoder readings
  double environment_force, master_torque, slave_torque;
  double tank, damping, torque_scale;
  double friction_dissipated, reclaimed, damper_extracted;   // cumulative
  double injected_master, injected_slave;
};

struct ClosedLoopSummary {
  double duration_s = 0.0;
  double friction_dissipated_J = 0.0;  // physical, slave
  double reclaimed_J = 0.0;
  double damper_energy_J = 0.0;        // what the damper took from the user
  double rms_force_error_N = 0.0;      // RMS of master actuator force minus environment force
  double tank_min_J = 0.0;
  double tank_final_J = 0.0;
  double max_reclaim_excess_J = 0.0;   // max over time of reclaimed - physically dissipated
  double max_energy_created_J = 0.0;   // max over time of the plant's energy created (energy_audit.hpp)
  double injected_master_J = 0.0;
  double injected_slave_J = 0.0;
  double rms_tracking_error_m = 0.0;   // master minus slave position
  long non_finite_steps = 0;
  double model_bound_active_fraction = 0.0;  // of joint-steps where the friction model's bound was the smaller
  [[nodiscard]] double reclaim_ratio() const noexcept {
    return friction_dissipated_J > 0.0 ? reclaimed_J / friction_dissipated_J : 0.0;
  }
};

using ClosedLoopObserver = std::function<void(const ClosedLoopSample&)>;

[[nodiscard]] ClosedLoopSummary run_closed_loop(const control::ControllerParameters& controller,
                                                const PlantModel& plant, double duration_s,
                                                std::uint64_t seed, const ClosedLoopObserver& observe = {});

// ---- Fig. 4 (open loop) ----------------------------------------------------------------------
struct Fig4Setup {
  double amplitude = 2.0;  // m, read off the figure's axes
  double omega = 0.5;      // rad/s
  double duration_s = 20.0;
  double period_s = 1e-3;
  control::FrictionModel friction{.coulomb = 0.1, .viscous = 2.0, .quantization_step = 9.58e-5,
                                  .noise_sigma = 5e-4};
  control::EstimatorSettings windowed;  // window, margin, windows of `windowed` and `multiwindow`
  std::vector<control::EstimatorKind> estimators{control::EstimatorKind::none, control::EstimatorKind::paper,
                                                 control::EstimatorKind::exact, control::EstimatorKind::windowed,
                                                 control::EstimatorKind::multiwindow};
};

struct Fig4Component {
  double physical_J = 0.0;
  double uncompensated_J = 0.0;
  double compensated_J = 0.0;
  double max_excess_J = 0.0;  // max over samples of compensated - physical
};
struct Fig4Result {
  control::EstimatorKind kind;
  Fig4Component coulomb, viscous;
};
struct Fig4Sample {
  double time_s, position, measured;
  double physical_coulomb, physical_viscous;
  // Per estimator (in the order of Fig4Summary::results): uncompensated and compensated.
  std::vector<control::FrictionEnergy> uncompensated, compensated;
};
using Fig4Observer = std::function<void(const Fig4Sample&)>;

[[nodiscard]] std::vector<Fig4Result> run_fig4(const Fig4Setup& setup, std::uint64_t seed,
                                               const Fig4Observer& observe = {});

// ---- sweep -----------------------------------------------------------------------------------
struct SweepCase {
  double amplitude_m, omega_rad_s;
  control::EstimatorKind estimator;
  int seeds;
  double reclaim_ratio;        // mean over seeds
  double reclaim_ratio_min;
  double reclaim_ratio_median;
  double max_excess_J;         // max over seeds
  double friction_dissipated_J;  // mean over seeds
  double credit_latency_s;     // median over the seeds where it is defined (credit_latency); NaN if none
  double damper_energy_J;      // mean over seeds
  double tank_min_J;           // min over seeds
};

struct SweepSetup {
  std::vector<double> amplitudes{0.0, 0.001, 0.02, 0.25, 2.0};
  std::vector<double> omegas{0.5, 1.0, 6.0};
  std::vector<control::EstimatorKind> estimators{control::EstimatorKind::none, control::EstimatorKind::paper,
                                                 control::EstimatorKind::exact, control::EstimatorKind::windowed,
                                                 control::EstimatorKind::multiwindow};
  int seeds = 20;
  double duration_s = 20.0;
  // The friction estimator alone, open loop as in Fig. 4: the slave follows the user's sinusoid
  // exactly, measured by the plant's encoder; no controller, tank or energy balance. What the
  // estimator can do, apart from what the closed loop lets the slave do.
  bool open_loop = false;
};

// How late the credit comes. With rho the reclaim ratio of the run's second half (the ratio of
// the increments, which a constant delay does not change), for each level L = f x the final
// reclaimed energy, f = 0.1, 0.2, ..., 0.9: the time at which the reclaimed energy first reaches L
// minus the time at which rho x the dissipated energy first reached it; the mean over the levels.
// A credit that follows the dissipation tau late at any constant ratio gives tau. NaN when the
// second half reclaimed or dissipated nothing. Per sample, non-decreasing curves.
[[nodiscard]] double credit_latency(const std::vector<double>& time_s, const std::vector<double>& dissipated,
                                    const std::vector<double>& reclaimed);

[[nodiscard]] std::vector<SweepCase> run_sweep(const control::ControllerParameters& controller,
                                               const PlantModel& plant, const SweepSetup& setup,
                                               std::uint64_t first_seed);

// ---- mismatch ----------------------------------------------------------------------------------
struct MismatchPlant {
  std::string name;
  PlantModel plant;
};
// Table I; a Stribeck plant (breakaway 1.5 × Coulomb, velocity 0.01 m/s); an asymmetric plant
// (Coulomb +0.1 / -0.06 N).
[[nodiscard]] std::vector<MismatchPlant> mismatch_plants(const PlantModel& table1);

struct MismatchSetup {
  std::vector<double> ratios{0.5, 0.8, 1.0, 1.25, 1.5, 2.0, 3.0};  // configured ÷ true friction
  int seeds = 20;
  double duration_s = 20.0;
};

struct MismatchCase {
  std::string plant;
  double ratio;
  int seeds;
  double reclaim_ratio_min, reclaim_ratio_median;
  double max_excess_J;  // max over seeds and time of reclaimed - physically dissipated
  double model_bound_active_fraction;  // mean over seeds
};

// The controller's friction (Coulomb and viscous) is the plant's slave friction (its positive
// Coulomb) times each ratio.
[[nodiscard]] std::vector<MismatchCase> run_mismatch(const control::ControllerParameters& controller,
                                                     const std::vector<MismatchPlant>& plants,
                                                     const MismatchSetup& setup, std::uint64_t first_seed);

}  // namespace teleop::sim
