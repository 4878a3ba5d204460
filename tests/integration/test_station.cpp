// The operator's station (issue 23 §1) against the plant's truth, in virtual time over the
// MemoryBus: the master held 0.2 m from the slave, then engaged. The slave's speed (the plant's,
// not an estimate) never exceeds the align bound, the master feels no transparency force before
// the station is aligned, and the plant gains no energy (sim::EnergyAudit). The same after a safe
// stop and enable with role master and role slave, the master moved in the meantime: the slave is
// not pulled to where the master went. The clutch (indexing), ten times while the user moves the
// master: the slave never jumps and tracks at each new offset.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <span>
#include <sstream>
#include <string>

#include "allocation_counter.hpp"
#include "books_noise.hpp"
#include "virtual_clock.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/peer_link.hpp"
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

using teleop::testing::VirtualClock;

constexpr double kAlignVelocity = 0.1;  // station.align.max_velocity, m/s
constexpr double kOffset = 0.2;         // how far from the slave the master is held, m
constexpr double kSlaveStart = -0.25;   // where the slave starts: in the wall (paper-sim's at -0.2 m)
// The slave's speed may exceed its reference's by what the wall's push (below: the slave starts
// in it) and the encoder noise in the PD's damping term add: 20 % (measured: 15 % with the wall,
// below 0 % without).
constexpr double kSpeedBound = 1.2 * kAlignVelocity;

