// The soft walls at the joint limits (joint_walls.hpp) against their closed forms: spring and
// damper inside each wall, nothing between them, never a pull into a wall; the request clamped to
// the actuator's limit where a wall acts; the overtravel bound of docs/design.md.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "teleop/control/joint_walls.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

JointWall wall() {
  return {.enabled = true, .min = -0.4, .max = 0.4, .margin = 0.02, .stiffness = 2000.0, .damping = 20.0,
          .overtravel = 0.04};
}

TEST(JointWall, SpringAndDamperInsideEachWallNothingBetween) {
  const JointWall w = wall();
  EXPECT_EQ(w.torque(0.0, 1.0), 0.0);
  EXPECT_EQ(w.torque(0.38, 1.0), 0.0);  // at the upper wall's start
  EXPECT_EQ(w.torque(-0.38, -1.0), 0.0);
  // 0.01 into the upper wall moving out at 0.1: -2000 x 0.01 - 20 x 0.1 = -22.
  EXPECT_NEAR(w.torque(0.39, 0.1), -22.0, 1e-9);
  EXPECT_NEAR(w.torque(-0.39, -0.1), 22.0, 1e-9);
  // Moving back out slowly: the damper takes from the spring's push, which stays a push.
  EXPECT_NEAR(w.torque(0.39, -0.5), -10.0, 1e-9);
  JointWall off = w;
  off.enabled = false;
  EXPECT_EQ(off.torque(0.5, 1.0), 0.0);
}

TEST(JointWall, NeverPullsTheJointIntoAWall) {
  const JointWall w = wall();
  // Leaving fast: -2000 x 0.01 + 20 x 2 = +20 would pull it back in; the wall lets go instead.
  EXPECT_EQ(w.torque(0.39, -2.0), 0.0);
  EXPECT_EQ(w.torque(-0.39, 2.0), 0.0);
}

TEST(JointWall, TheRequestItActsOnIsClampedToTheActuatorsLimit) {
  JointWalls walls{};
  walls[0] = wall();
  walls[1] = wall();
  std::array<double, kMaxJoints> limit{};
  limit.fill(30.0);
  JointVector q(2), v(2), request(2);
  q << 0.39, 0.0;
  v << 0.0, 0.0;
  request << 100.0, 100.0;  // joint 1 is between its walls: left alone
  add_wall_torques(walls, q, v, limit, request);
  EXPECT_NEAR(request[0], 30.0 - 20.0, 1e-9);
  EXPECT_EQ(request[1], 100.0);
}

TEST(JointWall, OvertravelBoundIsTheSpringsStoppingDepthLessTheMargin) {
  const JointWall w = wall();
  // (30 + sqrt(900 + 2000 x 0.1 x 0.0625)) / 2000 - 0.02.
  const double expected = (30.0 + std::sqrt(900.0 + 12.5)) / 2000.0 - 0.02;
  EXPECT_NEAR(wall_overtravel_bound(w, 30.0, 0.1, 0.25), expected, 1e-12);
  EXPECT_EQ(wall_overtravel_bound(w, 0.0, 0.1, 0.0), 0.0);  // nothing pushes: stays inside the margin
  JointWall soft = w;
  soft.stiffness = 0.0;
  EXPECT_EQ(wall_overtravel_bound(soft, 1.0, 0.1, 0.1), std::numeric_limits<double>::infinity());
}

TEST(JointWall, RefusesWallsThatOverlapOrLimitsOutOfOrder) {
  JointWall w = wall();
  EXPECT_NO_THROW(w.validate("slave joint 0 limits"));
  w.margin = 0.5;
  EXPECT_THROW(w.validate("slave joint 0 limits"), ParameterError);
  w = wall();
  w.max = -0.5;
  EXPECT_THROW(w.validate("slave joint 0 limits"), ParameterError);
}

}  // namespace
}  // namespace teleop::control
