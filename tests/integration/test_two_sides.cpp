// role master and role slave (issue 14) in one process, in virtual time: two Teleoperations, each
// with its own side's emulated devices on its own MemoryBus, joined by an in-memory PeerLink in
// place of DDS. Each emulator's plant integrates both sides, but only its own side has drives:
// the master's plant is moved by the §V user, the slave's meets the wall. The start waits for the
// peer, silence is a safe stop on each side, a refused peer stops with the link's reason.
// (Above 500 lines: one rig of two sides, one file; each case is a short test on it.)
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <span>
#include <sstream>
#include <string>

#include "allocation_counter.hpp"
#include "books_noise.hpp"
#include "flight_recorder_checks.hpp"
#include "paper_sim_calibration.hpp"
#include "virtual_clock.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/joint_walls.hpp"
#include "teleop/control/parameter_error.hpp"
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

// A bounded one-way channel, delivered at once (no allocation).
template <typename T>
struct Pipe {
  static constexpr std::size_t kCapacity = 256;
  std::array<T, kCapacity> ring{};
  std::size_t head = 0, tail = 0;
  bool push(const T& v) {
    if (head - tail == kCapacity) return false;
    ring[head++ % kCapacity] = v;
    return true;
  }
  bool pop(T& out) {
    if (head == tail) return false;
    out = ring[tail++ % kCapacity];
    return true;
  }
};

struct Wire {
  Pipe<drivers::StateMessage> states;
  Pipe<drivers::EnergyMessage> energy;
};

// One side's end: pushes into `out`, polls `in`. `cut` loses everything sent; `refusals` stands
// for records the DDS link refused (another config hash).
class MemoryPeerLink final : public PeerLink {
 public:
  MemoryPeerLink(Wire& out, Wire& in) : out_(out), in_(in) {}
  bool try_push_state(const drivers::StateMessage& m) noexcept override { return cut || out_.states.push(m); }
  bool try_push_energy(const drivers::EnergyMessage& m) noexcept override { return cut || out_.energy.push(m); }
  bool poll_state(drivers::StateMessage& m) noexcept override { return in_.states.pop(m); }
  bool poll_energy(drivers::EnergyMessage& m) noexcept override { return in_.energy.pop(m); }
  [[nodiscard]] std::uint64_t refused() const noexcept override { return refusals; }
  [[nodiscard]] std::string last_refusal() const override {
    return refusals ? "refused a slave record: config hash 0x1 is not this side's 0x2" : "";
  }
  bool cut = false;
  std::uint64_t refusals = 0;

 private:
  Wire& out_;
  Wire& in_;
};

// What a test changes in paper-sim.yaml.
struct SideOptions {
  int drive_deadline_ms = 0;        // > 0: replaces safety.drive_deadline_ms
  bool use_drive_velocity = false;  // true: every axis uses its drive's velocity
  std::string slave_velocity_noise{};  // with it: the slave axis's velocity_noise_sigma and velocity_lag_ms
  std::function<void(config::TeleopdConfig&)> tweak{};  // on the parsed config, before anything is built
};

// Replaces every "KEY VALUE" line's value (KEY with its indentation and colon).
void set_every(std::string& text, const std::string& key, const std::string& value) {
  std::size_t at = text.find(key);
  EXPECT_NE(at, std::string::npos) << "paper-sim.yaml has no " << key;
  for (; at != std::string::npos; at = text.find(key, at + 1)) {
    const std::size_t end = text.find_first_of(",}\n", at + key.size());
    text.replace(at + key.size(), end - at - key.size(), " " + value);
  }
}

