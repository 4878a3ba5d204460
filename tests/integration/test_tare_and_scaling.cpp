// The force sensor's tare and motion scaling (issue 23, parts 5 and 3), in virtual time against
// the emulator's plant: the tare removes a sensor offset the emulator adds (sim.force_sensor.offset)
// and refuses one during motion or beyond max_tare; position_scale scales the slave's motion and
// the plant still gains no energy, the tank stays >= 0 and the reclaim stays within what friction
// really dissipated.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "books_noise.hpp"
#include "virtual_clock.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/force_tare.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/daemon/teleoperation_params.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"
#include "teleop/sim/energy_audit.hpp"

#ifndef TELEOP_SOURCE_DIR
#error "TELEOP_SOURCE_DIR must point at the repository"
#endif

namespace teleop::daemon {
namespace {

using control::TareOutcome;

class EmulatorPeer final : public SimPeer {
 public:
  explicit EmulatorPeer(sim::DeviceEmulator& e) : emulator(e) {}
  void poll(std::int64_t now_ns) noexcept override { emulator.poll(now_ns); }
  sim::DeviceEmulator& emulator;
};

// paper-sim.yaml with its text edited: each pair replaces a line that must be there.
config::TeleopdConfig paper_sim_with(const std::vector<std::pair<std::string, std::string>>& edits) {
  std::ifstream in(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  for (const auto& [from, to] : edits) {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "paper-sim.yaml has no " << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
  }
  auto c = config::parse_teleopd_config(text, "paper-sim.yaml (edited)");
  c.telemetry.status_socket.clear();
  return c;
}

const std::pair<std::string, std::string> kUserAtRest{"user: {amplitude: 0.25, omega: 1.0}",
                                                      "user: {amplitude: 0, omega: 1.0}"};
const std::string kSimBus = "  bus: {adapter_tx_us: 20, adapter_rx_us: 30, response_us: {mean: 150, jitter: 50}}";
// The emulated sensor reads 0.3 N more than the plant's force.
const std::pair<std::string, std::string> kSensorOffset{kSimBus, kSimBus + "\n  force_sensor: {offset: 0.3}"};
const std::string kSensorScale = "    scale: 0.001             # N per count (1 mN resolution)";
std::pair<std::string, std::string> tares(const std::string& keys) {
  return {kSensorScale, kSensorScale + "\n    " + keys};
}

// Daemon + emulator over one MemoryBus per bus, one period per step (as test_daemon_sim.cpp's Rig).
struct Rig {
  explicit Rig(const config::TeleopdConfig& c) : config(c) {
    for (const auto& b : config.buses) {
      auto& bus = buses.emplace_back(std::make_unique<drivers::MemoryBus>(drivers::MemoryBusOptions{}));
      drivers::MemoryEndpointOptions endpoint;
      endpoint.name = b.name;
      ports.push_back(BusPort{&bus->add_endpoint(endpoint), b.name, true});
      endpoint.name = b.name + "-devices";
      device_endpoints.push_back(&bus->add_endpoint(endpoint));
    }
    emulator = std::make_unique<sim::DeviceEmulator>(sim::emulator_setup(config), device_endpoints,
                                                     sim::EmulatorOptions{});
    peer = std::make_unique<EmulatorPeer>(*emulator);
    audit = std::make_unique<sim::EnergyAudit>(emulator->plant());
    teleop = std::make_unique<Teleoperation>(teleoperation_params(config), ports, peer.get(), clock);
    period = std::llround(config.controller.period_s * 1e9);
    teleop->begin(clock.now);
  }
  void step() {
    for (auto& b : buses) b->set_time_ns(clock.now);
    teleop->cycle(clock.now, 0);
    const bool ran = teleop->totals().running_cycles != running_seen;
    running_seen = teleop->totals().running_cycles;
    audit->observe(emulator->plant(), teleop->controller().energy(), ran);
    torque_steps.add(teleop->commanded_master(), teleop->commanded_slave());
    clock.now += period;
  }
  void run_s(double seconds) {
    for (long k = 0, n = std::lround(seconds / config.controller.period_s); k < n; ++k) step();
  }
  void start() {
    for (int i = 0; i < 5000 && teleop->state() != RunState::running; ++i) step();
    ASSERT_EQ(teleop->state(), RunState::running) << teleop->stop_message();
  }
  // The largest |master torque| commanded over the next `seconds`.
  double max_master_torque_over(double seconds) {
    double largest = 0.0;
    for (long k = 0, n = std::lround(seconds / config.controller.period_s); k < n; ++k) {
      step();
      largest = std::max(largest, std::abs(teleop->commanded_master()[0]));
    }
    return largest;
  }
  [[nodiscard]] double created_bound() const { return torque_steps.bound(config.plant.encoder); }

  config::TeleopdConfig config;
  teleop::testing::VirtualClock clock;
  std::vector<std::unique_ptr<drivers::MemoryBus>> buses;
  std::vector<BusPort> ports;
  std::vector<drivers::CanBus*> device_endpoints;
  std::unique_ptr<sim::DeviceEmulator> emulator;
  std::unique_ptr<EmulatorPeer> peer;
  std::unique_ptr<sim::EnergyAudit> audit;
  std::unique_ptr<Teleoperation> teleop;
  std::int64_t period = 0;
  std::uint64_t running_seen = 0;
  teleop::testing::TorqueSteps torque_steps;
};

// One torque step of the drives (rated 10 N, 1 per mille) and the sensor's 1 mN count: what is
// left of a removed offset.
constexpr double kTorqueStep = 0.01;

// The master at rest and the slave free (the wall is at -0.2 m): the true interaction force is 0,
// so all the master feels is the sensor's offset, unless the tare at the start removes it.
TEST(ForceTare, TheStartRemovesTheSensorsOffset) {
  Rig rig(paper_sim_with({kUserAtRest, kSensorOffset, tares("max_tare: 0.5")}));
  rig.start();
  rig.run_s(0.5);  // the 200 ms window, and after
  const control::TareResult tare = rig.teleop->tare_result();
  ASSERT_EQ(tare.outcome, TareOutcome::applied) << control::describe_tare(tare, 1);
  EXPECT_NEAR(tare.offset[0], 0.3, 2e-3);
  // The tare's zero and the configuration's differ by 0.3 N: the energy balance allows for it.
  const double half_count = rig.config.controller.slave_balance[0].force_error;
  EXPECT_NEAR(rig.teleop->controller().energy_balance(0).settings().force_error, half_count + 0.3, 2e-3);
  EXPECT_LE(rig.max_master_torque_over(1.0), kTorqueStep + 1e-9) << "the offset still pushes the master";
  EXPECT_LE(rig.audit->max_energy_created_J(), rig.created_bound());
  EXPECT_GE(rig.teleop->controller().energy().tank_min, 0.0);
}

// Positive control: the same station without tares: the offset pushes the master for ever.
TEST(ForceTare, WithoutTheTareTheOffsetPushesTheMaster) {
  Rig rig(paper_sim_with({kUserAtRest, kSensorOffset}));
  rig.start();
  rig.run_s(0.5);
  EXPECT_EQ(rig.teleop->tare_result().outcome, TareOutcome::none);
  EXPECT_NEAR(rig.max_master_torque_over(1.0), 0.3, kTorqueStep + 1e-9);
}

// The offset is larger than max_tare: refused, named, and the reading left as it was.
TEST(ForceTare, AnOffsetBeyondMaxTareIsRefused) {
  Rig rig(paper_sim_with({kUserAtRest, kSensorOffset, tares("max_tare: 0.1")}));
  rig.start();
  rig.run_s(0.5);
  const control::TareResult tare = rig.teleop->tare_result();
  ASSERT_EQ(tare.outcome, TareOutcome::refused_offset) << control::describe_tare(tare, 1);
  EXPECT_EQ(tare.joint, 0);
  EXPECT_NEAR(tare.value, 0.3, 2e-3);
  EXPECT_EQ(tare.offset[0], 0.0);
  const std::string text = control::describe_tare(tare, 1);
  EXPECT_NE(text.find("max_tare"), std::string::npos) << text;
  EXPECT_NEAR(rig.max_master_torque_over(0.5), 0.3, kTorqueStep + 1e-9);
}

// §V's user moves the master at up to 0.25 m/s: a tare asked for then is refused, and says so.
TEST(ForceTare, ATareDuringMotionIsRefused) {
  Rig rig(paper_sim_with({kSensorOffset, tares("max_tare: 0.5\n    tare_at_start: false")}));
  rig.start();
  rig.run_s(1.0);  // at t ~ 1 s the hand moves at ~0.13 m/s
  EXPECT_EQ(rig.teleop->tare_result().outcome, TareOutcome::none);
  rig.teleop->request_tare();
  rig.run_s(0.5);
  const control::TareResult tare = rig.teleop->tare_result();
  ASSERT_EQ(tare.outcome, TareOutcome::refused_motion) << control::describe_tare(tare, 1);
  EXPECT_EQ(tare.sequence, 1U);
  EXPECT_EQ(tare.joint, 0);
  EXPECT_GT(std::abs(tare.value), tare.limit);
  EXPECT_EQ(tare.offset[0], 0.0);
  const std::string text = control::describe_tare(tare, 1);
  EXPECT_NE(text.find("the slave moved"), std::string::npos) << text;
}

// station.engage: command and force_sensor.tare_at_engage (the default): teleopctl engage first
// tares, the slave held and at rest, for the 200 ms window, and only then aligns; engaged, the
// offset no longer pushes the master. The control: with tare_at_engage false the engage goes at
// once and the 0.3 N push stays.
const std::pair<std::string, std::string> kEngageByCommand{"  engage: at_start ", "  engage: command "};

TEST(ForceTare, AnEngageTaresFirstWithTheSlaveHeld) {
  Rig rig(paper_sim_with({kUserAtRest, kSensorOffset, kEngageByCommand, tares("max_tare: 0.5\n    tare_at_start: false")}));
  rig.start();
  rig.run_s(0.5);
  ASSERT_EQ(rig.teleop->station(), control::StationState::disengaged);
  EXPECT_EQ(rig.teleop->tare_result().outcome, TareOutcome::none);
  rig.teleop->request_engage(true);
  int held_cycles = 0;
  for (; held_cycles < 1000 && rig.teleop->station() == control::StationState::disengaged; ++held_cycles) rig.step();
  const control::TareResult tare = rig.teleop->tare_result();
  std::printf("engage: held %d cycles for the tare (%s)\n", held_cycles, control::describe_tare(tare, 1).c_str());
  ASSERT_EQ(tare.outcome, TareOutcome::applied) << control::describe_tare(tare, 1);
  EXPECT_NEAR(tare.offset[0], 0.3, 2e-3);
  EXPECT_GE(held_cycles, rig.config.devices.force_sensor->tare.window_samples) << "it engaged before the window ended";
  EXPECT_LE(held_cycles, rig.config.devices.force_sensor->tare.window_samples + 3);
  rig.run_s(0.5);
  EXPECT_EQ(rig.teleop->station(), control::StationState::engaged);
  EXPECT_LE(rig.max_master_torque_over(1.0), kTorqueStep + 1e-9) << "the offset still pushes the master";
  EXPECT_LE(rig.audit->max_energy_created_J(), rig.created_bound());
}

TEST(ForceTare, WithoutTareAtEngageTheEngageGoesAtOnceAndTheOffsetStays) {
  Rig rig(paper_sim_with({kUserAtRest, kSensorOffset, kEngageByCommand,
                          tares("max_tare: 0.5\n    tare_at_start: false\n    tare_at_engage: false")}));
  rig.start();
  rig.run_s(0.5);
  rig.teleop->request_engage(true);
  rig.step();
  rig.step();
  EXPECT_NE(rig.teleop->station(), control::StationState::disengaged);
  rig.run_s(0.5);
  EXPECT_EQ(rig.teleop->tare_result().outcome, TareOutcome::none);
  EXPECT_NEAR(rig.max_master_torque_over(1.0), 0.3, kTorqueStep + 1e-9);
}

// The request path at rest, after the start: the same request is applied (the positive control of
// the refusal above), and one outside operation is refused at once.
TEST(ForceTare, ARequestedTareAtRestIsAppliedAndOneInSafeStopRefused) {
  Rig rig(paper_sim_with({kUserAtRest, kSensorOffset, tares("max_tare: 0.5\n    tare_at_start: false")}));
  rig.start();
  rig.run_s(0.3);
  EXPECT_NEAR(rig.max_master_torque_over(0.2), 0.3, kTorqueStep + 1e-9);
  rig.teleop->request_tare();
  rig.run_s(0.5);
  ASSERT_EQ(rig.teleop->tare_result().outcome, TareOutcome::applied);
  EXPECT_LE(rig.max_master_torque_over(0.5), kTorqueStep + 1e-9);
  rig.teleop->request_safe_stop(StopCause::operator_stop);
  rig.run_s(0.1);
  rig.teleop->request_tare();
  rig.run_s(0.01);
  const control::TareResult refused = rig.teleop->tare_result();
  EXPECT_EQ(refused.outcome, TareOutcome::refused_state);
  EXPECT_EQ(refused.sequence, 2U);
  EXPECT_NEAR(refused.offset[0], 0.3, 2e-3) << "a refusal keeps the offset in effect";
}

// §V (paper-sim) with transparency.position_scale: the slave's motion is the master's scaled, and
// the passivity promise holds against the plant.
class PositionScale : public ::testing::TestWithParam<double> {};

TEST_P(PositionScale, ScalesTheSlavesMotionAndCreatesNoEnergy) {
  const double scale = GetParam();
  std::ostringstream key;
  key << "  force_scale: 1           # master force = force_scale · measured interaction force\n"
      << "  position_scale: " << scale;
  // The slave's travel scales too: at scale 2 it reaches 0.5 m, past paper-sim's ±0.4 m limits,
  // whose wall would stop it at 0.39 m (the wall's own test: JointWalls.*). Limits that the scaled
  // motion stays inside.
  Rig rig(paper_sim_with(
      {{"  force_scale: 1           # master force = force_scale · measured interaction force", key.str()},
       {"limits: {min: -0.4, max: 0.4,", "limits: {min: -0.8, max: 0.8,"}}));
  ASSERT_EQ(rig.config.controller.gains.position_scale[0], scale);
  rig.start();
  // The positive half-wave has no wall (it is at -0.2 m): its peaks compare the motions.
  double master_peak = 0.0, slave_peak = 0.0;
  const double start_s = rig.emulator->plant().time();
  for (long k = 0; k < 20'000; ++k) {
    rig.step();
    if (rig.emulator->plant().time() - start_s < 5.0) continue;  // past the first peak's transient
    master_peak = std::max(master_peak, rig.emulator->plant().master_position()[0]);
    slave_peak = std::max(slave_peak, rig.emulator->plant().slave_position()[0]);
  }
  ASSERT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  // Within 10 %: the PD's tracking error at the peak (Coulomb friction against k_ps, the limiter
  // when the tank is low) takes 6 % off at s = 0.5 (0.117 m for 0.125).
  EXPECT_NEAR(slave_peak / master_peak, scale, 0.1 * scale) << "master peak " << master_peak << ", slave " << slave_peak;
  std::printf("position_scale %g: slave peak / master peak %.3f, tank min %.4f J, created %.2e J (bound %.2e), "
              "reclaimed %.4f J of %.4f J dissipated\n",
              scale, slave_peak / master_peak, rig.teleop->controller().energy().tank_min,
              rig.audit->max_energy_created_J(), rig.created_bound(), rig.teleop->controller().energy().reclaimed,
              rig.emulator->plant().energy().slave_friction());
  const auto& e = rig.teleop->controller().energy();
  EXPECT_GE(e.tank_min, 0.0);
  EXPECT_LE(rig.audit->max_energy_created_J(), rig.created_bound()) << "energy created in the plant";
  EXPECT_LE(rig.audit->max_reclaim_excess_J(), rig.config.controller.estimator.tolerance)
      << "reclaimed beyond the friction the plant dissipated";
  EXPECT_LE(e.reclaimed, rig.emulator->plant().energy().slave_friction() + rig.config.controller.estimator.tolerance);
}

INSTANTIATE_TEST_SUITE_P(HalfAndDouble, PositionScale, ::testing::Values(0.5, 2.0));

}  // namespace
}  // namespace teleop::daemon
