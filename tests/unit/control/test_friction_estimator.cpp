#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <initializer_list>
#include <numbers>
#include <random>
#include <vector>

#include "teleop/control/friction_estimator.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

constexpr double kT = 1e-3;
const FrictionModel kModel{.coulomb = 0.1, .viscous = 2.0, .quantization_step = 1e-4, .noise_sigma = 5e-4};

EstimatorSettings settings(EstimatorKind kind, int window = 50, double margin = 1.0) {
  return EstimatorSettings{.kind = kind, .window = window, .noise_margin = margin};
}

// Feeds positions and returns the sum of what update() handed to the tank.
double feed(FrictionEnergyEstimator& e, const std::vector<double>& positions) {
  double total = 0.0;
  for (double q : positions) total += e.update(q);
  return total;
}

TEST(FrictionEstimator, FirstSampleOnlySetsTheReference) {
  FrictionEnergyEstimator e(kModel, settings(EstimatorKind::exact), kT);
  EXPECT_EQ(e.update(5.0), 0.0);
  EXPECT_EQ(e.uncompensated().total(), 0.0);
}

TEST(FrictionEstimator, UncompensatedIsEquations7And9) {
  FrictionEnergyEstimator e(kModel, settings(EstimatorKind::exact), kT);
  (void)e.update(0.0);
  (void)e.update(0.002);
  EXPECT_DOUBLE_EQ(e.uncompensated().coulomb, 0.1 * 0.002);             // b_c |dq|
  EXPECT_DOUBLE_EQ(e.uncompensated().viscous, 2.0 * 0.002 * 0.002 / kT);  // b_v dq^2 / T
}

TEST(FrictionEstimator, PaperIsEquation21AsPrinted) {
  FrictionEnergyEstimator e(kModel, settings(EstimatorKind::paper), kT);
  const double reclaimed = feed(e, {0.0, 0.002});
  // 2 mu_|eta| with mu_|eta| = sigma / sqrt(2 pi) (eq. 18), 2 mu_eta2 = 2 sigma^2 (eq. 19-20).
  const double reduced = 0.002 - 1e-4;  // eq. 12
  const double coulomb = 0.1 * (reduced - 2.0 * 5e-4 / std::sqrt(2.0 * std::numbers::pi));
  const double viscous = 2.0 * (reduced * reduced - 2.0 * 5e-4 * 5e-4) / kT;
  EXPECT_NEAR(e.compensated().coulomb, coulomb, 1e-15);
  EXPECT_NEAR(e.compensated().viscous, viscous, 1e-15);
  EXPECT_NEAR(reclaimed, coulomb + viscous, 1e-15);
}

TEST(FrictionEstimator, ExactUsesTheCorrectNoiseStatistics) {
  FrictionEnergyEstimator e(kModel, settings(EstimatorKind::exact), kT);
  (void)feed(e, {0.0, 0.002});
  const double reduced = 0.002 - 1e-4;
  // E|eta(k) - eta(k-1)| = 2 sigma / sqrt(pi); E[(eta(k) - eta(k-1))^2] = 2 sigma^2.
  EXPECT_NEAR(e.compensated().coulomb, 0.1 * (reduced - 2.0 * 5e-4 / std::sqrt(std::numbers::pi)), 1e-15);
  EXPECT_NEAR(e.compensated().viscous, 2.0 * (reduced * reduced - 2.0 * 5e-4 * 5e-4) / kT, 1e-15);
}

TEST(FrictionEstimator, PrintedEquation12GoesNegativeAndSquaresPositive) {
  // Without AWGN, a displacement smaller than one quantization step: eq. 12 as printed gives
  // sgn(dq)(|dq| - D) = -0.5e-4, whose magnitude and square are then claimed as dissipation.
  const FrictionModel quantized{.coulomb = 0.1, .viscous = 2.0, .quantization_step = 1e-4, .noise_sigma = 0.0};
  FrictionEnergyEstimator paper(quantized, settings(EstimatorKind::paper), kT);
  FrictionEnergyEstimator exact(quantized, settings(EstimatorKind::exact), kT);
  (void)feed(paper, {0.0, 0.5e-4});
  (void)feed(exact, {0.0, 0.5e-4});
  EXPECT_NEAR(paper.compensated().coulomb, 0.1 * 0.5e-4, 1e-18);
  EXPECT_NEAR(paper.compensated().viscous, 2.0 * 0.25e-8 / kT, 1e-18);
  EXPECT_EQ(exact.compensated().total(), 0.0);  // clamped at zero
}

