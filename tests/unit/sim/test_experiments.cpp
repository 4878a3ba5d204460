// The paper's experiments, checked against what the control-core issue asks them to show.
#include <gtest/gtest.h>

#include <cstdio>

#include <algorithm>
#include <cmath>
#include <vector>

#include "teleop/sim/energy_audit.hpp"
#include "teleop/sim/experiments.hpp"

namespace teleop::sim {
namespace {

using control::ControllerParameters;
using control::EstimatorKind;

const Fig4Result& find(const std::vector<Fig4Result>& results, EstimatorKind kind) {
  return *std::find_if(results.begin(), results.end(), [&](const auto& r) { return r.kind == kind; });
}

TEST(Fig4, UncompensatedViscousOvershootsByAbout100Percent) {
  const auto results = run_fig4(Fig4Setup{}, 1);
  const auto& v = find(results, EstimatorKind::paper).viscous;  // eq. 9 per sample, no compensation
  const double overshoot = v.uncompensated_J / v.physical_J - 1.0;
  EXPECT_GE(overshoot, 0.8);
  EXPECT_LE(overshoot, 1.2);
  EXPECT_GT(find(results, EstimatorKind::paper).coulomb.uncompensated_J,
            find(results, EstimatorKind::paper).coulomb.physical_J);
}

TEST(Fig4, ExactAndWindowedStayBelowPhysicalAtEverySample) {
  const auto results = run_fig4(Fig4Setup{}, 1);
  for (auto kind : {EstimatorKind::exact, EstimatorKind::windowed, EstimatorKind::multiwindow}) {
    const auto& r = find(results, kind);
    EXPECT_LE(r.coulomb.max_excess_J, 0.0) << to_string(kind);
    EXPECT_LE(r.viscous.max_excess_J, 0.0) << to_string(kind);
  }
  // And the windowed estimates lose little: within 10 % of physical at the end.
  for (auto kind : {EstimatorKind::windowed, EstimatorKind::multiwindow}) {
    const auto& w = find(results, kind);
    EXPECT_GT(w.coulomb.compensated_J, 0.9 * w.coulomb.physical_J) << to_string(kind);
    EXPECT_GT(w.viscous.compensated_J, 0.9 * w.viscous.physical_J) << to_string(kind);
  }
}

// `exact` is conservative only in expectation: in the first samples, where one sample's noise
// is as large as the motion, some seeds overshoot. `windowed` holds for every seed.
TEST(Fig4, WindowedHoldsForEverySeedWhereExactDoesNot) {
  double exact_worst = 0.0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const auto results = run_fig4(Fig4Setup{}, seed);
    for (auto kind : {EstimatorKind::windowed, EstimatorKind::multiwindow}) {
      const auto& w = find(results, kind);
      EXPECT_LE(std::max(w.coulomb.max_excess_J, w.viscous.max_excess_J), 0.0) << to_string(kind) << " seed " << seed;
    }
    const auto& e = find(results, EstimatorKind::exact);
    exact_worst = std::max({exact_worst, e.coulomb.max_excess_J, e.viscous.max_excess_J});
  }
  EXPECT_GT(exact_worst, 0.0);
  RecordProperty("exact_worst_excess_J", std::to_string(exact_worst));
}

struct Sec5 : ::testing::Test {
  static ClosedLoopSummary run(EstimatorKind kind, double* damper_active_fraction = nullptr) {
    auto p = ControllerParameters::paper_table1();
    p.estimator.kind = kind;
    long active = 0, samples = 0;
    auto s = run_closed_loop(p, PlantModel::paper_table1(), 20.0, 1, [&](const ClosedLoopSample& r) {
      ++samples;
      if (r.damping > 0.0) ++active;
    });
    if (damper_active_fraction) *damper_active_fraction = static_cast<double>(active) / static_cast<double>(samples);
    return s;
  }
};

TEST_F(Sec5, TableIResultsOfTheDefaultEstimator) {
  double none_active = 0.0;
  const auto none = run(EstimatorKind::none, &none_active);
  const auto def = run(ControllerParameters::paper_table1().estimator.kind);
  EXPECT_EQ(ControllerParameters::paper_table1().estimator.kind, EstimatorKind::multiwindow);

  // `none` reclaims nothing and the damper works throughout.
  EXPECT_EQ(none.reclaimed_J, 0.0);
  EXPECT_GT(none_active, 0.95);
  EXPECT_GT(none.damper_energy_J, 0.9 * none.friction_dissipated_J);

  // The default reclaims >= 97 % of the friction energy without ever claiming more than was dissipated
  // (`windowed`, the single 50-sample window, reclaims 94 %).
  EXPECT_GT(def.friction_dissipated_J, 1.0);
  EXPECT_GE(def.reclaim_ratio(), 0.97);
  EXPECT_LE(def.max_reclaim_excess_J, 0.0);
  const auto single = run(EstimatorKind::windowed);
  EXPECT_GE(single.reclaim_ratio(), 0.9);
  EXPECT_LE(single.max_reclaim_excess_J, 0.0);
  // Transparency: damper energy and force error at most half of `none`'s.
  EXPECT_LE(def.damper_energy_J, 0.5 * none.damper_energy_J);
  EXPECT_LE(def.rms_force_error_N, 0.5 * none.rms_force_error_N);
  // Limiting on: the tank never goes below zero.
  EXPECT_GE(def.tank_min_J, 0.0);
  EXPECT_GE(none.tank_min_J, 0.0);
  // And the plant's verdict (energy_audit.hpp): nothing out beyond what was stored at the start.
  EXPECT_LE(def.max_energy_created_J, 1e-3);
  EXPECT_LE(none.max_energy_created_J, 1e-3);
  EXPECT_EQ(def.non_finite_steps, 0);
}

TEST_F(Sec5, DeterministicForASeed) {
  const auto a = run(EstimatorKind::multiwindow);
  const auto b = run(EstimatorKind::multiwindow);
  EXPECT_EQ(a.reclaimed_J, b.reclaimed_J);
  EXPECT_EQ(a.rms_force_error_N, b.rms_force_error_N);
}

// The friction-model estimators alone (no energy balance bound): the default is a lower bound, the
// paper's printed one is not.
TEST(Sweep, DefaultEstimatorNeverOverclaimsWhileThePaperDoesAtSlowMotion) {
  SweepSetup setup;  // 5 amplitudes x 3 frequencies x 10 seeds, 20 s each (the README's sweep has 50)
  setup.seeds = 10;
  setup.estimators = {EstimatorKind::multiwindow, EstimatorKind::paper};
  ControllerParameters model_only = ControllerParameters::paper_table1();
  model_only.slave_balance[0].mass = 0.0;
  const auto cases = run_sweep(model_only, PlantModel::paper_table1(), setup, 1);
  ASSERT_EQ(cases.size(), 5u * 3u * 2u);
  double paper_worst = 0.0;
  for (const auto& c : cases) {
    EXPECT_EQ(c.seeds, 10);
    if (c.estimator == EstimatorKind::multiwindow) {
      EXPECT_LE(c.max_excess_J, 1e-3) << "A=" << c.amplitude_m << " w=" << c.omega_rad_s;
    } else if (c.amplitude_m == 0.0) {
      paper_worst = std::max(paper_worst, c.max_excess_J);
    }
  }
  EXPECT_GT(paper_worst, 1e-2);  // the printed noise constant overclaims at standstill
  RecordProperty("paper_standstill_excess_J", std::to_string(paper_worst));

  // With the energy balance bound (the default) the same estimator's claim is capped.
  SweepSetup standstill;
  standstill.amplitudes = {0.0};
  standstill.estimators = {EstimatorKind::paper};
  standstill.seeds = 5;
  for (const auto& c : run_sweep(ControllerParameters::paper_table1(), PlantModel::paper_table1(), standstill, 1)) {
    EXPECT_LE(c.max_excess_J, 1e-3) << "w=" << c.omega_rad_s;
  }
}

// A credit that follows the dissipation 0.4 s late, at 90 % of it, is 0.4 s late, though it ends
// short of 90 % of the total.
TEST(Sweep, CreditLatencyIsTheDelayOfACreditThatFollowsTheDissipation) {
  std::vector<double> t, d, r;
  for (int k = 0; k <= 10'000; ++k) {
    t.push_back(k * 1e-3);
    d.push_back(0.5 * k * 1e-3);
    r.push_back(0.9 * 0.5 * std::max(0.0, k * 1e-3 - 0.4));
  }
  EXPECT_NEAR(credit_latency(t, d, r), 0.4, 2e-3);
  EXPECT_TRUE(std::isnan(credit_latency(t, d, std::vector<double>(t.size(), 0.0))));
}

// The friction estimator alone on the slow, small motions (open loop, 3 seeds): at least
// 80 % at 2 cm for 0.5 rad/s and up, 90 % at 25 cm down to 0.1 rad/s, never 1 mJ too much, also
// at standstill where the long windows see only noise.
TEST(Sweep, MultiwindowReclaimsSlowSmallMotionOpenLoop) {
  SweepSetup setup;
  setup.open_loop = true;
  setup.seeds = 3;
  setup.amplitudes = {0.0, 0.02, 0.25};
  setup.omegas = {0.1, 0.5, 1.0, 6.0};
  setup.estimators = {EstimatorKind::multiwindow};
  for (const auto& c : run_sweep(ControllerParameters::paper_table1(), PlantModel::paper_table1(), setup, 1)) {
    SCOPED_TRACE("A=" + std::to_string(c.amplitude_m) + " w=" + std::to_string(c.omega_rad_s));
    EXPECT_LE(c.max_excess_J, 1e-3);
    if (c.amplitude_m == 0.02 && c.omega_rad_s >= 0.5) {
      EXPECT_GE(c.reclaim_ratio_median, 0.8);
    }
    if (c.amplitude_m == 0.25) {
      EXPECT_GE(c.reclaim_ratio_median, 0.9);
    }
  }
}

// The same in the closed loop (both bounds, the default two-path velocity estimate; 5 seeds):
// the slave follows and is credited. The truth is the plant's friction. With the 20 Hz estimate
// alone its torque jitter emptied the tank through the books and the slave stopped: 0 % at
// 2 cm below 6 rad/s and at 25 cm, 0.1 rad/s (docs/design.md "Velocity").
TEST(Sweep, ClosedLoopReclaimsSlowSmallMotionWithTheQuietVelocity) {
  SweepSetup setup;
  setup.seeds = 5;
  setup.amplitudes = {0.0, 0.02, 0.25};
  setup.omegas = {0.1, 0.5, 1.0};
  setup.estimators = {EstimatorKind::multiwindow};
  for (const bool quiet : {true, false}) {
    auto p = ControllerParameters::paper_table1();
    if (!quiet) p.velocity_slow_cutoff_hz = 0.0;
    for (const auto& c : run_sweep(p, PlantModel::paper_table1(), setup, 1)) {
      SCOPED_TRACE("A=" + std::to_string(c.amplitude_m) + " w=" + std::to_string(c.omega_rad_s) +
                   (quiet ? " two paths" : " fast path alone"));
      EXPECT_LE(c.max_excess_J, 0.0);
      EXPECT_GE(c.tank_min_J, 0.0);
      const bool required = (c.amplitude_m == 0.02 && c.omega_rad_s >= 0.5) || c.amplitude_m == 0.25;
      if (!required) continue;
      if (quiet) {
        EXPECT_GE(c.reclaim_ratio_median, c.amplitude_m == 0.25 ? 0.9 : 0.8);
      } else if (c.amplitude_m == 0.02 || c.omega_rad_s == 0.1) {
        EXPECT_LT(c.reclaim_ratio_median, 0.5);  // what the slow path is for
      }
    }
  }
}

// A long window credits later: alone, 5000 samples lag the dissipation by seconds (half a window
// and more: at 1 rad/s a 5 s window also spans a reversal), 50 samples by tens of ms.
TEST(Sweep, ALongWindowCreditsLater) {
  SweepSetup setup;
  setup.open_loop = true;
  setup.seeds = 1;
  setup.amplitudes = {0.25};
  setup.omegas = {1.0};
  setup.estimators = {EstimatorKind::multiwindow};
  double latency[2] = {};
  for (int i = 0; i < 2; ++i) {
    auto p = ControllerParameters::paper_table1();
    p.estimator.windows[0] = i == 0 ? 50 : 5000;
    p.estimator.window_count = 1;
    const auto cases = run_sweep(p, PlantModel::paper_table1(), setup, 1);
    ASSERT_EQ(cases.size(), 1U);
    latency[i] = cases[0].credit_latency_s;
  }
  EXPECT_LT(latency[0], 0.1);
  EXPECT_GT(latency[1], 1.5);
  EXPECT_LT(latency[1], 6.0);
}

TEST(Sweep, CasesCarryMedianLatencyDamperAndTank) {
  SweepSetup setup;
  setup.seeds = 3;
  setup.amplitudes = {0.25};
  setup.omegas = {1.0};
  setup.estimators = {EstimatorKind::multiwindow, EstimatorKind::none};
  const auto cases = run_sweep(ControllerParameters::paper_table1(), PlantModel::paper_table1(), setup, 1);
  ASSERT_EQ(cases.size(), 2U);
  const auto& m = cases[0];
  EXPECT_GE(m.reclaim_ratio_median, m.reclaim_ratio_min);
  EXPECT_GT(m.reclaim_ratio_median, 0.97);
  EXPECT_GT(m.credit_latency_s, 0.0);
  EXPECT_LT(m.credit_latency_s, 0.5);
  EXPECT_GE(m.tank_min_J, 0.0);
  // The reclaim is what spares the user the damper.
  EXPECT_LT(m.damper_energy_J, 0.2 * cases[1].damper_energy_J);
  EXPECT_TRUE(std::isnan(cases[1].credit_latency_s));  // nothing reclaimed
}

// The limiter's promise across gains: slave stiffness {100, 1000, 3000, 10000} x damping {10, 100}
// on the §V scenario, 20 seeds each: the tank never goes below zero (with limit_torques, the
// default). Where gains are unusable this shows as lost transparency, not as energy from nowhere,
// and the plant says so too (energy_audit.hpp; the ledger's tank alone would not see books that
// part from the plant): the friction credited never beyond what was dissipated (the estimator's
// tolerance, 0.5 mJ), and the energy created at most the books' noise bound. The limiter keeps the
// books' tank >= 0; the plant's true work differs from the books by the torques' work on the
// encoder's error, sum e(k)·(tau(k-2) - tau(k-1)) (docs/design.md "The books' noise bound"), zero
// mean, 5 standard deviations sigma_e·sqrt(sum d tau²) plus the end terms. At 10 000 N/m, where the
// limiter holds the tank at zero, the plant does receive some of that: up to 5.9 mJ (seed 17),
// within its bound. Noise-free the books are the plant's to the quantization and the energy
// created is at most 1 mJ (NoiseFreeCreatesAtMostAMillijoule).
struct TorqueSteps {
  void add(double master, double slave) {
    if (any) sum_squares += (master - last_master) * (master - last_master) + (slave - last_slave) * (slave - last_slave);
    max_abs = std::max({max_abs, std::abs(master), std::abs(slave)});
    last_master = master;
    last_slave = slave;
    any = true;
  }
  [[nodiscard]] double bound(const EncoderModel& e) const {
    const double sigma = std::sqrt(e.noise_sigma * e.noise_sigma + e.quantization_step * e.quantization_step / 12.0);
    return 5.0 * sigma * std::sqrt(sum_squares) + 4.0 * 5.0 * sigma * max_abs;
  }
  double last_master = 0.0, last_slave = 0.0, sum_squares = 0.0, max_abs = 0.0;
  bool any = false;
};

TEST(Sec5Gains, TankNeverBelowZeroAcrossStiffnessDampingAndSeeds) {
  const double tolerance = ControllerParameters::paper_table1().estimator.tolerance;
  for (double stiffness : {100.0, 1000.0, 3000.0, 10000.0}) {
    for (double damping : {10.0, 100.0}) {
      double worst = 1e9, most_created = -1e9, its_bound = 0.0, most_excess = -1e9;
      std::uint64_t worst_seed = 0, created_seed = 0;
      for (std::uint64_t seed = 1; seed <= 20; ++seed) {
        auto p = ControllerParameters::paper_table1();
        p.gains = control::TransparencyGains::uniform(1, stiffness, damping);
        TorqueSteps steps;
        const auto r = run_closed_loop(p, PlantModel::paper_table1(), 20.0, seed,
                                       [&](const ClosedLoopSample& x) { steps.add(x.master_torque, x.slave_torque); });
        if (r.tank_min_J < worst) {
          worst = r.tank_min_J;
          worst_seed = seed;
        }
        const double bound = steps.bound(PlantModel::paper_table1().encoder);
        EXPECT_LE(r.max_energy_created_J, bound) << "stiffness " << stiffness << ", damping " << damping << ", seed "
                                                 << seed << ": energy created (plant truth)";
        if (r.max_energy_created_J > most_created) {
          most_created = r.max_energy_created_J;
          its_bound = bound;
          created_seed = seed;
        }
        most_excess = std::max(most_excess, r.max_reclaim_excess_J);
        ASSERT_EQ(r.non_finite_steps, 0);
      }
      EXPECT_GE(worst, 0.0) << "stiffness " << stiffness << ", damping " << damping << ": tank min " << worst
                            << " J at seed " << worst_seed;
      EXPECT_LE(most_excess, tolerance) << "stiffness " << stiffness << ", damping " << damping;
      std::printf("k %g b %g: tank min %.4g J, energy created %.3g J (seed %lu, noise bound %.3g J), reclaim excess "
                  "%.3g J\n",
                  stiffness, damping, worst, most_created, static_cast<unsigned long>(created_seed), its_bound,
                  most_excess);
      RecordProperty("tank_min_J_k" + std::to_string(static_cast<int>(stiffness)) + "_b" +
                         std::to_string(static_cast<int>(damping)),
                     std::to_string(worst));
    }
  }
}

// The same gains on the same plant with the encoder's noise off (its quantization kept): the plant
// creates at most 1 mJ at any gain. Positive control: the limiter off (limit_torques: false) at
// the stiffest gains, and the same check reports the energy the sampled, delayed stiffness creates.
TEST(Sec5Gains, NoiseFreeCreatesAtMostAMillijoule) {
  auto plant = PlantModel::paper_table1();
  plant.encoder.noise_sigma = 0.0;
  for (bool limiter : {true, false}) {
    for (double stiffness : {100.0, 1000.0, 3000.0, 10000.0}) {
      for (double damping : {10.0, 100.0}) {
        if (!limiter && stiffness < 10000.0) continue;
        auto p = ControllerParameters::paper_table1();
        p.gains = control::TransparencyGains::uniform(1, stiffness, damping);
        p.tank.limit_torques = limiter;
        const auto r = run_closed_loop(p, plant, 20.0, 1);
        std::printf("noise-free, limiter %s, k %g b %g: tank min %.4g J, energy created %.3g J, reclaim excess %.3g J\n",
                    limiter ? "on" : "off", stiffness, damping, r.tank_min_J, r.max_energy_created_J,
                    r.max_reclaim_excess_J);
        if (limiter) {
          EXPECT_LE(r.max_energy_created_J, 1e-3) << "stiffness " << stiffness << ", damping " << damping;
          EXPECT_LE(r.max_reclaim_excess_J, p.estimator.tolerance);
        } else {
          EXPECT_GT(r.max_energy_created_J, 1e-3) << "the check did not trip: stiffness " << stiffness;
        }
      }
    }
  }
}

}  // namespace
}  // namespace teleop::sim

