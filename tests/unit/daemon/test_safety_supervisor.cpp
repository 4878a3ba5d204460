// The safety supervisor trigger by trigger: each limit just inside and just outside, `off`
// limits, and which cause wins when several trip in the same cycle.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>

#include "teleop/daemon/safety_supervisor.hpp"

namespace teleop::daemon {
namespace {

constexpr double kEps = 1e-9;

// Two joints: axes 0, 1 are the master's, 2, 3 the slave's. Everything nominal.
struct Cycle {
  Cycle() {
    limits.max_missed_cycles = 3;
    limits.max_position_error = 0.1;
    limits.max_velocity = 2.0;
    limits.min_tank_energy = 0.001;
    step.tank = 0.01;
  }
  SafetyVerdict check_feedback() const { return SafetySupervisor::check(inputs(nullptr)); }
  SafetyVerdict check() {
    step.master_position = master_position;
    step.slave_position = slave_position;
    step.master_velocity = master_velocity;
    step.slave_velocity = slave_velocity;
    return SafetySupervisor::check(inputs(&step));
  }
  SafetyInputs inputs(const StepSafetyFacts* s) const {
    return SafetyInputs{.axes = axes, .force_missed_cycles = force_missed, .foreign_frames = foreign, .step = s,
                        .limits = limits};
  }

  std::array<AxisSafetyFacts, 4> axes{};
  std::uint32_t force_missed = 0;
  std::uint64_t foreign = 0;
  SafetyLimits limits;
  StepSafetyFacts step;
  std::array<double, 2> master_position{0.3, -0.2}, slave_position{0.3, -0.2};
  std::array<double, 2> master_velocity{0.5, -0.5}, slave_velocity{0.5, -0.5};
};

constexpr SafetyVerdict none{};
SafetyVerdict stop(StopCause cause, int axis) { return {cause, axis}; }

TEST(SafetySupervisor, NominalCycleTripsNothing) {
  Cycle c;
  EXPECT_EQ(c.check_feedback(), none);
  EXPECT_EQ(c.check(), none);
  EXPECT_FALSE(c.check());
}

TEST(SafetySupervisor, DriveDownIsDriveFailedOnItsAxis) {
  for (int i = 0; i < 4; ++i) {
    Cycle c;
    c.axes[static_cast<std::size_t>(i)].drive_down = true;
    EXPECT_EQ(c.check_feedback(), stop(StopCause::drive_failed, i));
    EXPECT_EQ(c.check(), stop(StopCause::drive_failed, i));
  }
}

TEST(SafetySupervisor, EmergencyIsEmergencyOnItsAxis) {
  Cycle c;
  c.axes[2].emergency = true;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::emergency, 2));
}

TEST(SafetySupervisor, MissedFeedbackTripsPastMaxMissedCycles) {
  Cycle c;
  c.axes[1].missed_cycles = 3;  // held for max_missed_cycles: still running (degraded)
  EXPECT_EQ(c.check_feedback(), none);
  c.axes[1].missed_cycles = 4;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::feedback_lost, 1));
}

TEST(SafetySupervisor, ZeroMissedCyclesAllowedTripsOnTheFirstMiss) {
  Cycle c;
  c.limits.max_missed_cycles = 0;
  EXPECT_EQ(c.check_feedback(), none);
  c.axes[3].missed_cycles = 1;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::feedback_lost, 3));
}

TEST(SafetySupervisor, ForceSensorFollowsTheDrivesRuleAndNamesNoAxis) {
  Cycle c;
  c.force_missed = 3;
  EXPECT_EQ(c.check_feedback(), none);
  c.force_missed = 4;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::feedback_lost, -1));
}