std::string paper_text() {
  std::ifstream in(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void replace(std::string& text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos) << "paper-sim.yaml has no " << from;
  text.replace(at, from.size(), to);
}

// paper-sim.yaml with the master at `master_at` (moved by a sine of amplitude `amplitude` around
// it), the slave at `slave_at`, positions absolute, the align rule of the constants above; for ROLE.
std::string station_text(config::Role role, double master_at, double slave_at, double amplitude,
                         const std::string& engage) {
  std::string text = paper_text();
  replace(text, "  master: {mass: 0.1, coulomb: 0.0, viscous: 0.1}",
          "  master: {mass: 0.1, coulomb: 0.0, viscous: 0.1, initial_position: " + std::to_string(master_at) + "}");
  replace(text, "  slave: {mass: 0.1, coulomb: 0.1, viscous: 2.0}",
          "  slave: {mass: 0.1, coulomb: 0.1, viscous: 2.0, initial_position: " + std::to_string(slave_at) + "}");
  replace(text, "  user: {amplitude: 0.25, omega: 1.0}", "  user: {amplitude: " + std::to_string(amplitude) + ", omega: 0.5}");
  replace(text, "  mode: relative", "  mode: absolute");
  replace(text, "  engage: at_start ", "  engage: " + engage + " ");
  replace(text, "align: {max_velocity: 0.05, max_acceleration: 0.5,",
          "align: {max_velocity: " + std::to_string(kAlignVelocity) + ", max_acceleration: 0.5,");
  if (role == config::Role::local) return text;
  const std::size_t master = text.find("  master:\n    axes:"), slave = text.find("  slave:\n    axes:");
  const std::size_t end = text.find("\ncanopen:");
  if (role == config::Role::master) {
    text.erase(slave, end + 1 - slave);
  } else {
    text.erase(master, slave - master);
  }
  return text + (role == config::Role::master ? "role: master\n" : "role: slave\n") + "network: {timeout_ms: 50}\n";
}

class EmulatorPeer final : public SimPeer {
 public:
  explicit EmulatorPeer(sim::DeviceEmulator& e) : emulator(e) {}
  void poll(std::int64_t now_ns) noexcept override { emulator.poll(now_ns); }
  sim::DeviceEmulator& emulator;
};

// A bounded one-way channel, delivered at once (no allocation).
template <typename T>
struct Pipe {
  std::array<T, 256> ring{};
  std::size_t head = 0, tail = 0;
  bool push(const T& v) {
    if (head - tail == ring.size()) return false;
    ring[head++ % ring.size()] = v;
    return true;
  }
  bool pop(T& out) {
    if (head == tail) return false;
    out = ring[tail++ % ring.size()];
    return true;
  }
};
struct Wire {
  Pipe<drivers::StateMessage> states;
  Pipe<drivers::EnergyMessage> energy;
};
class MemoryPeerLink final : public PeerLink {
 public:
  MemoryPeerLink(Wire& out, Wire& in) : out_(out), in_(in) {}
  bool try_push_state(const drivers::StateMessage& m) noexcept override { return out_.states.push(m); }
  bool try_push_energy(const drivers::EnergyMessage& m) noexcept override { return out_.energy.push(m); }
  bool poll_state(drivers::StateMessage& m) noexcept override { return in_.states.pop(m); }
  bool poll_energy(drivers::EnergyMessage& m) noexcept override { return in_.energy.pop(m); }
  [[nodiscard]] std::uint64_t refused() const noexcept override { return 0; }
  [[nodiscard]] std::string last_refusal() const override { return ""; }

 private:
  Wire& out_;
  Wire& in_;
};

// One teleopd (any role) and its emulated devices on one MemoryBus.
struct Station {
  Station(config::Role role, const VirtualClock& clock, const std::string& text, Wire* out = nullptr,
          Wire* in = nullptr)
      : config(config::parse_teleopd_config(text, "station.yaml")) {
    config.telemetry.status_socket.clear();
    bus = std::make_unique<drivers::MemoryBus>();
    drivers::MemoryEndpointOptions endpoint;
    endpoint.name = config.buses.front().name;
    auto& daemon_side = bus->add_endpoint(endpoint);
    endpoint.name += "-devices";
    drivers::CanBus* device_side = &bus->add_endpoint(endpoint);
    emulator = std::make_unique<sim::DeviceEmulator>(sim::emulator_setup(config), std::span(&device_side, 1));
    peer = std::make_unique<EmulatorPeer>(*emulator);
    teleop = std::make_unique<Teleoperation>(teleoperation_params(config),
                                             std::vector<BusPort>{BusPort{&daemon_side, endpoint.name, true}},
                                             peer.get(), clock);
    if (role != config::Role::local) {
      link = std::make_unique<MemoryPeerLink>(*out, *in);
      teleop->set_peer_link(link.get());
    }
    audit = std::make_unique<sim::EnergyAudit>(emulator->plant());
    teleop->begin(clock.now);
  }
  void cycle(std::int64_t now) {
    bus->set_time_ns(now);
    teleop->cycle(now);
    audit->observe(emulator->plant(), teleop->energy());
    if (teleop->station() != StationState::engaged) {
      // No transparency force: the master's command is its damping alone (0 here).
      max_master_torque_not_engaged = std::max(max_master_torque_not_engaged, std::abs(teleop->commanded_master()[0]));
    }
    max_slave_speed = std::max(max_slave_speed, std::abs(emulator->plant().slave_velocity()[0]));
    torque_steps.add(teleop->commanded_master(), teleop->commanded_slave());
  }
  [[nodiscard]] bool running() const {
    return teleop->state() == RunState::running || teleop->state() == RunState::degraded;
  }

  config::TeleopdConfig config;
  std::unique_ptr<drivers::MemoryBus> bus;
  std::unique_ptr<sim::DeviceEmulator> emulator;
  std::unique_ptr<EmulatorPeer> peer;
  std::unique_ptr<MemoryPeerLink> link;
  std::unique_ptr<Teleoperation> teleop;
  std::unique_ptr<sim::EnergyAudit> audit;
  // How far the plant's energy may be from the books with encoder noise (books_noise.hpp): the
  // audit's energy created is held under it, as every rig's is.
  [[nodiscard]] double created_bound() const { return torque_steps.bound(config.plant.encoder); }

  double max_master_torque_not_engaged = 0.0;
  double max_slave_speed = 0.0;
  testing::TorqueSteps torque_steps;
};

constexpr std::int64_t kPeriod = 1'000'000;

// The slave starts 5 cm inside the wall (at -0.25 m, the wall at -0.2 m: 1 N on the force sensor),
// the master held 0.2 m away: the master would feel the wall while the slave aligns out of it if
// the transparency force were on. The modulated damper is off (alpha 0), so the master's command
// is exactly 0 until engaged.
std::string wall_station_text(const std::string& engage) {
  std::string text = station_text(config::Role::local, kSlaveStart + kOffset, kSlaveStart, 0.0, engage);
  replace(text, "    alpha: 100", "    alpha: 0");
  replace(text, "    initial_energy: 0.01", "    initial_energy: 0.1");  // the limiter does not set the pace
  return text;
}

TEST(Station, EngagedLateTheSlaveAlignsAtTheBoundThenTracks) {
  VirtualClock clock;
  Station s(config::Role::local, clock, wall_station_text("command"));
  auto run = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      s.cycle(clock.now);
      clock.now += kPeriod;
    }
  };
  run(1000);
  ASSERT_TRUE(s.running()) << s.teleop->stop_message();
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  // Disengaged, the slave holds where it started (a passive hold, against the wall's 1 N).
  EXPECT_NEAR(s.emulator->plant().slave_position()[0], kSlaveStart, 0.011);
  EXPECT_GT(std::abs(s.teleop->controller().output().slave_torque[0]), 0.5) << "the hold pushes against the wall";
  // The clutch acts while aligning or engaged: teleopctl clutch on is refused, and says why.
  EXPECT_NE(s.teleop->clutch_refusal(true).find("the station is disengaged"), std::string::npos)
      << s.teleop->clutch_refusal(true);
  EXPECT_EQ(s.teleop->clutch_refusal(false), "");
  s.teleop->request_engage(true);
  run(2);
  EXPECT_EQ(s.teleop->station(), StationState::aligning);
  // 0.2 m at 0.1 m/s, ramps of 0.5 m/s²: 2.2 s, plus the PD's lag and the tank's pace.
  int cycles = 0;
  for (; cycles < 20000 && s.teleop->station() != StationState::engaged; ++cycles) run(1);
  ASSERT_EQ(s.teleop->station(), StationState::engaged) << "after " << cycles << " cycles";
  EXPECT_EQ(s.teleop->station_cause(), StationCause::aligned);
  EXPECT_GE(cycles, 2000) << "the align path is bounded at 0.1 m/s: 0.2 m takes more than 2 s";
  run(2000);
  EXPECT_TRUE(s.running()) << s.teleop->stop_message();
  EXPECT_NEAR(s.emulator->plant().slave_position()[0], kSlaveStart + kOffset, 5e-3) << "engaged, the slave tracks";
  std::printf("align: %d cycles, slave speed max %.4f m/s (bound %.3f), energy created %.3g J (bound %.3g)\n",
              cycles, s.max_slave_speed, kSpeedBound, s.audit->max_energy_created_J(), s.created_bound());
  EXPECT_LE(s.max_slave_speed, kSpeedBound) << "the plant's slave faster than the align bound";
  EXPECT_EQ(s.max_master_torque_not_engaged, 0.0) << "a transparency force before aligned";
  EXPECT_LE(s.audit->max_energy_created_J(), s.created_bound()) << "the plant gained energy";
  // Released (teleopctl disengage): the slave holds where it is.
  s.teleop->request_engage(false);
  run(1000);
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  EXPECT_EQ(s.teleop->station_cause(), StationCause::command);
  EXPECT_NEAR(s.emulator->plant().slave_position()[0], kSlaveStart + kOffset, 5e-3);
  EXPECT_LE(s.audit->max_energy_created_J(), s.created_bound());
}

