// Transparency layer (eq. 26), velocity estimation, and the bilateral controller as a whole.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "allocation_counter.hpp"
#include "teleop/control/bilateral_controller.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

JointVector vec(std::initializer_list<double> values) {
  JointVector v(static_cast<int>(values.size()));
  int i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

TEST(TransparencyLayer, PositionForceControllerOfEquation26) {
  auto gains = TransparencyGains::uniform(2, 100.0, 10.0);
  gains.slave_stiffness[1] = 50.0;
  TransparencyLayer layer(2, gains);
  const auto& r = layer.step(vec({0.2, -0.1}), vec({0.15, 0.0}), vec({0.3, -0.2}), vec({1.5, -0.25}));
  EXPECT_NEAR(r.slave[0], 100.0 * 0.05 - 10.0 * 0.3, 1e-12);  // k_ps (q_m - q_s) - k_ds q_s'
  EXPECT_NEAR(r.slave[1], 50.0 * -0.1 - 10.0 * -0.2, 1e-12);
  EXPECT_DOUBLE_EQ(r.master[0], 1.5);  // tau_TLm = tau_e
  EXPECT_DOUBLE_EQ(r.master[1], -0.25);
}

// Motion scaling happens in one place: the slave's target is position_scale times the master's
// position, and the PD tracks whatever reference it is given (the target, or the station's path).
TEST(TransparencyLayer, TheSlavesTargetIsTheScaledMasterPosition) {
  auto gains = TransparencyGains::uniform(2, 100.0, 10.0);
  gains.position_scale = vec({0.5, 2.0});
  TransparencyLayer layer(2, gains);
  const JointVector target = layer.slave_target(vec({0.2, -0.1}));
  EXPECT_DOUBLE_EQ(target[0], 0.1);
  EXPECT_DOUBLE_EQ(target[1], -0.2);
  const auto& r = layer.step(target, vec({0.0, 0.0}), vec({0.0, 0.0}), vec({0.0, 0.0}));
  EXPECT_NEAR(r.slave[0], 100.0 * 0.1, 1e-12);
  EXPECT_NEAR(r.slave[1], 100.0 * -0.2, 1e-12);
}

TEST(TransparencyLayer, RefusesGainsOfTheWrongSizeOrSign) {
  auto gains = TransparencyGains::uniform(2, 100.0, 10.0);
  EXPECT_THROW(TransparencyLayer(3, gains), ParameterError);
  gains.slave_damping[1] = -1.0;
  try {
    TransparencyLayer(2, gains);
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_STREQ(e.what(), "transparency.slave_damping[1] = -1: expected a finite number >= 0");
  }
}

TEST(VelocityEstimator, ConvergesToTheSlopeOfARamp) {
  VelocityEstimator v(1, 1e-3, 20.0);
  MotionTracker m(1);
  for (int k = 0; k < 2000; ++k) (void)v.update(m.update(vec({0.3 * k * 1e-3})));
  EXPECT_NEAR(v.velocity()[0], 0.3, 1e-9);
}

TEST(VelocityEstimator, FirstOrderStepResponse) {
  const double T = 1e-3, fc = 10.0;
  VelocityEstimator v(1, T, fc);
  MotionTracker m(1);
  (void)v.update(m.update(vec({0.0})));
  (void)v.update(m.update(vec({1e-3})));  // one sample of 1 m/s
  EXPECT_NEAR(v.velocity()[0], 1.0 - std::exp(-2.0 * M_PI * fc * T), 1e-12);
}

TEST(VelocityEstimator, RefusesCutoffAtOrAboveNyquist) {
  EXPECT_THROW(VelocityEstimator(1, 1e-3, 500.0), ParameterError);
  EXPECT_THROW(VelocityEstimator(1, 1e-3, 0.0), ParameterError);
}

// The slow path, as configured by default: 20 Hz fast, 2 x 2 Hz slow, Table I's encoder noise.
constexpr double kT = 1e-3, kFastHz = 20.0, kSlowHz = 2.0, kSigma = 5e-4;
std::array<double, kMaxJoints> table1_sigma() {
  std::array<double, kMaxJoints> s{};
  s.fill(kSigma);
  return s;
}

struct NoiseFigures {
  double estimate_sd;  // of the estimate at standstill
  double change_sd;    // of its change per period: what the PD and the damper make torque jitter of
  double reported_sd;  // the root mean square of what the estimator reported as its noise sigma
  double slow_only_sd; // of the estimate over the periods it reported as all slow path
  double beyond_3;     // fractions of the periods with the estimate beyond 3 and 5 reported sigma
  double beyond_5;
};

NoiseFigures standstill_noise(VelocityEstimator& v, double slow_sigma, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, kSigma);
  MotionTracker m(1);
  double sum_sq = 0.0, change_sq = 0.0, reported_sq = 0.0, slow_sq = 0.0, last = 0.0;
  long slow_n = 0, beyond_3 = 0, beyond_5 = 0;
  const int settle = 5000, n = 200000;
  for (int k = 0; k < settle + n; ++k) {
    const double e = v.update(m.update(vec({noise(rng)})))[0];
    if (k >= settle) {
      sum_sq += e * e;
      change_sq += (e - last) * (e - last);
      reported_sq += v.noise_sigma(0) * v.noise_sigma(0);
      beyond_3 += std::abs(e) > 3.0 * v.noise_sigma(0);
      beyond_5 += std::abs(e) > 5.0 * v.noise_sigma(0);
      if (v.noise_sigma(0) == slow_sigma) {
        slow_sq += e * e;
        ++slow_n;
      }
    }
    last = e;
  }
  return {std::sqrt(sum_sq / n), std::sqrt(change_sq / n), std::sqrt(reported_sq / n),
          slow_n > 0 ? std::sqrt(slow_sq / static_cast<double>(slow_n)) : 0.0,
          static_cast<double>(beyond_3) / n, static_cast<double>(beyond_5) / n};
}

