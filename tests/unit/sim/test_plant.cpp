#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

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
  EXPECT_EQ(wall_force(wall, -0.1, -1.0), 0.0);  // not in contact
  // p = -0.05: -k_pe p - k_de |p| p' = 1.0 - 100 * 0.05 * (-0.3) = 2.5
  EXPECT_NEAR(wall_force(wall, -0.25, -0.3), 2.5, 1e-12);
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

// End stops (sim.slave.end_stops): a 2 N push holds the slave at 2 N / 20000 N/m past the stop,
// and the books balance with the stop's spring counted: its work is minus its stored energy.
TEST(Plant, EndStopHoldsThePushAndItsSpringIsInTheBooks) {
  PlantModel m = free_slave();
  m.slave.end_stops = true;
  m.slave.end_stop_min = -0.1;
  m.slave.end_stop_max = 0.05;
  m.slave.end_stop_stiffness = 20'000.0;
  Plant plant(m);
  for (int k = 0; k < 3000; ++k) plant.advance(one(0.0), one(2.0), 1e-3);
  const double x = plant.slave_position()[0] - 0.05;
  // The push less the Coulomb friction that holds it once stuck, within it: (2 +- 0.1) / 20000.
  EXPECT_NEAR(x, 2.0 / 20'000.0, 0.1 / 20'000.0 + 1e-9);
  const auto& e = plant.energy();
  // What the spring holds, to the integrator's error: the slave hit the stop at about 0.9 m/s
  // (40 mJ) and bounced; 10 uJ is the stated tolerance (0.4 uJ seen).
  std::printf("end stop: work %.3g J, minus the spring's energy %.3g J\n", e.slave_end_stop, -0.5 * 20'000.0 * x * x);
  EXPECT_NEAR(e.slave_end_stop, -0.5 * 20'000.0 * x * x, 1e-5);
  const double kinetic = 0.5 * m.slave.mass * std::pow(plant.slave_velocity()[0], 2);
  EXPECT_NEAR(e.slave_actuator + e.slave_end_stop, e.slave_friction() + kinetic, 1e-3 * e.slave_friction());
  EXPECT_EQ(end_stop_force(m.slave, 0.0), 0.0);
  EXPECT_NEAR(end_stop_force(m.slave, -0.11), 200.0, 1e-9);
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

// ---- the optional friction terms and the offset --------------------------------------------------------

// The slave integrator as it was before the optional terms: what the defaults must reproduce bit
// for bit (same expressions in the same order, so the same rounding).
struct ReferenceSlave {
  double q = 0.0, v = 0.0, coulomb = 0.0, viscous = 0.0, actuator = 0.0, environment = 0.0;
  void advance(const PlantModel& m, double torque, double period_s) {
    const double h = period_s / m.substeps;
    const DeviceModel& s = m.slave;
    for (int step = 0; step < m.substeps; ++step) {
      const double v0 = v;
      const double wall = wall_force(m.wall, q, v0);
      const double drive = torque + wall;
      double v1;
      if (v0 == 0.0 && std::abs(drive) <= s.coulomb) {
        v1 = 0.0;
      } else {
        const double direction = v0 != 0.0 ? std::copysign(1.0, v0) : std::copysign(1.0, drive);
        const double accel = (drive - s.coulomb * direction - s.viscous * v0) / s.mass;
        v1 = v0 + accel * h;
        if (v1 * direction < 0.0) v1 = 0.0;
      }
      const double dq = 0.5 * (v0 + v1) * h;
      coulomb += s.coulomb * std::abs(dq);
      viscous += s.viscous * (v0 * v0 + v0 * v1 + v1 * v1) / 3.0 * h;
      actuator += torque * dq;
      environment += wall * dq;
      q += dq;
      v = v1;
    }
  }
};

// The slave tracks the master with the paper's PD gains (k_ps = 100, k_ds = 10) through the wall at
// -0.2 while the user moves the master 0.25 sin t: the §V motion without the controller.
double tracking_torque(const Plant& p) {
  return 100.0 * (p.master_position()[0] - p.slave_position()[0]) +
         10.0 * (p.master_velocity()[0] - p.slave_velocity()[0]);
}

TEST(PlantFriction, AbsentTermsGiveTodaysTrajectoryExactly) {
  const PlantModel m = PlantModel::paper_table1();
  EXPECT_EQ(m.slave, (DeviceModel{.mass = 0.1, .coulomb = 0.1, .viscous = 2.0}));
  EXPECT_FALSE(m.slave.coulomb_negative.has_value());
  Plant plant(m);
  ReferenceSlave ref;
  bool touched_wall = false;
  int at_rest = 0;
  for (int k = 0; k < 10000; ++k) {
    // A ripple on the torque too, so that the slave also stops and sticks now and then.
    const double tau = tracking_torque(plant) + 0.15 * std::sin(37.0 * k * 1e-3);
    plant.advance(one(0.0), one(tau), 1e-3);
    ref.advance(m, tau, 1e-3);
    ASSERT_EQ(plant.slave_position()[0], ref.q) << "step " << k;
    ASSERT_EQ(plant.slave_velocity()[0], ref.v) << "step " << k;
    touched_wall = touched_wall || ref.q < m.wall.position;
    if (ref.v == 0.0) ++at_rest;
  }
  EXPECT_TRUE(touched_wall);
  EXPECT_GT(at_rest, 0);
  const auto& e = plant.energy();
  EXPECT_EQ(e.slave_coulomb, ref.coulomb);
  EXPECT_EQ(e.slave_viscous, ref.viscous);
  EXPECT_EQ(e.slave_actuator, ref.actuator);
  EXPECT_EQ(e.environment, ref.environment);
  EXPECT_EQ(e.slave_conservative, 0.0);
}

PlantModel stribeck_slave() {
  PlantModel m = free_slave();  // b_cs = 0.1, b_vs = 2
  m.slave.stribeck_breakaway = 0.3;
  m.slave.stribeck_velocity = 0.01;
  return m;
}

TEST(PlantFriction, StribeckHoldsBelowTheBreakawayAndSlidesOnCoulomb) {
  Plant stuck(stribeck_slave());
  for (int k = 0; k < 1000; ++k) stuck.advance(one(0.0), one(0.29), 1e-3);  // above b_cs, below breakaway
  EXPECT_EQ(stuck.slave_velocity()[0], 0.0);
  EXPECT_EQ(stuck.slave_position()[0], 0.0);

  Plant plant(stribeck_slave());
  plant.advance(one(0.0), one(0.31), 1e-3);
  ASSERT_GT(plant.slave_velocity()[0], 0.0);
  // Just after breakaway the friction is near 0.3: m v' ~ 0.01 N, not the 0.21 N of plain Coulomb.
  EXPECT_LT(plant.slave_velocity()[0], 0.3e-3);
  for (int k = 0; k < 2000; ++k) plant.advance(one(0.0), one(0.31), 1e-3);
  // At v ~ 0.1 m/s = 10 stribeck velocities: v = (0.31 - 0.1) / 2 up to exp(-10).
  EXPECT_NEAR(plant.slave_velocity()[0], 0.105, 1e-4);
  // Energy per metre dissipated by the Coulomb-type term while sliding fast: b_cs.
  const double e0 = plant.energy().slave_coulomb, q0 = plant.slave_position()[0];
  for (int k = 0; k < 1000; ++k) plant.advance(one(0.0), one(0.31), 1e-3);
  EXPECT_NEAR((plant.energy().slave_coulomb - e0) / (plant.slave_position()[0] - q0), 0.1, 1e-4);

  // Once sliding, a force between b_cs and the breakaway keeps it going: stick–slip hysteresis.
  for (int k = 0; k < 3000; ++k) plant.advance(one(0.0), one(0.2), 1e-3);
  // v = (0.2 - F_c(v)) / 2 with F_c(0.0493) = 0.1 + 0.2 exp(-4.93) = 0.10144
  EXPECT_NEAR(plant.slave_velocity()[0], 0.04928, 1e-4);
}

TEST(PlantFriction, StribeckDecelerationApproachesCoulombWhenFast) {
  PlantModel m = stribeck_slave();
  m.slave.viscous = 0.0;
  Plant plant(m);
  for (int k = 0; k < 500; ++k) plant.advance(one(0.0), one(0.31), 1e-3);
  ASSERT_GT(plant.slave_velocity()[0], 0.05);
  // Coasting: the deceleration is F_c(v)/m, and F_c(v) = 0.1 up to 0.2 exp(-5) = 1.3e-3 N at 0.05 m/s.
  const double v0 = plant.slave_velocity()[0];
  for (int k = 0; k < 10; ++k) plant.advance(one(0.0), one(0.0), 1e-3);
  const double v1 = plant.slave_velocity()[0];
  ASSERT_GT(v1, 0.05);
  const double friction = m.slave.mass * (v0 - v1) / 10e-3;
  EXPECT_GT(friction, 0.1);
  EXPECT_LT(friction, 0.1 + 0.2 * std::exp(-5.0));
}

TEST(PlantFriction, AsymmetricCoulombDissipatesPerMetreAsConfigured) {
  PlantModel m = free_slave();
  m.slave.coulomb_negative = 0.3;  // b_cs = 0.1 for positive velocity
  auto per_metre = [&](double force) {
    Plant plant(m);
    for (int k = 0; k < 500; ++k) plant.advance(one(0.0), one(force), 1e-3);
    const double e0 = plant.energy().slave_coulomb, q0 = plant.slave_position()[0];
    for (int k = 0; k < 1000; ++k) plant.advance(one(0.0), one(force), 1e-3);
    return (plant.energy().slave_coulomb - e0) / std::abs(plant.slave_position()[0] - q0);
  };
  EXPECT_NEAR(per_metre(1.0), 0.1, 1e-12);
  EXPECT_NEAR(per_metre(-1.0), 0.3, 1e-12);

  Plant held(m);
  for (int k = 0; k < 500; ++k) held.advance(one(0.0), one(-0.25), 1e-3);  // below 0.3 that way
  EXPECT_EQ(held.slave_velocity()[0], 0.0);
  Plant moves(m);
  for (int k = 0; k < 2000; ++k) moves.advance(one(0.0), one(0.25), 1e-3);
  EXPECT_NEAR(moves.slave_velocity()[0], (0.25 - 0.1) / 2.0, 1e-6);

  // With Stribeck the negative breakaway scales like the Coulomb level: 0.2 * 0.3 / 0.1 = 0.6.
  m.slave.stribeck_breakaway = 0.2;
  m.slave.stribeck_velocity = 0.01;
  EXPECT_NEAR(coulomb_magnitude(m.slave, -1.0, 0.0, 0.0), 0.6, 1e-15);
  EXPECT_NEAR(coulomb_magnitude(m.slave, +1.0, 0.0, 0.0), 0.2, 1e-15);
  Plant stuck(m);
  for (int k = 0; k < 500; ++k) stuck.advance(one(0.0), one(-0.55), 1e-3);
  EXPECT_EQ(stuck.slave_velocity()[0], 0.0);
  Plant breaks(m);
  for (int k = 0; k < 500; ++k) breaks.advance(one(0.0), one(-0.65), 1e-3);
  EXPECT_LT(breaks.slave_velocity()[0], 0.0);
}

PlantModel ripple_slave(double amplitude) {
  PlantModel m = free_slave();
  m.slave.ripple_amplitude = amplitude;
  m.slave.ripple_period = 0.01;  // 1 cm
  return m;
}

TEST(PlantFriction, RippleAveragesToCoulombOverAPeriod) {
  // 2 m at ~0.5 m/s: 200 ripple periods; a part period left over changes the mean by < 1e-4 N.
  for (const double force : {1.1, -1.1}) {
    Plant plant(ripple_slave(0.05));
    for (int k = 0; k < 100; ++k) plant.advance(one(0.0), one(force), 1e-3);
    const double e0 = plant.energy().slave_coulomb, q0 = plant.slave_position()[0];
    while (std::abs(plant.slave_position()[0] - q0) < 2.0) plant.advance(one(0.0), one(force), 1e-3);
    EXPECT_NEAR((plant.energy().slave_coulomb - e0) / std::abs(plant.slave_position()[0] - q0), 0.1, 1e-4)
        << "force " << force;
  }
}

TEST(PlantFriction, RippleVariesWithPositionWithinAPeriod) {
  Plant plant(ripple_slave(0.05));
  for (int k = 0; k < 1000; ++k) plant.advance(one(0.0), one(1.1), 1e-3);
  // Short control periods: 1e-4 s is 0.05 mm, 1/200 of the ripple's period.
  double lowest = 1.0, highest = 0.0;
  for (int k = 0; k < 400; ++k) {
    const double e0 = plant.energy().slave_coulomb, q0 = plant.slave_position()[0];
    plant.advance(one(0.0), one(1.1), 1e-4);
    const double q1 = plant.slave_position()[0];
    const double local = (plant.energy().slave_coulomb - e0) / (q1 - q0);
    EXPECT_NEAR(local, 0.1 + 0.05 * std::sin(2.0 * std::numbers::pi * 0.5 * (q0 + q1) / 0.01), 2e-4);
    lowest = std::min(lowest, local);
    highest = std::max(highest, local);
  }
  EXPECT_NEAR(lowest, 0.05, 1e-3);
  EXPECT_NEAR(highest, 0.15, 1e-3);

  // Ripple deeper than b_cs: the friction reaches 0 but never pushes, in either direction.
  for (const double force : {1.1, -1.1}) {
    Plant deep(ripple_slave(0.15));
    bool reached_zero = false;
    for (int k = 0; k < 4000; ++k) {
      const double e0 = deep.energy().slave_coulomb;
      deep.advance(one(0.0), one(force), 1e-4);
      ASSERT_GE(deep.energy().slave_coulomb, e0);
      reached_zero = reached_zero || deep.energy().slave_coulomb == e0;
    }
    EXPECT_TRUE(reached_zero) << "force " << force;
  }
}

TEST(PlantFriction, OffsetAcceleratesAFreeSlaveAtOffsetOverMass) {
  PlantModel m = free_slave();
  m.slave.coulomb = 0.0;
  m.slave.viscous = 0.0;
  m.slave.offset = -0.05;  // N: a = -0.5 m/s²
  Plant plant(m);
  for (int k = 0; k < 1000; ++k) plant.advance(one(0.0), one(0.0), 1e-3);
  EXPECT_NEAR(plant.slave_velocity()[0], -0.5, 1e-12);
  EXPECT_NEAR(plant.slave_position()[0], -0.25, 1e-12);  // a t² / 2
  EXPECT_NEAR(plant.energy().slave_conservative, 0.05 * 0.25, 1e-12);
  EXPECT_NEAR(plant.slave_kinetic_energy(), plant.energy().slave_conservative, 1e-12);
}

TEST(PlantFriction, OffsetIsHeldByStaticFrictionWithTheActuator) {
  PlantModel m = free_slave();  // b_cs = 0.1
  m.slave.offset = 0.05;
  Plant rests(m);  // 0.05 alone: held
  for (int k = 0; k < 500; ++k) rests.advance(one(0.0), one(0.0), 1e-3);
  EXPECT_EQ(rests.slave_position()[0], 0.0);
  Plant against(m);  // |-0.12 + 0.05| = 0.07: held
  for (int k = 0; k < 500; ++k) against.advance(one(0.0), one(-0.12), 1e-3);
  EXPECT_EQ(against.slave_position()[0], 0.0);
  Plant along(m);  // 0.06 + 0.05 = 0.11 > 0.1: slides at (0.11 - 0.1) / 2
  for (int k = 0; k < 2000; ++k) along.advance(one(0.0), one(0.06), 1e-3);
  EXPECT_NEAR(along.slave_velocity()[0], 0.005, 1e-6);
}

TEST(PlantFriction, OffsetDoesNoNetWorkOverAClosedPath) {
  PlantModel m = free_slave();
  m.slave.offset = 0.05;
  Plant plant(m);
  // Out to ~0.1 m and back along 0.1 sin t (PD, the paper's gains), over one period.
  double at_far_end = 0.0;
  for (int k = 0; k < 6283; ++k) {
    const double t = k * 1e-3;
    const double tau = 100.0 * (0.1 * std::sin(t) - plant.slave_position()[0]) +
                       10.0 * (0.1 * std::cos(t) - plant.slave_velocity()[0]);
    plant.advance(one(0.0), one(tau), 1e-3);
    if (k == 1571) at_far_end = plant.energy().slave_conservative;
    // A potential: the work so far is offset x displacement, whatever the path.
    ASSERT_NEAR(plant.energy().slave_conservative, 0.05 * plant.slave_position()[0], 1e-12);
  }
  EXPECT_NEAR(at_far_end, 0.05 * 0.1, 2e-4);  // stored on the way out
  EXPECT_LT(std::abs(plant.slave_position()[0]), 3e-3);
  EXPECT_LT(std::abs(plant.energy().slave_conservative), 0.05 * 3e-3);  // returned on the way back
  EXPECT_GT(plant.energy().slave_friction(), 0.01);
}

// kinetic(t) - kinetic(0) = actuator + wall + offset work - friction losses, for each new term and
// all together, over the §V motion through the wall, at every control period. The residual is the
// viscous term's integration error (~2e-6 J here; the books dissipate ~0.8 J).
TEST(PlantFriction, EnergyBalanceHoldsForEveryTerm) {
  struct Case {
    const char* name;
    void (*apply)(DeviceModel&);
  };
  const Case cases[] = {
      {"stribeck", [](DeviceModel& d) { d.stribeck_breakaway = 0.3; d.stribeck_velocity = 0.01; }},
      {"asymmetric", [](DeviceModel& d) { d.coulomb_negative = 0.25; }},
      {"ripple", [](DeviceModel& d) { d.ripple_amplitude = 0.08; d.ripple_period = 0.02; }},
      {"offset", [](DeviceModel& d) { d.offset = -0.3; }},
      {"all", [](DeviceModel& d) {
         d.stribeck_breakaway = 0.3; d.stribeck_velocity = 0.01; d.coulomb_negative = 0.25;
         d.ripple_amplitude = 0.08; d.ripple_period = 0.02; d.offset = -0.3;
       }},
  };
  for (const Case& c : cases) {
    PlantModel m = PlantModel::paper_table1();
    c.apply(m.slave);
    Plant plant(m);
    const auto& e = plant.energy();
    double min_q = 0.0, worst = 0.0;
    for (int k = 0; k < 10000; ++k) {
      plant.advance(one(0.0), one(tracking_torque(plant)), 1e-3);
      min_q = std::min(min_q, plant.slave_position()[0]);
      const double books = e.slave_actuator + e.environment + e.slave_conservative - e.slave_friction();
      worst = std::max(worst, std::abs(plant.slave_kinetic_energy() - books));
    }
    ASSERT_LT(min_q, m.wall.position) << c.name;  // the run went into the wall
    ASSERT_GT(e.slave_friction(), 0.5) << c.name;
    EXPECT_LT(worst, 1e-5) << c.name;
  }
}

TEST(PlantFriction, MasterTermsChangeNothingMeasured) {
  PlantModel m = PlantModel::paper_table1();
  m.master.coulomb = 0.05;
  m.master.stribeck_breakaway = 0.5;
  m.master.stribeck_velocity = 0.01;
  m.master.coulomb_negative = 0.2;
  m.master.ripple_amplitude = 0.1;
  m.master.ripple_period = 0.01;
  m.master.offset = 1.0;
  Plant with(m);
  Plant without(PlantModel::paper_table1());
  for (int k = 0; k < 2000; ++k) {
    with.advance(one(1.0), one(tracking_torque(with)), 1e-3);
    without.advance(one(1.0), one(tracking_torque(without)), 1e-3);
  }
  EXPECT_EQ(with.master_position()[0], without.master_position()[0]);
  EXPECT_EQ(with.slave_position()[0], without.slave_position()[0]);
  EXPECT_EQ(with.energy().master_actuator, without.energy().master_actuator);
}

TEST(PlantFriction, RefusesBadTermsByName) {
  auto refusal = [](void (*apply)(PlantModel&)) {
    PlantModel m = PlantModel::paper_table1();
    apply(m);
    try {
      Plant p(m);
    } catch (const control::ParameterError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(refusal([](PlantModel& m) { m.slave.stribeck_breakaway = 0.5; }),
            "sim.slave.stribeck.velocity = 0: expected a finite number > 0");
  EXPECT_EQ(refusal([](PlantModel& m) { m.slave.stribeck_breakaway = -1.0; }),
            "sim.slave.stribeck.breakaway = -1: expected a finite number >= 0");
  EXPECT_EQ(refusal([](PlantModel& m) { m.slave.stribeck_breakaway = 0.0625; m.slave.stribeck_velocity = 0.01; }),
            "sim.slave.stribeck.breakaway = 0.0625: expected a finite number >= 0.1");
  EXPECT_EQ(refusal([](PlantModel& m) { m.slave.coulomb_negative = -1.0; }),
            "sim.slave.coulomb_negative = -1: expected a finite number >= 0");
  EXPECT_EQ(refusal([](PlantModel& m) {
              m.slave.coulomb = 0.0; m.slave.coulomb_negative = 0.5;
              m.slave.stribeck_breakaway = 1.0; m.slave.stribeck_velocity = 0.01;
            }),
            "sim.slave.coulomb = 0: expected a finite number > 0 with both stribeck and coulomb_negative set (the "
            "negative side's breakaway is breakaway·coulomb_negative/coulomb)");
  EXPECT_EQ(refusal([](PlantModel& m) { m.slave.ripple_amplitude = 0.05; }),
            "sim.slave.ripple.period = 0: expected a finite number > 0");
  EXPECT_EQ(refusal([](PlantModel& m) { m.master.ripple_amplitude = -1.0; }),
            "sim.master.ripple.amplitude = -1: expected a finite number >= 0");
  EXPECT_EQ(refusal([](PlantModel& m) { m.slave.offset = std::nan(""); }),
            "sim.slave.offset = nan: expected a finite number");
  // 0 is a valid negative-side friction, not "unset".
  EXPECT_EQ(refusal([](PlantModel& m) { m.slave.coulomb_negative = 0.0; }), "accepted");
}

}  // namespace
}  // namespace teleop::sim