// Positive control: the same station with no align limit to speak of (max_velocity 100 m/s):
// the slave jumps at the master past the bound the test above holds it to (as fast as the tank
// lets it: 0.14 m/s here).
TEST(Station, PositiveControlWithoutTheAlignBoundTheSlaveJumps) {
  VirtualClock clock;
  std::string text = wall_station_text("at_start");
  replace(text, "align: {max_velocity: " + std::to_string(kAlignVelocity) + ", max_acceleration: 0.5",
          "align: {max_velocity: 100, max_acceleration: 10000");
  Station s(config::Role::local, clock, text);
  for (int i = 0; i < 4000; ++i) {
    s.cycle(clock.now);
    clock.now += kPeriod;
  }
  std::printf("without the align bound: slave speed max %.4f m/s\n", s.max_slave_speed);
  EXPECT_GT(s.max_slave_speed, kSpeedBound);
}

// The station's states and their changes allocate nothing in the cycle: disengaged, engage,
// aligning, engaged, disengage (the teleopctl requests are atomics).
TEST(Station, TheCycleAllocatesNothingThroughEngageAlignAndDisengage) {
  VirtualClock clock;
  Station s(config::Role::local, clock, wall_station_text("command"));
  auto run = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      s.cycle(clock.now);
      clock.now += kPeriod;
    }
  };
  run(1000);
  ASSERT_TRUE(s.running()) << s.teleop->stop_message();
  testing::AllocationScope scope;
  s.teleop->request_engage(true);
  run(5000);
  const StationState engaged = s.teleop->station();
  s.teleop->request_engage(false);
  run(100);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(engaged, StationState::engaged);
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
}

// safety.max_position_error is the slave's error from what it tracks: sides 0.2 m apart align
// under a 0.1 m limit (the error from the align path stays small), where a check against the
// master's position would stop at once.
TEST(Station, ThePositionErrorLimitAppliesToTheReferenceWhileAligning) {
  VirtualClock clock;
  std::string text = wall_station_text("at_start");
  replace(text, "  max_position_error: 0.5", "  max_position_error: 0.1");
  Station s(config::Role::local, clock, text);
  int cycles = 0;
  for (; cycles < 20000 && s.teleop->station() != StationState::engaged; ++cycles) {
    s.cycle(clock.now);
    clock.now += kPeriod;
  }
  EXPECT_EQ(s.teleop->station(), StationState::engaged) << s.teleop->stop_message();
  EXPECT_TRUE(s.running()) << s.teleop->stop_message();
}

// Two PCs: the sides start apart and align; a safe stop on both, the master moves on while they
// are stopped, and enable: the slave aligns again at the bound instead of being pulled.
TEST(Station, TwoPcReEnableAlignsAgainInsteadOfPulling) {
  VirtualClock clock;
  Wire to_slave, to_master;
  // The master drifts around 0.2 m by 0.1 m at 0.5 rad/s (0.05 m/s at most, below the bound).
  // The modulated damper is off, so the master's command is exactly 0 until its side engages.
  auto text = [](config::Role role) {
    std::string t = station_text(role, kOffset, 0.0, 0.1, "at_start");
    replace(t, "    alpha: 100", "    alpha: 0");
    return t;
  };
  Station master(config::Role::master, clock, text(config::Role::master), &to_slave, &to_master);
  Station slave(config::Role::slave, clock, text(config::Role::slave), &to_master, &to_slave);
  auto run = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      master.cycle(clock.now);
      slave.cycle(clock.now);
      clock.now += kPeriod;
    }
  };
  int cycles = 0;
  for (; cycles < 30000 && slave.teleop->station() != StationState::engaged; ++cycles) {
    run(1);
  }
  ASSERT_EQ(slave.teleop->station(), StationState::engaged) << slave.teleop->stop_message();
  // The clutch is one teleopd's for now: refused on either side, and the request does nothing.
  for (Station* side : {&master, &slave}) {
    EXPECT_NE(side->teleop->clutch_refusal(false).find("one teleopd only"), std::string::npos);
    side->teleop->request_clutch(true);
  }
  run(2000);
  EXPECT_EQ(slave.teleop->station(), StationState::engaged);
  ASSERT_TRUE(slave.running() && master.running()) << slave.teleop->stop_message() << master.teleop->stop_message();
  master.teleop->request_safe_stop(StopCause::operator_stop);
  slave.teleop->request_safe_stop(StopCause::operator_stop);
  run(3000);  // the master moves on by up to 0.15 m meanwhile
  EXPECT_EQ(slave.teleop->station(), StationState::disengaged);
  const double stopped_at = slave.emulator->plant().slave_position()[0];
  master.teleop->request_enable();
  slave.teleop->request_enable();
  for (cycles = 0; cycles < 30000 && slave.teleop->station() != StationState::engaged; ++cycles) {
    run(1);
  }
  ASSERT_EQ(slave.teleop->station(), StationState::engaged) << slave.teleop->stop_message() << " / " << master.teleop->stop_message();
  run(1000);
  EXPECT_TRUE(slave.running()) << slave.teleop->stop_message();
  EXPECT_GT(std::abs(slave.emulator->plant().slave_position()[0] - stopped_at), 0.01) << "the slave went on tracking";
  std::printf("two PCs, re-enable: slave speed max %.4f m/s, energy created slave %.3g J master %.3g J\n",
              slave.max_slave_speed, slave.audit->max_energy_created_J(), master.audit->max_energy_created_J());
  EXPECT_LE(slave.max_slave_speed, kSpeedBound) << "the slave pulled to the master after enable";
  EXPECT_EQ(master.max_master_torque_not_engaged, 0.0) << "a transparency force at the master before aligned";
  // Each side's plant gains nothing beyond what its tank got from the peer (the audit is net of it).
  EXPECT_LE(slave.audit->max_energy_created_J(), slave.created_bound());
  EXPECT_LE(master.audit->max_energy_created_J(), master.created_bound());
}


