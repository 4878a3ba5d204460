#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include "teleop/control/parameter_error.hpp"
#include "teleop/control/passivity_layer.hpp"

namespace teleop::control {
namespace {

constexpr double kT = 1e-3;

JointVector vec(std::initializer_list<double> values) {
  JointVector v(static_cast<int>(values.size()));
  int i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

// One layer's inputs, positions turned into motions as the controller does (MotionTracker).
struct Step {
  JointVector qm, qs, vm, vs, rm, rs;
  double reclaimed = 0.0;
  std::optional<MotionTracker> master_motion{}, slave_motion{};
  PassivityInput input(const HeldMask& master_held = {}, const HeldMask& slave_held = {}) {
    if (!master_motion) master_motion.emplace(static_cast<int>(qm.size()));
    if (!slave_motion) slave_motion.emplace(static_cast<int>(qs.size()));
    return {&master_motion->update(qm, 1, master_held), &slave_motion->update(qs, 1, slave_held), &vm, &vs,
            &rm, &rs, reclaimed};
  }
};

TankSettings unlimited(double initial = 1.0) {
  TankSettings s;
  s.initial_energy = initial;
  s.desired_energy = 0.1;
  s.damper_gain = 100.0;
  s.limit_torques = false;
  return s;
}

TEST(ActuatorModel, RoundsToTheStepAndClampsInWholeSteps) {
  const ActuatorModel drive{.torque_step = 0.01, .torque_limit = 0.5};
  EXPECT_DOUBLE_EQ(drive.realize(0.123), 0.12);
  EXPECT_DOUBLE_EQ(drive.realize(-0.126), -0.13);
  EXPECT_DOUBLE_EQ(drive.realize(7.0), 0.5);
  EXPECT_DOUBLE_EQ(drive.realize(-1e12), -0.5);
  EXPECT_EQ(drive.realize(std::numeric_limits<double>::quiet_NaN()), 0.0);
  EXPECT_EQ(drive.realize(std::numeric_limits<double>::infinity()), 0.0);
  const ActuatorModel continuous{};
  EXPECT_EQ(continuous.realize(1e12), 1e12);
  const ActuatorModel no_limit{.torque_step = 0.01, .torque_limit = 0.0};
  EXPECT_THROW(no_limit.validate("a"), ParameterError);
}

// A torque the drive clamps is booked as clamped: booking the request would credit the tank with
// the work of the 9.5 N that never acted (here against the motion: energy from nowhere).
TEST(PassivityLayer, BooksTheTorqueTheDriveRealizesNotTheRequest) {
  Actuators drives;
  drives.master[0] = {.torque_step = 0.01, .torque_limit = 100.0};
  drives.slave[0] = {.torque_step = 0.01, .torque_limit = 0.5};
  PassivityLayer layer(1, kT, unlimited(), /*actuation_delay_periods=*/0, drives);
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({1.0}), vec({0.0}), vec({-10.0})};
  const auto& first = layer.step(s.input());
  EXPECT_DOUBLE_EQ(first.slave_torque[0], -0.5);
  EXPECT_EQ(first.saturated, 1);
  s.qs = vec({0.01});
  (void)layer.step(s.input());
  EXPECT_NEAR(layer.energy().injected_slave, -0.5 * 0.01, 1e-15);
  EXPECT_NEAR(layer.energy().tank, 1.0 + 0.005, 1e-15);
}

// The master's damper and transparency torques are one command: the sum is realized, and the
// books split it so that their sum is what acted.
TEST(PassivityLayer, TheMastersCommandIsRealizedAsOneTorque) {
  Actuators drives;
  drives.master[0] = {.torque_step = 0.01, .torque_limit = 0.3};
  drives.slave[0] = {.torque_step = 0.01, .torque_limit = 100.0};
  TankSettings settings = unlimited(/*initial=*/0.0);  // below H_d: the damper acts
  PassivityLayer layer(1, kT, settings, 0, drives);
  Step s{vec({0.0}), vec({0.0}), vec({0.01}), vec({0.0}), vec({0.2}), vec({0.0})};
  const auto& out = layer.step(s.input());
  EXPECT_GT(out.damping, 0.0);
  EXPECT_LE(std::abs(out.master_torque[0]), 0.3);
  const double applied = out.master_torque[0];
  EXPECT_NEAR(applied / 0.01, std::round(applied / 0.01), 1e-9);
  s.qm = vec({0.02});
  (void)layer.step(s.input());
  const auto& e = layer.energy();
  EXPECT_NEAR(e.injected_master - e.damper_extracted, applied * 0.02, 1e-15);
}

// At rest a torque predicts no work, but its displacement is measured with noise: the books can
// take |tau|·delta. With a nearly empty tank the limiter scales the torque so that even the worst
// measurement error (+delta) books no more than the tank holds.
TEST(PassivityLayer, LimiterReservesForTheMeasurementErrorOfADisplacement) {
  TankSettings settings;
  settings.initial_energy = 1e-3;
  settings.desired_energy = 0.0;  // no damper
  settings.limit_torques = true;
  const double delta = displacement_error_bound(5e-4, 0.0);
  EXPECT_NEAR(delta, 5.0 * std::sqrt(2.0) * 5e-4, 1e-15);
  MeasurementErrors errors;
  errors.master[0] = errors.slave[0] = delta;
  PassivityLayer layer(1, kT, settings, /*actuation_delay_periods=*/0, {}, errors);
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({10.0})};
  const auto& out = layer.step(s.input());
  EXPECT_NEAR(out.slave_torque[0], 1e-3 / delta, 1e-12);  // |tau|·delta = what the tank holds
  EXPECT_LT(out.torque_scale, 1.0);
  s.qs = vec({delta});  // the worst the noise can do
  (void)layer.step(s.input());
  EXPECT_GE(layer.energy().tank, -1e-15);
  // Without the reserve (errors 0) the torque is not limited at rest, and the same noise books
  // 10 N x delta = 35 mJ from a 1 mJ tank.
  PassivityLayer blind(1, kT, settings, 0);
  Step b{vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({10.0})};
  EXPECT_EQ(blind.step(b.input()).slave_torque[0], 10.0);
  b.qs = vec({delta});
  (void)blind.step(b.input());
  EXPECT_LT(blind.energy().tank, -0.03);
}

TEST(PassivityLayer, BooksTheWorkOfTheTorqueAppliedDuringThePeriod) {
  PassivityLayer layer(1, kT, unlimited(), /*actuation_delay_periods=*/0);
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({2.0}), vec({-3.0})};
  (void)layer.step(s.input());  // reference only
  EXPECT_DOUBLE_EQ(layer.energy().tank, 1.0);
  s.qm = vec({0.01});
  s.qs = vec({0.02});
  s.reclaimed = 0.005;
  (void)layer.step(s.input());
  // eq. 2-3: tank loses tau_m dq_m + tau_s dq_s = 2*0.01 + (-3)*0.02 = -0.04, gains the reclaim.
  EXPECT_NEAR(layer.energy().injected_master, 0.02, 1e-15);
  EXPECT_NEAR(layer.energy().injected_slave, -0.06, 1e-15);
  EXPECT_NEAR(layer.energy().reclaimed, 0.005, 1e-15);
  EXPECT_NEAR(layer.energy().tank, 1.0 + 0.04 + 0.005, 1e-15);
}