TEST(VelocityEstimator, TheSlowPathsNoiseIsWhatItReportsAndFarBelowTheFastPaths) {
  const double fast_sigma = VelocityEstimator::noise_sigma(kSigma, kT, kFastHz, 1);
  const double slow_sigma = VelocityEstimator::noise_sigma(kSigma, kT, kSlowHz, 2);
  VelocityEstimator fast(1, kT, kFastHz, 0.0, table1_sigma());
  VelocityEstimator blended(1, kT, kFastHz, kSlowHz, table1_sigma());
  const NoiseFigures f = standstill_noise(fast, -1.0, 7);
  const NoiseFigures b = standstill_noise(blended, slow_sigma, 7);
  // Each path's sigma as the formulas give it, from white position noise over 200 000 periods.
  EXPECT_NEAR(f.estimate_sd, fast_sigma, 0.05 * fast_sigma);
  EXPECT_NEAR(b.slow_only_sd, slow_sigma, 0.1 * slow_sigma);
  // What the blend reports bounds its error as a Gaussian's sigma would: a noise spike of the
  // fast path past 4 sigma blends some of it in, and the bound with it (its RMS is not the sigma
  // of such a spike, but the bound's 5-sigma event stays as rare).
  EXPECT_LT(b.beyond_3, 2 * 0.0027);
  EXPECT_LT(b.beyond_5, 1e-5);
  EXPECT_GT(b.reported_sd, slow_sigma);
  EXPECT_LT(b.estimate_sd, f.estimate_sd / 10.0);
  // The jitter per period is what drains a tank through the books (docs/design.md "Velocity").
  EXPECT_LT(b.change_sd, f.change_sd / 100.0);
}

