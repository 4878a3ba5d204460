// The calibration analysis (calibration_fit.hpp) on synthetic records whose truth is known.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "teleop/control/calibration_fit.hpp"

namespace teleop::control {
namespace {

constexpr double kT = 1e-3;

bool has_note(const CalibrationResult& r, const std::string& part) {
  for (const auto& n : r.notes) {
    if (n.find(part) != std::string::npos) return true;
  }
  return false;
}

// A record: a standstill of `sigma` white noise, then per level both directions with torque =
// friction(v) + AR(1) noise (correlation `rho` per sample, as a closed loop makes it).
struct Synthetic {
  double sigma = 5e-4;
  double quantization = 0.0;
  double drive_velocity_sigma = -1.0;   // >= 0: the drive reports its velocity, white noise of this sigma
  double drive_velocity_bias = 0.0;     // added to it
  double velocity_quantization = 0.0;   // of that velocity (one 0x606C unit)
  std::vector<double> velocities{0.005, 0.012, 0.03, 0.07, 0.15, 0.32};
  std::function<double(double v, double q)> friction = [](double v, double) {
    return (v > 0 ? 0.1 : -0.1) + 2.0 * v;
  };
  double torque_noise = 0.05;
  double rho = 0.95;
  long samples_per_segment = 4000;
  std::function<double(int segment)> force = [](int) { return 0.0; };

  std::vector<CalibrationSample> record;
  std::vector<CalibrationSegmentPlan> plan;

