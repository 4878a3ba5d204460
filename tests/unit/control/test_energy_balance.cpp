// The energy balance bound on synthetic, exactly known motion (the closed loop against the plant's
// truth is in tests/unit/sim/test_experiments.cpp).
#include <gtest/gtest.h>

#include "teleop/control/energy_balance.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

constexpr double kT = 1e-3;

// A joint moved at constant velocity v by a torque that balances friction F (and, if set, a
// conservative force opposing the motion). Returns the bound after `seconds`.
double bound_after(const BalanceSettings& settings, double friction, double gravity, double seconds) {
  EnergyBalanceBound balance(settings, 0.0, 0.0, 25);
  const double v = 0.1;
  double last = 0.0;
  const long steps = static_cast<long>(seconds / kT);
  for (long k = 0; k <= steps; ++k) {
    last = balance.update({.position = v * kT * static_cast<double>(k), .velocity = v, .velocity_sigma = 0.0, .velocity_lag_s = 0.0,
                           .applied_torque = friction + gravity, .force = 0.0});
  }
  return last;
}

TEST(EnergyBalance, ExactMeasurementsBoundTheFrictionWorkLessTheKineticEnergy) {
  const BalanceSettings s{.mass = 0.5, .conservative_force = 0.0, .force_measured = false};
  const double friction = 0.2, seconds = 10.0;
  const double dissipated = friction * 0.1 * seconds;
  const double b = bound_after(s, friction, 0.0, seconds);
  EXPECT_LE(b, dissipated);
  // What is missing: the kinetic energy at the end, and the work before the first window filled
  // (2h+1 samples) and after its centre (h samples).
  EXPECT_GT(b, dissipated - 0.5 * 0.5 * 0.1 * 0.1 - friction * 0.1 * 80 * kT);
}

// A frictionless joint accelerated from rest by a constant torque: all the work the torque does
// is the joint's kinetic energy, nothing is dissipated, so the bound on friction stays <= 0 at
// every sample however much work has been done (here 0.2 N over 2 s: 0.16 J).
TEST(EnergyBalance, WorkThatBecameKineticEnergyIsNotDissipation) {
  const BalanceSettings s{.mass = 0.5, .conservative_force = 0.0, .force_measured = false};
  EnergyBalanceBound balance(s, 0.0, 0.0, 25);
  const double torque = 0.2, a = torque / s.mass;
  double work = 0.0;
  for (long k = 0; k <= 2000; ++k) {
    const double t = kT * static_cast<double>(k);
    const double bound = balance.update({.position = 0.5 * a * t * t, .velocity = a * t, .velocity_sigma = 0.0,
                                         .velocity_lag_s = 0.0, .applied_torque = torque, .force = 0.0});
    work = torque * 0.5 * a * t * t;
    ASSERT_LE(bound, 1e-12) << "at t = " << t << " s, after " << work << " J of work";
  }
  EXPECT_GT(work, 0.15);
}

// Lifting against gravity stores energy, which the balance must not count as dissipated: with the
// conservative force declared, the bound stays below the friction's work; without, it would not.
TEST(EnergyBalance, ADeclaredConservativeForceIsNotCountedAsDissipation) {
  const double friction = 0.2, gravity = 0.5, seconds = 5.0;
  const double dissipated = friction * 0.1 * seconds;
  const BalanceSettings undeclared{.mass = 0.5, .conservative_force = 0.0, .force_measured = false};
  const BalanceSettings declared{.mass = 0.5, .conservative_force = gravity, .force_measured = false};
  EXPECT_GT(bound_after(undeclared, friction, gravity, seconds), dissipated);
  EXPECT_LE(bound_after(declared, friction, gravity, seconds), dissipated);
}

// A joint lifted at 0.1 rad/s through 0.5 rad against a true gravity load -0.5 cos(q) N·m (the arm
// horizontal at q = 0), with the balance given a load model. Returns the bound after 5 s.
double lifted_bound(const LoadModel& model) {
  const LoadModel truth{.amplitude = -0.5, .phase = 1.5707963267948966};
  const double friction = 0.2, v = 0.1;
  EnergyBalanceBound balance({.mass = 0.5, .conservative_force = 0.0, .force_measured = false}, 0.0, 0.0, 25);
  balance.set_load_unchecked(model);
  double last = 0.0;
  for (long k = 0; k <= 5000; ++k) {
    const double q = v * kT * static_cast<double>(k);
    last = balance.update({.position = q, .velocity = v, .velocity_sigma = 0.0, .velocity_lag_s = 0.0,
                           .applied_torque = friction - truth.torque(q), .force = 0.0});
  }
  return last;
}

// With the load model the balance counts the lift's potential as stored: the bound stays below
// the friction's work (0.1 J) and, the model right, close to it, where a conservative_force of
// 0.5 would give up 0.25 J and certify nothing. A model 50 % wrong is safe only with its error
// bound: without it (the positive control) the bound passes what was dissipated.
TEST(EnergyBalance, ALoadModelsPotentialAndErrorBoundAreNotCountedAsDissipation) {
  const double dissipated = 0.2 * 0.1 * 5.0;
  const double right = lifted_bound({.amplitude = -0.5, .phase = 1.5707963267948966});
  EXPECT_LE(right, dissipated);
  EXPECT_GT(right, dissipated - 0.01);
  EXPECT_LE(lifted_bound({.amplitude = -0.25, .phase = 1.5707963267948966, .error_bound = 0.25}), dissipated);
  EXPECT_LE(lifted_bound({.amplitude = -0.75, .phase = 1.5707963267948966, .error_bound = 0.25}), dissipated);
  EXPECT_GT(lifted_bound({.amplitude = -0.25, .phase = 1.5707963267948966, .error_bound = 0.0}), dissipated);
  EXPECT_GT(lifted_bound({}), dissipated);  // no model: the lift counted as dissipation
}

// A stop keeps what was certified; the new segment starts from nothing (its kinetic energy
// reference is new).
TEST(EnergyBalance, RestartKeepsWhatWasCertified) {
  const BalanceSettings s{.mass = 0.5, .conservative_force = 0.0, .force_measured = false};
  EnergyBalanceBound balance(s, 0.0, 0.0, 2);
  for (int k = 0; k <= 1000; ++k) (void)balance.update({.position = 1e-4 * k, .velocity = 0.1, .velocity_sigma = 0.0, .velocity_lag_s = 0.0, .applied_torque = 0.2, .force = 0.0});
  const double before = balance.bound();
  EXPECT_GT(before, 0.0);
  balance.restart();
  EXPECT_DOUBLE_EQ(balance.bound(), before);
  (void)balance.update({.position = 5.0, .velocity = 0.0, .velocity_sigma = 0.0, .velocity_lag_s = 0.0, .applied_torque = 0.0, .force = 0.0});
  EXPECT_DOUBLE_EQ(balance.bound(), before);
}

TEST(EnergyBalance, RefusesBadSettings) {
  EXPECT_THROW(EnergyBalanceBound({.mass = -1.0}, 0.0, 0.0, 1), ParameterError);
  EXPECT_THROW(EnergyBalanceBound({.mass = 1.0, .conservative_force = -1.0}, 0.0, 0.0, 1), ParameterError);
  EXPECT_THROW(EnergyBalanceBound({.mass = 1.0}, 0.0, 0.0, EnergyBalanceBound::kMaxHalfWindow + 1),
               ParameterError);
}

}  // namespace
}  // namespace teleop::control