// ---- The dead-man input (station.engage: input): a bit of the master drive's 0x60FD, in TPDO3.

// The wall station with the dead-man input on master 0's bit 16, and sim.inputs setting it.
std::string deadman_station_text(const std::string& sim_inputs) {
  std::string text = wall_station_text("input");
  replace(text, "  master_damping: 0 ", "  inputs:\n    deadman: {axis: master 0, bit: 16}\n  master_damping: 0 ");
  replace(text, "  duration_s: 20\n", "  duration_s: 20\n  inputs: " + sim_inputs + "\n");
  // TPDO3 is one more frame on the bus: the schedule check finds paper-sim's 1 Mbit/s bus full
  // with devices that answer in 150 +- 50 us; these answer faster.
  replace(text, "response_us: {mean: 150, jitter: 50}", "response_us: {mean: 80, jitter: 20}");
  return text;
}

// Pressed at 1 s (plant time): the slave aligns at the bound, no transparency force before it
// is aligned, the plant gains nothing, then it tracks. Released at 6 s: the slave holds where it
// was and the master feels nothing.
TEST(Deadman, PressedTheSlaveAlignsAtTheBoundReleasedItHolds) {
  VirtualClock clock;
  Station s(config::Role::local, clock,
            deadman_station_text("[{at_s: 1.0, axis: master 0, bit: 16, value: true},"
                                 " {at_s: 6.0, axis: master 0, bit: 16, value: false}]"));
  const auto plant_time = [&] { return s.emulator->plant().time(); };
  auto step = [&] {
    s.cycle(clock.now);
    clock.now += kPeriod;
  };
  while (plant_time() < 0.99) step();
  ASSERT_TRUE(s.running()) << s.teleop->stop_message();
  EXPECT_EQ(s.teleop->deadman(), InputState::released);
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  EXPECT_NEAR(s.emulator->plant().slave_position()[0], kSlaveStart, 0.011) << "released, the slave holds";
  while (plant_time() < 1.01) step();
  EXPECT_EQ(s.teleop->deadman(), InputState::pressed);
  EXPECT_EQ(s.teleop->station(), StationState::aligning);
  EXPECT_EQ(s.teleop->station_cause(), StationCause::deadman_pressed);
  double engaged_at = -1.0;
  while (plant_time() < 5.99) {
    step();
    if (engaged_at < 0.0 && s.teleop->station() == StationState::engaged) engaged_at = plant_time();
  }
  ASSERT_GT(engaged_at, 0.0) << "not engaged by 6 s";
  EXPECT_GE(engaged_at, 3.0) << "0.2 m at 0.1 m/s takes more than 2 s";
  EXPECT_NEAR(s.emulator->plant().slave_position()[0], kSlaveStart + kOffset, 5e-3) << "engaged, the slave tracks";
  const double held_at = s.emulator->plant().slave_position()[0];
  std::printf("dead-man: engaged at %.3f s, slave speed max %.4f m/s (bound %.3f), energy created %.3g J (bound %.3g)\n",
              engaged_at, s.max_slave_speed, kSpeedBound, s.audit->max_energy_created_J(), s.created_bound());
  EXPECT_LE(s.max_slave_speed, kSpeedBound) << "the plant's slave faster than the align bound";
  EXPECT_EQ(s.max_master_torque_not_engaged, 0.0) << "a transparency force before aligned";
  // Released: disengaged at once, the slave holds (within 5 mm), the master's command is 0.
  while (plant_time() < 6.01) step();
  EXPECT_EQ(s.teleop->deadman(), InputState::released);
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  EXPECT_EQ(s.teleop->station_cause(), StationCause::deadman_released);
  double drift = 0.0;
  for (int i = 0; i < 2000; ++i) {
    step();
    drift = std::max(drift, std::abs(s.emulator->plant().slave_position()[0] - held_at));
  }
  std::printf("dead-man released: slave drift %.4f m over 2 s\n", drift);
  EXPECT_LE(drift, 5e-3) << "released, the slave did not hold";
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  EXPECT_EQ(s.max_master_torque_not_engaged, 0.0) << "a transparency force while released";
  EXPECT_LE(s.audit->max_energy_created_J(), s.created_bound()) << "the plant gained energy";
  EXPECT_EQ(s.teleop->totals().deadman_releases, 1u);
  EXPECT_TRUE(s.running()) << s.teleop->stop_message();
}