TEST(FrictionEstimator, CumulativeLowerBoundOfEquation22) {
  FrictionEnergyEstimator e(kModel, settings(EstimatorKind::exact), kT);
  // A real displacement, then standstill: each standstill sample's compensated estimate is
  // negative, so the running sum falls, but never below zero; what was credited stays.
  double handed = feed(e, {0.0, 0.003});
  const double after_motion = e.compensated().total();
  ASSERT_GT(after_motion, 0.0);
  for (int i = 0; i < 100; ++i) {
    const double step = e.update(0.003);
    EXPECT_EQ(step, 0.0);
    handed += step;
    EXPECT_GE(e.compensated().coulomb, 0.0);
    EXPECT_GE(e.compensated().viscous, 0.0);
  }
  EXPECT_EQ(e.compensated().total(), 0.0);
  EXPECT_NEAR(handed, after_motion, 1e-15);  // credited once, never taken back
  EXPECT_NEAR(e.credited().total(), after_motion, 1e-15);
}

TEST(FrictionEstimator, WindowedUsesTheDisplacementOverTheWindow) {
  const int W = 4;
  const FrictionModel m{.coulomb = 0.1, .viscous = 2.0, .quantization_step = 1e-4, .noise_sigma = 5e-4};
  FrictionEnergyEstimator e(m, settings(EstimatorKind::windowed, W, 0.5), kT);
  const double v = 0.5;  // m/s, constant
  std::vector<double> q;
  for (int k = 0; k <= W + 2; ++k) q.push_back(v * k * kT);
  double handed = 0.0;
  for (int k = 0; k <= W + 2; ++k) {
    handed += e.update(q[static_cast<std::size_t>(k)]);
    if (k < W) {
      EXPECT_EQ(e.compensated().total(), 0.0) << "no full window yet at sample " << k;
    }
  }
  // Three full windows (ending at W, W+1, W+2), each contributing 1/W of its energy.
  const double D = v * W * kT - 1e-4;
  const double c = 1.5 * 2.0 * 5e-4 / std::sqrt(std::numbers::pi);  // (1 + margin) 2 sigma / sqrt(pi)
  const double c2 = 1.5 * 2.0 * 5e-4 * 5e-4;
  const double per_window = 0.1 * (D - c) + 2.0 * (D * D - c2) / (W * kT);
  EXPECT_NEAR(e.compensated().total(), 3.0 * per_window / W, 1e-15);
  EXPECT_NEAR(handed, e.compensated().total(), 1e-15);
  EXPECT_NEAR(e.uncompensated().viscous, 3.0 / W * 2.0 * std::pow(v * W * kT, 2) / (W * kT), 1e-15);
}

// Triangle inequality and Cauchy–Schwarz: without noise, every estimator except `paper` stays
// below the physically dissipated energy for any motion sampled fast enough.
TEST(FrictionEstimator, NoiseFreeEstimatesAreLowerBounds) {
  const FrictionModel exact_model{.coulomb = 0.3, .viscous = 1.5, .quantization_step = 0.0, .noise_sigma = 0.0};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> amp(0.01, 1.0), freq(0.2, 8.0), phase(0.0, 6.28);
  for (int trial = 0; trial < 20; ++trial) {
    const double a1 = amp(rng), w1 = freq(rng), p1 = phase(rng), a2 = amp(rng), w2 = freq(rng);
    auto q = [&](double t) { return a1 * std::sin(w1 * t + p1) + 0.3 * a2 * std::sin(w2 * t); };
    auto v = [&](double t) { return a1 * w1 * std::cos(w1 * t + p1) + 0.3 * a2 * w2 * std::cos(w2 * t); };
    for (auto kind : {EstimatorKind::exact, EstimatorKind::windowed, EstimatorKind::multiwindow}) {
      FrictionEnergyEstimator e(exact_model, settings(kind, 25), kT);
      double physical = 0.0;
      for (int k = 0; k <= 5000; ++k) {
        const double t = k * kT;
        if (k > 0) {
          for (int j = 0; j < 50; ++j) {
            const double vv = v(t - kT + (j + 0.5) * kT / 50);
            physical += (0.3 * std::abs(vv) + 1.5 * vv * vv) * kT / 50;
          }
        }
        (void)e.update(q(t));
        ASSERT_LE(e.compensated().total(), physical + 1e-9) << to_string(kind) << " trial " << trial;
      }
      EXPECT_GT(e.compensated().total(), 0.9 * physical) << to_string(kind);
    }
  }
}

