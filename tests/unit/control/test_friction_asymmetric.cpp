// Per-direction Coulomb friction in the estimator (passivity.friction.coulomb_negative, issue 11):
// on an asymmetric plant the credit stays below what friction dissipated at every sample, while
// one symmetric value at the larger side's friction overclaims.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "teleop/control/friction_estimator.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

constexpr double kT = 1e-3;
constexpr double kPositive = 0.12, kNegative = 0.08, kViscous = 1.5;

struct Outcome {
  double max_excess = -1e9;  // credited - dissipated, J, at any sample
  double credited = 0.0;
  double dissipated = 0.0;
};

// q(t) = A sin(w t) + c t (a drift makes the two directions' distances differ), measured with
// the paper's quantizer and noise; the true dissipation from 20 substeps per period.
Outcome run(const FrictionModel& model, std::uint64_t seed, double amplitude = 0.25, double omega = 1.0,
            double creep = 0.01, double duration = 20.0) {
  FrictionEnergyEstimator e(model, EstimatorSettings{}, kT);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, model.noise_sigma);
  auto q = [&](double t) { return amplitude * std::sin(omega * t) + creep * t; };
  Outcome o;
  const long steps = std::lround(duration / kT);
  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * kT;
    if (k > 0) {
      for (int i = 0; i < 20; ++i) {
        const double a = t - kT + i * kT / 20.0, b = a + kT / 20.0;
        const double dq = q(b) - q(a);
        const double v = dq / (kT / 20.0);
        o.dissipated += (dq > 0 ? kPositive : kNegative) * std::abs(dq) + kViscous * v * v * kT / 20.0;
      }
    }
    const double measured = std::floor(q(t) / model.quantization_step) * model.quantization_step + noise(rng);
    (void)e.update(measured);
    o.max_excess = std::max(o.max_excess, e.credited().total() - o.dissipated);
  }
  o.credited = e.credited().total();
  return o;
}

FrictionModel asymmetric() {
  return FrictionModel{.coulomb = kPositive, .viscous = kViscous, .quantization_step = 9.58e-5, .noise_sigma = 5e-4,
                       .coulomb_negative = kNegative};
}

TEST(FrictionAsymmetric, SignOfTheDisplacementPicksTheCoefficient) {
  FrictionModel m = asymmetric();
  m.noise_sigma = 0.0;
  m.quantization_step = 0.0;
  FrictionEnergyEstimator e(m, EstimatorSettings{.kind = EstimatorKind::exact}, kT);
  (void)e.update(0.0);
  (void)e.update(0.002);
  EXPECT_DOUBLE_EQ(e.compensated().coulomb, kPositive * 0.002);
  (void)e.update(0.0);
  EXPECT_DOUBLE_EQ(e.compensated().coulomb, kPositive * 0.002 + kNegative * 0.002);
  // Unset, the negative side follows coulomb.
  m.coulomb_negative.reset();
  EXPECT_EQ(m.coulomb_for(-1.0), kPositive);
}

TEST(FrictionAsymmetric, ReclaimStaysBelowTheDissipationOnAnAsymmetricPlant) {
  double worst = -1e9, ratio_min = 1.0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const Outcome o = run(asymmetric(), seed);
    worst = std::max(worst, o.max_excess);
    ratio_min = std::min(ratio_min, o.credited / o.dissipated);
  }
  std::printf("[asymmetric plant +0.12/-0.08 N, 1.5 N·s/m, 10 seeds] max(credited - dissipated) %.3g J, "
              "min reclaim ratio %.3f\n", worst, ratio_min);
  EXPECT_LE(worst, 0.0);
  EXPECT_GT(ratio_min, 0.8);  // and it still reclaims most of it
}

TEST(FrictionAsymmetric, OneSymmetricValueAtTheLargerSideOverclaims) {
  // Without coulomb_negative the choice is the larger side's (overclaims on the other) or the
  // smaller's (safe, less reclaimed): the per-direction model gets more, safely.
  FrictionModel high = asymmetric();
  high.coulomb_negative.reset();
  FrictionModel low = high;
  low.coulomb = kNegative;
  const Outcome h = run(high, 3), l = run(low, 3), both = run(asymmetric(), 3);
  std::printf("[asymmetric plant] symmetric 0.12: excess %.3g J; symmetric 0.08: %.4f J of %.4f; per direction: "
              "%.4f J\n", h.max_excess, l.credited, l.dissipated, both.credited);
  EXPECT_GT(h.max_excess, 0.0);
  EXPECT_LE(l.max_excess, 0.0);
  EXPECT_GT(both.credited, l.credited);
}

TEST(FrictionAsymmetric, RefusesANegativeCoulombNegative) {
  FrictionModel m = asymmetric();
  m.coulomb_negative = -0.1;
  try {
    m.validate("slave joint 0");
    FAIL() << "accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("slave joint 0: friction.coulomb_negative"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace teleop::control