// The input's TPDO3 stops (the drive's TPDO3 lost, the rest of its feedback still there): the
// pressed value is held for the positions' grace (safety.max_missed_cycles) and no longer, then
// the lost input is a release, named so; no safe stop.
TEST(Deadman, ATpdo3ThatStopsDisengagesAfterTheHeldSampleGrace) {
  VirtualClock clock;
  Station s(config::Role::local, clock, deadman_station_text("[{at_s: 0.5, axis: master 0, bit: 16, value: true}]"));
  auto step = [&] {
    s.cycle(clock.now);
    clock.now += kPeriod;
  };
  for (int i = 0; i < 6000 && s.teleop->station() != StationState::engaged; ++i) step();
  ASSERT_EQ(s.teleop->station(), StationState::engaged) << s.teleop->stop_message();
  for (int i = 0; i < 500; ++i) step();
  ASSERT_EQ(s.teleop->station(), StationState::engaged);
  const double held_at = s.emulator->plant().slave_position()[0];
  s.emulator->master_drive(0).faults().tpdo3 = false;
  const int grace = static_cast<int>(s.config.safety.max_missed_cycles);
  int cycles = 0;
  for (; cycles < grace + 10 && s.teleop->station() != StationState::disengaged; ++cycles) step();
  std::printf("dead-man TPDO3 lost: disengaged after %d cycle(s) (grace %d)\n", cycles, grace);
  EXPECT_GT(cycles, grace) << "a TPDO3 late within the grace disengaged the station";
  EXPECT_LE(cycles, grace + 2) << "a lost dead-man input held the station engaged";
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  EXPECT_EQ(s.teleop->station_cause(), StationCause::deadman_lost);
  EXPECT_EQ(s.teleop->deadman(), InputState::lost);
  for (int i = 0; i < 1000; ++i) step();
  EXPECT_TRUE(s.running()) << "a lost input is a release, not a stop: " << s.teleop->stop_message();
  EXPECT_NEAR(s.emulator->plant().slave_position()[0], held_at, 5e-3) << "the slave holds";
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  // Back: the input reads pressed again and the station aligns (it was never released in between,
  // but a lost input counts as released, so this is a new press).
  s.emulator->master_drive(0).faults().tpdo3 = true;
  for (int i = 0; i < 3; ++i) step();
  EXPECT_EQ(s.teleop->deadman(), InputState::pressed);
  EXPECT_NE(s.teleop->station(), StationState::disengaged);
}

// teleopctl engage while released changes nothing (the input wins); disengage while pressed holds
// the slave until the input is released and pressed again.
TEST(Deadman, TheSocketCannotEngageWhileReleasedAndDisengageHoldsUntilPressedAgain) {
  VirtualClock clock;
  Station s(config::Role::local, clock,
            deadman_station_text("[{at_s: 3.0, axis: master 0, bit: 16, value: true},"
                                 " {at_s: 6.0, axis: master 0, bit: 16, value: false},"
                                 " {at_s: 6.5, axis: master 0, bit: 16, value: true}]"));
  const auto plant_time = [&] { return s.emulator->plant().time(); };
  auto step = [&] {
    s.cycle(clock.now);
    clock.now += kPeriod;
  };
  while (plant_time() < 1.0) step();
  ASSERT_TRUE(s.running()) << s.teleop->stop_message();
  s.teleop->request_engage(true);  // what teleopctl engage would post, were it not refused
  while (plant_time() < 2.9) step();
  EXPECT_EQ(s.teleop->station(), StationState::disengaged) << "the socket engaged a released station";
  EXPECT_NEAR(s.emulator->plant().slave_position()[0], kSlaveStart, 0.011) << "the slave moved while released";
  while (plant_time() < 3.1) step();
  EXPECT_EQ(s.teleop->station(), StationState::aligning);
  s.teleop->request_engage(false);  // teleopctl disengage while pressed
  step();
  step();
  EXPECT_EQ(s.teleop->station(), StationState::disengaged);
  EXPECT_EQ(s.teleop->station_cause(), StationCause::command);
  while (plant_time() < 6.4) step();
  EXPECT_EQ(s.teleop->station(), StationState::disengaged) << "disengage held until released and pressed again";
  while (plant_time() < 6.6) step();
  EXPECT_EQ(s.teleop->station(), StationState::aligning) << "pressed again: it aligns";
  EXPECT_EQ(s.teleop->station_cause(), StationCause::deadman_pressed);
}