// The noise constant that the corrected estimators subtract is the real mean of |eta(k)-eta(k-1)|,
// and the printed one is not.
TEST(FrictionEstimator, StandstillNoiseMeanMatchesTheCorrectedConstant) {
  const double sigma = 5e-4;
  const FrictionModel m{.coulomb = 1.0, .viscous = 0.0, .quantization_step = 0.0, .noise_sigma = sigma};
  FrictionEnergyEstimator e(m, settings(EstimatorKind::exact), kT);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, sigma);
  const int n = 400000;
  for (int k = 0; k <= n; ++k) (void)e.update(noise(rng));
  const double mean_abs = e.uncompensated().coulomb / n;
  EXPECT_NEAR(mean_abs / (2.0 * sigma / std::sqrt(std::numbers::pi)), 1.0, 0.01);
  EXPECT_GT(mean_abs / (sigma * std::sqrt(2.0 / std::numbers::pi)), 1.35);  // printed: 41 % too low
}

// After an overrun a displacement spans more than one period: the viscous bound must divide by
// the time it really took, or it claims (k+1) times too much.
TEST(FrictionEstimator, ViscousBoundUsesTheRealSpanAfterAnOverrun) {
  const FrictionModel m{.coulomb = 0.0, .viscous = 2.0, .quantization_step = 0.0, .noise_sigma = 0.0};
  FrictionEnergyEstimator e(m, settings(EstimatorKind::exact), kT);
  (void)e.update(0.0);
  (void)e.update(0.003, /*periods=*/3);  // 1 m/s for 3 ms
  EXPECT_NEAR(e.compensated().viscous, 2.0 * 0.003 * 0.003 / (3 * kT), 1e-15);  // = b_v v^2 * 3 ms
}

TEST(FrictionEstimator, NoneReclaimsNothing) {
  FrictionEnergyEstimator e(kModel, settings(EstimatorKind::none), kT);
  EXPECT_EQ(feed(e, {0.0, 0.01, 0.03, 0.02}), 0.0);
  EXPECT_GT(e.uncompensated().total(), 0.0);
}

TEST(FrictionEstimator, SetModelKeepsTheRunningSums) {
  FrictionEnergyEstimator e(kModel, settings(EstimatorKind::exact), kT);
  (void)feed(e, {0.0, 0.004});
  const double before = e.compensated().total();
  e.set_model(FrictionModel{.coulomb = 0.2, .viscous = 0.0, .quantization_step = 0.0, .noise_sigma = 0.0});
  EXPECT_DOUBLE_EQ(e.compensated().total(), before);
  (void)e.update(0.005);
  EXPECT_NEAR(e.compensated().total() - before, 0.2 * 0.001, 1e-15);
}