TEST(VelocityEstimator, FollowsQuickMotionWithTheFastPathsLag) {
  VelocityEstimator blended(1, kT, kFastHz, kSlowHz, table1_sigma());
  MotionTracker m(1);
  for (int k = 0; k < 3000; ++k) (void)blended.update(m.update(vec({1.0 * k * kT})));  // 1 m/s, 16 sigma_f
  EXPECT_NEAR(blended.velocity()[0], 1.0, 1e-6);
  EXPECT_DOUBLE_EQ(blended.lag_s(0), VelocityEstimator::lag_s(kT, kFastHz, 1));
  EXPECT_DOUBLE_EQ(blended.noise_sigma(0), VelocityEstimator::noise_sigma(kSigma, kT, kFastHz, 1));
}

// The claim the energy balance relies on: behind an acceleration of at most a, the estimate is
// off by at most a x lag_s() as it reports it, also while it moves between the paths.
TEST(VelocityEstimator, ItsErrorBehindABoundedAccelerationStaysWithinTheReportedLag) {
  VelocityEstimator blended(1, kT, kFastHz, kSlowHz, table1_sigma());
  MotionTracker m(1);
  const double amplitude = 0.1, omega = 2.0;  // peak 0.2 m/s: through both paths every half cycle
  const double a_max = amplitude * omega * omega;
  auto position = [&](double t) { return amplitude * std::sin(omega * t); };
  double worst_ratio = 0.0;
  int slow_samples = 0, fast_samples = 0, blended_samples = 0;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * kT;
    const double estimate = blended.update(m.update(vec({position(t)})))[0];
    if (k < 2000) continue;  // the start from rest is a step, not a bounded acceleration
    const double mean_velocity = (position(t) - position(t - kT)) / kT;  // what a difference measures
    worst_ratio = std::max(worst_ratio, std::abs(estimate - mean_velocity) / (a_max * blended.lag_s(0)));
    const double lag = blended.lag_s(0);
    slow_samples += lag == VelocityEstimator::lag_s(kT, kSlowHz, 2);
    fast_samples += lag == VelocityEstimator::lag_s(kT, kFastHz, 1);
    blended_samples += lag != VelocityEstimator::lag_s(kT, kSlowHz, 2) && lag != VelocityEstimator::lag_s(kT, kFastHz, 1);
  }
  EXPECT_LE(worst_ratio, 1.0);
  EXPECT_GT(worst_ratio, 0.05);  // the bound is not vacuous
  EXPECT_GT(slow_samples, 0);
  EXPECT_GT(fast_samples, 0);
  EXPECT_GT(blended_samples, 0);
}

TEST(VelocityEstimator, RefusesASlowCutoffAtOrAboveNyquist) {
  EXPECT_THROW(VelocityEstimator(1, 1e-3, 20.0, 500.0), ParameterError);
  EXPECT_THROW(VelocityEstimator(1, 1e-3, 20.0, -1.0), ParameterError);
}

Measurements at_rest(int joints) {
  Measurements m;
  m.master_position = JointVector::Zero(joints);
  m.slave_position = JointVector::Zero(joints);
  m.interaction_force = JointVector::Zero(joints);
  return m;
}

