// Transparency layer (eq. 26), velocity estimation, and the bilateral controller as a whole.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>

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
  for (int k = 0; k < 2000; ++k) (void)v.update(vec({0.3 * k * 1e-3}));
  EXPECT_NEAR(v.velocity()[0], 0.3, 1e-9);
}

TEST(VelocityEstimator, FirstOrderStepResponse) {
  const double T = 1e-3, fc = 10.0;
  VelocityEstimator v(1, T, fc);
  (void)v.update(vec({0.0}));
  (void)v.update(vec({1e-3}));  // one sample of 1 m/s
  EXPECT_NEAR(v.velocity()[0], 1.0 - std::exp(-2.0 * M_PI * fc * T), 1e-12);
}

TEST(VelocityEstimator, RefusesCutoffAtOrAboveNyquist) {
  EXPECT_THROW(VelocityEstimator(1, 1e-3, 500.0), ParameterError);
  EXPECT_THROW(VelocityEstimator(1, 1e-3, 0.0), ParameterError);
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
  const auto p = table1_two_joints();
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