void expect_refused(const std::function<void()>& make, const std::string& needle) {
  try {
    make();
    FAIL() << "accepted, expected an error naming " << needle;
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(FrictionEstimator, RefusesBadParametersNamingThem) {
  auto with = [](auto change) {
    FrictionModel m = kModel;
    change(m);
    return m;
  };
  expect_refused([&] { FrictionEnergyEstimator(with([](auto& m) { m.noise_sigma = -1e-4; }), {}, kT, "slave joint 0"); },
                 "slave joint 0: noise.sigma = -0.0001: expected a finite number >= 0");
  expect_refused([&] { FrictionEnergyEstimator(with([](auto& m) { m.coulomb = NAN; }), {}, kT); }, "friction.coulomb = nan");
  expect_refused([&] { FrictionEnergyEstimator(with([](auto& m) { m.viscous = -2; }), {}, kT); }, "friction.viscous = -2");
  expect_refused([&] { FrictionEnergyEstimator(with([](auto& m) { m.quantization_step = INFINITY; }), {}, kT); },
                 "noise.quantization_step = inf");
  expect_refused([&] { FrictionEnergyEstimator(kModel, {}, 0.0); }, "period = 0: expected a finite number > 0");
  expect_refused([&] { FrictionEnergyEstimator(kModel, {}, NAN); }, "period = nan");
  expect_refused([&] { FrictionEnergyEstimator(kModel, settings(EstimatorKind::windowed, 0), kT); },
                 "estimator.window = 0: expected an integer in [1, 1024]");
  expect_refused([&] { FrictionEnergyEstimator(kModel, settings(EstimatorKind::windowed, 5000), kT); },
                 "estimator.window = 5000");
  expect_refused([&] { FrictionEnergyEstimator(kModel, settings(EstimatorKind::windowed, 10, -0.5), kT); },
                 "estimator.noise_margin = -0.5");
  expect_refused([] { (void)estimator_kind_from_string("windowd"); },
                 "estimator \"windowd\": expected one of none, paper, exact, windowed, multiwindow");
}

}  // namespace
// At standstill the compensated estimate falls (its noise terms, with their margin, exceed what
// the noise measures); what was credited stays: the tank is never debited by the estimator.
TEST(FrictionEstimator, CreditIsTheRunningMaximumAndNeverFalls) {
  EstimatorSettings settings;
  settings.kind = EstimatorKind::windowed;
  settings.window = 10;
  FrictionEnergyEstimator e(FrictionModel{.coulomb = 0.1, .viscous = 2.0, .quantization_step = 0.0, .noise_sigma = 1e-4},
                            settings, kT);
  double credited = 0.0;
  for (int k = 0; k <= 200; ++k) credited += e.update(1e-3 * k);  // 1 m/s: well above the noise
  EXPECT_GT(credited, 0.0);
  EXPECT_DOUBLE_EQ(credited, e.credited().total());
  double peak = e.compensated().total();
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 1e-4);
  for (int k = 0; k < 5000; ++k) {
    const double step = e.update(0.2 + noise(rng));  // at rest, noisy
    EXPECT_GE(step, 0.0);
    credited += step;
    peak = std::max(peak, e.compensated().total());
  }
  EXPECT_LT(e.compensated().total(), peak - 0.003);  // the bound fell at standstill...
  EXPECT_NEAR(e.credited().total(), credited, 1e-12);
  EXPECT_GE(e.credited().total(), peak);            // ...the credit did not
}