// The clutch (indexing): one teleopd, reference.mode relative, position_scale 0.5, the master
// moved by the emulated user (0.25 sin t m), the align bound lifted (100 m/s) so that only the
// re-base keeps the slave from jumping at a release. Clutched for 1 s around each of the master's
// zero crossings (its fastest, 0.25 m/s), from t = π − 0.5 s, every π s: the master moves 0.24 m
// while clutched, back and forth, so the offset goes 0 → 0.12 → 0 → ... m and the slave stays clear
// of the wall (at −0.2 m) and the joint limits.
constexpr double kClutchScale = 0.5;
constexpr double kUserSpeed = 0.25;  // m/s: sim.user's amplitude times omega, paper-sim's
constexpr int kFirstEngagedCycles = 2642, kEngagedCycles = 2142, kClutchedCycles = 1000;

std::string clutch_station_text() {
  std::string text = paper_text();
  replace(text, "  force_scale: 1 ", "  force_scale: 1\n  position_scale: " + std::to_string(kClutchScale) + " ");
  replace(text, "align: {max_velocity: 0.05, max_acceleration: 0.5,", "align: {max_velocity: 100, max_acceleration: 10000,");
  return text;
}

struct ClutchRun {
  double max_speed = 0.0, max_acceleration = 0.0, min_tank = 1e9;
  // |slave − (scale·master + offset)| from 0.2 s after the start (offset 0; the tank's first
  // joules set the pace there) and after each release.
  double first_tracking_error = 0.0, max_tracking_error = 0.0;
  double min_offset_change = 1e9;  // between successive releases
  int releases = 0;
};

// `release` lets the clutch go at the end of each clutched stretch; the positive control passes its
// stand-in. Speed and acceleration are the plant's, over every cycle after the first second.
template <typename Release>
ClutchRun run_clutch_cycles(Station& s, VirtualClock& clock, int cycles, Release release) {
  ClutchRun out;
  double last_velocity = 0.0, offset = 0.0;
  int counted = 0;
  auto run = [&](int n, double* tracking_error) {
    for (int i = 0; i < n; ++i) {
      s.cycle(clock.now);
      clock.now += kPeriod;
      const auto& plant = s.emulator->plant();
      const double v = plant.slave_velocity()[0];
      if (++counted > 1000) {
        out.max_speed = std::max(out.max_speed, std::abs(v));
        out.max_acceleration = std::max(out.max_acceleration, std::abs(v - last_velocity) / 1e-3);
      }
      last_velocity = v;
      out.min_tank = std::min(out.min_tank, s.teleop->energy().tank);
      if (tracking_error != nullptr && i >= 200) {
        const double wanted = kClutchScale * plant.master_position()[0] + offset;
        *tracking_error = std::max(*tracking_error, std::abs(plant.slave_position()[0] - wanted));
      }
    }
  };
  run(kFirstEngagedCycles, &out.first_tracking_error);  // engaged at start (sides that start together)
  for (int c = 0; c < cycles; ++c) {
    s.teleop->request_clutch(true);
    run(kClutchedCycles, nullptr);
    // The offset the re-base should take, from the plant: where the slave holds, less the scaled master.
    const auto& plant = s.emulator->plant();
    const double next = plant.slave_position()[0] - kClutchScale * plant.master_position()[0];
    out.min_offset_change = std::min(out.min_offset_change, std::abs(next - offset));
    offset = next;
    release(s);
    ++out.releases;
    run(kEngagedCycles, &out.max_tracking_error);
  }
  return out;
}

// Done when (issue 23, "Clutch"): ten clutch cycles while the master moves. The slave never jumps:
// its speed stays within 1.3 times the scaled user's 0.125 m/s, its acceleration within 25 m/s²
// (stopping at a clutch from 0.125 m/s takes (k_ds + b_v)·v/m = 12·0.125/0.1 = 15 m/s², and the
// encoder noise in the damping adds); the tank never goes below 0, the plant gains no energy, and
// after each release the slave tracks the master at the new offset within 2 cm (the PD's lag at
// 0.125 m/s: ((k_ds + b_v)·v + b_c)/k_ps = 16 mm).
constexpr double kClutchSpeedBound = 1.3 * kClutchScale * kUserSpeed;
constexpr double kClutchAccelerationBound = 25.0;

TEST(Station, TenClutchCyclesWhileTheMasterMovesNeverJumpTheSlave) {
  VirtualClock clock;
  Station s(config::Role::local, clock, clutch_station_text());
  int clutched = 0;
  const ClutchRun r = run_clutch_cycles(s, clock, 10, [&](Station& st) {
    clutched += st.teleop->station() == StationState::clutched ? 1 : 0;
    st.teleop->request_clutch(false);
  });
  ASSERT_TRUE(s.running()) << s.teleop->stop_message();
  EXPECT_EQ(clutched, 10) << "each clutch on made the station clutched";
  EXPECT_EQ(s.teleop->station(), StationState::engaged);
  std::printf("clutch: %d releases, slave speed max %.4f m/s (bound %.4f), acceleration max %.2f m/s^2 (bound %.1f), "
              "tank min %.4f J, tracking error max %.4f m (before the first clutch %.4f m), offset change min %.4f m, "
              "energy created %.3g J (bound %.3g)\n",
              r.releases, r.max_speed, kClutchSpeedBound, r.max_acceleration, kClutchAccelerationBound, r.min_tank,
              r.max_tracking_error, r.first_tracking_error, r.min_offset_change, s.audit->max_energy_created_J(),
              s.created_bound());
  EXPECT_LE(r.max_speed, kClutchSpeedBound) << "the slave jumped";
  EXPECT_LE(r.max_acceleration, kClutchAccelerationBound) << "the slave jumped";
  EXPECT_GE(r.min_tank, 0.0);
  EXPECT_LE(s.audit->max_energy_created_J(), s.created_bound()) << "the plant gained energy";
  EXPECT_GT(r.min_offset_change, 0.1) << "the master did not move while clutched: the test shows nothing";
  EXPECT_LE(r.max_tracking_error, 0.02) << "the slave does not track at the re-based offset";
}