TEST(PassivityLayer, WithOnePeriodDelayTheCommandIsBookedWhenItActs) {
  PassivityLayer layer(1, kT, unlimited(), 1);
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({5.0})};
  (void)layer.step(s.input());  // commands 5 N at the slave, acting from the next sample on
  s.qs = vec({0.01});
  s.rs = vec({1.0});
  (void)layer.step(s.input());  // the period that just ended had no torque yet
  EXPECT_DOUBLE_EQ(layer.energy().injected_slave, 0.0);
  s.qs = vec({0.03});
  (void)layer.step(s.input());  // 5 N acted over 0.02 m
  EXPECT_NEAR(layer.energy().injected_slave, 0.1, 1e-15);
  s.qs = vec({0.04});
  (void)layer.step(s.input());  // then 1 N over 0.01 m
  EXPECT_NEAR(layer.energy().injected_slave, 0.11, 1e-15);
}

TEST(PassivityLayer, ModulatedDamperOfEquation1) {
  PassivityLayer layer(1, kT, unlimited(/*initial=*/0.04), 0);
  Step s{vec({0.0}), vec({0.0}), vec({0.5}), vec({0.0}), vec({0.0}), vec({0.0})};
  const auto& out = layer.step(s.input());
  // d = alpha (H_d - H) = 100 * (0.1 - 0.04) = 6; tau = -d * v_m.
  EXPECT_NEAR(out.damping, 6.0, 1e-12);
  EXPECT_NEAR(out.master_torque[0], -3.0, 1e-12);
  // The damper's work is booked as extracted energy: -tau * dq = 3 * 0.001.
  s.qm = vec({0.001});
  (void)layer.step(s.input());
  EXPECT_NEAR(layer.energy().damper_extracted, 0.003, 1e-15);
  EXPECT_NEAR(layer.energy().tank, 0.043, 1e-15);
}