// ---- the second bound: the slave's own energy balance ---------------------------------------------
namespace teleop::sim {
namespace {

// Friction configured 3x too high: the friction model alone claims far more than was dissipated
// (the plant's truth); the energy balance bound caps the claim at what was.
TEST(Mismatch, EnergyBalanceCapsAFrictionModelThatIsTooHigh) {
  const auto plants = mismatch_plants(PlantModel::paper_table1());
  ControllerParameters with_balance = ControllerParameters::paper_table1();
  ControllerParameters model_only = with_balance;
  model_only.slave_balance[0].mass = 0.0;
  MismatchSetup setup;
  setup.ratios = {3.0};
  setup.seeds = 2;
  for (const auto& c : run_mismatch(with_balance, plants, setup, 1)) {
    SCOPED_TRACE(c.plant);
    EXPECT_LE(c.max_excess_J, 1e-3);
    EXPECT_GT(c.reclaim_ratio_min, 0.9);  // and the balance still reclaims most of it
    EXPECT_LT(c.model_bound_active_fraction, 0.1);
  }
  for (const auto& c : run_mismatch(model_only, plants, setup, 1)) {
    SCOPED_TRACE(c.plant);
    EXPECT_GT(c.max_excess_J, 0.5);  // the model alone creates energy: what the balance prevents
  }
}

// At the right friction the model's estimate is the tighter bound most of the time, and the
// minimum keeps the §V reclaim of the model alone.
TEST(Mismatch, AtTheTrueFrictionTheReclaimStaysAbove90Percent) {
  MismatchSetup setup;
  setup.ratios = {1.0};
  setup.seeds = 3;
  const auto cases = run_mismatch(ControllerParameters::paper_table1(), {{"table1", PlantModel::paper_table1()}}, setup, 1);
  ASSERT_EQ(cases.size(), 1U);
  EXPECT_GE(cases[0].reclaim_ratio_median, 0.9);
  EXPECT_LE(cases[0].max_excess_J, 0.0);
  // With the multiwindow default both bounds are tight, each the smaller for a good share.
  EXPECT_GT(cases[0].model_bound_active_fraction, 0.2);
}

// The balance without its noise treatment would not be a bound: against raw positions the
// noise-driven jitter of the torque books tens of mJ either way; the bound never exceeds the
// plant's dissipation at any sample, over seeds, with the friction model taken out of the minimum.
TEST(EnergyBalance, NeverAboveThePlantsDissipationAtAnySample) {
  ControllerParameters p = ControllerParameters::paper_table1();
  p.slave_friction[0].coulomb = 100.0;  // the model never binds: the balance alone is credited
  p.slave_friction[0].viscous = 100.0;
  // (multiwindow would admit no window for so large a friction and credit nothing at all)
  p.estimator.kind = EstimatorKind::windowed;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    double worst = -1.0;
    double last_reclaimed = 0.0, last_dissipated = 0.0;
    (void)run_closed_loop(p, PlantModel::paper_table1(), 10.0, seed, [&](const ClosedLoopSample& s) {
      worst = std::max(worst, s.reclaimed - s.friction_dissipated);
      last_reclaimed = s.reclaimed;
      last_dissipated = s.friction_dissipated;
    });
    EXPECT_LE(worst, 0.0) << "seed " << seed;
    EXPECT_GT(last_reclaimed, 0.9 * last_dissipated) << "seed " << seed;
  }
}

}  // namespace
}  // namespace teleop::sim