TEST(SafetySupervisor, AnotherMastersFramesTripAboveTheirLimitAndNameNoAxis) {
  Cycle f;
  f.foreign = f.limits.max_foreign_frames;
  EXPECT_FALSE(f.check_feedback());
  f.foreign += 1;
  EXPECT_EQ(f.check_feedback(), (SafetyVerdict{StopCause::foreign_master, -1}));
  f.axes[0].drive_down = true;  // a drive down is named first
  EXPECT_EQ(f.check_feedback(), (SafetyVerdict{StopCause::drive_failed, 0}));
}

TEST(SafetySupervisor, NonFiniteStep) {
  Cycle c;
  c.step.finite = false;
  EXPECT_EQ(c.check_feedback(), none) << "the step's facts are not known before it";
  EXPECT_EQ(c.check(), stop(StopCause::non_finite, -1));
}

TEST(SafetySupervisor, TankBelowItsMinimum) {
  Cycle c;
  c.step.tank = c.limits.min_tank_energy;  // at the minimum: not below it
  EXPECT_EQ(c.check(), none);
  c.step.tank = c.limits.min_tank_energy - kEps;
  EXPECT_EQ(c.check(), stop(StopCause::tank_violation, -1));
}

TEST(SafetySupervisor, TankMinimumZeroAllowsAnEmptyTankNotANegativeOne) {
  Cycle c;
  c.limits.min_tank_energy = 0.0;
  c.step.tank = 0.0;
  EXPECT_EQ(c.check(), none);
  c.step.tank = -kEps;
  EXPECT_EQ(c.check(), stop(StopCause::tank_violation, -1));
}

TEST(SafetySupervisor, PositionErrorNamesTheSlaveAxisOfTheJoint) {
  for (const double sign : {1.0, -1.0}) {
    Cycle c;
    c.slave_position[1] = c.master_position[1] - sign * (c.limits.max_position_error - kEps);
    EXPECT_EQ(c.check(), none);
    c.slave_position[1] = c.master_position[1] - sign * (c.limits.max_position_error + kEps);
    EXPECT_EQ(c.check(), stop(StopCause::position_error, 3)) << "sign " << sign;
  }
}

TEST(SafetySupervisor, PositionErrorOffIsUnchecked) {
  Cycle c;
  c.limits.max_position_error = 0.0;
  c.slave_position[0] = c.master_position[0] + 1e6;
  EXPECT_EQ(c.check(), none);
}

TEST(SafetySupervisor, VelocityLimitNamesTheAxisOverIt) {
  const double just_inside = 2.0 - kEps, just_outside = 2.0 + kEps;
  {
    Cycle c;
    c.master_velocity[1] = -just_inside;
    c.slave_velocity[1] = just_inside;
    EXPECT_EQ(c.check(), none);
  }
  {
    Cycle c;
    c.master_velocity[1] = -just_outside;
    EXPECT_EQ(c.check(), stop(StopCause::velocity_limit, 1));
  }
  {
    Cycle c;
    c.slave_velocity[0] = just_outside;
    EXPECT_EQ(c.check(), stop(StopCause::velocity_limit, 2));
  }
  {
    Cycle c;  // both sides of a joint over: the master's axis is named
    c.master_velocity[0] = just_outside;
    c.slave_velocity[0] = -just_outside;
    EXPECT_EQ(c.check(), stop(StopCause::velocity_limit, 0));
  }
}

// Hard limits (limits + overtravel), per joint and side: inside, outside either way, `off`.
TEST(SafetySupervisor, JointLimitJustInsideAndOutside) {
  const auto hard = [](Cycle& c) {
    c.limits.master_hard[1] = {.enabled = true, .min = -0.3, .max = 0.3};
    c.limits.slave_hard[0] = {.enabled = true, .min = -0.2, .max = 0.25};
  };
  {
    Cycle c;
    hard(c);
    c.master_position[1] = 0.3 - kEps;
    c.slave_position[1] = 0.3 - kEps;  // within the position error; joint 1 of the slave has no limit
    c.slave_position[0] = -0.2 + kEps;
    c.master_position[0] = -0.2 + kEps;
    EXPECT_EQ(c.check(), none);
  }
  {
    Cycle c;
    hard(c);
    c.master_position[0] = c.slave_position[0] = 0.0;
    c.master_position[1] = -0.3 - kEps;
    c.slave_position[1] = -0.3 - kEps;
    EXPECT_EQ(c.check(), stop(StopCause::joint_limit, 1));
  }
  {
    Cycle c;
    hard(c);
    c.master_position[0] = 0.25 + kEps;
    c.slave_position[0] = 0.25 + kEps;
    EXPECT_EQ(c.check(), stop(StopCause::joint_limit, 2));
  }
  {
    Cycle c;  // off: unchecked
    c.master_position[0] = 0.25 + kEps;
    c.slave_position[0] = 0.25 + kEps;
    EXPECT_EQ(c.check(), none);
  }
}

