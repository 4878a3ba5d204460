// Two tanks over a delayed channel (issue 14): the energy exchange's dedupe and sending, and the
// per-side controllers it joins.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "allocation_counter.hpp"
#include "teleop/control/energy_exchange.hpp"
#include "teleop/control/parameter_error.hpp"
#include "teleop/control/side_controller.hpp"

namespace teleop::control {
namespace {

constexpr double kT = 1e-3;

TankSettings tank(double initial) {
  TankSettings s;
  s.initial_energy = initial;
  return s;
}

// A one-joint layer at rest, stepped once so that it has reserved for its (zero) torques.
std::unique_ptr<PassivityLayer> layer(double initial) {
  auto p = std::make_unique<PassivityLayer>(1, kT, tank(initial), 1);
  MotionTracker mm(1), ms(1);
  const JointVector zero = JointVector::Zero(1);
  (void)p->step({&mm.update(zero), &ms.update(zero), &zero, &zero, &zero, &zero, 0.0});
  return p;
}

TEST(EnergyReceiver, ADuplicateAddsOnce) {
  auto t = layer(0.0);
  EnergyReceiver rx;
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = 7, .quantum_J = 0.25}, *t), 0.25);
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = 7, .quantum_J = 0.25}, *t), 0.0);
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = 7, .quantum_J = 0.25}, *t), 0.0);
  EXPECT_DOUBLE_EQ(t->energy().tank, 0.25);
  EXPECT_EQ(rx.counts().duplicates, 2);
}

TEST(EnergyReceiver, ReorderedRecordsAddOnceEachAndTheirDuplicatesNever) {
  auto t = layer(0.0);
  EnergyReceiver rx;
  // 5, 3, 4, 1, then each again, then a jump ahead and the old ones once more.
  for (std::uint64_t s : {5, 3, 4, 1, 5, 3, 4, 1}) (void)rx.receive({.sequence = s, .quantum_J = 1.0}, *t);
  EXPECT_DOUBLE_EQ(t->energy().tank, 4.0);
  (void)rx.receive({.sequence = 60, .quantum_J = 1.0}, *t);  // 1..5 still inside the window
  for (std::uint64_t s : {5, 3, 4, 1, 2}) (void)rx.receive({.sequence = s, .quantum_J = 1.0}, *t);
  EXPECT_DOUBLE_EQ(t->energy().tank, 6.0);  // 60 and the never-seen 2
}

TEST(EnergyReceiver, RecordsOlderThanTheWindowAreDroppedEvenIfNeverSeen) {
  auto t = layer(0.0);
  EnergyReceiver rx;
  (void)rx.receive({.sequence = 1000, .quantum_J = 1.0}, *t);
  const std::uint64_t oldest = 1000 - EnergyReceiver::kWindow + 1;
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = oldest - 1, .quantum_J = 1.0}, *t), 0.0);  // just outside
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = oldest, .quantum_J = 1.0}, *t), 1.0);      // just inside
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = 0, .quantum_J = 1.0}, *t), 0.0);
  EXPECT_EQ(rx.counts().too_old, 2);
  // A jump of more than the window forgets everything below it: those are too old now.
  (void)rx.receive({.sequence = 5000, .quantum_J = 1.0}, *t);
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = 1000, .quantum_J = 1.0}, *t), 0.0);
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = 5000, .quantum_J = 1.0}, *t), 0.0);
  EXPECT_DOUBLE_EQ(t->energy().tank, 3.0);
}

TEST(EnergyReceiver, LostRecordsAreSimplyLostAndLateOnesInsideTheWindowStillCount) {
  auto t = layer(0.0);
  EnergyReceiver rx;
  for (std::uint64_t s = 0; s < 100; s += 2) (void)rx.receive({.sequence = s, .quantum_J = 0.5}, *t);  // odd lost
  EXPECT_DOUBLE_EQ(t->energy().tank, 25.0);
  (void)rx.receive({.sequence = 97, .quantum_J = 0.5}, *t);  // a late one within 64 of 98
  (void)rx.receive({.sequence = 97, .quantum_J = 0.5}, *t);
  EXPECT_DOUBLE_EQ(t->energy().tank, 25.5);
}