// paper-sim.yaml for ROLE with OPTIONS.
std::string side_text(config::Role role, const SideOptions& options = {}) {
  std::ifstream in(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  if (options.drive_deadline_ms > 0) set_every(text, "  drive_deadline_ms:", std::to_string(options.drive_deadline_ms));
  if (options.use_drive_velocity) {
    set_every(text, "use_drive_velocity:", "true");
    // Every drive's TPDO2 is then on the bus, and with the embedded default's 150 +- 50 us answers
    // the schedule check refuses 1 kHz (an RPDO past the next SYNC). These sides run on an untimed
    // MemoryBus, where every frame arrives at once (no adapter, no response time): the analysis is
    // told so. (About the velocity source, not about wire time: test_wire_time.cpp is.)
    const std::string timing = "bus: {adapter_tx_us: 20, adapter_rx_us: 30, response_us: {mean: 150, jitter: 50}}";
    const std::size_t at = text.find(timing);
    EXPECT_NE(at, std::string::npos) << "paper-sim.yaml has no " << timing;
    if (at != std::string::npos) {
      text.replace(at, timing.size(), "bus: {adapter_tx_us: 0, adapter_rx_us: 0, response_us: {mean: 0, jitter: 0}}");
    }
  }
  if (!options.slave_velocity_noise.empty()) {
    const std::string slave_axis_end = "use_drive_velocity: true, position_offset: 0}";
    const std::size_t at = text.find(slave_axis_end);
    EXPECT_NE(at, std::string::npos) << "paper-sim.yaml's slave axis has no " << slave_axis_end;
    if (at != std::string::npos) {
      text.replace(at, slave_axis_end.size(),
                   "use_drive_velocity: true, " + options.slave_velocity_noise + ", position_offset: 0}");
    }
  }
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

struct Side {
  Side(config::Role role, const VirtualClock& clock, Wire& out, Wire& in, const SideOptions& options = {})
      : config(config::parse_teleopd_config(side_text(role, options), "side.yaml")),
        link(out, in) {
    config.telemetry.status_socket.clear();
    if (options.tweak) options.tweak(config);
    auto& bus = buses.emplace_back(std::make_unique<drivers::MemoryBus>());
    drivers::MemoryEndpointOptions endpoint;
    endpoint.name = config.buses.front().name;
    auto& daemon_side = bus->add_endpoint(endpoint);
    endpoint.name += "-devices";
    drivers::CanBus* device_side = &bus->add_endpoint(endpoint);
    emulator = std::make_unique<sim::DeviceEmulator>(sim::emulator_setup(config), std::span(&device_side, 1));
    peer = std::make_unique<EmulatorPeer>(*emulator);
    teleop = std::make_unique<Teleoperation>(teleoperation_params(config), std::vector<BusPort>{BusPort{&daemon_side, endpoint.name, true}},
                                             peer.get(), clock);
    if (role != config::Role::local) teleop->set_peer_link(&link);
    teleop->set_flight_recorder(&recorder);
    audit = std::make_unique<sim::EnergyAudit>(emulator->plant());
  }
  // Every side checks its reclaim against its plant (sim::EnergyAudit): never more than the
  // friction really dissipated, beyond the estimator's tolerance (0.5 mJ). A positive control
  // that trips it clears check_reclaim_audit and checks the audit itself.
  ~Side() {
    if (check_reclaim_audit && std::isfinite(audit->max_reclaim_excess_J())) {
      EXPECT_LE(audit->max_reclaim_excess_J(), config.controller.estimator.tolerance)
          << "reclaimed beyond the friction the plant dissipated (ReclaimAudit)";
    }
  }
  Side(const Side&) = delete;
  Side& operator=(const Side&) = delete;
  void cycle(std::int64_t now) {
    buses.front()->set_time_ns(now);
    const bool was_stopped = teleop->state() == RunState::safe_stop;
    teleop->cycle(now);
    if (!was_stopped && teleop->state() == RunState::safe_stop) stop_cycle = teleop->totals().cycles;
    // The plant's truth after each cycle as teleopd's embedded emulator keeps it; the reclaim
    // after each running one. With a role the audit's energy created is net of what this side's
    // tank received from the peer (received - sent).
    const bool ran = teleop->totals().running_cycles != running_cycles_seen;
    running_cycles_seen = teleop->totals().running_cycles;
    audit->observe(emulator->plant(), teleop->energy(), ran);
    torque_steps.add(teleop->commanded_master(), teleop->commanded_slave());
  }
  // How far this side's books may be from its plant's actuator work (books_noise.hpp): what the
  // plant can be handed beyond the books' tank with encoder noise.
  [[nodiscard]] double books_noise_bound() const { return torque_steps.bound(config.plant.encoder); }
  // The flight recorder ends at this side's last safe stop (flight_recorder_checks.hpp).
  void expect_recorder_ends_at_the_stop(StopCause cause, const std::string& what) const {
    testing::expect_recorder_ends_at_the_stop(recorder, stop_cycle, teleop->totals().cycles, cause, what);
    testing::expect_last_stop_file_ends_at_the_stop(recorder, stop_cycle, cause, what);
  }
  config::TeleopdConfig config;
  MemoryPeerLink link;
  FlightRecorder recorder{2000};
  std::uint64_t stop_cycle = 0;  // the cycle the state last changed to safe stop in
  std::vector<std::unique_ptr<drivers::MemoryBus>> buses;
  std::unique_ptr<sim::DeviceEmulator> emulator;
  std::unique_ptr<EmulatorPeer> peer;
  std::unique_ptr<sim::EnergyAudit> audit;
  std::unique_ptr<Teleoperation> teleop;
  std::uint64_t running_cycles_seen = 0;
  bool check_reclaim_audit = true;
  testing::TorqueSteps torque_steps;
};

// The pair's energy created, from the plants of both sides (sim::energy_delivered_net: each
// plant's port work and what its slave holds, its own drives' only): what the two put out at the
// user and the environment beyond what both tanks and the slave held at the start. No net
// receipt: the link carries no physical energy, and energy sent and not (yet) received is held
// by neither tank. Each side's own figure (its audit) counts its net receipt from the other as
// put in; since a record arrives only after it was sent, the sides' net receipts sum to at most
// zero, and the pair's is at most the sum of the sides' (docs/design.md "Roles").
double pair_energy_created(const Side& master, const Side& slave) {
  return sim::energy_delivered_net(master.emulator->plant()) + sim::energy_delivered_net(slave.emulator->plant()) -
         master.audit->stored_at_start_J() - slave.audit->stored_at_start_J();
}

struct Pair {
  explicit Pair(const SideOptions& options = {})
      : master(config::Role::master, clock, to_slave, to_master, options),
        slave(config::Role::slave, clock, to_master, to_slave, options) {
    period = std::llround(master.config.controller.period_s * 1e9);
  }
  void begin(bool with_slave = true) {
    master.teleop->begin(clock.now);
    if (with_slave) slave.teleop->begin(clock.now);
  }
  void step(bool with_slave = true) {
    master.cycle(clock.now);
    if (with_slave) slave.cycle(clock.now);
    clock.now += period;
    max_energy_created_J = std::max(max_energy_created_J, pair_energy_created(master, slave));
  }
  bool both_running() const {
    return master.teleop->state() == RunState::running && slave.teleop->state() == RunState::running;
  }
  // Steps until both run (at most 10,000 cycles); the cycles it took.
  int step_until_both_running() {
    int steps = 0;
    for (; steps < 10'000 && !both_running(); ++steps) step();
    return steps;
  }
  VirtualClock clock;
  Wire to_slave, to_master;
  Side master, slave;
  std::int64_t period = 0;
  double max_energy_created_J = -std::numeric_limits<double>::infinity();  // pair_energy_created, over the steps
};

// §V's figures over `cycles` running cycles, from the plants' truth where they hold it: tracking
// (the master's joint against the slave's), the master's torque against the slave's measured force
// (as the summary's rms_force_error_N), the share of the slave's friction reclaimed.
// Also the plants' truth (sim::EnergyAudit) over the run: the most the slave's tank was ever
// credited beyond what friction had dissipated in its plant, and the most energy created, by
// each side net of its receipts and by the pair (pair_energy_created; local: its one plant).
struct Section5Figures {
  double tracking_rms_m = 0.0, force_rms_N = 0.0, reclaim_ratio = 0.0, tank_min_master_J = 0.0, tank_min_slave_J = 0.0;
  double max_reclaim_excess_J = -std::numeric_limits<double>::infinity();
  double created_master_J = 0.0, created_slave_J = 0.0, created_J = 0.0;
  double created_bound_J = 0.0;  // local: side_created_bound() of its one side
};

// The plants' energy created, J: the bound of teleop-sim delay's and the vcan tier's scenario 9
// (energy_created_J <= 1e-3 J). The tanks start at 10 mJ each and the figure is about minus what
// they hold, so it is the promise itself: nothing out beyond what was stored.
constexpr double kCreatedBound = 1e-3;
// A side's bound on it: kCreatedBound noise-free; with encoder noise its books' noise bound, since
// the limiter keeps the books' tank >= 0 and the plant's true work differs from the books by the
// noise (on §V at the 2 ms deadline over 20 s the slave side's figure reaches +4.8 mJ, its bound
// ~0.2 J).
double side_created_bound(const Side& side) {
  return side.config.plant.encoder.noise_sigma == 0.0 ? kCreatedBound : std::max(kCreatedBound, side.books_noise_bound());
}

double rms_force(const Teleoperation& master_side) {
  const auto& t = master_side.totals();
  return std::sqrt(t.force_error_sq / static_cast<double>(t.running_cycles));
}

// Role local, both sides in one plant: `startup` cycles (a pair's, to compare on the same cycles;
// kUntilRunning: until it runs, at most 10,000), then `cycles` measured.
constexpr int kUntilRunning = -1;
Section5Figures local_section5(const SideOptions& options, int startup, int cycles) {
  VirtualClock clock;
  Wire unused_out, unused_in;
  Side local(config::Role::local, clock, unused_out, unused_in, options);
  const std::int64_t period = std::llround(local.config.controller.period_s * 1e9);
  const auto& plant = local.emulator->plant();
  local.teleop->begin(clock.now);
  const int limit = startup == kUntilRunning ? 10'000 : startup;
  for (int i = 0; i < limit && !(startup == kUntilRunning && local.teleop->state() == RunState::running);
       ++i, clock.now += period) {
    local.cycle(clock.now);
  }
  EXPECT_EQ(local.teleop->state(), RunState::running) << local.teleop->stop_message();
  Section5Figures f;
  double sq = 0.0;
  for (int i = 0; i < cycles; ++i, clock.now += period) {
    local.cycle(clock.now);
    const double e = plant.master_position()[0] - plant.slave_position()[0];
    sq += e * e;
  }
  f.max_reclaim_excess_J = local.audit->max_reclaim_excess_J();
  f.created_J = f.created_master_J = f.created_slave_J = local.audit->max_energy_created_J();
  f.created_bound_J = side_created_bound(local);
  EXPECT_EQ(local.teleop->state(), RunState::running) << local.teleop->stop_message();
  f.tracking_rms_m = std::sqrt(sq / cycles);
  f.force_rms_N = rms_force(*local.teleop);
  f.reclaim_ratio = local.teleop->energy().reclaimed / plant.energy().slave_friction();
  f.tank_min_master_J = f.tank_min_slave_J = local.teleop->energy().tank_min;
  return f;
}

// Both sides until running, then `cycles` with no allocation in either; the figures.
Section5Figures pair_section5(Pair& pair, int cycles, int& startup) {
  pair.begin();
  startup = pair.step_until_both_running();
  EXPECT_TRUE(pair.both_running()) << pair.master.teleop->stop_message() << " / " << pair.slave.teleop->stop_message();
  for (const Side* side : {&pair.master, &pair.slave}) {  // what the audits took as stored at the start
    EXPECT_EQ(side->teleop->energy().initial, 0.5 * side->config.controller.tank.initial_energy);
    EXPECT_EQ(side->audit->stored_at_start_J(), side->teleop->energy().initial);
  }
  std::size_t allocations = 0;
  double sq = 0.0;
  Section5Figures f;
  const auto& slave_plant = pair.slave.emulator->plant();
  for (int i = 0; i < cycles; ++i) {
    const testing::AllocationScope scope;
    pair.step();
    allocations += scope.count();
    const double e = pair.master.emulator->plant().master_position()[0] - slave_plant.slave_position()[0];
    sq += e * e;
  }
  f.max_reclaim_excess_J = pair.slave.audit->max_reclaim_excess_J();
  f.created_master_J = pair.master.audit->max_energy_created_J();
  f.created_slave_J = pair.slave.audit->max_energy_created_J();
  f.created_J = pair.max_energy_created_J;
  EXPECT_TRUE(pair.both_running()) << pair.master.teleop->stop_message() << " / " << pair.slave.teleop->stop_message();
  EXPECT_EQ(allocations, 0U);
  f.tracking_rms_m = std::sqrt(sq / cycles);
  f.force_rms_N = rms_force(*pair.master.teleop);
  f.reclaim_ratio = pair.slave.teleop->energy().reclaimed / slave_plant.energy().slave_friction();
  f.tank_min_master_J = pair.master.teleop->energy().tank_min;
  f.tank_min_slave_J = pair.slave.teleop->energy().tank_min;
  return f;
}

void print(const char* what, const Section5Figures& f) {
  std::printf("%s: tracking %.4f m, force error %.4f N, reclaimed %.1f %%, tank min %.4f / %.4f J, energy created "
              "%.3g J (master %.3g, slave %.3g)\n",
              what, f.tracking_rms_m, f.force_rms_N, 100.0 * f.reclaim_ratio, f.tank_min_master_J, f.tank_min_slave_J,
              f.created_J, f.created_master_J, f.created_slave_J);
}

// The plants' verdict on a pair: no energy created by the pair, nor by either side net of its
// receipts, and the link accounted: neither tank received more than the other's sent; each side
// within side_created_bound().
void expect_pair_creates_no_energy(const Pair& pair, const Section5Figures& f) {
  const double master_bound = side_created_bound(pair.master), slave_bound = side_created_bound(pair.slave);
  std::printf("  energy created bounds: master %.3g J, slave %.3g J\n", master_bound, slave_bound);
  EXPECT_LE(f.created_J, master_bound + slave_bound) << "the pair, by both plants";
  EXPECT_LE(f.created_master_J, master_bound) << "the master's side, net of its receipts";
  EXPECT_LE(f.created_slave_J, slave_bound) << "the slave's side, net of its receipts";
  const auto& m = pair.master.teleop->energy();
  const auto& s = pair.slave.teleop->energy();
  EXPECT_LE(m.received, s.sent);
  EXPECT_LE(s.received, m.sent);
}

// `cycles` of §V with OPTIONS for the pair and for role local on the same cycles, printed under
// LABEL; both tanks of the pair checked >= 0, and each slave's credit against its plant.
struct Section5Comparison {
  Section5Figures two, local;
};
Section5Comparison compare_with_local(const SideOptions& options, int cycles, const char* label) {
  Pair pair(options);
  int startup = 0;
  Section5Comparison c;
  c.two = pair_section5(pair, cycles, startup);
  c.local = local_section5(options, startup, cycles);
  std::printf("%s\n", label);
  print("  two sides", c.two);
  print("  local", c.local);
  EXPECT_GE(c.two.tank_min_master_J, 0.0);
  EXPECT_GE(c.two.tank_min_slave_J, 0.0);
  EXPECT_LE(c.two.max_reclaim_excess_J, 1e-12);  // the slave's plant: credited <= dissipated
  EXPECT_LE(c.local.max_reclaim_excess_J, 1e-12);
  expect_pair_creates_no_energy(pair, c.two);
  EXPECT_LE(c.local.created_J, c.local.created_bound_J);
  return c;
}

TEST(TwoSides, BothRunTheSection5ScenarioExchangeAndKeepTheirTanks) {
  Pair pair;  // the embedded default's 20 ms drive deadline
  int startup = 0;
  const int cycles = 5000;
  const Section5Figures two = pair_section5(pair, cycles, startup);
  const auto& m = pair.master.teleop->totals();
  const auto& s = pair.slave.teleop->totals();
  EXPECT_GT(m.peer_states_received, 0U);
  EXPECT_GT(m.peer_energy_received, 0U);
  EXPECT_GT(s.peer_states_received, 0U);
  EXPECT_EQ(m.peer_push_refused + s.peer_push_refused, 0U);
  EXPECT_GE(two.tank_min_master_J, 0.0);
  EXPECT_GE(two.tank_min_slave_J, 0.0);
  expect_pair_creates_no_energy(pair, two);
  const auto& master_plant = pair.master.emulator->plant();
  const auto& slave_plant = pair.slave.emulator->plant();
  EXPECT_NE(master_plant.energy().master_actuator, 0.0);  // the master's drive fed back the wall
  EXPECT_NE(slave_plant.energy().slave_actuator, 0.0);  // the slave's drive did the moving
  EXPECT_EQ(slave_plant.energy().master_actuator, 0.0);  // no master drive at the slave
  const Section5Figures local = local_section5({}, startup, cycles);
  print("two sides, 20 ms drive deadline", two);
  print("local, 20 ms drive deadline", local);
  RecordProperty("rms_tracking_m", std::to_string(two.tracking_rms_m));
  RecordProperty("rms_tracking_local_m", std::to_string(local.tracking_rms_m));
  // With the 20 ms deadline the stall reserve (docs/design.md "Stalls"; not in the paper) binds
  // often, and the two differ by design: the local limiter scales master and slave torques alike
  // (bound in 7.8 % of the cycles of 20 s), the split ones each side's own (master 1.6 %, slave
  // 8.4 %), so the slave spends more on tracking and the master's damper takes it from the user.
  // Measured over these 5 s: tracking 0.035 m against 0.047 m, force error 0.24 N against 0.19 N;
  // over 20 s 0.027 against 0.031 m and 0.12 against 0.10 N. The 10 % check is the next test's.
  EXPECT_LT(two.tracking_rms_m, 1.10 * local.tracking_rms_m);
}

// §V as the paper runs it: a drive deadline of 2 ms, so that the stall reserve (not in the paper)
// stays small. 20 s of §V, its wall contact included: tracking, force error and reclaim within 10 %
// of role local on the same cycles, both tanks >= 0.
TEST(TwoSides, TheSection5FiguresAreWithinTenPercentOfLocalAtAShortDriveDeadline) {
  const auto [two, local] = compare_with_local({.drive_deadline_ms = 2}, 20'000, "2 ms drive deadline");
  EXPECT_NEAR(two.tracking_rms_m, local.tracking_rms_m, 0.10 * local.tracking_rms_m);
  EXPECT_NEAR(two.force_rms_N, local.force_rms_N, 0.10 * local.force_rms_N);
  EXPECT_NEAR(two.reclaim_ratio, local.reclaim_ratio, 0.10 * local.reclaim_ratio);
  EXPECT_GT(local.reclaim_ratio, 0.5);  // the comparison is of a reclaim that works
}

// A vertical slave (gravity 0.5 N·m sin(q + pi/2) in its plant, rad and N·m as in
// test_daemon_sim.cpp's Gravity tests) with its load model: the slave's side adds the
// feed-forward and books it in its own tank, as local does. Within 10 % of local, both tanks >= 0,
// the pair creates no energy and the slave's reclaim stays within its friction (compare_with_local).
TEST(TwoSides, AVerticalSlaveWithItsLoadModelRunsAsInLocal) {
  const SideOptions vertical{.drive_deadline_ms = 2, .tweak = [](config::TeleopdConfig& c) {
                               c.plant.slave.gravity_amplitude = 0.5;
                               c.plant.slave.gravity_phase = 1.5707963267948966;
                               c.controller.slave_load[0] = {.amplitude = 0.5, .phase = 1.5707963267948966, .error_bound = 0.05};
                             }};
  const auto [two, local] = compare_with_local(vertical, 10'000, "vertical slave with its load model, 2 ms drive deadline");
  EXPECT_NEAR(two.tracking_rms_m, local.tracking_rms_m, 0.10 * local.tracking_rms_m);
  EXPECT_NEAR(two.force_rms_N, local.force_rms_N, 0.10 * local.force_rms_N);
}

// use_drive_velocity with a role, as with local: each side's drives report velocity actual and
// the side controller uses it. §V at the short deadline, within 10 % of local with the same
// setting, tanks >= 0.
TEST(TwoSides, DriveReportedVelocitiesServeBothSidesAsInLocal) {
  const SideOptions drives{.drive_deadline_ms = 2, .use_drive_velocity = true};
  const auto master_config = config::parse_teleopd_config(side_text(config::Role::master, drives), "m.yaml");
  ASSERT_TRUE(master_config.devices.master.front().use_drive_velocity);
  const auto [two, local] = compare_with_local(drives, 10'000, "drives' velocities, 2 ms drive deadline");
  EXPECT_NEAR(two.tracking_rms_m, local.tracking_rms_m, 0.10 * local.tracking_rms_m);
  EXPECT_NEAR(two.force_rms_N, local.force_rms_N, 0.10 * local.force_rms_N);
}

// The same with the slave drive's velocity error declared: the slave's side controller takes it
// (SlaveReclaim and the limiter, as local does), and the pair stays within 10 % of local.
TEST(TwoSides, ADeclaredDriveVelocityErrorServesTheSlavesSideAsInLocal) {
  const SideOptions drives{.drive_deadline_ms = 2, .use_drive_velocity = true,
                           .slave_velocity_noise = "velocity_noise_sigma: 1.0e-6, velocity_lag_ms: 0"};
  const auto slave_config = config::parse_teleopd_config(side_text(config::Role::slave, drives), "s.yaml");
  ASSERT_TRUE(slave_config.controller.slave_drive_velocity[0].declared);
  const auto [two, local] = compare_with_local(drives, 10'000, "drives' velocities, the slave's error declared");
  EXPECT_NEAR(two.tracking_rms_m, local.tracking_rms_m, 0.10 * local.tracking_rms_m);
  EXPECT_NEAR(two.force_rms_N, local.force_rms_N, 0.10 * local.force_rms_N);
  EXPECT_NEAR(two.reclaim_ratio, local.reclaim_ratio, 0.10 * local.reclaim_ratio);
}

// A slave drive's velocity with its error declared (velocity_noise_sigma, velocity_lag_ms): the
// emulator reports the plant's velocity at the SYNC, quantized to 0x606C's 1e-7 m/s, so 1e-6 m/s
// and no lag bound it from above. The energy balance then uses that instead of the estimator's
// worst path: the bound on the reclaim is tighter, the tank holds more, and the master's damper
// takes less from the user. Against the plant's own books, the tank is never credited more than
// friction has dissipated, with the declaration or without.
TEST(DriveVelocity, ADeclaredErrorBoundReclaimsMoreAndNeverMoreThanFrictionDissipated) {
  const int cycles = 20'000;
  const Section5Figures differentiated = local_section5({}, kUntilRunning, cycles);
  const Section5Figures undeclared = local_section5({.use_drive_velocity = true}, kUntilRunning, cycles);
  const Section5Figures declared = local_section5(
      {.use_drive_velocity = true, .slave_velocity_noise = "velocity_noise_sigma: 1.0e-6, velocity_lag_ms: 0"},
      kUntilRunning, cycles);
  print("differentiated", differentiated);
  print("drive velocity, error undeclared", undeclared);
  print("drive velocity, error declared", declared);
  for (const Section5Figures* run : {&differentiated, &undeclared, &declared}) {
    EXPECT_LE(run->max_reclaim_excess_J, 1e-12);
    EXPECT_LE(run->created_J, run->created_bound_J);
    EXPECT_GE(run->tank_min_slave_J, 0.0);
  }
  // Measured (paper-sim.yaml's 20 ms drive deadline): force error 0.154 N undeclared, 0.109 N
  // declared, 0.102 N differentiated; reclaimed 98.0, 98.7 and 98.3 %.
  EXPECT_GE(declared.reclaim_ratio, undeclared.reclaim_ratio);
  EXPECT_LT(declared.force_rms_N, 0.9 * undeclared.force_rms_N);
}

// The pair's energy by the plants of both sides (pair_energy_created), with what crossed the link
// accounted (each side net of its receipts; neither received more than the other sent), on §V and
// on the stiff undamped wall (200 N/m, no damping, the user at 3 rad/s), noise-free: at most
// kCreatedBound. Positive control: the slave's friction configured 3 times the plant's and its
// energy balance guard off, on the wall: the slave's tank is credited joules that were never
// dissipated, it sends them on, the master spends them, and both checks trip (the pair's and the
// slave side's reclaim audit).
struct PairCase {
  const char* name;
  bool stiff_wall = false;
  bool overestimated_friction = false;  // the positive control
};
class PairEnergy : public ::testing::TestWithParam<PairCase> {};

TEST_P(PairEnergy, ThePlantsOfBothSidesCreateNoEnergy) {
  const PairCase& c = GetParam();
  SideOptions options{.drive_deadline_ms = 2};
  options.tweak = [c](config::TeleopdConfig& config) {
    config.plant.encoder.noise_sigma = 0.0;
    if (c.stiff_wall) {
      config.plant.wall.stiffness = 200.0;
      config.plant.wall.damping = 0.0;
      config.plant.user.omega = 3.0;
      config.safety.max_position_error = 0.0;
      config.safety.max_velocity = 5.0;
    }
    if (c.overestimated_friction) {
      config.controller.slave_friction[0].coulomb *= 3.0;
      config.controller.slave_friction[0].viscous *= 3.0;
      config.controller.slave_balance[0].mass = 0.0;
    }
  };
  Pair pair(options);
  pair.slave.check_reclaim_audit = !c.overestimated_friction;
  int startup = 0;
  const Section5Figures f = pair_section5(pair, 5000, startup);
  print(c.name, f);
  const auto& m = pair.master.teleop->energy();
  const auto& s = pair.slave.teleop->energy();
  std::printf("  sent master %.4f J slave %.4f J, received master %.4f J slave %.4f J, slave reclaim excess %.3g J\n",
              m.sent, s.sent, m.received, s.received, pair.slave.audit->max_reclaim_excess_J());
  EXPECT_GT(s.sent, 0.0);
  EXPECT_GT(m.sent, 0.0);
  if (!c.overestimated_friction) {
    expect_pair_creates_no_energy(pair, f);
    EXPECT_GE(f.tank_min_master_J, 0.0);
    EXPECT_GE(f.tank_min_slave_J, 0.0);
  } else {
    EXPECT_GT(f.created_J, kCreatedBound) << "the pair's check did not trip";
    EXPECT_GT(pair.slave.audit->max_reclaim_excess_J(), pair.slave.config.controller.estimator.tolerance);
  }
}

INSTANTIATE_TEST_SUITE_P(TwoSides, PairEnergy,
                         ::testing::Values(PairCase{"section5_noise_free"}, PairCase{"stiff_wall_noise_free", true},
                                           PairCase{"stiff_wall_friction_overestimated", true, true}),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

// The slave's wall in role slave (docs/design.md "Walls at the joint limits"): the slave's PC has
// the limits and the wall, the master's PC none; the §V master goes 0.1 m past the slave's upper
// limit (0.15 m) and the slave stays within the stated overtravel, the pair creating no energy.
// The local rig's JointWalls tests have the positive controls (no wall, a weak wall).
TEST(TwoSides, TheSlavesWallHoldsItInRoleSlaveAndThePairCreatesNoEnergy) {
  const control::JointWall wall{.enabled = true, .min = -0.4, .max = 0.15, .margin = 0.02, .stiffness = 2000.0,
                                .damping = 20.0, .overtravel = 0.04};
  SideOptions options{.drive_deadline_ms = 2};
  options.tweak = [wall](config::TeleopdConfig& config) {
    config.plant.encoder.noise_sigma = 0.0;
    if (config.role == config::Role::slave) config.controller.slave_walls[0] = wall;
  };
  Pair pair(options);
  pair.begin();
  ASSERT_LT(pair.step_until_both_running(), 10'000);
  double max_slave = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < 5000 && pair.both_running(); ++k) {
    pair.step();
    max_slave = std::max(max_slave, pair.slave.emulator->plant().slave_position()[0]);
  }
  ASSERT_TRUE(pair.both_running()) << pair.master.teleop->stop_message() << " / " << pair.slave.teleop->stop_message();
  const auto& c = pair.slave.config;
  const double bound = control::wall_overtravel_bound(wall, c.controller.actuators.slave[0].torque_limit, c.plant.slave.mass,
                                                      c.plant.user.amplitude * c.plant.user.omega);
  std::printf("role slave: the slave's highest position %.4f m (wall from %.2f m, limit %.2f m + bound %.4f m)\n",
              max_slave, wall.max - wall.margin, wall.max, bound);
  EXPECT_GT(max_slave, wall.max - wall.margin) << "the slave never reached the wall";
  EXPECT_LE(max_slave, wall.max + bound);
  EXPECT_LE(pair.max_energy_created_J, kCreatedBound);
}

TEST(TwoSides, TheStartWaitsForThePeerAtZeroTorque) {
  Pair pair;
  pair.begin(/*with_slave=*/false);
  for (int k = 0; k < 5000; ++k) pair.step(/*with_slave=*/false);
  EXPECT_EQ(pair.master.teleop->state(), RunState::starting);
  EXPECT_FALSE(pair.master.teleop->reached_running());
  EXPECT_FALSE(pair.master.teleop->peer_heard());
  EXPECT_EQ(pair.master.emulator->master_torque()[0], 0.0);
  EXPECT_EQ(pair.master.emulator->plant().energy().master_actuator, 0.0);  // the truth: no work done
  EXPECT_GT(pair.master.teleop->totals().peer_states_sent, 0U);            // its records go out meanwhile
  pair.slave.teleop->begin(pair.clock.now);
  pair.step_until_both_running();
  EXPECT_TRUE(pair.both_running());
}

TEST(TwoSides, SilenceSafeStopsEachSideWithinTheTimeoutPlusTwoCycles) {
  Pair pair;
  pair.begin();
  pair.step_until_both_running();
  for (int k = 0; k < 1000; ++k) pair.step();
  ASSERT_TRUE(pair.both_running());
  pair.master.link.cut = pair.slave.link.cut = true;
  // The last records delivered are those of the cycles before the cut.
  const std::int64_t last_sent = pair.clock.now - pair.period;
  const std::int64_t timeout = 50'000'000;
  while (pair.clock.now <= last_sent + timeout + 2 * pair.period) {
    pair.step();
    if (pair.clock.now < last_sent + timeout) {
      ASSERT_TRUE(pair.both_running()) << "stopped before the timeout";
    }
  }
  for (Side* side : {&pair.master, &pair.slave}) {
    EXPECT_EQ(side->teleop->state(), RunState::safe_stop);
    EXPECT_EQ(side->teleop->stop_cause(), StopCause::peer_lost);
    EXPECT_EQ(side->teleop->stop_message().substr(0, 26), "peer lost: peer silent for") << side->teleop->stop_message();
    side->expect_recorder_ends_at_the_stop(StopCause::peer_lost,
                                           side == &pair.master ? "peer_lost_master" : "peer_lost_slave");
  }
  // Reconnection: enable on one side waits for the other's enable.
  pair.master.link.cut = pair.slave.link.cut = false;
  for (int k = 0; k < 300; ++k) pair.step();  // the drives' stop sequences
  pair.master.teleop->request_enable();
  for (int k = 0; k < 3000; ++k) pair.step();
  EXPECT_EQ(pair.master.teleop->state(), RunState::starting);
  EXPECT_EQ(pair.slave.teleop->state(), RunState::safe_stop);
  pair.slave.teleop->request_enable();
  pair.step_until_both_running();
  EXPECT_TRUE(pair.both_running()) << pair.master.teleop->stop_message() << " / " << pair.slave.teleop->stop_message();
  for (int k = 0; k < 1000; ++k) pair.step();
  EXPECT_TRUE(pair.both_running());
  EXPECT_GE(pair.master.teleop->energy().tank_min, 0.0);
  EXPECT_GE(pair.slave.teleop->energy().tank_min, 0.0);
}

// A peer process that died and was started again (systemd's Restart=): its records number from its
// own start time, above its predecessor's, so this side takes them as new once enabled again, and
// energy flows both ways. (Numbered from 0 again, as before, this side's receivers took the new
// slave's states as old: the master never heard it and waited for good.)
TEST(TwoSides, APeerThatRestartedIsHeardAfterAnEnable) {
  VirtualClock clock;
  Wire to_slave, to_master;
  Side master(config::Role::master, clock, to_slave, to_master);
  auto slave = std::make_unique<Side>(config::Role::slave, clock, to_master, to_slave);
  const std::int64_t period = std::llround(master.config.controller.period_s * 1e9);
  auto step = [&] {
    master.cycle(clock.now);
    if (slave) slave->cycle(clock.now);
    clock.now += period;
  };
  auto both_running = [&] {
    return master.teleop->state() == RunState::running && slave && slave->teleop->state() == RunState::running;
  };
  master.teleop->begin(clock.now);
  slave->teleop->begin(clock.now);
  int startup = 0;
  for (; startup < 10'000 && !both_running(); ++startup) step();
  const int ran = 3 * startup + 1000;  // the old slave numbered its records well past a new start
  for (int k = 0; k < ran; ++k) step();
  ASSERT_TRUE(both_running());

  slave.reset();  // the slave process dies
  for (int k = 0; k < 1000 && master.teleop->state() == RunState::running; ++k) step();
  ASSERT_EQ(master.teleop->stop_cause(), StopCause::peer_lost) << master.teleop->stop_message();
  for (int k = 0; k < 300; ++k) step();

  slave = std::make_unique<Side>(config::Role::slave, clock, to_master, to_slave);  // started again
  slave->teleop->begin(clock.now);
  master.teleop->request_enable();
  const double received_before = master.teleop->energy().received;
  int restart = 0;
  for (; restart < 10'000 && !both_running(); ++restart) step();
  ASSERT_TRUE(both_running()) << master.teleop->stop_message() << " / " << slave->teleop->stop_message();
  // As soon as the new slave is up: not once its numbers pass the old one's, `ran` cycles later.
  EXPECT_LE(restart, startup + 100) << "first start " << startup << " cycles";
  for (int k = 0; k < 2000; ++k) step();
  EXPECT_TRUE(both_running()) << master.teleop->stop_message() << " / " << slave->teleop->stop_message();
  EXPECT_GT(master.teleop->energy().received, received_before);  // the new slave's quanta were credited
  EXPECT_GT(slave->teleop->energy().received, 0.0);
  EXPECT_GE(master.teleop->energy().tank_min, 0.0);
  EXPECT_GE(slave->teleop->energy().tank_min, 0.0);
}

// A reload on one PC (SIGHUP, teleopctl set) retunes that side while both run: the slave's new
// stiffness reaches its cycle, the pair runs on, and a parameter no running controller takes is
// refused by name as with role local.
TEST(TwoSides, EachSideTakesARetuneOfItsOwnWhileBothRun) {
  Pair pair;
  pair.begin();
  pair.step_until_both_running();
  for (int k = 0; k < 500; ++k) pair.step();
  ASSERT_TRUE(pair.both_running());
  auto stiffer = pair.slave.config.controller;
  stiffer.gains.slave_stiffness *= 1.5;
  EXPECT_TRUE(pair.slave.teleop->post_retune(stiffer));
  for (int k = 0; k < 2000; ++k) pair.step();
  EXPECT_TRUE(pair.both_running()) << pair.master.teleop->stop_message() << " / " << pair.slave.teleop->stop_message();
  EXPECT_GE(pair.slave.teleop->energy().tank_min, 0.0);
  auto other_rate = pair.master.config.controller;
  other_rate.period_s *= 2.0;
  EXPECT_THROW((void)pair.master.teleop->post_retune(other_rate), control::ParameterError);
}

// teleopd calibrate on the slave's PC (role slave): this side's axes alone, no peer needed, the
// emulated slave's friction found (paper-sim: 0.1 N, 2 N·s/m) with bounds on the safe side.
TEST(TwoSides, TheSlavesPcCalibratesItsAxesWithoutAPeer) {
  VirtualClock clock;
  Wire unused_out, unused_in;
  Side slave(config::Role::slave, clock, unused_out, unused_in);
  control::CalibrationController calibration(testing::paper_sim_calibration_settings().quick(),
                                             slave.config.controller.period_s);
  slave.teleop->set_calibration({&calibration});  // the one axis this teleopd drives
  slave.teleop->begin(clock.now);
  const std::int64_t period = std::llround(slave.config.controller.period_s * 1e9);
  int cycles = 0;
  for (; cycles < 25'000 && !slave.teleop->calibration_finished(); ++cycles, clock.now += period) slave.cycle(clock.now);
  ASSERT_TRUE(slave.teleop->calibration_finished()) << slave.teleop->stop_message();
  ASSERT_EQ(calibration.status().phase, control::CalibrationPhase::done) << control::to_string(calibration.status().stop);
  EXPECT_EQ(slave.teleop->state(), RunState::running) << slave.teleop->stop_message();
  EXPECT_EQ(slave.teleop->totals().peer_states_received, 0U);
  std::printf("calibrated on the slave's PC in %d cycles\n", cycles);
  EXPECT_GT(cycles, 5000);  // the quick plan's standstill and segments, in device time
  const control::CalibrationResult result = testing::fit_slave_axis(calibration, slave.config);
  ASSERT_TRUE(result.ok) << result.failure;
  EXPECT_NEAR(result.fit.coulomb_positive.estimate, 0.1, 0.01);
  EXPECT_NEAR(result.fit.viscous.estimate, 2.0, 0.2);
  EXPECT_LE(result.written.coulomb, 0.1);
  EXPECT_LE(result.written.viscous, 2.0);
}

TEST(TwoSides, ARefusedPeerIsASafeStopWithTheLinksReason) {
  Pair pair;
  pair.begin();
  pair.step_until_both_running();
  ASSERT_TRUE(pair.both_running());
  pair.master.link.refusals = 1;
  pair.step();
  EXPECT_EQ(pair.master.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(pair.master.teleop->stop_cause(), StopCause::peer_refused);
  EXPECT_EQ(pair.master.teleop->stop_message(),
            "peer refused: refused a slave record: config hash 0x1 is not this side's 0x2");
  pair.step();
  pair.master.expect_recorder_ends_at_the_stop(StopCause::peer_refused, "peer_refused");
  // Role master: the slave side has no drives here, its per-axis facts no column.
  const FlightRow& stop = pair.master.recorder.rows()[pair.master.recorder.rows().size() - 1];
  EXPECT_EQ(stop.master_axes, 1);
  EXPECT_EQ(stop.slave_axes, 0);
}

}  // namespace
}  // namespace teleop::daemon