TEST(SafetySupervisor, VelocityLimitOffIsUnchecked) {
  Cycle c;
  c.limits.max_velocity = 0.0;
  c.master_velocity[0] = 1e6;
  c.slave_velocity[1] = -1e6;
  EXPECT_EQ(c.check(), none);
}

// A NaN compares false: it is the step's status (non_finite), not a limit, that stops on it.
TEST(SafetySupervisor, NaNFactsTripNoLimit) {
  Cycle c;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  c.step.tank = nan;
  c.slave_position[0] = nan;
  c.master_velocity[1] = nan;
  EXPECT_EQ(c.check(), none);
}

TEST(SafetySupervisor, WithinAnAxisDriveThenEmergencyThenFeedback) {
  Cycle c;
  c.axes[1] = AxisSafetyFacts{.drive_down = true, .emergency = true, .missed_cycles = 10};
  EXPECT_EQ(c.check_feedback(), stop(StopCause::drive_failed, 1));
  c.axes[1].drive_down = false;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::emergency, 1));
  c.axes[1].emergency = false;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::feedback_lost, 1));
}

TEST(SafetySupervisor, AxesInOrderMasterBeforeSlave) {
  Cycle c;
  c.axes[3].drive_down = true;
  c.axes[2].emergency = true;
  c.axes[1].missed_cycles = 4;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::feedback_lost, 1));
  c.axes[1].missed_cycles = 0;
  EXPECT_EQ(c.check_feedback(), stop(StopCause::emergency, 2));
}

TEST(SafetySupervisor, DrivesBeforeTheForceSensorBeforeTheStep) {
  Cycle c;
  c.force_missed = 4;
  c.step.finite = false;
  c.axes[3].missed_cycles = 4;
  EXPECT_EQ(c.check(), stop(StopCause::feedback_lost, 3));
  c.axes[3].missed_cycles = 0;
  EXPECT_EQ(c.check(), stop(StopCause::feedback_lost, -1));
  c.force_missed = 0;
  EXPECT_EQ(c.check(), stop(StopCause::non_finite, -1));
}

TEST(SafetySupervisor, NonFiniteThenTankThenJointByJoint) {
  Cycle c;
  c.step.finite = false;
  c.step.tank = -1.0;
  c.slave_position[0] = 10.0;
  c.master_velocity[0] = 10.0;
  EXPECT_EQ(c.check(), stop(StopCause::non_finite, -1));
  c.step.finite = true;
  EXPECT_EQ(c.check(), stop(StopCause::tank_violation, -1));
  c.step.tank = 1.0;
  EXPECT_EQ(c.check(), stop(StopCause::position_error, 2)) << "a joint's position error before its velocity";
  c.slave_position[0] = c.master_position[0];
  EXPECT_EQ(c.check(), stop(StopCause::velocity_limit, 0));
}

TEST(SafetySupervisor, AnEarlierJointsVelocityBeforeALaterJointsPositionError) {
  Cycle c;
  c.slave_velocity[0] = 10.0;
  c.slave_position[1] = 10.0;
  EXPECT_EQ(c.check(), stop(StopCause::velocity_limit, 2));
}

}  // namespace
}  // namespace teleop::daemon