  CalibrationResult analyse(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> unit(0.0, 1.0);
    record.clear();
    plan.clear();
    double t = 0.0;
    for (int k = 0; k < 10000; ++k, t += kT) {
      double q = 0.01 + sigma * unit(rng);
      if (quantization > 0.0) q = std::floor((0.01 + 0.3 * quantization + sigma * unit(rng)) / quantization) * quantization;
      record.push_back({.time = t, .position = q, .segment = -1, .settled = true});
      if (drive_velocity_sigma >= 0.0) {
        double v = drive_velocity_bias + drive_velocity_sigma * unit(rng);
        if (velocity_quantization > 0.0) v = std::round(v / velocity_quantization) * velocity_quantization;
        record.back().drive_velocity = v;
      }
    }
    double q = 0.0;  // each segment goes on from where the last ended, as the controller's passes do
    for (std::size_t l = 0; l < velocities.size(); ++l) {
      for (const int dir : {1, -1}) {
        const double v = dir * velocities[l];
        const int index = static_cast<int>(plan.size());
        plan.push_back({.velocity = v});
        double e = 0.0;
        const double innovation = torque_noise * std::sqrt(1.0 - rho * rho);
        for (long k = 0; k < samples_per_segment; ++k, t += kT) {
          e = rho * e + innovation * unit(rng);
          q += v * kT;  // passes through a 0.24 m window, wrapped
          if (q > 0.12) q -= 0.24;
          if (q < -0.12) q += 0.24;
          record.push_back({.time = t, .position = q + sigma * unit(rng), .torque = friction(v, q) + e,
                            .force = force(index), .reference_velocity = v,
                            .segment = static_cast<std::int16_t>(index), .settled = true});
        }
        t += 0.5;  // the reversal, not recorded as settled
      }
    }
    CalibrationFitInput in{.samples = record, .plan = plan, .period_s = kT, .quantization_step = quantization,
                           .velocity_quantization_step = velocity_quantization};
    return analyse_calibration(in);
  }
};

TEST(CalibrationFit, QuantilesMatchTheTables) {
  EXPECT_NEAR(normal_quantile(0.95), 1.644854, 1e-6);
  EXPECT_NEAR(normal_quantile(0.05), -1.644854, 1e-6);
  EXPECT_NEAR(student_t_quantile(0.95, 1), 6.3138, 1e-3);
  EXPECT_NEAR(student_t_quantile(0.95, 2), 2.9200, 1e-3);
  EXPECT_NEAR(student_t_quantile(0.95, 5), 2.0150, 5e-3);
  EXPECT_NEAR(student_t_quantile(0.95, 9), 1.8331, 2e-3);
  EXPECT_NEAR(student_t_quantile(0.95, 30), 1.6973, 1e-3);
  EXPECT_NEAR(chi_square_quantile(0.05, 10), 3.9403, 0.02);
  EXPECT_NEAR(chi_square_quantile(0.05, 1000), 927.59, 0.2);
  EXPECT_NEAR(chi_square_quantile(0.99, 40), 63.691, 0.1);
}

TEST(CalibrationFit, RecoversTheTruthWithBoundsBelowIt) {
  Synthetic s;
  const auto r = s.analyse(1);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_NEAR(r.fit.coulomb_positive.estimate, 0.1, 0.003);
  EXPECT_NEAR(r.fit.coulomb_negative.estimate, 0.1, 0.003);
  EXPECT_NEAR(r.fit.viscous.estimate, 2.0, 0.03);
  EXPECT_LT(r.fit.coulomb_positive.bound, r.fit.coulomb_positive.estimate);
  EXPECT_NEAR(r.noise.sigma.estimate, 5e-4, 2e-5);
  EXPECT_GT(r.noise.sigma.bound, r.noise.sigma.estimate);
  EXPECT_LT(r.noise.sigma.bound, 1.03 * r.noise.sigma.estimate);
  EXPECT_FALSE(r.fit.asymmetric);
  EXPECT_EQ(r.written.coulomb, std::min(r.fit.coulomb_positive.bound, r.fit.coulomb_negative.bound));
  EXPECT_EQ(r.written.noise_sigma, r.noise.sigma.bound);
  EXPECT_FALSE(r.ripple.significant);
}

// Correlated torque noise: batch means give an honest standard error (a naive sigma/sqrt(n) is
// ~6x too small at rho = 0.95), so the bounds cover the truth at about their confidence.
TEST(CalibrationFit, BatchMeansKeepTheBoundsHonestUnderCorrelatedNoise) {
  Synthetic s;
  int coulomb_below = 0, viscous_below = 0, sigma_above = 0;
  const int trials = 100;
  double se_ratio = 0.0;
  for (int i = 0; i < trials; ++i) {
    const auto r = s.analyse(100 + i);
    ASSERT_TRUE(r.ok);
    coulomb_below += r.fit.coulomb_positive.bound <= 0.1 && r.fit.coulomb_negative.bound <= 0.1;
    viscous_below += r.fit.viscous.bound <= 2.0;
    sigma_above += r.noise.sigma.bound >= 5e-4;
    // The true standard error of a segment mean of AR(1) noise.
    const double n = static_cast<double>(s.samples_per_segment);
    const double truth = s.torque_noise * std::sqrt((1 + s.rho) / (1 - s.rho) / n);
    se_ratio += r.segments[5].standard_error / truth / trials;
  }
  std::printf("[synthetic, rho 0.95, %d trials] both Coulomb bounds <= truth %d, viscous %d, sigma bound >= truth %d; "
              "batch-means SE / true SE %.2f\n", trials, coulomb_below, viscous_below, sigma_above, se_ratio);
  EXPECT_GE(coulomb_below, 85);  // two 95 % bounds at once: ~90 %
  EXPECT_GE(viscous_below, 90);
  EXPECT_GE(sigma_above, 90);
  EXPECT_NEAR(se_ratio, 1.0, 0.25);
}

TEST(CalibrationFit, ContactSegmentsAreExcludedAndReported) {
  Synthetic s;
  s.force = [](int segment) { return segment == 7 ? 0.5 : 0.0; };
  // In contact the torque also carries the wall's force; it must not reach the fit.
  s.friction = [](double v, double q) { return (v > 0 ? 0.1 : -0.1) + 2.0 * v + (std::abs(v - -0.07) < 1e-9 ? 0.5 + 0 * q : 0.0); };
  const auto r = s.analyse(2);
  ASSERT_TRUE(r.ok);
  EXPECT_TRUE(r.segments[7].contact);
  EXPECT_FALSE(r.segments[7].in_fit);
  EXPECT_TRUE(has_note(r, "segment 8 (-0.07 per s): excluded, the force sensor read contact"));
  EXPECT_NEAR(r.fit.coulomb_negative.estimate, 0.1, 0.003);
}

TEST(CalibrationFit, StribeckSegmentsLieAboveAndTheWrittenValueBelowTheSlidingFriction) {
  Synthetic s;
  s.friction = [](double v, double) {
    const double f = 0.1 + 0.05 * std::exp(-std::abs(v) / 0.01);
    return (v > 0 ? f : -f) + 2.0 * v;
  };
  const auto r = s.analyse(3);
  ASSERT_TRUE(r.ok);
  EXPECT_TRUE(r.segments[0].stribeck);
  EXPECT_TRUE(r.segments[1].stribeck);
  EXPECT_GT(r.fit.breakaway_positive, 0.12);
  EXPECT_LE(r.written.coulomb, 0.1);
  EXPECT_TRUE(has_note(r, "Stribeck region"));
}

TEST(CalibrationFit, AnOffsetIsNamedAsTheAmbiguityAndTheWrittenValueIsTheSmallerSide) {
  Synthetic s;
  s.friction = [](double v, double) { return (v > 0 ? 0.1 : -0.1) + 2.0 * v - 0.05; };  // a 0.05 N push along +
  const auto r = s.analyse(4);
  ASSERT_TRUE(r.ok);
  EXPECT_NEAR(r.fit.coulomb_positive.estimate, 0.05, 0.003);
  EXPECT_NEAR(r.fit.coulomb_negative.estimate, 0.15, 0.003);
  EXPECT_TRUE(r.fit.asymmetric);
  EXPECT_TRUE(has_note(r, "constant offset force"));
  EXPECT_LE(r.written.coulomb, 0.05);
}

TEST(CalibrationFit, RippleIsSeenAndTakenOffTheWrittenValue) {
  Synthetic s;
  s.torque_noise = 0.01;
  s.friction = [](double v, double q) {
    const double f = 0.1 + 0.02 * std::sin(2.0 * M_PI * q / 0.02);
    return (v > 0 ? f : -f) + 2.0 * v;
  };
  const auto r = s.analyse(5);
  ASSERT_TRUE(r.ok);
  std::printf("[synthetic ripple 0.02 N] amplitude %.4f significant %d written %.4f\n", r.ripple.amplitude,
              r.ripple.significant, r.written.coulomb);
  EXPECT_TRUE(r.ripple.significant);
  EXPECT_NEAR(r.ripple.amplitude, 0.02, 0.004);
  EXPECT_LE(r.written.coulomb, 0.08 + 0.002);
}

TEST(CalibrationFit, NoiseBelowOneCountIsQuantizationDominated) {
  Synthetic s;
  s.sigma = 1e-6;
  s.quantization = 1e-4;
  const auto r = s.analyse(6);
  ASSERT_TRUE(r.ok);
  EXPECT_TRUE(r.noise.quantization_dominated);
  EXPECT_GE(r.noise.sigma.bound, 0.5e-4);
  EXPECT_TRUE(has_note(r, "quantization-dominated"));
}

// A drive's own velocity at standstill: the RMS of its error, with an upper bound that lies above
// the truth in about 95 % of calibrations (one-sided 95 %); a bias counts in it; below one 0x606C
// unit it is quantization-dominated and nothing is offered. Without it (NaN) nothing is reported.
TEST(CalibrationFit, TheDrivesVelocityNoiseIsBoundedFromAbove) {
  Synthetic s;
  s.velocities = {0.1};  // the fit is not looked at: the standstill is analysed first
  s.drive_velocity_sigma = 2e-3;
  int above = 0;
  const int seeds = 200;
  for (int seed = 0; seed < seeds; ++seed) {
    const auto r = s.analyse(100 + static_cast<std::uint64_t>(seed));
    ASSERT_EQ(r.noise.drive_velocity_samples, 10000);
    EXPECT_NEAR(r.noise.drive_velocity_sigma.estimate, 2e-3, 1e-4);
    EXPECT_GE(r.noise.drive_velocity_sigma.bound, r.noise.drive_velocity_sigma.estimate);
    above += r.noise.drive_velocity_sigma.bound >= 2e-3 ? 1 : 0;
  }
  std::printf("drive velocity sigma bound above the truth in %d of %d calibrations\n", above, seeds);
  EXPECT_GE(above, 180);  // 95 % expected: 190; 180 is 2.3 standard deviations below
  EXPECT_LT(above, seeds);  // a bound that is always above is not a 95 % one

  s.drive_velocity_sigma = 1e-7;
  s.velocity_quantization = 1e-4;
  const auto quantized = s.analyse(7);
  EXPECT_TRUE(quantized.noise.drive_velocity_quantization_dominated);
  EXPECT_GE(quantized.noise.drive_velocity_sigma.bound, 0.5e-4);
  EXPECT_TRUE(has_note(quantized, "no velocity_noise_sigma is offered"));

  // A bias (the drive's velocity offset at rest) counts as error: RMS sqrt(sigma² + bias²).
  s.drive_velocity_sigma = 2e-3;
  s.velocity_quantization = 0.0;
  s.drive_velocity_bias = 3e-3;
  const auto biased = s.analyse(9);
  EXPECT_NEAR(biased.noise.drive_velocity_sigma.estimate, std::hypot(2e-3, 3e-3), 1e-4);
  EXPECT_GE(biased.noise.drive_velocity_sigma.bound, std::hypot(2e-3, 3e-3));
  EXPECT_FALSE(biased.noise.drive_velocity_quantization_dominated);
  s.drive_velocity_bias = 0.0;

  s.drive_velocity_sigma = -1.0;
  const auto none = s.analyse(8);
  EXPECT_EQ(none.noise.drive_velocity_samples, 0);
  EXPECT_FALSE(has_note(none, "drive velocity"));
}

TEST(CalibrationFit, TooFewSegmentsIsAFailureNotAFit) {
  Synthetic s;
  s.velocities = {0.1};
  const auto r = s.analyse(7);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("too few usable segments"), std::string::npos);
}

}  // namespace
}  // namespace teleop::control