TEST(PassivityLayer, DamperIsOffAboveTheDesiredLevelAndCappedBelow) {
  PassivityLayer full(1, kT, unlimited(/*initial=*/0.2), 0);
  Step s{vec({0.0}), vec({0.0}), vec({0.5}), vec({0.0}), vec({0.0}), vec({0.0})};
  EXPECT_EQ(full.step(s.input()).damping, 0.0);
  TankSettings capped = unlimited(0.0);
  capped.max_damping = 4.0;
  PassivityLayer empty(1, kT, capped, 0);
  EXPECT_EQ(empty.step(s.input()).damping, 4.0);  // alpha H_d = 10 capped at 4
}

TEST(PassivityLayer, LimitingScalesDrawingTorquesToWhatTheTankHolds) {
  TankSettings s = unlimited(/*initial=*/0.001);
  s.limit_torques = true;
  s.prediction_margin = 2.0;
  s.desired_energy = 0.0;  // damper off
  PassivityLayer layer(2, kT, s, 0);
  // Joint 0 at the slave draws 10 N * 1 m/s; joint 1 pushes against its motion (feeds the tank).
  Step in{vec({0, 0}), vec({0, 0}), vec({0, 0}), vec({1.0, 1.0}), vec({0, 0}), vec({10.0, -4.0})};
  const auto& out = layer.step(in.input());
  // Predicted draw = margin * T * 10 W = 0.02 J against 0.001 J available: scale 0.05.
  EXPECT_NEAR(out.torque_scale, 0.05, 1e-12);
  EXPECT_NEAR(out.slave_torque[0], 0.5, 1e-12);
  EXPECT_NEAR(out.slave_torque[1], -4.0, 1e-12);
}

TEST(PassivityLayer, EmptyTankStopsEveryDrawingTorque) {
  TankSettings s = unlimited(0.0);
  s.limit_torques = true;
  s.desired_energy = 0.0;
  PassivityLayer layer(1, kT, s, 0);
  Step in{vec({0}), vec({0}), vec({0}), vec({0}), vec({3.0}), vec({2.0})};  // at rest
  const auto& out = layer.step(in.input());
  EXPECT_EQ(out.torque_scale, 0.0);
  EXPECT_EQ(out.master_torque[0], 0.0);
  EXPECT_EQ(out.slave_torque[0], 0.0);
}

// The books balance exactly, whatever the torques and motions.
TEST(PassivityLayer, EnergyBalanceInvariant) {
  for (int delay : {0, 1}) {
    TankSettings s = unlimited(0.05);
    s.limit_torques = true;
    PassivityLayer layer(3, kT, s, delay);
    std::mt19937_64 rng(3);
    std::normal_distribution<double> n(0.0, 1.0);
    JointVector qm = JointVector::Zero(3), qs = JointVector::Zero(3);
    MotionTracker master_motion(3), slave_motion(3);
    for (int k = 0; k < 5000; ++k) {
      JointVector vm(3), vs(3), rm(3), rs(3);
      for (int i = 0; i < 3; ++i) {
        vm[i] = n(rng) * 0.3;
        vs[i] = n(rng) * 0.3;
        rm[i] = n(rng);
        rs[i] = n(rng) * 5;
      }
      qm += vm * kT + JointVector::Constant(3, 1e-4 * n(rng));
      qs += vs * kT;
      const double reclaimed = std::abs(n(rng)) * 1e-5;
      HeldMask held{};
      held[static_cast<std::size_t>(k % 3)] = k % 7 == 0;  // now and then a sample held
      const PassivityInput in{&master_motion.update(qm, 1, held), &slave_motion.update(qs, 1, held), &vm, &vs,
                              &rm, &rs, reclaimed};
      (void)layer.step(in);
      const auto& e = layer.energy();
      ASSERT_NEAR(e.tank, 0.05 + e.damper_extracted + e.reclaimed - e.injected_master - e.injected_slave, 1e-12);
      ASSERT_LE(e.tank_min, e.tank);
    }
  }
}

