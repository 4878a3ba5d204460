// The station's engage gate (control/engage_gate.hpp): the reference's path from the slave to the
// master stays within the align bounds and never steps beyond the tolerance; disengaging holds.
#include <gtest/gtest.h>

#include <cmath>

#include "teleop/control/engage_gate.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

constexpr double kDt = 1e-3;

AlignSettings settings() {
  return AlignSettings{.max_velocity = 0.1, .max_acceleration = 0.5, .tolerance = 0.002, .master_damping = 0.0};
}

// Sides that start together (one teleopd, reference.mode relative: both at 0 at the start) engage
// at the first step even when the master has moved on by more than the tolerance in that period
// (0.3 m/s at 125 Hz: 2.4 mm), and it is the tracking step the reference would have taken. Control:
// a gate not told so aligns instead, and a master moving at 0.3 m/s is never caught at 0.1 m/s.
TEST(EngageGate, SidesThatStartTogetherEngageAtOnce) {
  const double dt = 0.008;
  for (const bool together : {true, false}) {
    EngageGate gate(1, settings());
    gate.restart();
    if (together) gate.start_together();
    JointVector master = JointVector::Zero(1), slave = JointVector::Zero(1);
    for (int k = 1; k <= 200; ++k) {
      master[0] = 0.3 * dt * k;
      (void)gate.step(master, slave, dt);
      slave[0] = gate.reference()[0];
    }
    EXPECT_EQ(gate.engaged(), together);
    if (together) {
      EXPECT_EQ(gate.reference()[0], master[0]);
    }
  }
}

TEST(EngageGate, AlignsWithinTheBoundsThenTracks) {
  EngageGate gate(1, settings());
  JointVector master = JointVector::Constant(1, 0.2), slave = JointVector::Zero(1);
  gate.request(false);
  EXPECT_EQ(gate.step(master, slave, kDt)[0], 0.0) << "disengaged: the hold point is the slave's position";
  EXPECT_EQ(gate.state(), StationState::disengaged);
  gate.request(true);
  double last = 0.0, last_velocity = 0.0;
  int steps = 0;
  for (; steps < 10000 && !gate.engaged(); ++steps) {
    const double r = gate.step(master, slave, kDt)[0];
    slave[0] = r;  // a slave that follows its reference exactly
    const double v = (r - last) / kDt;
    if (!gate.engaged()) {
      EXPECT_LE(std::abs(v), 0.1 + 1e-12) << "step " << steps;
      EXPECT_LE(std::abs(v - last_velocity) / kDt, 0.5 + 1e-9) << "step " << steps;
    } else {
      // The last align move and the snap to the master, which is within the tolerance.
      EXPECT_LE(std::abs(r - last), 0.002 + 0.1 * kDt + 1e-12) << "the step at engaging";
    }
    last = r;
    last_velocity = v;
  }
  ASSERT_TRUE(gate.engaged());
  // 0.2 m at 0.1 m/s with 0.2 s ramps each way: 2.2 s, less the slow end of the braking ramp
  // that the tolerance cuts off (from 0.045 m/s at 2 mm).
  EXPECT_GT(steps * kDt, 2.0);
  EXPECT_LT(steps * kDt, 2.2);
  master[0] = 0.3;
  EXPECT_EQ(gate.step(master, slave, kDt)[0], 0.3) << "engaged: the reference is the master";
}

TEST(EngageGate, DisengagingHoldsAtTheSlaveAndRestartAlignsFromIt) {
  EngageGate gate(1, settings());
  JointVector master = JointVector::Constant(1, 0.001), slave = JointVector::Zero(1);
  (void)gate.step(master, slave, kDt);
  ASSERT_TRUE(gate.engaged()) << "within the tolerance at once";
  gate.request(false);
  slave[0] = 0.05;
  EXPECT_EQ(gate.step(master, slave, kDt)[0], 0.05);
  master[0] = 0.5;
  EXPECT_EQ(gate.step(master, slave, kDt)[0], 0.05) << "the hold point stays";
  gate.request(true);
  gate.restart();
  slave[0] = 0.06;
  const double r = gate.step(master, slave, kDt)[0];
  EXPECT_EQ(gate.state(), StationState::aligning);
  EXPECT_NEAR(r, 0.06, 0.5 * kDt * kDt + 1e-12) << "a restart aligns from where the slave is now";
}

// A slave that cannot follow (held back by the tank's limiter, say) is not pulled on by an ever
// longer spring: the reference waits at k_ds/k_ps · v_max + tolerance ahead of it.
TEST(EngageGate, TheReferenceWaitsForASlaveThatLags) {
  EngageGate gate(1, settings());
  gate.set_gains(JointVector::Constant(1, 100.0), JointVector::Constant(1, 10.0));
  const JointVector master = JointVector::Constant(1, 0.2), slave = JointVector::Zero(1);
  double r = 0.0;
  for (int k = 0; k < 5000; ++k) r = gate.step(master, slave, kDt)[0];
  EXPECT_EQ(gate.state(), StationState::aligning);
  const double lead = 0.1 * 10.0 / 100.0 + 0.002;
  EXPECT_LE(r, lead + 0.1 * kDt);  // within a step of it
  EXPECT_GT(r, 0.9 * lead);
}

TEST(EngageGate, RefusesSettingsOutsideTheirRange) {
  AlignSettings s = settings();
  s.max_velocity = 0.0;
  EXPECT_THROW(EngageGate(1, s), ParameterError);
  s = settings();
  s.tolerance = -1.0;
  EXPECT_THROW(EngageGate(1, s), ParameterError);
}

}  // namespace
}  // namespace teleop::control