// Positive control: the same run, but the first release aligns the slave back to the offset from
// before (0: a disengage and an engage, with the align bound lifted as above), which is what a
// release without the re-base does. The slave jumps past both bounds.
TEST(Station, PositiveControlAReleaseWithoutTheReBaseJumpsTheSlave) {
  VirtualClock clock;
  Station s(config::Role::local, clock, clutch_station_text());
  const ClutchRun r = run_clutch_cycles(s, clock, 1, [&](Station& st) {
    st.teleop->request_engage(false);
    st.cycle(clock.now);
    clock.now += kPeriod;
    st.teleop->request_engage(true);
  });
  std::printf("without the re-base: slave speed max %.4f m/s, acceleration max %.2f m/s^2, tracking error %.4f m\n",
              r.max_speed, r.max_acceleration, r.max_tracking_error);
  EXPECT_GT(r.max_speed, kClutchSpeedBound);
  EXPECT_GT(r.max_acceleration, kClutchAccelerationBound);
}

// Clutched, the master feels no transparency force (the modulated damper is off here, so its
// command is exactly 0) though the slave pushes a wall (moved to −0.1 m: the slave, at −0.12 m when
// clutched near the bottom of its motion, is 2 cm in it), and the slave holds where it was clutched
// while the user moves the master away.
TEST(Station, ClutchedTheMasterIsFreeAndTheSlaveHolds) {
  VirtualClock clock;
  std::string text = clutch_station_text();
  replace(text, "    alpha: 100", "    alpha: 0");
  replace(text, "    initial_energy: 0.01", "    initial_energy: 0.1");
  replace(text, "wall_position: -0.2,", "wall_position: -0.1,");
  Station s(config::Role::local, clock, text);
  auto run = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      s.cycle(clock.now);
      clock.now += kPeriod;
    }
  };
  run(4500);
  ASSERT_EQ(s.teleop->station(), StationState::engaged) << s.teleop->stop_message();
  EXPECT_EQ(s.max_master_torque_not_engaged, 0.0);
  s.teleop->request_clutch(true);
  run(1);
  EXPECT_EQ(s.teleop->station(), StationState::clutched);
  EXPECT_EQ(s.teleop->station_cause(), StationCause::command);
  const double held = s.emulator->plant().slave_position()[0];
  const double master_at = s.emulator->plant().master_position()[0];
  double drift = 0.0, master_moved = 0.0;
  for (int i = 0; i < 2000; ++i) {
    run(1);
    drift = std::max(drift, std::abs(s.emulator->plant().slave_position()[0] - held));
    master_moved = std::max(master_moved, std::abs(s.emulator->plant().master_position()[0] - master_at));
  }
  const double pushed = std::abs(s.teleop->controller().output().slave_torque[0]);
  std::printf("clutched: slave drift %.4f m while the master moved %.4f m, the hold's torque %.3f N\n", drift,
              master_moved, pushed);
  EXPECT_GT(master_moved, 0.2);
  EXPECT_GT(pushed, 0.2) << "the slave does not push the wall: the master's zero force shows nothing";
  EXPECT_EQ(s.max_master_torque_not_engaged, 0.0) << "the master felt a force while clutched";
  EXPECT_LT(drift, 0.01) << "the slave was not held while clutched";
  s.teleop->request_clutch(false);
  run(1);
  EXPECT_EQ(s.teleop->station(), StationState::engaged);
  EXPECT_TRUE(s.running()) << s.teleop->stop_message();
}

// The clutch's pedal (station.inputs.clutch: master 0's bit 17, in its TPDO3), pressed and let go
// by sim.inputs around three of the master's zero crossings as above: the same bounds hold (no
// jump, tank >= 0, no energy created), each press clutches and each release re-bases, and the
// causes name the pedal. teleopctl clutch is refused while a pedal is configured (it wins).
std::string clutch_pedal_text(const std::string& sim_inputs) {
  std::string text = clutch_station_text();
  replace(text, "  master_damping: 0 ", "  inputs:\n    clutch: {axis: master 0, bit: 17}\n  master_damping: 0 ");
  replace(text, "  duration_s: 20\n", "  duration_s: 20\n  inputs: " + sim_inputs + "\n");
  // TPDO3 is one more frame: as for the dead-man input, devices that answer in 80 +- 20 us.
  replace(text, "response_us: {mean: 150, jitter: 50}", "response_us: {mean: 80, jitter: 20}");
  return text;
}

