// The paper's experiments, checked against what the control-core issue asks them to show.
#include <gtest/gtest.h>

#include <algorithm>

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
  for (auto kind : {EstimatorKind::exact, EstimatorKind::windowed}) {
    const auto& r = find(results, kind);
    EXPECT_LE(r.coulomb.max_excess_J, 0.0) << to_string(kind);
    EXPECT_LE(r.viscous.max_excess_J, 0.0) << to_string(kind);
  }
  // And the windowed estimate loses little: within 10 % of physical at the end.
  const auto& w = find(results, EstimatorKind::windowed);
  EXPECT_GT(w.coulomb.compensated_J, 0.9 * w.coulomb.physical_J);
  EXPECT_GT(w.viscous.compensated_J, 0.9 * w.viscous.physical_J);
}

// `exact` is conservative only in expectation: in the first samples, where one sample's noise
// is as large as the motion, some seeds overshoot. `windowed` holds for every seed.
TEST(Fig4, WindowedHoldsForEverySeedWhereExactDoesNot) {
  double exact_worst = 0.0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const auto results = run_fig4(Fig4Setup{}, seed);
    const auto& w = find(results, EstimatorKind::windowed);
    EXPECT_LE(std::max(w.coulomb.max_excess_J, w.viscous.max_excess_J), 0.0) << "seed " << seed;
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
  EXPECT_EQ(ControllerParameters::paper_table1().estimator.kind, EstimatorKind::windowed);

  // `none` reclaims nothing and the damper works throughout.
  EXPECT_EQ(none.reclaimed_J, 0.0);
  EXPECT_GT(none_active, 0.95);
  EXPECT_GT(none.damper_energy_J, 0.9 * none.friction_dissipated_J);

  // The default reclaims >= 90 % of the friction energy without ever claiming more than 1 mJ too much.
  EXPECT_GT(def.friction_dissipated_J, 1.0);
  EXPECT_GE(def.reclaim_ratio(), 0.9);
  EXPECT_LE(def.max_reclaim_excess_J, 1e-3);
  // Transparency: damper energy and force error at most half of `none`'s.
  EXPECT_LE(def.damper_energy_J, 0.5 * none.damper_energy_J);
  EXPECT_LE(def.rms_force_error_N, 0.5 * none.rms_force_error_N);
  // Limiting on: the tank never goes below zero.
  EXPECT_GE(def.tank_min_J, 0.0);
  EXPECT_GE(none.tank_min_J, 0.0);
  EXPECT_EQ(def.non_finite_steps, 0);
}

TEST_F(Sec5, DeterministicForASeed) {
  const auto a = run(EstimatorKind::windowed);
  const auto b = run(EstimatorKind::windowed);
  EXPECT_EQ(a.reclaimed_J, b.reclaimed_J);
  EXPECT_EQ(a.rms_force_error_N, b.rms_force_error_N);
}

TEST(Sweep, DefaultEstimatorNeverOverclaimsWhileThePaperDoesAtSlowMotion) {
  SweepSetup setup;  // 5 amplitudes x 3 frequencies x 20 seeds, 20 s each
  setup.estimators = {EstimatorKind::windowed, EstimatorKind::paper};
  const auto cases = run_sweep(ControllerParameters::paper_table1(), PlantModel::paper_table1(), setup, 1);
  ASSERT_EQ(cases.size(), 5u * 3u * 2u);
  double paper_worst = 0.0;
  for (const auto& c : cases) {
    EXPECT_EQ(c.seeds, 20);
    if (c.estimator == EstimatorKind::windowed) {
      EXPECT_LE(c.max_excess_J, 1e-3) << "A=" << c.amplitude_m << " w=" << c.omega_rad_s;
    } else if (c.amplitude_m == 0.0) {
      paper_worst = std::max(paper_worst, c.max_excess_J);
    }
  }
  EXPECT_GT(paper_worst, 1e-2);  // the printed noise constant overclaims at standstill
  RecordProperty("paper_standstill_excess_J", std::to_string(paper_worst));
}

// The limiter's promise across gains: slave stiffness {100, 1000, 3000, 10000} x damping {10, 100}
// on the §V scenario, 20 seeds each: the tank never goes below zero (with limit_torques, the
// default). Where gains are unusable this shows as lost transparency, not as energy from nowhere.
TEST(Sec5Gains, TankNeverBelowZeroAcrossStiffnessDampingAndSeeds) {
  for (double stiffness : {100.0, 1000.0, 3000.0, 10000.0}) {
    for (double damping : {10.0, 100.0}) {
      double worst = 1e9;
      std::uint64_t worst_seed = 0;
      for (std::uint64_t seed = 1; seed <= 20; ++seed) {
        auto p = ControllerParameters::paper_table1();
        p.gains = control::TransparencyGains::uniform(1, stiffness, damping);
        const auto r = run_closed_loop(p, PlantModel::paper_table1(), 20.0, seed);
        if (r.tank_min_J < worst) {
          worst = r.tank_min_J;
          worst_seed = seed;
        }
        ASSERT_EQ(r.non_finite_steps, 0);
      }
      EXPECT_GE(worst, 0.0) << "stiffness " << stiffness << ", damping " << damping << ": tank min " << worst
                            << " J at seed " << worst_seed;
      RecordProperty("tank_min_J_k" + std::to_string(static_cast<int>(stiffness)) + "_b" +
                         std::to_string(static_cast<int>(damping)),
                     std::to_string(worst));
    }
  }
}

}  // namespace
}  // namespace teleop::sim
