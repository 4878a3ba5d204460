#include <gtest/gtest.h>

#include <cmath>

#include "teleop/control/parameter_error.hpp"
#include "teleop/sim/plant.hpp"

namespace teleop::sim {
namespace {

JointVector one(double x) { return JointVector::Constant(1, x); }

PlantModel free_slave() {
  PlantModel m = PlantModel::paper_table1();
  m.wall.enabled = false;
  m.user.amplitude = 0.0;
  return m;
}

TEST(Plant, WallForceOfEquation25) {
  const WallModel wall;  // q_w = -0.2, k_pe = 20, k_de = 100
  EXPECT_EQ(wall.force(-0.1, -1.0), 0.0);  // not in contact
  // p = -0.05: -k_pe p - k_de |p| p' = 1.0 - 100 * 0.05 * (-0.3) = 2.5
  EXPECT_NEAR(wall.force(-0.25, -0.3), 2.5, 1e-12);
}

TEST(Plant, SlaveSticksBelowTheCoulombForce) {
  Plant plant(free_slave());
  for (int k = 0; k < 100; ++k) plant.advance(one(0.0), one(0.099), 1e-3);  // b_cs = 0.1
  EXPECT_EQ(plant.slave_velocity()[0], 0.0);
  EXPECT_EQ(plant.slave_position()[0], 0.0);
}

TEST(Plant, SlaveReachesTheSteadyVelocityAboveIt) {
  Plant plant(free_slave());
  for (int k = 0; k < 2000; ++k) plant.advance(one(0.0), one(1.1), 1e-3);
  // m v' = F - b_c - b_v v  ->  v = (1.1 - 0.1) / 2
  EXPECT_NEAR(plant.slave_velocity()[0], 0.5, 1e-6);
}

TEST(Plant, FrictionStopsTheSlaveWithoutChattering) {
  PlantModel m = free_slave();
  Plant plant(m);
  for (int k = 0; k < 200; ++k) plant.advance(one(0.0), one(1.1), 1e-3);
  int sign_changes = 0;
  double last = plant.slave_velocity()[0];
  for (int k = 0; k < 1000; ++k) {
    plant.advance(one(0.0), one(0.0), 1e-3);
    const double v = plant.slave_velocity()[0];
    if (v * last < 0.0) ++sign_changes;
    if (v != 0.0) last = v;
  }
  EXPECT_EQ(plant.slave_velocity()[0], 0.0);
  EXPECT_EQ(sign_changes, 0);
}

// Energy balance of the slave: actuator work + wall work = friction losses + kinetic energy.
TEST(Plant, SlaveEnergyBooksBalance) {
  PlantModel m = PlantModel::paper_table1();
  Plant plant(m);
  for (int k = 0; k < 5000; ++k) {
    const double t = k * 1e-3;
    plant.advance(one(0.0), one(2.0 * std::sin(3.0 * t) - 0.8), 1e-3);
  }
  const auto& e = plant.energy();
  const double kinetic = 0.5 * m.slave.mass * std::pow(plant.slave_velocity()[0], 2);
  ASSERT_GT(e.slave_friction(), 0.1);
  EXPECT_NEAR(e.slave_actuator + e.environment, e.slave_friction() + kinetic, 1e-3 * e.slave_friction());
}

// The master is a position source: the user moves it whatever its actuator does (eq. 24), and the
// actuator's work is the torque times the path. A force of 3 N pushing, then -3 N: the position
// still follows 0.25 sin t, and the books hold 3 N x (q(1.571) - 0) - 3 N x (q(3.142) - q(1.571)).
TEST(Plant, MasterFollowsTheUsersSinusoidWhateverItsActuatorDoes) {
  Plant plant(PlantModel::paper_table1());
  for (int k = 0; k < 1571; ++k) plant.advance(one(3.0), one(0.0), 1e-3);
  const double q1 = plant.master_position()[0];
  EXPECT_NEAR(q1, 0.25 * std::sin(1.571), 1e-9);  // q_m = 0.25 sin t
  EXPECT_NEAR(plant.master_velocity()[0], 0.25 * std::cos(1.571), 1e-6);
  EXPECT_NEAR(plant.energy().master_actuator, 3.0 * q1, 1e-9);
  for (int k = 0; k < 1571; ++k) plant.advance(one(-3.0), one(0.0), 1e-3);
  const double q2 = plant.master_position()[0];
  EXPECT_NEAR(q2, 0.25 * std::sin(3.142), 1e-9);
  EXPECT_NEAR(plant.energy().master_actuator, 3.0 * q1 - 3.0 * (q2 - q1), 1e-9);
  EXPECT_EQ(plant.energy().slave_actuator, 0.0);
}

TEST(Encoder, QuantizesThenAddsSeededNoise) {
  Encoder quantizer(EncoderModel{.quantization_step = 0.01, .noise_sigma = 0.0}, 1);
  EXPECT_DOUBLE_EQ(quantizer.measure(0.0349), 0.03);
  EXPECT_DOUBLE_EQ(quantizer.measure(-0.0001), -0.01);
  Encoder a(EncoderModel{.quantization_step = 0.0, .noise_sigma = 1e-3}, 42);
  Encoder b(EncoderModel{.quantization_step = 0.0, .noise_sigma = 1e-3}, 42);
  double sum = 0.0, sum_sq = 0.0;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double x = a.measure(0.0);
    ASSERT_EQ(x, b.measure(0.0));  // same seed, same sequence
    sum += x;
    sum_sq += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 1e-5);
  EXPECT_NEAR(std::sqrt(sum_sq / n), 1e-3, 1e-5);
}

TEST(Plant, RefusesBadModels) {
  PlantModel m = PlantModel::paper_table1();
  m.slave.mass = 0.0;
  try {
    Plant p(m);
    FAIL();
  } catch (const control::ParameterError& e) {
    EXPECT_STREQ(e.what(), "sim.slave.mass = 0: expected a finite number > 0");
  }
}

}  // namespace
}  // namespace teleop::sim