// ---- the plant's verdict (energy_audit.hpp) -------------------------------------------------------
namespace teleop::sim {
namespace {

// Energy created is what the ports got (the master actuator's work on the user, the slave's on the
// environment) plus what the slave holds, beyond what was stored and received: a slave pushed by
// its drive with nothing booked has created its kinetic energy (its friction dissipated the rest
// inside); a net receipt from a peer pays for as much.
TEST(EnergyAudit, CountsWhatThePortsGotAndTheSlaveHoldsBeyondWhatWasStoredAndReceived) {
  PlantModel model = PlantModel::paper_table1();
  model.wall.enabled = false;
  Plant plant(model);
  EnergyAudit audit(plant);
  control::EnergyBookkeeping books;
  books.initial = 0.01;
  audit.observe(plant, books, false);
  EXPECT_DOUBLE_EQ(audit.energy_created_J(), -0.01);
  EXPECT_DOUBLE_EQ(audit.stored_at_start_J(), 0.01);
  const JointVector push = JointVector::Constant(1, 2.0), none = JointVector::Zero(1);
  for (int k = 0; k < 300; ++k) plant.advance(none, push, 1e-3);
  audit.observe(plant, books, false);
  const double expected = plant.energy().master_actuator - plant.energy().environment + plant.slave_kinetic_energy() - 0.01;
  EXPECT_NEAR(audit.energy_created_J(), expected, 1e-12);
  EXPECT_GT(plant.slave_kinetic_energy(), 0.01);  // more than was stored: created
  EXPECT_GT(audit.max_energy_created_J(), 0.0);
  books.received = 1.0;  // a peer's quanta pay for it
  audit.observe(plant, books, false);
  EXPECT_LT(audit.energy_created_J(), 0.0);
  EXPECT_GT(audit.max_energy_created_J(), 0.0);  // the maximum stays
  // The reclaim: credited beyond what friction dissipated.
  books.reclaimed = plant.energy().slave_friction() + 0.002;
  audit.observe(plant, books, /*reached_plant=*/false);
  EXPECT_FALSE(std::isfinite(audit.max_reclaim_excess_J()));  // not a step that reached the plant
  audit.observe(plant, books);
  EXPECT_NEAR(audit.max_reclaim_excess_J(), 0.002, 1e-12);
}

}  // namespace
}  // namespace teleop::sim
