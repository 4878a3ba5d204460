// The force sensor's tare (force_tare.hpp): the mean over the window, and each refusal by name.
#include <gtest/gtest.h>

#include "allocation_counter.hpp"
#include "teleop/control/force_tare.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

TareSettings settings(double max_offset = 0.5) {
  return TareSettings{.max_offset = max_offset, .window_samples = 10, .max_velocity = 0.01, .at_start = true};
}

JointVector one(double v) { return JointVector::Constant(1, v); }

TEST(ForceTare, SubtractsTheMeanOverTheWindow) {
  ForceTare tare(1, settings());
  tare.begin();
  for (int k = 0; k < 10; ++k) {
    EXPECT_TRUE(tare.measuring());
    tare.sample(one(k % 2 == 0 ? 0.29 : 0.31), one(0.001), true);
  }
  ASSERT_EQ(tare.result().outcome, TareOutcome::applied);
  EXPECT_FALSE(tare.measuring());
  EXPECT_NEAR(tare.offset()[0], 0.30, 1e-12);
  EXPECT_EQ(tare.result().sequence, 1U);
  JointVector out = one(0.0);
  tare.apply(one(1.3), out);
  EXPECT_NEAR(out[0], 1.0, 1e-12);
  tare.sample(one(5.0), one(0.0), true);  // no window: ignored
  EXPECT_NEAR(tare.offset()[0], 0.30, 1e-12);
}

TEST(ForceTare, MotionRefusesAndKeepsTheOffset) {
  ForceTare tare(1, settings());
  tare.begin();
  tare.sample(one(0.3), one(0.0), true);
  tare.sample(one(0.3), one(-0.02), true);
  ASSERT_EQ(tare.result().outcome, TareOutcome::refused_motion);
  EXPECT_EQ(tare.result().joint, 0);
  EXPECT_DOUBLE_EQ(tare.result().value, -0.02);
  EXPECT_EQ(tare.offset()[0], 0.0);
  EXPECT_NE(describe_tare(tare.result(), 1).find("the slave moved (joint 0"), std::string::npos);
}

TEST(ForceTare, AnOffsetBeyondTheBoundIsRefused) {
  ForceTare tare(1, settings(0.25));
  tare.begin();
  for (int k = 0; k < 10; ++k) tare.sample(one(0.3), one(0.0), true);
  ASSERT_EQ(tare.result().outcome, TareOutcome::refused_offset);
  EXPECT_NEAR(tare.result().value, 0.3, 1e-12);
  EXPECT_EQ(tare.result().limit, 0.25);
  EXPECT_EQ(tare.offset()[0], 0.0);
  EXPECT_NE(describe_tare(tare.result(), 1).find("beyond devices.force_sensor.max_tare"), std::string::npos);
}

TEST(ForceTare, AMissingSampleOrTaresOffRefuse) {
  ForceTare tare(1, settings());
  tare.begin();
  tare.sample(one(0.3), one(0.0), false);
  EXPECT_EQ(tare.result().outcome, TareOutcome::refused_sensor);
  ForceTare off(1, settings(0.0));
  off.begin();
  EXPECT_EQ(off.result().outcome, TareOutcome::refused_off);
  EXPECT_FALSE(off.measuring());
}

TEST(ForceTare, BadSettingsAreNamed) {
  TareSettings s = settings();
  s.max_velocity = 0.0;
  EXPECT_THROW(ForceTare(1, s), ParameterError);
}

TEST(ForceTare, AWindowAllocatesNothing) {
  ForceTare tare(2, TareSettings{.max_offset = 1.0, .window_samples = 100, .max_velocity = 0.01});
  const JointVector f = JointVector::Constant(2, 0.1), v = JointVector::Zero(2);
  JointVector out = JointVector::Zero(2);
  teleop::testing::AllocationScope scope;
  tare.begin();
  for (int k = 0; k < 100; ++k) {
    tare.sample(f, v, true);
    tare.apply(f, out);
  }
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_EQ(tare.result().outcome, TareOutcome::applied);
}

}  // namespace
}  // namespace teleop::control