TEST(EnergyReceiver, NeverCreditsANegativeOrNonFiniteQuantum) {
  auto t = layer(0.1);
  EnergyReceiver rx;
  std::uint64_t sequence = 0;
  for (double q : {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    EXPECT_EQ(rx.receive({.sequence = sequence++, .quantum_J = q}, *t), 0.0);
  }
  EXPECT_DOUBLE_EQ(t->energy().tank, 0.1);
  EXPECT_EQ(rx.counts().invalid, 3);
}

// A receiver that has heard the peer report `level` with `acknowledged`.
EnergyReceiver heard(double level, std::uint64_t acknowledged = 0, std::uint64_t sequence = 0) {
  EnergyReceiver rx;
  auto sink = layer(0.0);
  (void)rx.receive({.sequence = sequence, .quantum_J = 0.0, .sender_tank_J = level, .acknowledged = acknowledged},
                   *sink);
  return rx;
}

TEST(EnergySender, SendsHalfTheDifferenceTimesTheFractionDownhillAndItLeavesTheTankWhenSent) {
  auto t = layer(0.5);
  const EnergyReceiver peer = heard(0.1);
  EnergySender tx({.send_fraction = 0.1});
  const EnergyRecord a = tx.send(*t, peer);
  EXPECT_EQ(a.sequence, 0u);
  EXPECT_DOUBLE_EQ(a.quantum_J, 0.1 * (0.5 - 0.1) / 2);
  EXPECT_DOUBLE_EQ(t->energy().tank, 0.5 - a.quantum_J);  // out now, before any arrival
  EXPECT_DOUBLE_EQ(a.sender_tank_J, t->energy().tank);     // the level after it left
  EXPECT_EQ(a.acknowledged, 1u);                           // the peer's record 0 was seen
  // The peer has not acknowledged record 0 yet: it counts as the peer's, in flight.
  const EnergyRecord b = tx.send(*t, peer);
  EXPECT_EQ(b.sequence, 1u);
  EXPECT_DOUBLE_EQ(b.quantum_J, 0.1 * ((0.5 - a.quantum_J) - (0.1 + a.quantum_J)) / 2);
  EXPECT_DOUBLE_EQ(t->energy().tank, 0.5 - a.quantum_J - b.quantum_J);
}

TEST(EnergySender, SendsNothingUphillOrLevelOrBeforeTheFirstReport) {
  auto t = layer(0.2);
  EnergySender tx({.send_fraction = 0.5});
  EXPECT_EQ(tx.send(*t, EnergyReceiver{}).quantum_J, 0.0);  // nothing heard yet
  EXPECT_EQ(tx.send(*t, heard(0.3)).quantum_J, 0.0);        // uphill
  EXPECT_EQ(tx.send(*t, heard(0.2)).quantum_J, 0.0);        // level
  EXPECT_DOUBLE_EQ(t->energy().tank, 0.2);
  EXPECT_EQ(tx.send(*t, EnergyReceiver{}).sequence, 3u);  // the sequence goes on
}

// What was sent after the record the peer acknowledged is in flight (or lost): counted as the
// peer's until a report shows whether it arrived.
TEST(EnergySender, CountsWhatIsInFlightSinceThePeersAcknowledgement) {
  auto t = layer(1.0);
  EnergySender tx({.send_fraction = 0.2});
  const EnergyReceiver low = heard(0.0);
  double sent[5];
  for (double& q : sent) q = tx.send(*t, low).quantum_J;  // records 0..4
  const auto report = [](std::uint64_t acknowledged) {
    return PeerReport{.heard = true, .sequence = 9, .tank_J = 0.05, .acknowledged = acknowledged};
  };
  EXPECT_DOUBLE_EQ(tx.peer_estimate(report(0)), 0.05 + sent[0] + sent[1] + sent[2] + sent[3] + sent[4]);
  EXPECT_NEAR(tx.peer_estimate(report(3)), 0.05 + sent[3] + sent[4], 1e-15);
  EXPECT_DOUBLE_EQ(tx.peer_estimate(report(5)), 0.05);
  // An acknowledgement of records never sent is wrong: the report alone.
  EXPECT_DOUBLE_EQ(tx.peer_estimate(report(100)), 0.05);
  EXPECT_EQ(tx.peer_estimate(PeerReport{}), 0.0);
  // Acknowledgements older than the history: what the history remembers is in flight.
  for (std::uint64_t k = 0; k < EnergySender::kHistory; ++k) (void)tx.send(*t, EnergyReceiver{});  // 0 J each
  EXPECT_DOUBLE_EQ(tx.peer_estimate(report(0)), 0.05);
}

// Numbered from first_sequence (teleopd: its start time in us): the in-flight count is the same
// as from 0, and a receiver that saw a predecessor numbered lower takes the new records as new
// while the predecessor's duplicates stay old.
TEST(EnergySender, NumbersFromTheFirstSequenceAndARestartedSenderIsTakenAsNew) {
  const std::uint64_t first = 1'797'000'000'000'000;  // 2026-12 in us since 1970
  auto t = layer(1.0);
  EnergySender tx({.send_fraction = 0.2, .first_sequence = first});
  const EnergyReceiver low = heard(0.0);
  double sent[3];
  for (double& q : sent) q = tx.send(*t, low).quantum_J;  // records first .. first + 2
  const auto report = [](std::uint64_t acknowledged) {
    return PeerReport{.heard = true, .sequence = 9, .tank_J = 0.05, .acknowledged = acknowledged};
  };
  EXPECT_DOUBLE_EQ(tx.peer_estimate(report(0)), 0.05 + sent[0] + sent[1] + sent[2]);  // none acknowledged
  EXPECT_NEAR(tx.peer_estimate(report(first + 2)), 0.05 + sent[2], 1e-15);
  EXPECT_DOUBLE_EQ(tx.peer_estimate(report(first + 3)), 0.05);

  auto receiving = layer(0.0);
  EnergyReceiver rx;
  for (std::uint64_t k = 0; k < 500; ++k) (void)rx.receive({.sequence = k, .quantum_J = 1e-3}, *receiving);
  const double before = receiving->energy().tank;
  // The restarted sender numbers from its own, later start: credited.
  EXPECT_DOUBLE_EQ(rx.receive({.sequence = first, .quantum_J = 2e-3}, *receiving), 2e-3);
  // Its predecessor's records, late or duplicated: never.
  EXPECT_EQ(rx.receive({.sequence = 499, .quantum_J = 1e-3}, *receiving), 0.0);
  EXPECT_EQ(rx.receive({.sequence = 500, .quantum_J = 1e-3}, *receiving), 0.0);
  EXPECT_DOUBLE_EQ(receiving->energy().tank, before + 2e-3);
}

TEST(EnergyReceiver, TheNewestRecordIsThePeersReportAndABadLevelIsNone) {
  auto t = layer(0.0);
  EnergyReceiver rx;
  EXPECT_FALSE(rx.report().heard);
  EXPECT_EQ(rx.acknowledged(), 0u);
  (void)rx.receive({.sequence = 4, .quantum_J = 0.0, .sender_tank_J = 0.3, .acknowledged = 2}, *t);
  (void)rx.receive({.sequence = 3, .quantum_J = 0.0, .sender_tank_J = 0.9, .acknowledged = 1}, *t);  // older
  (void)rx.receive({.sequence = 4, .quantum_J = 0.0, .sender_tank_J = 0.9, .acknowledged = 1}, *t);  // again
  EXPECT_TRUE(rx.report().heard);
  EXPECT_EQ(rx.report().sequence, 4u);
  EXPECT_DOUBLE_EQ(rx.report().tank_J, 0.3);
  EXPECT_EQ(rx.report().acknowledged, 2u);
  EXPECT_EQ(rx.acknowledged(), 5u);
  for (double level : {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    (void)rx.receive({.sequence = rx.acknowledged(), .quantum_J = 0.1, .sender_tank_J = level}, *t);
  }
  EXPECT_DOUBLE_EQ(rx.report().tank_J, 0.3);
  EXPECT_DOUBLE_EQ(t->energy().tank, 0.3);  // the quanta still count: the level is only a hint
}

// A report is a hint: whatever it says (an empty peer, one acknowledging everything), what is sent
// comes out of the tank, and nothing is ever credited for it.
TEST(EnergySender, AWrongReportOnlyMovesWhatTheTankHolds) {
  auto t = layer(0.3);
  EnergySender tx({.send_fraction = 1.0});
  const EnergyReceiver liar = heard(0.0, 1u << 30);
  double sent = 0.0;
  for (int k = 0; k < 50; ++k) sent += tx.send(*t, liar).quantum_J;
  EXPECT_GE(t->energy().tank, 0.0);
  EXPECT_NEAR(sent + t->energy().tank, 0.3, 1e-12);
  EXPECT_EQ(t->energy().received, 0.0);
}

// Sending never takes what the limiter reserved for the torques in flight: a torque along a fast
// motion keeps its worst booking in the tank, and the tank stays >= 0 when it is booked.
TEST(EnergySender, NeverTakesTheLimitersReserve) {
  TankSettings settings = tank(0.05);
  settings.damper_gain = 0.0;  // the request alone, along the motion
  PassivityLayer p(1, kT, settings, 1);
  MotionTracker mm(1), ms(1);
  JointVector q = JointVector::Zero(1);
  const JointVector v = JointVector::Constant(1, 2.0), zero = JointVector::Zero(1);
  const JointVector request = JointVector::Constant(1, 5.0);  // 10 mJ a period along v
  for (int k = 0; k < 3; ++k) {
    (void)p.step({&mm.update(q), &ms.update(zero), &v, &zero, &request, &zero, 0.0});
    const double spare = p.spare_energy();
    EXPECT_LT(spare, p.energy().tank);
    const double taken = p.take_to_send(1.0);  // asks for everything
    EXPECT_DOUBLE_EQ(taken, spare);
    EXPECT_GE(p.energy().tank, 0.0);
    q[0] += v[0] * kT;
  }
  for (int k = 0; k < 5; ++k) {  // the torques in flight are booked: the reserve covered them
    (void)p.step({&mm.update(q), &ms.update(zero), &v, &zero, &zero, &zero, 0.0});
    q[0] += v[0] * kT;
  }
  EXPECT_GE(p.energy().tank_min, 0.0);
  EXPECT_EQ(p.take_to_send(-1.0), 0.0);
  EXPECT_EQ(p.take_to_send(std::numeric_limits<double>::quiet_NaN()), 0.0);
}

TEST(ExchangeSettings, RefusesBadSettingsNamingThem) {
  EXPECT_THROW(EnergySender({.send_fraction = 1.5}), ParameterError);
  EXPECT_THROW(EnergySender({.send_fraction = std::numeric_limits<double>::quiet_NaN()}), ParameterError);
  try {
    EnergySender({.send_fraction = -0.1});
    FAIL();
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("send_fraction"), std::string::npos);
  }
}

TEST(StateReceiver, KeepsTheNewestBySequenceAndMeasuresTheDelayFromTheSendTime) {
  StateReceiver rx;
  EXPECT_EQ(rx.latest(), nullptr);
  StateRecord r;
  r.position = JointVector::Constant(1, 1.0);
  r.sequence = 5;
  r.send_time_s = 1.000;
  EXPECT_TRUE(rx.receive(r, 1.025));
  EXPECT_NEAR(rx.delay_s(), 0.025, 1e-12);
  r.sequence = 4;  // reordered: older than the latest
  r.position[0] = 2.0;
  EXPECT_FALSE(rx.receive(r, 1.030));
  r.sequence = 5;  // duplicate
  EXPECT_FALSE(rx.receive(r, 1.030));
  ASSERT_NE(rx.latest(), nullptr);
  EXPECT_EQ(rx.latest()->position[0], 1.0);
  EXPECT_EQ(rx.ignored(), 2);
}

// Two sides joined directly, every energy record delivered three times and state one period late:
// what the tanks hold together never exceeds what they started with plus what the damper and
// the reclaim brought in.
TEST(SideController, DuplicatedEnergyRecordsNeverAddTwice) {
  auto p = ControllerParameters::paper_table1();
  SideController master(Side::master, p, {.send_fraction = 0.05});
  SideController slave(Side::slave, p, {.send_fraction = 0.05});
  SideMeasurements mm, ms;
  mm.position.setZero(1);
  ms.position.setZero(1);
  ms.interaction_force.setZero(1);
  for (int k = 0; k < 2000; ++k) {
    const double t = k * kT;
    mm.position[0] = 0.1 * std::sin(t);
    ms.position[0] = 0.1 * std::sin(t - 0.01);
    ASSERT_EQ(master.step(mm, t), StepStatus::ok);
    ASSERT_EQ(slave.step(ms, t), StepStatus::ok);
    for (int copy = 0; copy < 3; ++copy) {
      (void)slave.receive_energy(master.energy_to_send());
      (void)master.receive_energy(slave.energy_to_send());
    }
    master.receive_state(slave.state_to_send(), t + kT);
    slave.receive_state(master.state_to_send(), t + kT);
  }
  const auto& em = master.energy();
  const auto& es = slave.energy();
  EXPECT_GT(em.sent + es.sent, 0.01);
  EXPECT_DOUBLE_EQ(es.received, em.sent);
  EXPECT_DOUBLE_EQ(em.received, es.sent);
  EXPECT_EQ(master.energy_receiver().counts().duplicates, 2 * 2000);
  EXPECT_NEAR(master.output().remote_age_s, kT, 1e-12);
}

// A held sample (the feedback missed) is not a standstill: the velocity estimate waits for the
// next real sample instead of reading a zero step and then a double one (joint_motion.hpp). The
// same repeated positions without the flag show the difference the wiring makes.
// A reload on one PC retunes that side: the slave's PD follows the new stiffness at once (the
// torque on the same 1 cm error doubles with k_ps), and a friction model of 0 reclaims nothing.
TEST(SideController, ARetuneTakesThisSidesNewGainsAndFriction) {
  auto p = ControllerParameters::paper_table1();
  p.tank.initial_energy = 1.0;  // the limiter leaves these torques alone
  p.align.tolerance = 0.05;     // the 1 cm offset is tracked at once, not aligned first (engage_gate.hpp)
  auto stiffer = p;
  stiffer.gains = TransparencyGains::uniform(1, 2.0 * p.gains.slave_stiffness[0], p.gains.slave_damping[0]);
  SideController as_before(Side::slave, p, ExchangeSettings{});
  SideController retuned(Side::slave, p, ExchangeSettings{});
  BilateralController::check_retune(p, stiffer);
  retuned.apply_checked_retune(stiffer);
  StateRecord master_at;
  master_at.position = JointVector::Constant(1, 0.01);
  master_at.velocity = master_at.force = master_at.desired_force = JointVector::Zero(1);
  SideMeasurements ms;
  ms.position.setZero(1);
  ms.interaction_force.setZero(1);
  for (SideController* c : {&as_before, &retuned}) {
    c->receive_state(master_at, 0.0);
    ASSERT_EQ(c->step(ms, kT), StepStatus::ok);
  }
  EXPECT_NEAR(as_before.output().torque[0], p.gains.slave_stiffness[0] * 0.01, 0.05);
  EXPECT_NEAR(retuned.output().torque[0], 2.0 * as_before.output().torque[0], 0.05);

  // Sliding at 0.1 m/s, pushed by the PD 1 cm behind the master (the actuator's work is what the
  // energy balance lets the reclaim take): reclaim with Table I's friction, none once the model is
  // retuned to 0.
  master_at.velocity[0] = 0.1;
  auto frictionless = p;
  frictionless.slave_friction[0].coulomb = frictionless.slave_friction[0].viscous = 0.0;
  BilateralController::check_retune(p, frictionless);
  SideController reclaiming(Side::slave, p, ExchangeSettings{});
  SideController none(Side::slave, p, ExchangeSettings{});
  none.apply_checked_retune(frictionless);
  double reclaimed = 0.0, reclaimed_none = 0.0;
  for (int k = 1; k < 3000; ++k) {
    ms.position[0] = 0.1 * k * kT;
    master_at.position[0] = ms.position[0] + 0.01;
    master_at.sequence = static_cast<std::uint64_t>(k);
    for (SideController* c : {&reclaiming, &none}) {
      c->receive_state(master_at, k * kT);
      ASSERT_EQ(c->step(ms, k * kT), StepStatus::ok);
    }
    reclaimed += reclaiming.output().reclaimed_this_step;
    reclaimed_none += none.output().reclaimed_this_step;
  }
  EXPECT_GT(reclaimed, 0.0);
  EXPECT_EQ(reclaimed_none, 0.0);
}

// use_drive_velocity per joint, as with role local: the drive's velocity instead of the
// estimate, for the PD, the state sent to the peer and the books; a non-finite one where it is
// used is a non-finite input (zero torque), where it is not it is never read.
TEST(SideController, UsesTheDrivesVelocityWhereTheJointSaysSo) {
  const auto p = ControllerParameters::paper_table1();
  SideController slave(Side::slave, p, ExchangeSettings{});
  SideMeasurements ms;
  ms.position.setZero(1);
  ms.interaction_force.setZero(1);
  ms.velocity = JointVector::Constant(1, 0.37);
  ms.drive_velocity[0] = true;
  for (int k = 0; k < 5; ++k) {
    ms.position[0] = 1e-4 * k;  // differentiated: 0.1 m/s
    ASSERT_EQ(slave.step(ms, k * kT), StepStatus::ok);
    EXPECT_EQ(slave.output().velocity[0], 0.37);
    EXPECT_EQ(slave.state_to_send().velocity[0], 0.37);
  }
  ms.velocity[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(slave.step(ms, 5 * kT), StepStatus::non_finite_input);
  EXPECT_EQ(slave.output().torque[0], 0.0);
  ms.drive_velocity[0] = false;  // not used: never read
  EXPECT_EQ(slave.step(ms, 6 * kT), StepStatus::ok);
  EXPECT_NE(slave.output().velocity[0], 0.37);
}

TEST(SideController, HeldSamplesWaitForTheNextRealOne) {
  auto p = ControllerParameters::paper_table1();
  SideController flagged(Side::slave, p, ExchangeSettings{});
  SideController unflagged(Side::slave, p, ExchangeSettings{});
  SideMeasurements ms;
  ms.position.setZero(1);
  ms.interaction_force.setZero(1);
  double spread_flagged = 0.0, spread_unflagged = 0.0, last = 0.0;
  for (int k = 0; k < 3000; ++k) {
    const bool held = k > 1000 && k % 3 == 1;
    if (!held) last = 0.1 * k * kT;  // 0.1 m/s; a held sample repeats the last real position
    ms.position[0] = last;
    ms.held[0] = held;
    ASSERT_EQ(flagged.step(ms, k * kT), StepStatus::ok);
    ms.held[0] = false;
    ASSERT_EQ(unflagged.step(ms, k * kT), StepStatus::ok);
    if (k > 1500) {
      spread_flagged = std::max(spread_flagged, std::abs(flagged.output().velocity[0] - 0.1));
      spread_unflagged = std::max(spread_unflagged, std::abs(unflagged.output().velocity[0] - 0.1));
    }
  }
  EXPECT_LT(spread_flagged, 0.01);
  EXPECT_GT(spread_unflagged, 3 * spread_flagged);
}

TEST(SideController, StepAndExchangeMakeNoHeapAllocation) {
  auto p = ControllerParameters::paper_table1();
  auto master = std::make_unique<SideController>(Side::master, p, ExchangeSettings{});
  auto slave = std::make_unique<SideController>(Side::slave, p, ExchangeSettings{});
  SideMeasurements mm, ms;
  mm.position.setZero(1);
  ms.position.setZero(1);
  ms.interaction_force.setZero(1);
  testing::AllocationScope scope;
  for (int k = 0; k < 2000; ++k) {
    mm.position[0] = 0.25 * std::sin(k * kT);
    ms.position[0] = 0.2 * std::sin(k * kT - 0.1);
    (void)master->step(mm, k * kT);
    (void)slave->step(ms, k * kT);
    (void)slave->receive_energy(master->energy_to_send());
    (void)master->receive_energy(slave->energy_to_send());
    master->receive_state(slave->state_to_send(), k * kT);
    slave->receive_state(master->state_to_send(), k * kT);
  }
  EXPECT_EQ(scope.count(), 0u);
}

TEST(SideController, NonFiniteInputZeroesTheTorqueAndSendsNothing) {
  auto p = ControllerParameters::paper_table1();
  SideController slave(Side::slave, p, ExchangeSettings{});
  SideMeasurements ms;
  ms.position.setZero(1);
  ms.interaction_force = JointVector::Constant(1, std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(slave.step(ms, 0.0), StepStatus::non_finite_input);
  EXPECT_FALSE(slave.output().sent);
  EXPECT_EQ(slave.output().torque[0], 0.0);
}

TEST(SideController, RefusesAStateRecordOfTheWrongShapeOrNotFinite) {
  auto p = ControllerParameters::paper_table1();
  SideController master(Side::master, p, ExchangeSettings{});
  StateRecord r;
  r.position = JointVector::Zero(2);  // another joint count
  r.velocity = JointVector::Zero(2);
  r.force = JointVector::Zero(2);
  master.receive_state(r, 0.0);
  r.position = r.velocity = JointVector::Zero(1);
  r.force = JointVector::Constant(1, std::numeric_limits<double>::infinity());
  master.receive_state(r, 0.0);
  EXPECT_EQ(master.refused_states(), 2);
  EXPECT_EQ(master.state_receiver().latest(), nullptr);
  r.force.setZero();
  master.receive_state(r, 0.0);
  EXPECT_NE(master.state_receiver().latest(), nullptr);
}

}  // namespace
}  // namespace teleop::control