TEST(ClutchPedal, ThreePedalCyclesWhileTheMasterMovesNeverJumpTheSlave) {
  std::string events = "[";
  for (int k = 0; k < 3; ++k) {
    const double press = 2.642 + 3.14159 * k;
    events += (k ? ", " : "") + std::string("{at_s: ") + std::to_string(press) +
              ", axis: master 0, bit: 17, value: true}, {at_s: " + std::to_string(press + 1.0) +
              ", axis: master 0, bit: 17, value: false}";
  }
  VirtualClock clock;
  Station s(config::Role::local, clock, clutch_pedal_text(events + "]"));
  EXPECT_NE(s.teleop->clutch_refusal(true), "") << "teleopctl clutch taken beside a pedal";
  double last_velocity = 0.0, max_speed = 0.0, max_acceleration = 0.0, min_tank = 1e9;
  int presses = 0, releases = 0;
  StationState before = s.teleop->station();
  for (int i = 0; i < 12000; ++i) {
    s.cycle(clock.now);
    clock.now += kPeriod;
    const double v = s.emulator->plant().slave_velocity()[0];
    if (i > 1000) {
      max_speed = std::max(max_speed, std::abs(v));
      max_acceleration = std::max(max_acceleration, std::abs(v - last_velocity) / 1e-3);
    }
    last_velocity = v;
    min_tank = std::min(min_tank, s.teleop->energy().tank);
    const StationState now = s.teleop->station();
    if (now != before && now == StationState::clutched) {
      ++presses;
      EXPECT_EQ(s.teleop->station_cause(), StationCause::clutch_pressed);
    }
    if (now != before && before == StationState::clutched) {
      ++releases;
      EXPECT_EQ(now, StationState::engaged) << "a release re-bases: nothing left to align";
      EXPECT_EQ(s.teleop->station_cause(), StationCause::clutch_released);
    }
    before = now;
  }
  ASSERT_TRUE(s.running()) << s.teleop->stop_message();
  std::printf("clutch pedal: %d presses, %d releases, slave speed max %.4f m/s (bound %.4f), acceleration max %.2f "
              "m/s^2 (bound %.1f), tank min %.4f J, energy created %.3g J (bound %.3g)\n",
              presses, releases, max_speed, kClutchSpeedBound, max_acceleration, kClutchAccelerationBound, min_tank,
              s.audit->max_energy_created_J(), s.created_bound());
  EXPECT_EQ(presses, 3);
  EXPECT_EQ(releases, 3);
  EXPECT_LE(max_speed, kClutchSpeedBound) << "the slave jumped";
  EXPECT_LE(max_acceleration, kClutchAccelerationBound) << "the slave jumped";
  EXPECT_GE(min_tank, 0.0);
  EXPECT_LE(s.audit->max_energy_created_J(), s.created_bound()) << "the plant gained energy";
}

// The pedal's TPDO3 lost while engaged: clutched once the held-sample grace is over (the safe side: the slave
// holds, the master is free), named so; back, the pedal reads let go and the station re-bases.
TEST(ClutchPedal, ALostPedalClutchesAndTheSlaveHolds) {
  VirtualClock clock;
  Station s(config::Role::local, clock, clutch_pedal_text("[]"));
  auto step = [&] {
    s.cycle(clock.now);
    clock.now += kPeriod;
  };
  for (int i = 0; i < 3000; ++i) step();
  ASSERT_EQ(s.teleop->station(), StationState::engaged) << s.teleop->stop_message();
  s.emulator->master_drive(0).faults().tpdo3 = false;
  const int grace = static_cast<int>(s.config.safety.max_missed_cycles);
  int cycles = 0;
  for (; cycles < grace + 10 && s.teleop->station() != StationState::clutched; ++cycles) step();
  EXPECT_GT(cycles, grace) << "a TPDO3 late within the grace clutched";
  EXPECT_LE(cycles, grace + 2) << "a lost clutch pedal did not clutch";
  EXPECT_EQ(s.teleop->station_cause(), StationCause::clutch_lost);
  const double held = s.emulator->plant().slave_position()[0];
  double drift = 0.0;
  for (int i = 0; i < 1000; ++i) {
    step();
    drift = std::max(drift, std::abs(s.emulator->plant().slave_position()[0] - held));
  }
  std::printf("clutch pedal lost: clutched after %d cycle(s), slave drift %.4f m over 1 s\n", cycles, drift);
  EXPECT_LT(drift, 0.01) << "the slave did not hold";
  EXPECT_TRUE(s.running()) << s.teleop->stop_message();
  s.emulator->master_drive(0).faults().tpdo3 = true;
  for (int i = 0; i < 3; ++i) step();
  EXPECT_EQ(s.teleop->station(), StationState::engaged);
  EXPECT_EQ(s.teleop->station_cause(), StationCause::clutch_released);
}

// The clutch's changes allocate nothing in the cycle.
TEST(Station, TheCycleAllocatesNothingThroughClutchCycles) {
  VirtualClock clock;
  Station s(config::Role::local, clock, clutch_station_text());
  auto run = [&](int cycles) {
    for (int i = 0; i < cycles; ++i) {
      s.cycle(clock.now);
      clock.now += kPeriod;
    }
  };
  run(1000);
  testing::AllocationScope scope;
  for (int c = 0; c < 3; ++c) {
    s.teleop->request_clutch(true);
    run(300);
    s.teleop->request_clutch(false);
    run(300);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(s.teleop->station(), StationState::engaged);
}

}  // namespace
}  // namespace teleop::daemon