// ---- multiwindow ---------------------------------------------------------------------------------
namespace {

EstimatorSettings multiwindow(std::initializer_list<int> windows = {50, 200, 1000, 5000}) {
  EstimatorSettings s;
  s.kind = EstimatorKind::multiwindow;
  s.window_count = 0;
  for (int w : windows) s.windows[static_cast<std::size_t>(s.window_count++)] = w;
  return s;
}

const FrictionModel kTable1{.coulomb = 0.1, .viscous = 2.0, .quantization_step = 9.58e-5, .noise_sigma = 5e-4};

TEST(Multiwindow, IsTheDefaultAndKeepsAtMost16BlockMeansPerWindow) {
  EXPECT_EQ(EstimatorSettings{}.kind, EstimatorKind::multiwindow);
  EXPECT_EQ(estimator_kind_from_string("multiwindow"), EstimatorKind::multiwindow);
  FrictionEnergyEstimator e(kTable1, EstimatorSettings{}, kT);
  ASSERT_EQ(e.window_count(), 4);
  const int lengths[] = {50, 200, 1000, 5000}, blocks[] = {5, 20, 100, 500};
  for (int i = 0; i < 4; ++i) {
    const auto w = e.window(i);
    EXPECT_EQ(w.length, lengths[i]);
    EXPECT_EQ(w.block, blocks[i]);  // the smallest s dividing W with W/s <= 16
    EXPECT_TRUE(w.admitted) << w.length;
    EXPECT_LT(w.failure_probability, 1e-12) << w.length;  // Table I is far inside the default target
  }
  // A prime length has no divisor to use: one block mean of the whole window.
  FrictionEnergyEstimator prime(kTable1, multiwindow({997}), kT);
  EXPECT_EQ(prime.window(0).block, 997);
}

// Constant velocity, W = 20 kept as 10 block means of 2 samples: block means 10 blocks apart
// differ by v W T, as the sliding window's displacement does; the noise terms are those of a
// block mean, sigma^2 / 2 of variance.
TEST(Multiwindow, BlockMeansTenBlocksApartGiveTheWindowsDisplacement) {
  EstimatorSettings s = multiwindow({20});
  s.tolerance = 1.0;  // admitted: a 20-sample window's viscous noise needs a wide tolerance
  FrictionEnergyEstimator e(kModel, s, kT);
  ASSERT_EQ(e.window(0).block, 2);
  ASSERT_TRUE(e.window(0).admitted);
  const double v = 0.5;
  double handed = 0.0;
  for (int k = 0; k < 26; ++k) handed += e.update(v * k * kT);  // 13 blocks: 3 full windows
  const double sigma_b = 5e-4 / std::sqrt(2.0);
  const double D = v * 20 * kT - 1e-4;
  const double c = 2.0 * 2.0 * sigma_b / std::sqrt(std::numbers::pi);  // (1 + margin) E|difference|
  const double c2 = 2.0 * 2.0 * sigma_b * sigma_b;
  const double per_window = 0.1 * (D - c) + 2.0 * (D * D - c2) / (20 * kT);
  EXPECT_NEAR(e.compensated().total(), 3.0 * per_window / 10, 1e-15);
  EXPECT_NEAR(handed, e.compensated().total(), 1e-15);
}

// After an overrun the block's samples span more periods: the viscous bound divides by the mean
// span of the block's windows (the mean of the period stamps), not the nominal W T.
TEST(Multiwindow, ViscousBoundUsesTheMeanSpanOfABlock) {
  const FrictionModel m{.coulomb = 0.0, .viscous = 2.0, .quantization_step = 0.0, .noise_sigma = 0.0};
  FrictionEnergyEstimator e(m, multiwindow({2}), kT);  // s = 1, R = 2
  (void)e.update(0.0);
  (void)e.update(0.001);
  (void)e.update(0.004, /*periods=*/3);  // 1 m/s throughout; the window spans 4 periods
  EXPECT_NEAR(e.compensated().viscous, 0.5 * 2.0 * 0.004 * 0.004 / (4 * kT), 1e-15);
}

// The confidence target (design.md "Several windows"): pure noise, 10 minutes, 4 seeds; at rest
// nothing is dissipated, so all that is credited is noise, and it stays below the tolerance.
TEST(Multiwindow, AtRestTheCreditStaysBelowTheTolerance) {
  for (double coulomb : {0.1, 1.0}) {
    const FrictionModel m{.coulomb = coulomb, .viscous = 2.0, .quantization_step = 9.58e-5, .noise_sigma = 5e-4};
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      FrictionEnergyEstimator e(m, EstimatorSettings{}, kT);
      std::mt19937_64 rng(seed);
      std::normal_distribution<double> noise(0.0, 5e-4);
      for (int k = 0; k < 600'000; ++k) (void)e.update(std::floor(0.01 / 9.58e-5) * 9.58e-5 + noise(rng));
      EXPECT_LE(e.credited().total(), e.settings().tolerance) << "coulomb " << coulomb << " seed " << seed;
    }
  }
}

// A window whose noise could gain more than the tolerance is not credited; the longer windows,
// whose noise is smaller per unit time, still are.
TEST(Multiwindow, AWindowOutsideTheTargetIsNotCredited) {
  EstimatorSettings s = multiwindow({50, 1000});
  s.tolerance = 1e-4;
  FrictionEnergyEstimator e(kTable1, s, kT);
  EXPECT_FALSE(e.window(0).admitted);
  EXPECT_GT(e.window(0).failure_probability, 1.0 - s.confidence);
  EXPECT_TRUE(e.window(1).admitted);
  for (int k = 0; k <= 3000; ++k) (void)e.update(0.2 * k * kT);  // 0.2 m/s: both windows bound it
  EXPECT_GT(e.window(0).compensated.total(), e.window(1).compensated.total());
  EXPECT_EQ(e.compensated().coulomb, e.window(1).compensated.coulomb);  // only the admitted one counts
  EXPECT_EQ(e.compensated().viscous, e.window(1).compensated.viscous);
  // The probability falls with the tolerance's growth and the window's length.
  s.tolerance = 3e-4;
  FrictionEnergyEstimator looser(kTable1, s, kT);
  EXPECT_TRUE(looser.window(0).admitted);
  EXPECT_LT(looser.window(0).failure_probability, e.window(0).failure_probability);
  EXPECT_LT(looser.window(1).failure_probability, looser.window(0).failure_probability);
  // Retuning the friction up raises the noise in energy terms: the admission follows.
  looser.set_model(FrictionModel{.coulomb = 10.0, .viscous = 200.0, .quantization_step = 9.58e-5, .noise_sigma = 5e-4});
  EXPECT_FALSE(looser.window(0).admitted);
}

// Slow and small: 2 cm at 0.5 rad/s (1 cm/s) moves 0.5 mm in 50 ms, one sigma; `windowed` credits
// nothing, the long windows most of it, and neither more than was dissipated.
TEST(Multiwindow, ReclaimsSlowSmallMotionThatTheSingleWindowCannot) {
  for (auto kind : {EstimatorKind::windowed, EstimatorKind::multiwindow}) {
    EstimatorSettings s;
    s.kind = kind;
    FrictionEnergyEstimator e(kTable1, s, kT);
    std::mt19937_64 rng(3);
    std::normal_distribution<double> noise(0.0, 5e-4);
    double physical = 0.0, worst = -1.0;
    for (int k = 0; k <= 20'000; ++k) {
      const double t = k * kT;
      if (k > 0) {
        for (int j = 0; j < 10; ++j) {
          const double v = 0.02 * 0.5 * std::cos(0.5 * (t - kT + (j + 0.5) * kT / 10));
          physical += (0.1 * std::abs(v) + 2.0 * v * v) * kT / 10;
        }
      }
      const double q = 0.02 * std::sin(0.5 * t);
      (void)e.update(std::floor(q / 9.58e-5) * 9.58e-5 + noise(rng));
      worst = std::max(worst, e.credited().total() - physical);
    }
    EXPECT_LE(worst, 0.0) << to_string(kind);
    if (kind == EstimatorKind::windowed) {
      EXPECT_LT(e.credited().total(), 0.05 * physical);
    } else {
      EXPECT_GT(e.credited().total(), 0.8 * physical);
    }
  }
}

TEST(Multiwindow, RestartForgetsThePositionsAndKeepsTheSums) {
  FrictionEnergyEstimator e(kTable1, multiwindow({10, 40}), kT);
  for (int k = 0; k <= 200; ++k) (void)e.update(1e-3 * k);
  const FrictionEnergy before = e.credited();
  ASSERT_GT(before.total(), 0.0);
  e.restart();
  for (int k = 0; k <= 5; ++k) EXPECT_EQ(e.update(5.0), 0.0);  // a new reference, not a 4.8 m jump
  EXPECT_EQ(e.credited().total(), before.total());
  e.reset();
  EXPECT_EQ(e.credited().total(), 0.0);
  EXPECT_EQ(e.window(1).compensated.total(), 0.0);
}

TEST(Multiwindow, RefusesBadSettingsNamingThem) {
  auto refused = [](EstimatorSettings s, const std::string& needle) {
    expect_refused([&] { FrictionEnergyEstimator(kTable1, s, kT, "slave joint 0"); }, needle);
  };
  EstimatorSettings s = multiwindow({50, 50});
  refused(s, "slave joint 0: estimator.windows[1] = 50: expected an integer in [51, 600000]");
  s = multiwindow({50, 700'000});
  refused(s, "estimator.windows[1] = 700000");
  s = multiwindow({});
  refused(s, "estimator.windows: count = 0: expected an integer in [1, 8]");
  s = multiwindow();
  s.confidence = 1.0;
  refused(s, "estimator.confidence = 1: expected a probability in [0.5, 1)");
  s.confidence = 0.999;
  s.tolerance = 0.0;
  refused(s, "estimator.tolerance = 0: expected a finite number > 0");
  s.tolerance = 5e-4;
  s.noise_margin = 0.0;
  refused(s, "estimator.noise_margin (multiwindow) = 0: expected a finite number > 0");
}

}  // namespace
}  // namespace teleop::control
