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

// Indexing: clutched, the reference holds at the slave however the master moves; let go, it goes
// on from the hold point (no step) and follows the master's moves with the re-based offset.
TEST(EngageGate, TheClutchHoldsThenReBasesTheOffsetWithoutAStep) {
  EngageGate gate(1, settings());
  JointVector target = JointVector::Zero(1), slave = JointVector::Zero(1);
  (void)gate.step(target, slave, kDt);
  ASSERT_TRUE(gate.engaged());
  target[0] = 0.1;
  EXPECT_EQ(gate.step(target, slave, kDt)[0], 0.1);
  slave[0] = 0.098;  // a slave that lags a little
  gate.request_clutch(true);
  EXPECT_EQ(gate.step(target, slave, kDt)[0], 0.098) << "clutched: held where the slave is";
  EXPECT_EQ(gate.state(), StationState::clutched);
  EXPECT_FALSE(gate.engaged()) << "clutched, the master feels nothing";
  for (int k = 0; k < 100; ++k) {
    target[0] = 0.1 - 0.002 * k;  // the operator moves the master back by 0.2 m
    EXPECT_EQ(gate.step(target, slave, kDt)[0], 0.098) << "the hold point stays, step " << k;
  }
  gate.request_clutch(false);
  EXPECT_NEAR(gate.step(target, slave, kDt)[0], 0.098, 1e-15) << "released: no step (but rounding)";
  EXPECT_EQ(gate.state(), StationState::engaged) << "nothing left to align";
  EXPECT_NEAR(gate.offset()[0], 0.098 - target[0], 1e-15);
  const double at_release = target[0];
  target[0] += 0.05;
  EXPECT_NEAR(gate.step(target, slave, kDt)[0], 0.098 + 0.05, 1e-15) << "tracks with the new offset";
  // A second cycle adds to the offset: the reference again starts from its hold point.
  gate.request_clutch(true);
  slave[0] = 0.15;
  (void)gate.step(target, slave, kDt);
  target[0] = at_release - 0.1;
  gate.request_clutch(false);
  EXPECT_NEAR(gate.step(target, slave, kDt)[0], 0.15, 1e-15);
  EXPECT_NEAR(gate.offset()[0], 0.15 - target[0], 1e-15);
}

TEST(EngageGate, TheClutchWhileAligningHoldsAndReleasedItTracksFromThere) {
  EngageGate gate(1, settings());
  JointVector target = JointVector::Constant(1, 0.2), slave = JointVector::Zero(1);
  gate.request(false);
  (void)gate.step(target, slave, kDt);
  gate.request(true);
  for (int k = 0; k < 300; ++k) slave[0] = gate.step(target, slave, kDt)[0];
  ASSERT_EQ(gate.state(), StationState::aligning);
  gate.request_clutch(true);
  const double held = slave[0];
  EXPECT_EQ(gate.step(target, slave, kDt)[0], held);
  EXPECT_EQ(gate.state(), StationState::clutched);
  gate.request_clutch(false);
  EXPECT_NEAR(gate.step(target, slave, kDt)[0], held, 1e-15) << "the re-base leaves nothing to align";
  EXPECT_EQ(gate.state(), StationState::engaged);
}

// The clutch acts only on a station that is aligning or engaged; a disengage lets it go and drops
// the offset (an engage aligns to the master's target again), as a restart does.
TEST(EngageGate, DisengageAndRestartLetTheClutchGoAndDropTheOffset) {
  EngageGate gate(1, settings());
  JointVector target = JointVector::Zero(1), slave = JointVector::Zero(1);
  gate.request(false);
  (void)gate.step(target, slave, kDt);
  gate.request_clutch(true);  // held (an input) before the engage
  gate.request(true);
  (void)gate.step(target, slave, kDt);
  EXPECT_EQ(gate.state(), StationState::disengaged) << "engaged with the clutch held: it waits for the release";
  gate.request_clutch(false);
  (void)gate.step(target, slave, kDt);
  ASSERT_TRUE(gate.engaged());
  gate.request_clutch(true);
  (void)gate.step(target, slave, kDt);
  target[0] = 0.3;
  gate.request_clutch(false);
  (void)gate.step(target, slave, kDt);
  ASSERT_NEAR(gate.offset()[0], -0.3, 1e-15);
  gate.request(false);
  (void)gate.step(target, slave, kDt);
  EXPECT_FALSE(gate.clutch_requested());
  EXPECT_EQ(gate.offset()[0], 0.0) << "a disengage drops the offset";
  gate.request(true);
  (void)gate.step(target, slave, kDt);
  EXPECT_EQ(gate.state(), StationState::aligning) << "an engage aligns to the target again";
  gate.request_clutch(true);
  gate.restart();
  EXPECT_FALSE(gate.clutch_requested()) << "a restart lets the clutch go";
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