TEST(PassivityLayer, RefusesBadSettings) {
  TankSettings s;
  s.desired_energy = -1.0;
  EXPECT_THROW(PassivityLayer(1, kT, s, 1), ParameterError);
  s = {};
  s.prediction_margin = 0.5;
  try {
    PassivityLayer(1, kT, s, 1);
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_STREQ(e.what(), "passivity.tank.prediction_margin = 0.5: expected a finite number >= 1");
  }
  EXPECT_THROW(PassivityLayer(1, 0.0, TankSettings{}, 1), ParameterError);
  EXPECT_THROW(PassivityLayer(0, kT, TankSettings{}, 1), ParameterError);
  EXPECT_THROW(PassivityLayer(1, kT, TankSettings{}, 2), ParameterError);
}

}  // namespace
}  // namespace teleop::control

namespace teleop::control {
namespace {

// A stall: teleopd stops sending, the drive applies the last torque until its RPDO deadline. The
// limiter keeps in reserve what that torque can draw over period + deadline while the joint
// accelerates at up to max_acceleration from rest; the worst such motion then books no more
// than the tank holds.
TEST(PassivityLayer, StallReserveCoversATorqueActingUntilTheDriveDeadline) {
  TankSettings settings;
  settings.initial_energy = 1e-3;
  settings.desired_energy = 0.0;  // no damper
  settings.limit_torques = true;
  const StallBounds stall{.drive_deadline_s = 0.01, .max_velocity = 5.0, .max_acceleration = 10.0};
  PassivityLayer layer(1, kT, settings, /*actuation_delay_periods=*/0, {}, {}, stall);
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({10.0})};
  const double torque = layer.step(s.input()).slave_torque[0];
  const double h = kT + stall.drive_deadline_s;
  EXPECT_NEAR(torque, 1e-3 / (stall.max_acceleration * h * h), 1e-9);
  // The worst stall: the joint accelerates at the bound along the torque for h.
  s.qs = vec({0.5 * stall.max_acceleration * h * h});
  (void)layer.step(s.input());
  EXPECT_GE(layer.energy().tank, 0.0);
  // Without the deadline the same torque is limited for one period only, and the stall takes the
  // tank below zero.
  PassivityLayer blind(1, kT, settings, 0);
  s.master_motion.reset();  // a new layer: a new reference
  s.slave_motion.reset();
  s.qs = vec({0.0});
  EXPECT_GT(blind.step(s.input()).slave_torque[0], 2.0 * torque);
  s.qs = vec({0.5 * stall.max_acceleration * h * h});
  (void)blind.step(s.input());
  EXPECT_LT(blind.energy().tank, 0.0);
}

// A held sample (feedback missed) books nothing; the catch-up books the whole displacement with
// the torque in effect then. The torques in effect while held did other work, and the layer adds
// the most they could have done differently: here the joint moved +d under +1 N while its sample
// was held, then stood under -1 N. Booking -1 N·d, the truth being +1 N·d, would credit the tank
// with 2 N·d that never flowed.
TEST(PassivityLayer, AHeldSampleIsBookedAtCatchUpWithTheWorstTheTorquesMeanwhileCouldDo) {
  const double d = 1e-3;  // m per period: 1 m/s
  const StallBounds stall{.max_velocity = 1.0};
  PassivityLayer layer(1, kT, unlimited(), /*actuation_delay_periods=*/0, {}, {}, stall);
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({1.0})};
  (void)layer.step(s.input());  // reference; +1 N from now
  s.rs = vec({-1.0});
  HeldMask held{};
  held[0] = true;
  (void)layer.step(s.input({}, held));  // truly at +d, sample held at 0; -1 N from now
  EXPECT_EQ(layer.energy().injected_slave, 0.0);
  s.qs = vec({d});  // caught up: it stood still under -1 N
  (void)layer.step(s.input());
  const double truth = 1.0 * d;
  const double booked = layer.energy().injected_slave;
  EXPECT_GE(booked, truth);
  EXPECT_NEAR(booked, -1.0 * d + 2.0 * stall.max_velocity * kT, 1e-15);  // -1 N·d + |Δtau|·D
}