TEST(BilateralController, NonFiniteInputZeroesTheTorquesAndBooksNothing) {
  auto p = ControllerParameters::paper_table1();
  p.tank.initial_energy = 1.0;
  BilateralController c(p);
  Measurements m = at_rest(1);
  m.master_position[0] = 0.1;  // PD pulls the slave: non-zero torque
  ASSERT_EQ(c.step(m), StepStatus::ok);
  ASSERT_NE(c.output().slave_torque[0], 0.0);
  m.slave_position[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(c.step(m), StepStatus::non_finite_input);
  EXPECT_EQ(c.output().slave_torque[0], 0.0);
  EXPECT_EQ(c.output().master_torque[0], 0.0);
  EXPECT_TRUE(std::isfinite(c.energy().tank));
}

// A held slave sample, then the catch-up: the friction estimate is that of one displacement over
// two periods, not of 0 and then 2 dq in one period.
TEST(BilateralController, HeldSlaveSampleDoesNotInflateTheFrictionEstimate) {
  auto p = ControllerParameters::paper_table1();
  p.estimator.kind = EstimatorKind::exact;
  p.slave_friction[0] = FrictionModel{.coulomb = 0.0, .viscous = 2.0, .quantization_step = 0.0, .noise_sigma = 0.0};
  BilateralController c(p);
  Measurements m = at_rest(1);
  ASSERT_EQ(c.step(m), StepStatus::ok);
  m.slave.held[0] = true;  // position held at 0
  ASSERT_EQ(c.step(m), StepStatus::ok);
  m.slave.held[0] = false;
  m.slave_position[0] = 0.002;  // 1 m/s over the two periods
  ASSERT_EQ(c.step(m), StepStatus::ok);
  EXPECT_NEAR(c.friction_estimator(0).compensated().viscous, 2.0 * 0.002 * 0.002 / 2e-3, 1e-15);
}

// Table I on two identical joints.
ControllerParameters table1_two_joints() {
  auto p = ControllerParameters::paper_table1();
  p.joints = 2;
  p.gains = TransparencyGains::uniform(2, 100.0, 10.0);
  p.slave_friction[1] = p.slave_friction[0];
  p.master_encoder[1] = p.master_encoder[0];
  return p;
}

// A held sample then the catch-up: the velocity is that of the displacement over both periods
// (the filter's two-period step), never the spike of 2 dq in one period; a joint that is not held
// is differentiated as usual in the same steps.
TEST(BilateralController, HeldSampleKeepsTheVelocityEstimateAndTheCatchUpSpansBothPeriods) {
  auto p = table1_two_joints();
  p.velocity_slow_cutoff_hz = 0.0;  // the fast path alone, whose steps are easy to write down
  BilateralController c(p);
  Measurements m = at_rest(2);
  ASSERT_EQ(c.step(m), StepStatus::ok);
  m.slave.held[0] = true;  // joint 0 held at 0; joint 1 moves at 1 m/s
  m.slave_position[1] = 0.001;
  ASSERT_EQ(c.step(m), StepStatus::ok);
  EXPECT_EQ(c.output().slave_velocity[0], 0.0);
  const double s = 1.0 - std::exp(-2.0 * std::numbers::pi * p.velocity_cutoff_hz * p.period_s);
  EXPECT_NEAR(c.output().slave_velocity[1], s * 1.0, 1e-12);
  m.slave.held[0] = false;
  m.slave_position[0] = 0.002;  // 1 m/s over the two periods
  m.slave_position[1] = 0.002;
  ASSERT_EQ(c.step(m), StepStatus::ok);
  const double two_periods = 1.0 - (1.0 - s) * (1.0 - s);
  EXPECT_NEAR(c.output().slave_velocity[0], two_periods * 1.0, 1e-12);
  EXPECT_NEAR(c.output().slave_velocity[1], s * 1.0 + s * (1.0 - s * 1.0), 1e-12);
}

// use_drive_velocity is per joint: one joint of a side may report its velocity, the other not.
TEST(BilateralController, DriveVelocityIsChosenPerJoint) {
  const auto p = table1_two_joints();
  BilateralController c(p);
  Measurements m = at_rest(2);
  m.slave.drive_velocity[1] = true;
  m.slave_velocity = vec({9.0, 0.7});  // joint 0's is not read
  m.slave_velocity[0] = std::numeric_limits<double>::quiet_NaN();
  ASSERT_EQ(c.step(m), StepStatus::ok);
  EXPECT_EQ(c.output().slave_velocity[0], 0.0);  // differentiated: first sample
  EXPECT_EQ(c.output().slave_velocity[1], 0.7);
  m.slave_velocity[1] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(c.step(m), StepStatus::non_finite_input);
}

TEST(BilateralController, UsesDriveVelocityWhenReported) {
  auto p = ControllerParameters::paper_table1();
  BilateralController c(p);
  Measurements m = at_rest(1);
  m.slave.drive_velocity[0] = true;
  m.slave_velocity = vec({0.7});
  m.master_velocity = vec({0.0});
  ASSERT_EQ(c.step(m), StepStatus::ok);
  EXPECT_EQ(c.output().slave_velocity[0], 0.7);
  EXPECT_EQ(c.output().master_velocity[0], 0.0);  // differentiated: first sample
}

// The limiter predicts a slave joint on its drive's velocity from that velocity: its error bound
// is at least what the declared noise and lag allow (5 sigma + max_acceleration x lag), never
// less than the estimate's; undeclared, the estimate's.
TEST(BilateralController, ADeclaredDriveVelocityErrorNeverNarrowsTheLimitersBound) {
  auto p = ControllerParameters::paper_table1();
  p.stall.max_acceleration = 50.0;
  const auto undeclared = BilateralController::measurement_errors(p);
  const double estimate = undeclared.slave_velocity[0];
  ASSERT_GT(estimate, 0.0);
  p.slave_drive_velocity[0] = {.declared = true, .noise_sigma = 1e-9, .lag_s = 0.0};
  EXPECT_EQ(BilateralController::measurement_errors(p).slave_velocity[0], estimate);
  p.slave_drive_velocity[0] = {.declared = true, .noise_sigma = 0.2, .lag_s = 0.004};
  const double declared = 5.0 * 0.2 + 50.0 * 0.004;
  ASSERT_GT(declared, estimate);
  EXPECT_DOUBLE_EQ(BilateralController::measurement_errors(p).slave_velocity[0], declared);
  EXPECT_EQ(BilateralController::measurement_errors(p).master_velocity[0], undeclared.master_velocity[0]);
}

TEST(BilateralController, RetuneValidatesBeforeChangingAnything) {
  auto p = ControllerParameters::paper_table1();
  BilateralController c(p);
  auto bad = p;
  bad.slave_friction[0].coulomb = 0.5;
  bad.tank.damper_gain = -1.0;
  EXPECT_THROW(c.retune(bad), ParameterError);
  EXPECT_EQ(c.friction_estimator(0).model().coulomb, 0.1);
  auto good = p;
  good.slave_friction[0].coulomb = 0.3;
  good.gains.slave_stiffness[0] = 80.0;
  c.retune(good);
  EXPECT_EQ(c.friction_estimator(0).model().coulomb, 0.3);
  auto structural = p;
  structural.estimator.window = 10;
  EXPECT_THROW(c.retune(structural), ParameterError);
}

// What needs a new controller is one list, named by configuration keys; a retune names what it refuses.
TEST(BilateralController, RetuneNamesEveryFixedParameterItRefuses) {
  const auto p = ControllerParameters::paper_table1();
  auto next = p;
  next.velocity_slow_cutoff_hz = 3.0;
  next.estimator.confidence = 0.99;
  next.master_encoder[0].noise_sigma = 1e-3;
  EXPECT_EQ(fixed_parameter_changes(p, next),
            (std::vector<std::string>{"velocity.slow_cutoff_hz", "passivity.estimator.confidence",
                                      "passivity.master_encoder"}));
  BilateralController c(p);
  try {
    c.retune(next);
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_STREQ(e.what(), "retune: velocity.slow_cutoff_hz, passivity.estimator.confidence, "
                           "passivity.master_encoder cannot change while running");
  }
  EXPECT_TRUE(fixed_parameter_changes(p, p).empty());
}

// The partition is stated once (with_tunables_of): a field that no name in the list covers is
// fixed, not silently tunable. master_encoder_from_slave is such a field; so is any added later.
TEST(BilateralController, AFieldOutsideTheTunablesIsFixedEvenWhenNoNameCoversIt) {
  const auto p = ControllerParameters::paper_table1();
  auto next = p;
  next.master_encoder_from_slave = !p.master_encoder_from_slave;
  EXPECT_EQ(fixed_parameter_changes(p, next), (std::vector<std::string>{"a parameter that needs a restart"}));
  BilateralController c(p);
  EXPECT_THROW(c.retune(next), ParameterError);
  // What is tunable passes, all of it at once.
  auto tuned = p;
  tuned.gains.slave_stiffness[0] = 80.0;
  tuned.tank.damper_gain = 2.0 * p.tank.damper_gain + 1.0;
  tuned.slave_friction[0].viscous = 1.5;
  EXPECT_TRUE(fixed_parameter_changes(p, tuned).empty());
  EXPECT_EQ(with_tunables_of(p, tuned), tuned);
  // The tank's initial energy is not: the level is running state.
  auto refilled = p;
  refilled.tank.initial_energy = p.tank.initial_energy + 1.0;
  EXPECT_EQ(fixed_parameter_changes(p, refilled), (std::vector<std::string>{"passivity.tank.initial_energy"}));
}

// The slave's encoder noise is tunable: after a retune the energy balance and the velocity
// estimate's reported noise use the new sigma, so a noisier encoder makes the bound lower at once.
TEST(BilateralController, RetunedEncoderNoiseReachesTheBalanceBound) {
  const auto p = ControllerParameters::paper_table1();
  auto noisier = p;
  noisier.slave_friction[0].noise_sigma = 4.0 * p.slave_friction[0].noise_sigma;
  BilateralController plain(p), retuned(p);
  retuned.retune(noisier);
  Measurements m = at_rest(1);
  for (int k = 0; k < 3000; ++k) {  // the slave driven at 0.1 m/s against its friction
    m.slave_position[0] = 1e-4 * k;
    m.master_position[0] = 1e-4 * k + 0.01;
    ASSERT_EQ(plain.step(m), StepStatus::ok);
    ASSERT_EQ(retuned.step(m), StepStatus::ok);
  }
  EXPECT_LT(retuned.energy_balance(0).bound(), plain.energy_balance(0).bound() - 1e-4);
}

TEST(BilateralController, RefusesBadParametersNamingThem) {
  auto p = ControllerParameters::paper_table1();
  p.joints = 2;
  p.gains = TransparencyGains::uniform(2, 100.0, 10.0);
  p.slave_friction[1].noise_sigma = -1.0;
  try {
    BilateralController c(p);
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_STREQ(e.what(), "slave joint 1: noise.sigma = -1: expected a finite number >= 0");
  }
  p = ControllerParameters::paper_table1();
  p.joints = kMaxJoints + 1;
  EXPECT_THROW(BilateralController{p}, ParameterError);
}

// The real-time claim: after construction, step() never allocates, for any estimator and N.
TEST(BilateralController, StepMakesNoHeapAllocation) {
  for (int joints : {1, 7}) {
    for (auto kind : {EstimatorKind::none, EstimatorKind::paper, EstimatorKind::exact, EstimatorKind::windowed}) {
      auto p = ControllerParameters::paper_table1();
      p.joints = joints;
      p.gains = TransparencyGains::uniform(joints, 100.0, 10.0);
      for (int i = 1; i < joints; ++i) p.slave_friction[static_cast<std::size_t>(i)] = p.slave_friction[0];
      p.estimator.kind = kind;
      auto controller = std::make_unique<BilateralController>(p);
      Measurements m = at_rest(joints);
      testing::AllocationScope scope;
      for (int k = 0; k < 2000; ++k) {
        m.master_position.setConstant(0.25 * std::sin(k * 1e-3));
        m.slave_position.setConstant(0.2 * std::sin(k * 1e-3 - 0.1));
        m.interaction_force.setConstant(k % 100 == 0 ? 0.5 : 0.0);
        (void)controller->step(m);
      }
      EXPECT_EQ(scope.count(), 0u) << "joints " << joints << " estimator " << to_string(kind);
    }
  }
  // The counter itself works: it sees an allocation. A direct call of operator new (unlike a
  // new-expression such as make_unique's) is one the compiler may not leave out.
  testing::AllocationScope scope;
  void* block = ::operator new(64);
  ::operator delete(block);
  EXPECT_EQ(scope.count(), 1u);
}

}  // namespace
}  // namespace teleop::control