// The same, at random: torques, motions within the stall bounds (max_velocity alone, or with
// max_acceleration, which bounds each held period's displacement from the last real velocity),
// held samples on any joint, with and without the actuation delay. Whenever every sample is real
// again, what the books took from the tank is not less than the work the torques really did.
TEST(PassivityLayer, HeldSamplesNeverBookLessThanTheTorquesDid) {
  const int joints = 3;
  for (const double acceleration : {0.0, 20.0}) {
    for (int delay : {0, 1}) {
      const StallBounds stall{.max_velocity = 0.5, .max_acceleration = acceleration};
      PassivityLayer layer(joints, kT, unlimited(), delay, {}, {}, stall);
      MotionTracker master_motion(joints), slave_motion(joints);
      std::mt19937_64 rng(11 + static_cast<unsigned>(delay));
      std::uniform_real_distribution<double> unit(-1.0, 1.0);
      const JointVector zero = JointVector::Zero(joints);  // the master stands: only the slave works
      JointVector q = JointVector::Zero(joints), last_q = q, seen = q, rs(joints), v = zero;
      double truth = 0.0;
      int catch_ups = 0;
      for (int k = 0; k < 20000; ++k) {
        // The period that just ended, with the torque that acted during it.
        if (k > 0) truth += layer.slave_torque_in_effect().dot(q - last_q);
        HeldMask held{};
        bool any_held = false;
        for (int i = 0; i < joints; ++i) {
          const auto j = static_cast<std::size_t>(i);
          held[j] = k > 0 && unit(rng) > 0.6;
          any_held = any_held || held[j];
          if (!held[j]) seen[i] = q[i];
          rs[i] = 5.0 * unit(rng);
        }
        const JointMotion& ms = slave_motion.update(seen, 1, held);
        for (int i = 0; i < joints; ++i) catch_ups += ms.span[static_cast<std::size_t>(i)] > 1;
        (void)layer.step(PassivityInput{&master_motion.update(zero), &ms, &zero, &v, &zero, &rs, 0.0});
        if (!any_held) {
          ASSERT_GE(layer.energy().injected_slave, truth - 1e-12)
              << "acceleration " << acceleration << ", delay " << delay << ", step " << k;
        }
        // The coming period: velocity within the bounds, constant over the period.
        last_q = q;
        for (int i = 0; i < joints; ++i) {
          v[i] = acceleration > 0.0 ? std::clamp(v[i] + acceleration * kT * unit(rng), -0.5, 0.5) : 0.5 * unit(rng);
          q[i] += v[i] * kT;
        }
      }
      EXPECT_GT(catch_ups, 1000);  // the case under test happened
    }
  }
}

// A late RPDO (docs/design.md "The timed bus"): the drive latches at each SYNC the newest command
// that reached it before, so a command that missed its SYNC leaves the one before in effect for
// that period. Marked late, the books take the worse of the two and never book less than the
// torques did; ignoring the mark books the command that did not act (positive control below).
TEST(PassivityLayer, LateCommandsNeverBookLessThanTheTorquesThatActed) {
  for (const bool honour_late : {true, false}) {
    PassivityLayer layer(1, kT, unlimited(), /*actuation_delay_periods=*/1);
    MotionTracker master_motion(1), slave_motion(1);
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    const JointVector zero = JointVector::Zero(1);
    JointVector q = zero, last_q = zero, rs(1), v = zero;
    std::vector<double> sent;
    double truth = 0.0, acting = 0.0;
    int late_periods = 0;
    bool under_booked = false;
    for (int k = 0; k < 5000; ++k) {
      if (k > 0) truth += acting * (q[0] - last_q[0]);
      std::array<bool, kMaxJoints> late{};
      late[0] = k >= 2 && unit(rng) > 0.0;  // the command of step k - 1 missed this SYNC
      late_periods += late[0];
      if (k >= 1) acting = late[0] ? sent[static_cast<std::size_t>(k) - 2] : sent[static_cast<std::size_t>(k) - 1];
      rs[0] = 5.0 * unit(rng);
      PassivityInput in{&master_motion.update(zero), &slave_motion.update(q), &zero, &v, &zero, &rs, 0.0};
      if (honour_late) in.slave_late = &late;
      sent.push_back(layer.step(in).slave_torque[0]);
      if (honour_late) {
        ASSERT_GE(layer.energy().injected_slave, truth - 1e-12) << "step " << k;
      } else {
        under_booked = under_booked || layer.energy().injected_slave < truth - 1e-3;
      }
      last_q = q;
      v[0] = 0.5 * unit(rng);
      q[0] += v[0] * kT;
    }
    EXPECT_GT(late_periods, 1000);
    if (!honour_late) {
      EXPECT_TRUE(under_booked) << "the positive control: late commands ignored under-book";
    }
  }
}

// A joint held while it speeds up into max_velocity, at the worst the stall bounds allow: each held
// period i moves it min(v0 + a·i·T, v_max)·T, the acceleration-limited periods first, then the
// ones at max_velocity. The torque in effect is +1 N while held and -1 N in the period that
// catches up, so the -1 N alone would book the whole displacement as energy given back: the
// catch-up must book what the +1 N did in every held period, those at max_velocity included.
TEST(PassivityLayer, AHeldStretchThatReachesMaxVelocityIsBookedAtMaxVelocity) {
  const StallBounds stall{.max_velocity = 1.0, .max_acceleration = 10.0};
  PassivityLayer layer(1, kT, unlimited(), /*actuation_delay_periods=*/0, {}, {}, stall);
  const double v0 = 0.97;  // the velocity at the last real sample (exact: no velocity error)
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({v0}), vec({0.0}), vec({1.0})};
  (void)layer.step(s.input());  // the last real sample; +1 N from now
  HeldMask held{};
  held[0] = true;
  const int periods = 8;  // 3 periods accelerating, 5 at max_velocity
  double q = 0.0, truth = 0.0;
  for (int i = 1; i <= periods; ++i) {
    const double v = std::min(v0 + stall.max_acceleration * i * kT, stall.max_velocity);
    truth += layer.slave_torque_in_effect()[0] * v * kT;
    q += v * kT;
    s.rs = vec({i == periods ? -1.0 : 1.0});
    (void)layer.step(s.input({}, held));
  }
  truth += layer.slave_torque_in_effect()[0] * stall.max_velocity * kT;  // the catch-up period, at -1 N
  q += stall.max_velocity * kT;
  s.qs = vec({q});
  (void)layer.step(s.input());
  EXPECT_GT(truth, 0.0);  // the torques put energy in; -1 N times the displacement would say -q
  EXPECT_GE(layer.energy().injected_slave, truth - 1e-12);
  EXPECT_NEAR(layer.energy().injected_slave, truth, 1e-9);  // the bound is tight for this motion
}

// With max_acceleration known, a held period is bounded by the last real velocity and what the
// acceleration adds, far tighter than max_velocity: the surplus of one held period at rest is
// |Δtau|·(v_err + a·T)·T, not |Δtau|·v_max·T.
TEST(PassivityLayer, TheAccelerationBoundTightensAHeldPeriodsSurplus) {
  const StallBounds stall{.max_velocity = 5.0, .max_acceleration = 10.0};
  MeasurementErrors errors;
  errors.slave_velocity[0] = 0.01;
  PassivityLayer layer(1, kT, unlimited(), /*actuation_delay_periods=*/0, {}, errors, stall);
  Step s{vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({0.0}), vec({1.0})};
  (void)layer.step(s.input());
  s.rs = vec({-1.0});
  HeldMask held{};
  held[0] = true;
  (void)layer.step(s.input({}, held));
  (void)layer.step(s.input());  // caught up, it had not moved
  EXPECT_NEAR(layer.energy().injected_slave, 2.0 * (0.01 + 10.0 * kT) * kT, 1e-15);
}

TEST(PassivityLayer, ADeadlineNeedsAVelocityOrAccelerationBound) {
  EXPECT_THROW(PassivityLayer(1, kT, TankSettings{}, 1, {}, {}, StallBounds{.drive_deadline_s = 0.01}), ParameterError);
}

}  // namespace
}  // namespace teleop::control
