// The daemon's cycle and the emulated drives in one process over the MemoryBus, in virtual time
// (faster than real time): the §V scenario end to end through CANopen, and every safety trigger.
// (Above 500 lines: one rig, one file; each safety trigger is a short test on it.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <sstream>

#include "allocation_counter.hpp"
#include "books_noise.hpp"
#include "flight_recorder_checks.hpp"
#include "paper_sim_calibration.hpp"
#include "virtual_clock.hpp"
#include "teleop/config/calibration_config.hpp"
#include "teleop/config/can_schedule.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/calibration_controller.hpp"
#include "teleop/control/calibration_fit.hpp"
#include "teleop/control/joint_walls.hpp"
#include "teleop/control/parameter_error.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/daemon/teleoperation_params.hpp"
#include "teleop/drivers/error_frame.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"
#include "teleop/sim/energy_audit.hpp"
#include "teleop/sim/experiments.hpp"

#ifndef TELEOP_SOURCE_DIR
#error "TELEOP_SOURCE_DIR must point at the repository"
#endif

namespace teleop::daemon {
namespace {

using teleop::testing::VirtualClock;

class EmulatorPeer final : public SimPeer {
 public:
  explicit EmulatorPeer(sim::DeviceEmulator& e) : emulator(e) {}
  void poll(std::int64_t now_ns) noexcept override { emulator.poll(now_ns); }
  [[nodiscard]] double friction_dissipated() const noexcept {
    return emulator.plant().energy().slave_friction();
  }
  sim::DeviceEmulator& emulator;
};

config::TeleopdConfig paper_config() {
  auto c = config::load_teleopd_config(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
  c.telemetry.status_socket.clear();
  return c;
}

using teleop::testing::TorqueSteps;

// paper-sim.yaml with every drive's TPDO2 (velocity and torque actual) on the bus, for a test of
// what TPDO2 carries: the drives keep their own mapping (write_pdo_mapping: false). The Rig's
// MemoryBus is untimed (every frame arrives at once), so the schedule is analysed for devices that
// answer at once through no adapter; with the embedded default's 150 +- 50 us the five TPDOs do not
// fit 1 kHz (test_wire_time.cpp is about the wire's time).
config::TeleopdConfig paper_config_with_tpdo2() {
  std::ifstream in(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  const auto replace = [&](const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "paper-sim.yaml has no " << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
  };
  replace("  write_pdo_mapping: true", "  write_pdo_mapping: false");
  replace("bus: {adapter_tx_us: 20, adapter_rx_us: 30, response_us: {mean: 150, jitter: 50}}",
          "bus: {adapter_tx_us: 0, adapter_rx_us: 0, response_us: {mean: 0, jitter: 0}}");
  auto c = config::parse_teleopd_config(text, "paper-sim.yaml");
  c.telemetry.status_socket.clear();
  EXPECT_TRUE(config::sends_tpdo2(c.devices.slave[0], c.canopen));
  return c;
}

// Daemon + emulator on one MemoryBus per configured bus, stepped one period at a time.
struct Rig {
  // `devices`: the emulated drives' own configuration, when it is to differ from the daemon's.
  explicit Rig(const config::TeleopdConfig& c, std::uint64_t seed = 1,
               const config::TeleopdConfig* devices = nullptr)
      : config(c) {
    encoder_count = config::quantization_step(config.devices.slave[0]);
    for (const auto& b : config.buses) {
      drivers::MemoryBusOptions bus_options;
      bus_options.seed = seed;
      auto& bus = buses.emplace_back(std::make_unique<drivers::MemoryBus>(bus_options));
      drivers::MemoryEndpointOptions endpoint;
      endpoint.name = b.name;
      auto& daemon_side = bus->add_endpoint(endpoint);
      endpoint.name = b.name + "-devices";
      auto& device_side = bus->add_endpoint(endpoint);
      ports.push_back(BusPort{&daemon_side, b.name, true});
      device_endpoints.push_back(&device_side);
    }
    sim::EmulatorOptions emulator_options;
    emulator_options.seed = seed;
    emulator = std::make_unique<sim::DeviceEmulator>(sim::emulator_setup(devices ? *devices : config), device_endpoints,
                                                     emulator_options);
    peer = std::make_unique<EmulatorPeer>(*emulator);
    audit = std::make_unique<sim::EnergyAudit>(emulator->plant());
    teleop = std::make_unique<Teleoperation>(teleoperation_params(config), ports, peer.get(), clock);
    teleop->set_flight_recorder(&recorder);
    period = std::llround(config.controller.period_s * 1e9);
    scheduled = clock.now;
    teleop->begin(clock.now);
  }

  // One cycle, then on to the next period as the Runner does: a cycle that ran past its period
  // (a stall: the hook advanced the clock) is followed at once by the next, the whole periods
  // that passed skipped and counted as overruns.
  void step() {
    for (auto& b : buses) b->set_time_ns(clock.now);
    const bool was_stopped = stopped(teleop->state());
    teleop->cycle(scheduled, overrun);
    if (!was_stopped && stopped(teleop->state())) stop_cycle = teleop->totals().cycles;
    // The simulation's ground truth, observed as the runner does: after each cycle; the reclaim
    // after each running one.
    const bool ran = teleop->totals().running_cycles != running_cycles_seen;
    running_cycles_seen = teleop->totals().running_cycles;
    audit->observe(emulator->plant(), teleop->controller().energy(), ran);
    const std::int64_t next = scheduled + period;
    overrun = 0;
    if (clock.now >= next) {
      const std::int64_t skipped = (clock.now - next) / period;
      overrun = static_cast<std::uint16_t>(skipped);
      scheduled = next + skipped * period;
    } else {
      clock.now = next;
      scheduled = next;
    }
    torque_steps.add(teleop->commanded_master(), teleop->commanded_slave());
  }
  // Steps until `done` or `max_cycles`; returns the cycles taken.
  int run_until(const std::function<bool()>& done, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i) {
      if (done()) return i;
      step();
    }
    return max_cycles;
  }
  void start() {
    const int cycles = run_until([&] { return teleop->state() == RunState::running; }, 5000);
    ASSERT_EQ(teleop->state(), RunState::running) << "after " << cycles << " cycles: " << teleop->stop_message();
    EXPECT_EQ(audit->stored_at_start_J(), teleop->controller().energy().initial);  // what the audit counts as stored
  }
  // Largest |torque| the emulated drives apply now, in SI.
  double applied_torque() const {
    return std::max(emulator->master_torque().cwiseAbs().maxCoeff(), emulator->slave_torque().cwiseAbs().maxCoeff());
  }

  static bool stopped(RunState s) {
    return s == RunState::safe_stop || s == RunState::stopping || s == RunState::stopped;
  }
  // The flight recorder ends at the last stop, by its cause (flight_recorder_checks.hpp), in
  // memory and in last-stop.csv.
  void expect_recorder_ends_at_the_stop(StopCause cause, const std::string& what) const {
    testing::expect_recorder_ends_at_the_stop(recorder, stop_cycle, teleop->totals().cycles, cause, what);
    testing::expect_last_stop_file_ends_at_the_stop(recorder, stop_cycle, cause, what);
  }

  config::TeleopdConfig config;
  VirtualClock clock;
  FlightRecorder recorder{2000};  // the default's size
  std::uint64_t stop_cycle = 0;   // the cycle the state last changed to a stop in
  std::vector<std::unique_ptr<drivers::MemoryBus>> buses;
  std::vector<BusPort> ports;
  std::vector<drivers::CanBus*> device_endpoints;
  std::unique_ptr<sim::DeviceEmulator> emulator;
  std::unique_ptr<EmulatorPeer> peer;
  std::unique_ptr<Teleoperation> teleop;
  std::int64_t period = 0;
  std::int64_t scheduled = 0;  // when the next cycle is due
  std::uint16_t overrun = 0;   // periods skipped before it
  TorqueSteps torque_steps;
  std::uint64_t running_cycles_seen = 0;
  std::unique_ptr<sim::EnergyAudit> audit;  // the plant's truth: energy created, reclaim excess
  double encoder_count = 0.0;  // one count of the drives' 0x6064, m
  // Every rig checks the reclaim against the plant: never more than the friction really
  // dissipated, beyond the estimator's tolerance (passivity.estimator.tolerance, 0.5 mJ: its
  // promise, with probability 0.999 per hour). A positive control that trips it on purpose clears
  // this and checks the audit itself.
  bool check_reclaim_audit = true;
  ~Rig() {
    if (check_reclaim_audit && std::isfinite(audit->max_reclaim_excess_J())) {
      EXPECT_LE(audit->max_reclaim_excess_J(), reclaim_bound())
          << "reclaimed beyond the friction the plant dissipated (ReclaimAudit)";
    }
  }
  [[nodiscard]] double reclaim_bound() const { return config.controller.estimator.tolerance; }
  [[nodiscard]] bool noise_free() const { return config.plant.encoder.noise_sigma == 0.0; }

  // The actuators' work as the tank booked it, and as the plant received it (its exact books).
  [[nodiscard]] double booked_actuator_work() const {
    const auto& e = teleop->controller().energy();
    return e.injected_master - e.damper_extracted + e.injected_slave;
  }
  [[nodiscard]] double plant_actuator_work() const {
    const auto& p = emulator->plant().energy();
    return p.master_actuator + p.slave_actuator;
  }
  [[nodiscard]] double books_noise_bound() const { return torque_steps.bound(config.plant.encoder); }
  // How far the books may be from the plant's actuator work. Encoder noise: books_noise_bound().
  // Without noise the error is the encoder's quantization, deterministic; in motion a sample
  // crosses ~2.6 steps of 9.58e-5 m (§V at 0.25 m/s), so it is taken as white with the uniform
  // error's sigma, step/sqrt(12), the same 5 sigma bound (3.4 mJ over 10 s of §V; its worst
  // case, step·sum |d tau|, is 0.1 J, useless). A model, not a proof: near reversals the error is
  // correlated from sample to sample (over 8 seeds §V differs by at most 1.7 mJ against bounds of
  // 3.0 to 4.7 mJ, of either sign; the two-sided pair's slave over 20 s by 3.0 mJ against 1.45). Without quantization either, what is left is
  // the drives' 0x6064 count (1e-7 m), bounded by its worst case, and the one-period pairing of
  // torque and displacement, which is exact: a few µJ.
  [[nodiscard]] double books_bound() const {
    if (!noise_free() || config.plant.encoder.quantization_step > 0.0) return books_noise_bound();
    sim::EncoderModel count;
    count.quantization_step = encoder_count;
    count.noise_sigma = 0.0;
    return torque_steps.quantization_bound(count);
  }
};

// The plant's truth, with no noise in the books: a noise-free run may create at most this (J).
// The tank's initial energy is stored energy (passivity holds with respect to it), so this is
// over what was stored at the start: the plant's books are exact to the integrator, and what is
// left is what the books can miss without noise (books_bound(): ~1 mJ of quantization).
constexpr double kNoiseFreeCreatedBound = 1e-3;

// Passivity against the plant's truth (sim::EnergyAudit): at no time did the devices put out
// at their ports (user, environment) more than was stored at the start, up to the books' noise
// bound with encoder noise, kNoiseFreeCreatedBound without.
double created_bound(const Rig& rig) {
  return rig.noise_free() ? kNoiseFreeCreatedBound : rig.books_noise_bound();
}
void expect_no_energy_created(const Rig& rig, const std::string& what) {
  const double created = rig.audit->max_energy_created_J();
  EXPECT_LE(created, created_bound(rig))
      << what << ": energy created (plant truth) " << created << " J, bound " << created_bound(rig) << " J; "
      << "the actuators did " << rig.plant_actuator_work() << " J of work on the plant, friction dissipated "
      << rig.peer->friction_dissipated() << " J";
}

// The §V figures through CANopen agree with teleop-sim's (no CAN) within the stated tolerance.
// Differences that remain by design: the CAN path quantizes torques to 1 per mille of the rated
// torque (10 mN here) and starts after the drives' start-up sequence.
//
// The RMS force error is compared as the mean over kSeeds encoder-noise realizations, each side's
// own: one realization's figure spreads more than the tolerance (offline, seeds 1-8: 0.101 to
// 0.133 N; through CAN 0.093 to 0.130 N), and which one a run gets depends on when operation
// begins, since the emulated encoders draw their noise at every SYNC from power-on. Writing the PDO
// mapping (15 SDO transfers more, operation 15 ms later) took seed 1 from 0.1017 to 0.1138 N
// against the offline 0.1014, as 16 harmless extra `sdo:` transfers without the mapping did
// (0.1145); noise-free, the mapping moves it by 0.5 % (0.1397, 0.1404 N): not the physics.
constexpr std::uint64_t kSeeds = 8;

struct Section5Run {
  double rms_force_error_N = 0.0;  // after the first second
  double dissipated_J = 0.0, reclaimed_J = 0.0, reclaim_excess_J = 0.0, tank_min_J = 0.0, plant_time_s = 0.0;
  double damper_J = 0.0;
  std::uint64_t missed_feedback = 0;
  RunState state = RunState::starting;
  std::string stop_message;
};

Section5Run section5_over_can(std::uint64_t seed, const config::TeleopdConfig& config = paper_config()) {
  Rig rig(config, seed);
  rig.start();
  const double t0 = rig.emulator->plant().time();
  const long cycles = std::lround(20.0 / rig.config.controller.period_s);
  // The force error after the first second: the start differs by design (above), and its
  // transient (the user already moving at full speed while the estimates start from rest) is most
  // of a 20 s run's RMS.
  const long settle = std::lround(1.0 / rig.config.controller.period_s);
  double settle_sq = 0.0;
  std::uint64_t settle_cycles = 0;
  for (long k = 0; k < cycles; ++k) {
    rig.step();
    if (k + 1 == settle) {
      settle_sq = rig.teleop->totals().force_error_sq;
      settle_cycles = rig.teleop->totals().running_cycles;
    }
  }
  Section5Run r;
  r.rms_force_error_N = std::sqrt((rig.teleop->totals().force_error_sq - settle_sq) /
                                  static_cast<double>(rig.teleop->totals().running_cycles - settle_cycles));
  const auto& e = rig.teleop->controller().energy();
  r.dissipated_J = rig.peer->friction_dissipated();
  r.reclaimed_J = e.reclaimed;
  r.reclaim_excess_J = rig.audit->max_reclaim_excess_J();
  r.tank_min_J = e.tank_min;
  r.damper_J = e.damper_extracted;
  r.plant_time_s = rig.emulator->plant().time() - t0;
  r.missed_feedback = rig.teleop->totals().missed_feedback;
  r.state = rig.teleop->state();
  r.stop_message = rig.teleop->stop_message();
  return r;
}

TEST(DaemonOverMemoryBus, Section5MatchesTheOfflineSimulation) {
  const auto config = paper_config();
  double rms_sum = 0.0, offline_rms_sum = 0.0;
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    const Section5Run run = section5_over_can(seed);
    ASSERT_EQ(run.state, RunState::running) << "seed " << seed << ": " << run.stop_message;
    EXPECT_EQ(run.missed_feedback, 0u) << "seed " << seed;
    double offline_sq = 0.0;
    long offline_n = 0;
    const auto offline = sim::run_closed_loop(config.controller, config.plant, 20.0, seed,
                                              [&](const sim::ClosedLoopSample& s) {
                                                if (s.time_s < 1.0) return;
                                                const double error = s.master_torque - s.environment_force;
                                                offline_sq += error * error;
                                                ++offline_n;
                                              });
    const double offline_rms = std::sqrt(offline_sq / static_cast<double>(offline_n));
    rms_sum += run.rms_force_error_N;
    offline_rms_sum += offline_rms;
    std::printf("seed %llu: RMS force error after 1 s %.4f N (offline %.4f N); dissipated %.4f J (offline %.4f J), "
                "reclaimed %.4f J (offline %.4f J)\n",
                static_cast<unsigned long long>(seed), run.rms_force_error_N, offline_rms, run.dissipated_J,
                offline.friction_dissipated_J, run.reclaimed_J, offline.reclaimed_J);
    // Stated tolerance: 5 % on energies, 10 % on the RMS force error (below); the same hard limits as sec5.
    EXPECT_NEAR(run.dissipated_J, offline.friction_dissipated_J, 0.05 * offline.friction_dissipated_J) << "seed " << seed;
    EXPECT_NEAR(run.reclaimed_J, offline.reclaimed_J, 0.05 * offline.reclaimed_J) << "seed " << seed;
    EXPECT_GE(run.reclaimed_J / run.dissipated_J, 0.9) << "seed " << seed;
    EXPECT_LE(run.reclaim_excess_J, 1e-3) << "seed " << seed;
    EXPECT_GE(run.tank_min_J, 0.0) << "seed " << seed;
    EXPECT_GT(run.plant_time_s, 19.99) << "seed " << seed;
    if (seed == 1) {
      RecordProperty("dissipated_J", std::to_string(run.dissipated_J));
      RecordProperty("reclaimed_J", std::to_string(run.reclaimed_J));
    }
  }
  const double rms = rms_sum / kSeeds, offline_rms = offline_rms_sum / kSeeds;
  RecordProperty("rms_force_error_after_1s_N", std::to_string(rms));
  std::printf("mean over %llu seeds: RMS force error after 1 s %.4f N, offline %.4f N\n",
              static_cast<unsigned long long>(kSeeds), rms, offline_rms);
  EXPECT_NEAR(rms, offline_rms, 0.10 * offline_rms);
}

// The embedded default on the timed bus (wire time at 1 Mbit/s, devices answering 150 +- 50 us,
// the host adapter's 20/30 us; it writes the PDO mapping, so no TPDO2) against the embedded default
// before the bus had time (no wire time, devices answering at once, the drives' own mapping), as
// means over kSeeds encoder-noise realizations: which realization a run meets depends on when
// operation begins (above), and the timed default begins 15 ms later. Within 5 % each: the drives
// sample at the SYNC, so feedback in time leaves the physics as it was.
TEST(DaemonOverMemoryBus, TheTimedBusKeepsTheEmbeddedDefaultsFigures) {
  const auto timed = paper_config();
  ASSERT_GT(timed.buses[0].bitrate, 0U);
  auto instant = timed;
  for (auto& b : instant.buses) b.bitrate = 0;  // MemoryBus: no wire time
  instant.sim_bus = {};
  instant.sim_drives.clear();
  instant.sim_force_sensor_response.reset();
  instant.canopen.write_pdo_mapping = false;
  Section5Run now_sum, before_sum;
  const auto add = [](Section5Run& sum, const Section5Run& r) {
    sum.reclaimed_J += r.reclaimed_J;
    sum.damper_J += r.damper_J;
    sum.tank_min_J += r.tank_min_J;
    sum.rms_force_error_N += r.rms_force_error_N;
    sum.dissipated_J += r.dissipated_J;
  };
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    const Section5Run now = section5_over_can(seed, timed), before = section5_over_can(seed, instant);
    ASSERT_EQ(now.state, RunState::running) << "seed " << seed << ": " << now.stop_message;
    ASSERT_EQ(before.state, RunState::running) << "seed " << seed << ": " << before.stop_message;
    EXPECT_EQ(now.missed_feedback, 0U) << "seed " << seed;
    add(now_sum, now);
    add(before_sum, before);
  }
  const auto expect_within_5_percent = [](const char* what, double now, double before) {
    std::printf("mean over %llu seeds, %-22s timed bus %.6f, instant bus %.6f (%+.2f %%)\n",
                static_cast<unsigned long long>(kSeeds), what, now / kSeeds, before / kSeeds,
                100.0 * (now - before) / before);
    EXPECT_NEAR(now, before, 0.05 * before) << what;
  };
  expect_within_5_percent("reclaimed (J):", now_sum.reclaimed_J, before_sum.reclaimed_J);
  expect_within_5_percent("damper (J):", now_sum.damper_J, before_sum.damper_J);
  expect_within_5_percent("tank min (J):", now_sum.tank_min_J, before_sum.tank_min_J);
  expect_within_5_percent("force error rms (N):", now_sum.rms_force_error_N, before_sum.rms_force_error_N);
  expect_within_5_percent("dissipated (J):", now_sum.dissipated_J, before_sum.dissipated_J);
}

// The books against the plant's truth: the actuator work the tank booked is the work the plant
// received, within books_bound(); over §V, over a run whose stiffness saturates the slave's drive
// (booking the request instead of the clamped torque fails this by joules), and at Sec5Gains'
// stiffest gain (10 000 N/m, where books and plant are most likely to part). Each with the
// encoder's noise, without it (the quantization alone: to the millijoule), and exact (no
// quantization either: to the microjoule). No energy created, by the plant's truth.
enum class Encoder { noisy, quantized, exact };
struct BooksCase {
  const char* name;
  double stiffness;
  double torque_limit_per_mille;
  Encoder encoder = Encoder::noisy;
};

config::TeleopdConfig books_config(const BooksCase& c) {
  auto config = paper_config();
  config.controller.gains.slave_stiffness[0] = c.stiffness;
  for (auto* side : {&config.devices.master, &config.devices.slave}) {
    (*side)[0].units.torque_limit_per_mille = c.torque_limit_per_mille;
  }
  config.controller.actuators.master[0].torque_limit = 0.01 * c.torque_limit_per_mille;  // 10 N rated
  config.controller.actuators.slave[0].torque_limit = 0.01 * c.torque_limit_per_mille;
  config.safety.max_position_error = 0.0;
  if (c.encoder != Encoder::noisy) config.plant.encoder.noise_sigma = 0.0;  // the same plant otherwise
  if (c.encoder == Encoder::exact) config.plant.encoder.quantization_step = 0.0;
  return config;
}

class BooksAgainstThePlant : public ::testing::TestWithParam<BooksCase> {};

TEST_P(BooksAgainstThePlant, BookedActuatorWorkIsWhatThePlantReceived) {
  const BooksCase& c = GetParam();
  Rig rig(books_config(c));
  rig.start();
  for (int k = 0; k < 10000; ++k) rig.step();
  const double booked = rig.booked_actuator_work();
  const double plant = rig.plant_actuator_work();
  RecordProperty("booked_J", std::to_string(booked));
  RecordProperty("plant_J", std::to_string(plant));
  RecordProperty("books_bound_J", std::to_string(rig.books_bound()));
  RecordProperty("energy_created_J", std::to_string(rig.audit->max_energy_created_J()));
  RecordProperty("saturated", std::to_string(rig.teleop->totals().saturated_torques));
  std::printf("%s: booked %.6f J, plant %.6f J, difference %.3g J (bound %.3g J); energy created %.3g J (bound "
              "%.3g J), reclaim excess %.3g J\n",
              c.name, booked, plant, booked - plant, rig.books_bound(), rig.audit->max_energy_created_J(),
              created_bound(rig), rig.audit->max_reclaim_excess_J());
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  EXPECT_NEAR(booked, plant, rig.books_bound())
      << c.name << ": " << rig.teleop->totals().saturated_torques << " saturated torques";
  if (c.torque_limit_per_mille < 1000) {
    EXPECT_GT(rig.teleop->totals().saturated_torques, 100u);
  }
  EXPECT_GE(rig.teleop->controller().energy().tank_min, 0.0) << rig.teleop->stop_message();
  expect_no_energy_created(rig, c.name);
}

INSTANTIATE_TEST_SUITE_P(
    Daemon, BooksAgainstThePlant,
    ::testing::Values(BooksCase{"section5", 100.0, 3000}, BooksCase{"saturating", 1000.0, 30},
                      BooksCase{"stiff", 10000.0, 3000},
                      BooksCase{"section5_noise_free", 100.0, 3000, Encoder::quantized},
                      BooksCase{"saturating_noise_free", 1000.0, 30, Encoder::quantized},
                      BooksCase{"stiff_noise_free", 10000.0, 3000, Encoder::quantized},
                      BooksCase{"section5_exact_encoder", 100.0, 3000, Encoder::exact},
                      BooksCase{"stiff_exact_encoder", 10000.0, 3000, Encoder::exact}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// Positive control of the books' check: the controller not told the drives' torque limit books
// the clamped torque's request, not what acted; noise-free, the check that passes above (8 µJ
// against its 0.47 mJ bound) reports twice its bound.
TEST(DaemonOverMemoryBus, BooksOfTheRequestNotWhatActedFailTheBooksCheck) {
  auto config = books_config({"saturating_noise_free", 1000.0, 30, Encoder::quantized});
  config.controller.actuators.master[0].torque_limit = std::numeric_limits<double>::infinity();
  config.controller.actuators.slave[0].torque_limit = std::numeric_limits<double>::infinity();
  Rig rig(config);
  rig.check_reclaim_audit = false;  // not this control's subject
  rig.start();
  for (int k = 0; k < 10000; ++k) rig.step();
  const double difference = rig.booked_actuator_work() - rig.plant_actuator_work();
  std::printf("books of the request: booked - plant %.3g J (bound %.3g J)\n", difference, rig.books_bound());
  EXPECT_GT(std::abs(difference), rig.books_bound());  // measured: 10.3 mJ against 4.8 mJ
}

// Positive control of the exact-encoder check (the one-period pairing): a controller that books
// each displacement with the torque it computed at its start (actuation_delay_periods: 0) while
// the drives apply it one period later pairs every displacement with the wrong torque.
TEST(DaemonOverMemoryBus, BooksPairedWithTheWrongTorqueFailTheExactCheck) {
  auto config = books_config({"section5_exact_encoder", 100.0, 3000, Encoder::exact});
  config.controller.actuation_delay_periods = 0;
  Rig rig(config);
  rig.check_reclaim_audit = false;
  rig.start();
  for (int k = 0; k < 10000; ++k) rig.step();
  const double difference = rig.booked_actuator_work() - rig.plant_actuator_work();
  std::printf("books paired with the wrong torque: booked - plant %.3g J (bound %.3g J)\n", difference,
              rig.books_bound());
  EXPECT_GT(std::abs(difference), rig.books_bound());
}

// A stiff undamped wall (200 N/m, no damping; the user at 3 rad/s, as the delay experiment's
// stiff wall) through teleopd's cycle: the slave bounces off it every stroke, where the PD's
// sampled, one-period-late stiffness is active and the damper and limiter have to hold the loop
// passive. The plant's energy created stays within created_bound(): 1 mJ without encoder noise,
// the books' noise bound with it; at the Sec5Gains' stiffest gain too (10 000 N/m, the limiter
// binding). Positive controls, the same runs with a mechanism off, must trip the same checks:
//  - the limiter off at 10 000 N/m: the tank goes below zero, the plant creates tens of mJ
//    (the safety's tank check stops the run, after the fact);
//  - the slave's friction configured 3 times the plant's and the energy balance guard off: the
//    reclaim over-credits (audit excess in joules) and, with the damper idle on a full tank, the
//    loop spends it at the ports.
struct WallCase {
  const char* name;
  double stiffness;
  bool noise = false;
  std::function<void(config::TeleopdConfig&)> switch_off{};  // set: a positive control
};
class StiffUndampedWall : public ::testing::TestWithParam<WallCase> {};

TEST_P(StiffUndampedWall, ThePlantCreatesNoEnergy) {
  const WallCase& c = GetParam();
  auto config = paper_config();
  config.plant.wall.stiffness = 200.0;
  config.plant.wall.damping = 0.0;
  config.plant.user.omega = 3.0;
  if (!c.noise) config.plant.encoder.noise_sigma = 0.0;
  config.controller.gains.slave_stiffness[0] = c.stiffness;
  config.safety.max_position_error = 0.0;
  config.safety.max_velocity = 5.0;
  if (c.switch_off) c.switch_off(config);
  Rig rig(config);
  rig.check_reclaim_audit = !c.switch_off;  // a control checks the audit itself, below
  rig.start();
  for (int k = 0; k < 5000 && rig.teleop->state() == RunState::running; ++k) rig.step();
  const double created = rig.audit->max_energy_created_J();
  const double excess = rig.audit->max_reclaim_excess_J();
  RecordProperty("energy_created_J", std::to_string(created));
  RecordProperty("reclaim_excess_J", std::to_string(excess));
  std::printf("%s: energy created %.3g J (bound %.3g J), reclaim excess %.3g J (bound %.3g J), tank min %.3g J, %s\n",
              c.name, created, created_bound(rig), excess, rig.reclaim_bound(),
              rig.teleop->controller().energy().tank_min, rig.teleop->stop_message().c_str());
  if (!c.switch_off) {
    EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
    EXPECT_GT(rig.plant_actuator_work(), 0.5);  // it did push against the wall
    EXPECT_GE(rig.teleop->controller().energy().tank_min, 0.0);
    expect_no_energy_created(rig, c.name);
  } else {
    EXPECT_GT(created, created_bound(rig)) << c.name << ": the check did not trip";
  }
}

INSTANTIATE_TEST_SUITE_P(
    Daemon, StiffUndampedWall,
    ::testing::Values(WallCase{"section5_gains", 100.0}, WallCase{"section5_gains_noisy", 100.0, true},
                      WallCase{"stiff_gains", 10000.0},
                      WallCase{"stiff_gains_no_limiter", 10000.0, false,
                               [](config::TeleopdConfig& c) { c.controller.tank.limit_torques = false; }},
                      WallCase{"friction_overestimated", 100.0, false,
                               [](config::TeleopdConfig& c) {
                                 c.controller.slave_friction[0].coulomb *= 3.0;
                                 c.controller.slave_friction[0].viscous *= 3.0;
                                 c.controller.slave_balance[0].mass = 0.0;  // the guard against a wrong model
                               }}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// Walls at the joint limits (docs/design.md "Walls at the joint limits"). The master, a position
// source at the paper's amplitude and speed (0.25 m, 0.25 m/s), goes 0.1 m past the slave's upper
// limit (0.15 m); the plant has an end stop at 0.2 m. The wall (2000 N/m, 20 N·s/m, from 0.13 m)
// holds the slave within the stated overtravel (control::wall_overtravel_bound: the full 30 N
// torque and the slave's 0.1 kg entering at 0.25 m/s) and the plant gains no energy, its end
// stop's spring counted. Positive control: the same run without the wall reaches the end stop.
// A weak wall lets the push carry the slave past limit + overtravel: a safe stop that names the
// slave's axis and its position.
config::TeleopdConfig walls_config(double stiffness, double damping) {
  auto config = paper_config();
  auto& wall = config.controller.slave_walls[0];
  wall = {.enabled = true, .min = -0.4, .max = 0.15, .margin = 0.02, .stiffness = stiffness, .damping = damping,
          .overtravel = 0.04};
  config.devices.slave[0].limits = wall;
  config.plant.slave.end_stops = true;
  config.plant.slave.end_stop_min = -0.45;
  config.plant.slave.end_stop_max = 0.2;
  config.plant.slave.end_stop_stiffness = 20'000.0;
  return config;
}

struct WallRun {
  double max_slave_position = -std::numeric_limits<double>::infinity();  // the plant's
  double tank_min = 0.0;
};

WallRun push_past_the_limit(Rig& rig, double seconds) {
  rig.start();
  WallRun r;
  const long cycles = std::lround(seconds / rig.config.controller.period_s);
  for (long k = 0; k < cycles && rig.teleop->state() == RunState::running; ++k) {
    rig.step();
    r.max_slave_position = std::max(r.max_slave_position, rig.emulator->plant().slave_position()[0]);
  }
  r.tank_min = rig.teleop->controller().energy().tank_min;
  return r;
}

TEST(JointWalls, TheSlaveStopsWithinTheStatedOvertravelAndThePlantGainsNoEnergy) {
  auto config = walls_config(2000.0, 20.0);
  config.plant.encoder.noise_sigma = 0.0;  // the energy check at its noise-free bound, 1 mJ
  const control::JointWall& wall = config.controller.slave_walls[0];
  const double push = config.controller.actuators.slave[0].torque_limit;  // 30 N
  const double speed = config.plant.user.amplitude * config.plant.user.omega;
  const double bound = control::wall_overtravel_bound(wall, push, config.plant.slave.mass, speed);
  ASSERT_LT(bound, wall.overtravel);  // the stated bound is inside the hard limit
  Rig rig(config);
  const WallRun run = push_past_the_limit(rig, 10.0);  // two strokes into the wall
  ASSERT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  const double overtravel = run.max_slave_position - wall.max;
  std::printf("wall: overtravel %.4f m (bound %.4f m), energy created %.3g J (bound %.3g J), tank min %.3g J\n",
              overtravel, bound, rig.audit->max_energy_created_J(), created_bound(rig), run.tank_min);
  EXPECT_GT(run.max_slave_position, wall.max - wall.margin) << "the slave never reached the wall";
  EXPECT_LE(overtravel, bound);
  // The same bound with the push the PD can make here instead of the torque limit: k_ps times the
  // master's reach past the wall's start, plus k_ds times the master's speed (a tighter figure).
  const auto& gains = config.controller.gains;
  const double reach = config.plant.user.amplitude - (wall.max - wall.margin);
  const double pd_push = gains.slave_stiffness[0] * reach + gains.slave_damping[0] * speed;
  const double depth = run.max_slave_position - (wall.max - wall.margin);
  const double k = wall.stiffness;
  const double depth_bound = (pd_push + std::sqrt(pd_push * pd_push + k * config.plant.slave.mass * speed * speed)) / k;
  std::printf("wall: depth %.4f m into the wall, bound with the PD's %.1f N push %.4f m\n", depth, pd_push, depth_bound);
  EXPECT_LE(depth, depth_bound);
  EXPECT_GE(run.tank_min, 0.0);
  expect_no_energy_created(rig, "into the wall");

  // Positive control: no wall (and no hard limit), the slave follows the master to the end stop.
  auto open = config;
  open.controller.slave_walls[0].enabled = false;
  open.devices.slave[0].limits.enabled = false;
  Rig control_rig(open);
  const WallRun without = push_past_the_limit(control_rig, 10.0);
  ASSERT_EQ(control_rig.teleop->state(), RunState::running) << control_rig.teleop->stop_message();
  EXPECT_GT(without.max_slave_position - wall.max, 2.0 * bound) << "without the wall the check does not trip";
  EXPECT_GT(without.max_slave_position, config.plant.slave.end_stop_max) << "it did not reach the end stop";
  expect_no_energy_created(control_rig, "into the plant's end stop");
}

TEST(JointWalls, PastTheHardLimitASafeStopNamesTheJointAndItsPosition) {
  // 20 N/m from 0.13 m against the PD's 100 N/m from the master at 0.25 m: the slave would settle
  // near 0.23 m, past max + overtravel = 0.19 m.
  Rig rig(walls_config(20.0, 0.0));
  const WallRun run = push_past_the_limit(rig, 5.0);
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::joint_limit) << rig.teleop->stop_message();
  const std::string message = rig.teleop->stop_message();
  EXPECT_NE(message.find("slave axis 0"), std::string::npos) << message;
  EXPECT_NE(message.find("past the hard limit 0.19"), std::string::npos) << message;
  EXPECT_LE(run.max_slave_position, 0.19 + 0.01) << "stopped late";
  rig.expect_recorder_ends_at_the_stop(StopCause::joint_limit, "joint_limit");
  expect_no_energy_created(rig, "past the hard limit");
}

// The reclaim audit's positive control: with the friction over-estimated and the energy balance
// guard off, every rig's reclaim check (Rig::~Rig) trips: excess far above the 0.5 mJ tolerance.
TEST(DaemonOverMemoryBus, AnOverestimatedFrictionTripsTheReclaimAudit) {
  auto config = paper_config();
  config.controller.slave_friction[0].coulomb *= 1.5;
  config.controller.slave_friction[0].viscous *= 1.5;
  config.controller.slave_balance[0].mass = 0.0;
  Rig rig(config);
  rig.check_reclaim_audit = false;
  rig.start();
  for (int k = 0; k < 3000; ++k) rig.step();
  std::printf("friction 1.5 x the plant's: reclaim excess %.3g J (bound %.3g J)\n", rig.audit->max_reclaim_excess_J(),
              rig.reclaim_bound());
  EXPECT_GT(rig.audit->max_reclaim_excess_J(), 10.0 * rig.reclaim_bound());
}

TEST(DaemonOverMemoryBus, TheCycleMakesNoHeapAllocation) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 100; ++k) rig.step();  // warm up
  testing::AllocationScope scope;
  for (int k = 0; k < 3000; ++k) rig.step();
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(rig.teleop->state(), RunState::running);
}

// The recorder in the cycle: nothing allocated in running cycles (above, with the rig's recorder
// attached), nor in the cycle that stops and freezes it, nor in those after.
TEST(DaemonOverMemoryBus, TheCycleAllocatesNothingForTheRecorderThroughAStop) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 2500; ++k) rig.step();  // the ring wrapped
  testing::AllocationScope scope;
  rig.teleop->request_safe_stop(StopCause::operator_stop);
  for (int k = 0; k < 5; ++k) rig.step();
  EXPECT_EQ(scope.count(), 0u);
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  rig.expect_recorder_ends_at_the_stop(StopCause::operator_stop, "operator_stop_after_wrap");
}

// What the recorder keeps against what the emulated drives did: each cycle's torque actual is the
// torque the drives applied then (the plant's truth), which is the torque the cycle before
// commanded (one period of actuation delay), and each joint's booked work sums to the books.
// Positive control: paired with the same cycle's command instead, the torques differ.
TEST(DaemonOverMemoryBus, TheFlightRecordersTorquesAreWhatTheDrivesApplied) {
  Rig rig(paper_config_with_tpdo2());
  rig.start();
  std::vector<std::pair<std::uint64_t, double>> applied;  // cycle, the emulated slave's torque after it
  for (int k = 0; k < 2100; ++k) {  // more than the recorder keeps
    rig.step();
    applied.emplace_back(rig.teleop->totals().cycles, rig.emulator->slave_torque()[0]);
  }
  rig.teleop->request_safe_stop(StopCause::operator_stop);
  rig.step();
  rig.step();
  const auto rows = rig.recorder.rows();
  ASSERT_EQ(rows.size(), 2000u);
  const double quantum =  // one per mille, SI
      drivers::cia402::UnitConverter(teleoperation_params(rig.config).slave[0].units).torque(std::int16_t{1});
  int compared = 0, moving = 0, same_cycle_differs = 0;
  for (std::size_t i = 1; i + 1 < rows.size(); ++i) {
    const FlightRow& r = rows[i];
    const auto truth = std::find_if(applied.begin(), applied.end(), [&](const auto& a) { return a.first == r.cycle; });
    if (truth == applied.end()) continue;
    ++compared;
    EXPECT_NEAR(r.slave_torque_actual[0], truth->second, 1e-12) << "cycle " << r.cycle;
    EXPECT_NEAR(r.slave_torque_actual[0], rows[i - 1].slave_torque[0], 1e-12) << "cycle " << r.cycle;
    if (std::abs(r.slave_torque[0]) > 10 * quantum) ++moving;
    if (std::abs(r.slave_torque_actual[0] - r.slave_torque[0]) > quantum) ++same_cycle_differs;
    EXPECT_NEAR(r.master_booked[0], r.injected_master - r.damper_extracted, 1e-12);
    EXPECT_NEAR(r.slave_booked[0], r.injected_slave, 1e-12);
    EXPECT_EQ(r.held_cycles[0] + r.held_cycles[1], 0u) << "the MemoryBus delivers every sample in time";
  }
  EXPECT_EQ(compared, 1998);
  EXPECT_GT(moving, 500) << "the slave was commanded in most of these cycles";
  EXPECT_GT(same_cycle_differs, 100) << "positive control: the wrong pairing must be told apart";
}

// paper-sim.yaml itself disables the TPDO2s (no axis reads its drive's velocity): no torque actual
// comes, and the recorder says so (NaN, an empty cell) instead of a torque of 0.
TEST(DaemonOverMemoryBus, WithoutTpdo2TheRecorderHasNoTorqueActual) {
  Rig rig(paper_config());
  ASSERT_FALSE(config::sends_tpdo2(rig.config.devices.slave[0], rig.config.canopen));
  rig.start();
  int applied = 0;  // cycles after which the emulated slave drive applied a torque
  for (int k = 0; k < 1000; ++k) {
    rig.step();
    applied += rig.emulator->slave_torque()[0] != 0.0 ? 1 : 0;
  }
  EXPECT_GT(applied, 500) << "the drives applied torques: there was a torque actual to report";
  rig.teleop->request_safe_stop(StopCause::operator_stop);
  rig.step();
  const auto rows = rig.recorder.rows();  // frozen at the stop
  ASSERT_GT(rows.size(), 1000u);
  for (std::size_t i = rows.size() - 1000; i < rows.size(); ++i) {
    EXPECT_TRUE(std::isnan(rows[i].slave_torque_actual[0])) << "cycle " << rows[i].cycle;
    EXPECT_TRUE(std::isnan(rows[i].master_torque_actual[0])) << "cycle " << rows[i].cycle;
  }
}

// Each safety trigger: safe stop with the right cause, torques at the drives zero within 2 cycles
// of it, and no energy created (tank >= 0: out <= in + initial).
struct Trigger {
  const char* name;
  StopCause expected;
  std::function<void(config::TeleopdConfig&)> configure;  // before the rig is built
  std::function<void(Rig&)> inject;                        // once running
  bool warm_up = true;  // run 1.5 s first; false for limits that trip by themselves early on
  // The fault takes the bus itself away, so no zero-torque RPDO can reach the drives: they stop
  // by their own SYNC watchdog (canopen.sync_timeout_ms) instead.
  bool bus_dead = false;
};

class SafetyTrigger : public ::testing::TestWithParam<Trigger> {};

// An EMCY as a drive would send it, with no fault in its statusword (e.g. a temperature warning).
void send_emcy(Rig& rig, drivers::canopen::NodeId node, std::uint16_t code) {
  drivers::MemoryEndpointOptions options;
  options.name = "emcy-" + std::to_string(code);
  auto& endpoint = rig.buses[0]->add_endpoint(options);
  (void)endpoint.send(drivers::canopen::encode_emcy({node, code, 0x01, {}}, rig.config.canopen.cob_ids));
}

TEST_P(SafetyTrigger, StopsWithin2CyclesAndCreatesNoEnergy) {
  const Trigger& t = GetParam();
  auto config = paper_config();
  if (t.configure) t.configure(config);
  Rig rig(config);
  rig.start();
  if (t.warm_up) {
    for (int k = 0; k < 1500; ++k) rig.step();  // moving: torques are not zero
    ASSERT_GT(rig.applied_torque(), 0.0);
  }
  t.inject(rig);
  const int to_stop = rig.run_until([&] { return rig.teleop->state() == RunState::safe_stop; }, 2000);
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop) << t.name << " did not stop";
  EXPECT_EQ(rig.teleop->stop_cause(), t.expected) << rig.teleop->stop_message();
  RecordProperty("cycles_to_detect", to_stop);
  // The cycle that saw the cause commanded zero; nothing else is commanded after.
  EXPECT_EQ(rig.teleop->commanded_master().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(rig.teleop->commanded_slave().cwiseAbs().maxCoeff(), 0.0);
  const int allowed = t.bus_dead ? rig.config.canopen.sync_timeout_ms + 2 : 2;
  const int to_zero = rig.run_until([&] { return rig.applied_torque() == 0.0; }, 1000);
  EXPECT_LE(to_zero, allowed) << t.name << ": torque still applied " << to_zero << " cycles after the stop";
  RecordProperty("cycles_to_zero_torque", to_zero);
  for (int k = 0; k < 200; ++k) rig.step();
  EXPECT_EQ(rig.applied_torque(), 0.0);
  const auto& e = rig.teleop->controller().energy();
  EXPECT_GE(e.tank_min, 0.0);
  expect_no_energy_created(rig, t.name);
  EXPECT_FALSE(rig.teleop->stop_message().empty());
  rig.expect_recorder_ends_at_the_stop(t.expected, t.name);
}

INSTANTIATE_TEST_SUITE_P(
    Daemon, SafetyTrigger,
    ::testing::Values(
        Trigger{"feedback_silence", StopCause::feedback_lost, nullptr,
                [](Rig& r) { r.buses[0]->silence_until_cleared(); }, true, true},
        Trigger{"tpdos_stop", StopCause::feedback_lost, nullptr,
                [](Rig& r) { r.emulator->slave_drive(0).faults().tpdos = false; }},
        Trigger{"drive_fault_emcy", StopCause::drive_failed, nullptr,
                [](Rig& r) { r.emulator->slave_drive(0).inject_fault(0x2310, r.clock.now); }},
        Trigger{"heartbeat_lost", StopCause::drive_failed, nullptr,
                [](Rig& r) { r.emulator->master_drive(0).faults().heartbeat = false; }},
        Trigger{"bus_off", StopCause::bus_off, nullptr, [](Rig& r) { r.buses[0]->inject_bus_off(); }, true, true},
        Trigger{"tank_violation", StopCause::tank_violation,
                [](config::TeleopdConfig& c) { c.safety.min_tank_energy = 0.05; }, [](Rig&) {}, false},
        Trigger{"position_error", StopCause::position_error,
                [](config::TeleopdConfig& c) { c.safety.max_position_error = 0.02; }, [](Rig&) {}, false},
        Trigger{"velocity_limit", StopCause::velocity_limit,
                [](config::TeleopdConfig& c) { c.safety.max_velocity = 0.1; }, [](Rig&) {}, false},
        Trigger{"emcy_without_fault", StopCause::emergency, nullptr,
                [](Rig& r) { send_emcy(r, 2, 0x4210); }},
        Trigger{"operator_stop", StopCause::operator_stop, nullptr,
                [](Rig& r) { r.teleop->request_safe_stop(StopCause::operator_stop); }}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// A non-finite value end to end: the daemon's force-sensor scale is so large that the first
// contact force overflows to infinity. The cycle must stop on it, not feed it to the controller.
TEST(DaemonOverMemoryBus, NonFiniteForceStopsWithin2Cycles) {
  const auto devices = paper_config();
  auto daemon_config = devices;
  // At first contact the raw force jumps to a few mN: 2 x 1.5e308 overflows to infinity.
  daemon_config.devices.force_sensor->sensor.scale[0] = 1.5e308;
  Rig rig(daemon_config, 1, &devices);
  rig.start();
  rig.run_until([&] { return rig.teleop->state() == RunState::safe_stop; }, 10000);  // contact at ~4.5 s
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::non_finite) << rig.teleop->stop_message();
  const int to_zero = rig.run_until([&] { return rig.applied_torque() == 0.0; }, 100);
  EXPECT_LE(to_zero, 2);
  EXPECT_GE(rig.teleop->controller().energy().tank_min, 0.0);
  rig.expect_recorder_ends_at_the_stop(StopCause::non_finite, "non_finite");
  EXPECT_FALSE(rig.recorder.rows()[rig.recorder.rows().size() - 1].finite) << "the stop's row: the step not finite";
}

// The EMCY policy's exception: a class listed in safety.emcy_warnings is counted, not a stop; any
// other class still stops.
TEST(DaemonOverMemoryBus, EmcyOfAWarningClassIsCountedAndOthersStillStop) {
  auto config = paper_config();
  config.safety.emcy_warning_classes = {0x42};
  Rig rig(config);
  rig.start();
  for (int k = 0; k < 300; ++k) rig.step();
  send_emcy(rig, 2, 0x4210);
  for (int k = 0; k < 300; ++k) rig.step();
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  EXPECT_EQ(rig.teleop->totals().emcy_warnings, 1u);
  EXPECT_EQ(rig.teleop->last_emcy_warning(), (2U << 16U) | 0x4210U);
  send_emcy(rig, 1, 0x2310);
  rig.run_until([&] { return rig.teleop->state() == RunState::safe_stop; }, 10);
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::emergency);
  EXPECT_NE(rig.teleop->stop_message().find("0x2310"), std::string::npos) << rig.teleop->stop_message();
  EXPECT_NE(rig.teleop->stop_message().find("master axis 0"), std::string::npos) << rig.teleop->stop_message();
}

TEST(DaemonOverMemoryBus, ShutdownStopsCleanlyAndDisablesTheDrives) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 500; ++k) rig.step();
  rig.teleop->request_shutdown();
  rig.run_until([&] { return rig.teleop->state() == RunState::stopped; }, 2000);
  EXPECT_EQ(rig.teleop->state(), RunState::stopped);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::shutdown);
  EXPECT_EQ(rig.applied_torque(), 0.0);
  EXPECT_NE(rig.emulator->slave_drive(0).drive_state(), drivers::cia402::DriveState::operation_enabled);
  rig.expect_recorder_ends_at_the_stop(StopCause::shutdown, "shutdown");
}

TEST(DaemonOverMemoryBus, EnableLeavesSafeStopWithANewReference) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 500; ++k) rig.step();
  rig.teleop->request_safe_stop(StopCause::operator_stop);
  for (int k = 0; k < 100; ++k) rig.step();
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  rig.teleop->request_enable();
  rig.run_until([&] { return rig.teleop->state() == RunState::running; }, 3000);
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  for (int k = 0; k < 500; ++k) rig.step();
  EXPECT_EQ(rig.teleop->state(), RunState::running);
}

// Garbage is counted exactly: on a clean bus nothing is ignored; then 2000 frames on ids nobody
// uses, a quarter of them with a drive's node id in the low bits (0x681, 0x682: no service of
// nodes 1, 2), each counted once, and operation goes on.
TEST(DaemonOverMemoryBus, GarbageFramesAreCountedAndIgnored) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 500; ++k) rig.step();
  EXPECT_EQ(rig.teleop->totals().frames_ignored, 0u) << "a clean bus: every frame is someone's";
  drivers::MemoryEndpointOptions garbage;
  garbage.name = "garbage";
  auto& injector = rig.buses[0]->add_endpoint(garbage);
  drivers::SplitMix64 rng(5);
  for (int k = 0; k < 2000; ++k) {
    drivers::CanFrame f;
    f.id = k % 4 == 0 ? static_cast<std::uint32_t>(0x681 + (k / 4) % 2)            // node 1 or 2 in the low bits
                      : static_cast<std::uint32_t>(0x7E0 + rng.next() % 8);        // ids nobody uses
    f.size = static_cast<std::uint8_t>(rng.next() % 9);
    for (std::size_t i = 0; i < f.size; ++i) f.data[i] = static_cast<std::uint8_t>(rng.next());
    (void)injector.send(f);
    rig.step();
  }
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  EXPECT_EQ(rig.teleop->totals().frames_ignored, 2000u);
}

// A second master on the bus (its SYNCs make the drives sample and latch out of step with ours):
// a few of its frames are counted and tolerated, one more than safety.max_foreign_frames stops,
// naming the cause, and the drives' torque goes to zero.
TEST(DaemonOverMemoryBus, AnotherMastersSyncsStopAboveTheirLimit) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 200; ++k) rig.step();
  drivers::MemoryEndpointOptions other;
  other.name = "other master";
  auto& intruder = rig.buses[0]->add_endpoint(other);
  const std::uint32_t tolerated = SafetyLimits{}.max_foreign_frames;
  for (std::uint32_t k = 0; k < tolerated; ++k) {
    ASSERT_EQ(intruder.send(drivers::canopen::encode_sync({})), drivers::SendStatus::sent);
    rig.step();
  }
  EXPECT_EQ(rig.teleop->totals().foreign_frames, tolerated);
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  ASSERT_EQ(intruder.send(drivers::canopen::encode_sync({})), drivers::SendStatus::sent);
  rig.step();
  EXPECT_EQ(rig.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::foreign_master);
  EXPECT_NE(rig.teleop->stop_message().find("another CANopen master"), std::string::npos) << rig.teleop->stop_message();
  EXPECT_LT(rig.run_until([&] { return rig.applied_torque() == 0.0; }, 100), 100);
  rig.expect_recorder_ends_at_the_stop(StopCause::foreign_master, "foreign_master");
  const FlightRow& stop = rig.recorder.rows()[rig.recorder.rows().size() - 1];
  EXPECT_EQ(stop.foreign_frames, tolerated + 1) << "the stop's row: the supervisor's count";
}

// teleopd calibrate's cycle: the calibration controller in place of the bilateral one, through the
// same CANopen start-up, PDOs and safety, against the emulated slave. The fit of its record finds
// the emulator's friction (paper-sim: 0.1 N Coulomb, 2 N·s/m, sigma 0.5 mm), and its bounds are
// on the safe side of it. Quick settings: 20 s of device time at most.
TEST(DaemonOverMemoryBus, CalibratesTheSlaveThroughTheCycleAndFindsTheEmulatorsFriction) {
  Rig rig(paper_config());
  const control::CalibrationSettings settings = testing::paper_sim_calibration_settings();
  control::CalibrationController slave(settings.quick(), rig.config.controller.period_s);
  rig.teleop->set_calibration({nullptr, &slave});
  rig.start();
  const int cycles = rig.run_until([&] { return rig.teleop->calibration_finished(); }, 25'000);
  ASSERT_TRUE(rig.teleop->calibration_finished()) << "after " << cycles << " cycles";
  ASSERT_EQ(slave.status().phase, control::CalibrationPhase::done) << control::to_string(slave.status().stop);
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  EXPECT_LE(cycles * rig.config.controller.period_s, 20.0);

  const control::CalibrationResult result = testing::fit_slave_axis(slave, rig.config);
  ASSERT_TRUE(result.ok) << result.failure;
  const auto& fit = result.fit;
  std::printf("calibrated through the cycle: I+ %.4f (>= %.4f) I- %.4f (>= %.4f) b_v %.3f (>= %.3f) sigma %.2e (<= %.2e)\n",
              fit.coulomb_positive.estimate, fit.coulomb_positive.bound, fit.coulomb_negative.estimate,
              fit.coulomb_negative.bound, fit.viscous.estimate, fit.viscous.bound, result.noise.sigma.estimate,
              result.noise.sigma.bound);
  EXPECT_NEAR(fit.coulomb_positive.estimate, 0.1, 0.01);
  EXPECT_NEAR(fit.coulomb_negative.estimate, 0.1, 0.01);
  EXPECT_NEAR(fit.viscous.estimate, 2.0, 0.2);
  EXPECT_NEAR(result.noise.sigma.estimate, 5e-4, 5e-5);
  EXPECT_LE(result.written.coulomb, 0.1);
  EXPECT_LE(result.written.viscous, 2.0);
  EXPECT_GE(result.written.noise_sigma, 5e-4);
}

// A slave drive that reports its velocity (use_drive_velocity): the calibration records it and
// bounds its error at standstill. The emulator's 0x606C is the plant's velocity, exact to one unit
// (1e-7 m/s), and the joint rests: quantization-dominated, the bound half a unit, nothing offered.
TEST(DaemonOverMemoryBus, CalibrationBoundsTheDrivesOwnVelocityNoise) {
  auto config = paper_config();
  config.devices.slave[0].use_drive_velocity = true;
  Rig rig(config);
  control::CalibrationController slave(testing::paper_sim_calibration_settings().quick(), rig.config.controller.period_s);
  rig.teleop->set_calibration({nullptr, &slave});
  rig.start();
  rig.run_until([&] { return rig.teleop->calibration_finished(); }, 25'000);
  ASSERT_EQ(slave.status().phase, control::CalibrationPhase::done) << control::to_string(slave.status().stop);
  const control::CalibrationResult result = testing::fit_slave_axis(slave, rig.config);
  const double unit = config::velocity_quantization_step(rig.config.devices.slave[0]);
  std::printf("drive velocity at standstill: %ld samples, sigma %.3g, upper bound %.3g (one 0x606C unit %.3g)\n",
              result.noise.drive_velocity_samples, result.noise.drive_velocity_sigma.estimate,
              result.noise.drive_velocity_sigma.bound, unit);
  EXPECT_GT(result.noise.drive_velocity_samples, 100);
  EXPECT_TRUE(result.noise.drive_velocity_quantization_dominated);
  EXPECT_GE(result.noise.drive_velocity_sigma.bound, 0.5 * unit);
  EXPECT_LT(result.noise.drive_velocity_sigma.bound, 1e-4);  // far below the estimator's (~0.02 m/s)
  // Without use_drive_velocity nothing is recorded of it.
  Rig differentiated(paper_config());
  control::CalibrationController other(testing::paper_sim_calibration_settings().quick(), rig.config.controller.period_s);
  differentiated.teleop->set_calibration({nullptr, &other});
  differentiated.start();
  differentiated.run_until([&] { return differentiated.teleop->calibration_finished(); }, 25'000);
  EXPECT_EQ(testing::fit_slave_axis(other, differentiated.config).noise.drive_velocity_samples, 0);
}

// teleopd's own safety triggers apply during a calibration: here safety.max_velocity, below the
// calibration's fastest segment, stops it (velocity limit, torque zero) and ends the calibration.
TEST(DaemonOverMemoryBus, ACalibrationFasterThanSafetyMaxVelocityIsStopped) {
  auto config = paper_config();
  config.safety.max_velocity = 0.2;  // far above the filtered noise (~0.016 m/s), below the top segment (0.4)
  Rig rig(config);
  const control::CalibrationSettings settings = testing::paper_sim_calibration_settings();  // 0.5 m/s: above safety's
  control::CalibrationController slave(settings.quick(), rig.config.controller.period_s);
  rig.teleop->set_calibration({nullptr, &slave});
  rig.start();
  rig.run_until([&] { return rig.teleop->calibration_finished(); }, 25'000);
  EXPECT_EQ(rig.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::velocity_limit) << rig.teleop->stop_message();
  EXPECT_EQ(slave.status().phase, control::CalibrationPhase::stopped);
  // In the friction phase, past the standstill: the segments' speed, not the noise, tripped it.
  EXPECT_GT(slave.elapsed_s(), settings.quick().standstill_s) << slave.elapsed_s();
  EXPECT_LT(rig.run_until([&] { return rig.applied_torque() == 0.0; }, 100), 100);
}

// Friction calibrated on another drive: with safety.require_calibrated_drive the slave's drive is
// refused at boot, naming the identity field, what was expected and what it has; without, it runs
// (the runner logs the warning: config::calibrated_drive_mismatch).
TEST(DaemonOverMemoryBus, AFrictionCalibratedOnAnotherDriveIsRefusedWhenRequired) {
  auto config = paper_config();
  config.devices.slave[0].calibrated_on.fields[0] = 0x9B;  // the emulated drives report vendor 0
  config.safety.require_calibrated_drive = true;
  Rig refused(config);
  refused.run_until([&] { return refused.teleop->state() == RunState::safe_stop; }, 5000);
  ASSERT_EQ(refused.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(refused.teleop->stop_cause(), StopCause::startup_failed);
  EXPECT_NE(refused.teleop->stop_message().find("identity vendor (0x1018:01): expected 0x0000009B, found 0x00000000"),
            std::string::npos)
      << refused.teleop->stop_message();
  config.safety.require_calibrated_drive = false;
  Rig warned(config);
  warned.start();
  const std::string warning = config::calibrated_drive_mismatch(config.devices.slave[0], 0,
                                                                warned.teleop->drive(false, 0).identity());
  EXPECT_NE(warning.find("calibrated on the drive with vendor 0x0000009B, but this drive has vendor 0x00000000"),
            std::string::npos)
      << warning;
  config.devices.slave[0].calibrated_on.fields[0] = warned.teleop->drive(false, 0).identity().fields[0];
  EXPECT_EQ(config::calibrated_drive_mismatch(config.devices.slave[0], 0, warned.teleop->drive(false, 0).identity()), "");
}

// The force sensor silent from the start (the emulated devices have none): start-up times out,
// and the recorder's last row, the timeout's, shows the sensor's feedback missing all along.
TEST(DaemonOverMemoryBus, ASilentForceSensorTimesTheStartupOut) {
  const auto daemon_config = paper_config();
  auto devices = daemon_config;
  devices.devices.force_sensor.reset();
  Rig rig(daemon_config, 1, &devices);
  rig.run_until([&] { return rig.teleop->state() == RunState::safe_stop; }, 60'000);
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::startup_timeout) << rig.teleop->stop_message();
  EXPECT_NE(rig.teleop->stop_message().find("in time: force sensor: no feedback within the feedback deadline"),
            std::string::npos)
      << rig.teleop->stop_message();
  for (int k = 0; k < 10; ++k) rig.step();
  rig.expect_recorder_ends_at_the_stop(StopCause::startup_timeout, "startup_timeout");
  const auto rows = rig.recorder.rows();
  EXPECT_GE(rows[rows.size() - 1].force_held_cycles, rows.size() - 1) << "held since the first recorded cycle";
}

// One drive refuses its configuration while the other is still starting: the other must not be
// left enabled (it finishes its start-up after the stop began).
TEST(DaemonOverMemoryBus, StartupFailureLeavesNoOtherDriveEnabled) {
  Rig rig(paper_config());
  rig.emulator->slave_drive(0).faults().abort_sdo_index = 0x6060;
  rig.run_until([&] { return rig.teleop->state() == RunState::safe_stop; }, 3000);
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  EXPECT_EQ(rig.teleop->stop_cause(), StopCause::startup_failed);
  EXPECT_NE(rig.teleop->stop_message().find("0x6060"), std::string::npos) << rig.teleop->stop_message();
  for (int k = 0; k < 2000; ++k) rig.step();
  rig.expect_recorder_ends_at_the_stop(StopCause::startup_failed, "startup_failed");
  EXPECT_NE(rig.emulator->master_drive(0).drive_state(), drivers::cia402::DriveState::operation_enabled);
  EXPECT_NE(rig.emulator->slave_drive(0).drive_state(), drivers::cia402::DriveState::operation_enabled);
  EXPECT_EQ(rig.applied_torque(), 0.0);
}

// teleopctl stop, then systemctl stop: the drives go all the way down, not just quick-stopped.
TEST(DaemonOverMemoryBus, ShutdownAfterASafeStopTakesTheDrivesDown) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 300; ++k) rig.step();
  rig.teleop->request_safe_stop(StopCause::operator_stop);
  for (int k = 0; k < 300; ++k) rig.step();
  ASSERT_EQ(rig.teleop->state(), RunState::safe_stop);
  rig.teleop->request_shutdown();
  rig.run_until([&] { return rig.teleop->state() == RunState::stopped; }, 3000);
  EXPECT_EQ(rig.teleop->state(), RunState::stopped);
  rig.step();  // the emulated drives take the last frames (NMT stop) at their next poll
  for (bool master : {true, false}) {
    const auto& client = rig.teleop->drive(master, 0);
    EXPECT_EQ(client.step(), drivers::cia402::DriveStep::stopped) << client.failure_message();
    auto& node = master ? rig.emulator->master_drive(0) : rig.emulator->slave_drive(0);
    EXPECT_EQ(node.nmt_state(), drivers::canopen::NmtState::stopped) << (master ? "master" : "slave");
  }
}

// An enable that comes while the drives are still quick-stopping waits for them, then runs.
TEST(DaemonOverMemoryBus, EnableRightAfterStopWaitsForTheDrives) {
  Rig rig(paper_config());
  rig.start();
  for (int k = 0; k < 300; ++k) rig.step();
  rig.teleop->request_safe_stop(StopCause::operator_stop);
  rig.step();
  rig.teleop->request_enable();
  rig.run_until([&] { return rig.teleop->state() == RunState::running; }, 3000);
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
}

TEST(DaemonOverMemoryBus, RetuneAppliesAtACycleBoundaryWithoutAllocating) {
  Rig rig(paper_config());
  rig.start();
  auto p = rig.config.controller;
  p.slave_friction[0].coulomb = 0.05;
  p.gains.slave_stiffness[0] = 80.0;
  ASSERT_TRUE(rig.teleop->post_retune(p));
  EXPECT_FALSE(rig.teleop->post_retune(p)) << "a second change while one is pending";
  testing::AllocationScope scope;
  rig.step();
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(rig.teleop->controller().friction_estimator(0).model().coulomb, 0.05);
  EXPECT_TRUE(rig.teleop->post_retune(p));
  auto bad = p;
  bad.estimator.window = 7;
  EXPECT_THROW((void)rig.teleop->post_retune(bad), control::ParameterError);
}

// Stalls of teleopd (docs/design.md "Stalls"), injected by the cycle's test hook right after the
// RPDOs of a cycle went out, on the §V scenario in motion: the drives hold the torques latched at
// that cycle's SYNC until their RPDO deadline (safety.drive_deadline_ms, 0x1400:05) cuts them, and
// the emulated plant moves on with the clock meanwhile. Longer than the deadline: the drives fault
// with EMCY 0x8250 (RPDO timeout) and teleopd safe-stops on it; shorter: nothing but a late cycle.
//
// The energy checks are over the stall's window (from its cycle's SYNC to 1200 cycles on, or to the
// stop and 200 cycles after), not over the run, whose minimum is the start-up dip:
//  - the held torques' work, plant truth, over the stall: at most what they can do in
//    h = min(stall, deadline), sum_j |tau_j|·(|v_j|·h + a_j·h²/2) with v_j the joint's velocity at the
//    stall's start and a_j the most it can gain per second from the held torque alone (|tau|/m at
//    the slave, out of contact here; A·omega² at the master, a position source). It grows with the
//    stall up to the deadline and not past it: the drive's deadline is what bounds a stall;
//  - the books: shorter than the deadline, the cycle after the stall books the held torques' work
//    from the measured displacement over the stall, so within what one displacement's error can
//    book, sum_j |tau_j|·delta with delta = 5·sqrt(2)·sigma + step (the limiter's; 65 µJ without
//    noise); longer, nothing of it is booked (the drives fault, teleopd stops): the work the books
//    missed over the window (plant actuator work less booked) is the held work, and the tank at
//    the stall's start covers it;
//  - the tank never below zero over the window, and the plant's energy created over the window at
//    most the tank at its start (plus created_bound(): the books' noise, or 1 mJ without).
// Positive control: the drives' deadline and SYNC monitor off (teleopd does not write 0x1400:05, the
// emulator monitors no SYNC; the limiter still reserves for 20 ms): a 100 ms stall's held torques
// act for 100 ms and the first check reports them above its bound.
struct StallCase {
  const char* name;
  int stall_ms;
  bool noise = true;
  bool monitors_off = false;  // the positive control
};
class StallOfTeleopd : public ::testing::TestWithParam<StallCase> {};

TEST_P(StallOfTeleopd, TheDrivesBoundItAndNoEnergyIsCreated) {
  const StallCase& c = GetParam();
  auto config = paper_config();
  if (!c.noise) config.plant.encoder.noise_sigma = 0.0;
  auto devices = config;
  if (c.monitors_off) {
    config.safety.drive_deadline_ms = 0;   // not written to the drives; controller.stall keeps 20 ms
    devices.canopen.sync_timeout_ms = 0;   // the emulated drives' SYNC monitor
  }
  Rig rig(config, 1, &devices);
  const std::int64_t deadline_ns = std::int64_t{paper_config().safety.drive_deadline_ms} * 1'000'000;
  ASSERT_EQ(deadline_ns, 20'000'000);  // paper-sim.yaml
  rig.start();
  for (int k = 0; k < 3000; ++k) rig.step();  // 3 s into §V: moving, torques not zero, no contact
  ASSERT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  ASSERT_GT(rig.applied_torque(), 0.0);

  const std::uint64_t stall_cycle = rig.teleop->totals().cycles;  // the next cycle stalls
  const std::int64_t stall_ns = std::int64_t{c.stall_ms} * 1'000'000;
  std::int64_t sent_ns = -1;  // when the last RPDOs before the stall went out
  rig.teleop->set_stall_hook([&](std::uint64_t cycle) {
    if (cycle != stall_cycle) return;
    sent_ns = rig.clock.now;
    rig.clock.now += stall_ns;  // virtual time: the cycle's thread sleeps this long
  });
  rig.step();
  ASSERT_EQ(sent_ns, rig.clock.now - stall_ns);
  // The window starts at the stall cycle's SYNC: the plant is there, and the torques latched at it
  // are those held through the stall.
  const auto& plant = rig.emulator->plant();
  const double slave_held = rig.emulator->slave_torque()[0];
  const double master_held = rig.emulator->master_torque()[0];
  const double slave_speed = std::abs(plant.slave_velocity()[0]), master_speed = std::abs(plant.master_velocity()[0]);
  const double work_at_start = rig.plant_actuator_work(), booked_at_start = rig.booked_actuator_work();
  const double created_at_start = rig.audit->energy_created_J();
  const double tank_at_start = rig.teleop->controller().energy().tank;
  double tank_min = tank_at_start;
  const std::uint64_t caught_up = rig.emulator->counters().catch_up_periods;
  rig.step();  // the cycle after the stall: its SYNC shows the emulator the time that passed
  const double held_work = rig.plant_actuator_work() - work_at_start;
  const double booked_for_stall = rig.booked_actuator_work() - booked_at_start;  // by the catch-up
  EXPECT_EQ(rig.emulator->counters().catch_up_periods - caught_up,
            static_cast<std::uint64_t>(std::max(0, c.stall_ms - 1)));  // whole periods, the plant with the clock
  const bool past_deadline = !c.monitors_off && stall_ns > deadline_ns;  // no RPDO from sent_ns to the next cycle's
  auto step_window = [&](int cycles) {
    for (int k = 0; k < cycles; ++k) {
      rig.step();
      tank_min = std::min(tank_min, rig.teleop->controller().energy().tank);
    }
  };
  if (past_deadline) {
    rig.run_until([&] { return rig.teleop->state() == RunState::safe_stop; }, 5);
    ASSERT_EQ(rig.teleop->state(), RunState::safe_stop) << c.name;
    EXPECT_EQ(rig.teleop->stop_cause(), StopCause::drive_failed) << rig.teleop->stop_message();
    const std::string message = rig.teleop->stop_message();
    EXPECT_NE(message.find("EMCY 0x8250 RPDO timeout"), std::string::npos) << message;
    for (bool master : {true, false}) {
      const auto& node = master ? rig.emulator->master_drive(0) : rig.emulator->slave_drive(0);
      EXPECT_EQ(node.fault_cause(), sim::FaultCause::rpdo_timeout) << (master ? "master" : "slave");
      EXPECT_EQ(node.last_emcy_code(), sim::emcy_code::rpdo_timeout);
      const auto emcy = rig.teleop->drive(master, 0).last_emcy();
      ASSERT_TRUE(emcy.has_value());
      EXPECT_EQ(emcy->error_code, 0x8250);  // teleopd received it
    }
    // Torque off at the deadline, as the plant integrated it: held until sent + deadline, 0 after.
    const auto& slave = rig.emulator->slave_drive(0);
    if (slave_held != 0.0) {
      EXPECT_NE(slave.torque_at(sent_ns + deadline_ns - 1), 0);
    }
    EXPECT_EQ(slave.torque_at(sent_ns + deadline_ns), 0);
    step_window(200);
    EXPECT_EQ(rig.applied_torque(), 0.0);
  } else {
    step_window(1000);
    EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
    EXPECT_EQ(rig.emulator->slave_drive(0).fault_cause(), sim::FaultCause::none);
    step_window(200);
  }

  // What the held torques can do in the time they act (above).
  const double acting_s = 1e-9 * static_cast<double>(c.monitors_off ? stall_ns : std::min(stall_ns, deadline_ns));
  const auto& model = plant.model();
  const double slave_accel = std::abs(slave_held) / model.slave.mass;
  const double master_accel = model.user.amplitude * model.user.omega * model.user.omega;
  auto reach = [&](double deadline_s) {
    return std::abs(slave_held) * (slave_speed * deadline_s + 0.5 * slave_accel * deadline_s * deadline_s) +
           std::abs(master_held) * (master_speed * deadline_s + 0.5 * master_accel * deadline_s * deadline_s);
  };
  const double held_bound = reach(std::min(acting_s, 1e-9 * static_cast<double>(deadline_ns)));
  const double unbooked = (rig.plant_actuator_work() - work_at_start) - (rig.booked_actuator_work() - booked_at_start);
  const double delta = control::displacement_error_bound(rig.config.plant.encoder.noise_sigma,
                                                         rig.config.plant.encoder.quantization_step);
  const double catch_up_bound = (std::abs(slave_held) + std::abs(master_held)) * delta;
  const double created_in_window = rig.audit->energy_created_J() - created_at_start;
  RecordProperty("held_work_J", std::to_string(held_work));
  RecordProperty("booked_for_stall_J", std::to_string(booked_for_stall));
  RecordProperty("tank_min_in_window_J", std::to_string(tank_min));
  std::printf("%s (deadline %u ms): %s; held torques' work %.4g J (bound %.4g J at %.0f ms), booked for it %.4g J "
              "(within %.2g J), unbooked over the window %.3g J, tank at the start %.4g J, its minimum over the "
              "window %.4g J, energy created over the window %.3g J\n",
              c.name, rig.config.safety.drive_deadline_ms,
              past_deadline ? "drives torque-off, safe stop" : "running", held_work, held_bound,
              1e3 * std::min(acting_s, 1e-9 * static_cast<double>(deadline_ns)), booked_for_stall, catch_up_bound,
              unbooked, tank_at_start, tank_min, created_in_window);
  if (c.monitors_off) {
    EXPECT_GT(held_work, held_bound) << c.name << ": the check did not trip";
    return;
  }
  EXPECT_LE(held_work, held_bound) << c.name;
  if (past_deadline) {
    EXPECT_NEAR(booked_for_stall, 0.0, catch_up_bound) << "a stall past the deadline is not booked";
    EXPECT_NEAR(unbooked, held_work, catch_up_bound);
    EXPECT_LE(unbooked, tank_at_start);
  } else {
    EXPECT_NEAR(booked_for_stall, held_work, catch_up_bound) << "the catch-up books the stall";
  }
  EXPECT_GE(tank_min, 0.0) << c.name << ": tank minimum over the stall's window " << tank_min << " J";
  EXPECT_LE(created_in_window, tank_at_start + created_bound(rig)) << c.name;
  expect_no_energy_created(rig, c.name);
}

INSTANTIATE_TEST_SUITE_P(
    Daemon, StallOfTeleopd,
    ::testing::Values(StallCase{"stall_5ms", 5}, StallCase{"stall_15ms", 15}, StallCase{"stall_30ms", 30},
                      StallCase{"stall_100ms", 100}, StallCase{"stall_5ms_noise_free", 5, false},
                      StallCase{"stall_15ms_noise_free", 15, false}, StallCase{"stall_30ms_noise_free", 30, false},
                      StallCase{"stall_100ms_noise_free", 100, false},
                      StallCase{"stall_100ms_no_drive_deadline", 100, false, true}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

TEST(DaemonOverMemoryBus, RetuneAppliesAtACycleBoundary) {
  Rig rig(paper_config());
  rig.start();
  auto p = rig.config.controller;
  p.slave_friction[0].coulomb = 0.05;
  ASSERT_TRUE(rig.teleop->post_retune(p));
  rig.step();
  EXPECT_EQ(rig.teleop->controller().friction_estimator(0).model().coulomb, 0.05);
}

// ---- Gravity and constant loads (docs/design.md "Gravity and constant loads") ----
// The §V plant read as a revolute joint (rad, N·m, kg·m²: the equations are the same), its arm
// horizontal at q = 0: gravity 0.5 N·m · sin(q + pi/2) pulls along +q, 0.48 N·m at the §V
// amplitude of 0.25 rad. The load model on the slave axis says the same, or says it wrong.
namespace gravity {

constexpr double kGravity = 0.5;  // N·m
constexpr double kHorizontal = 1.5707963267948966;

config::TeleopdConfig vertical_slave(double model_amplitude, double error_bound, bool moving = true,
                                     double gravity = kGravity) {
  auto c = paper_config();
  c.plant.slave.gravity_amplitude = gravity;
  c.plant.slave.gravity_phase = kHorizontal;
  if (!moving) c.plant.user.amplitude = 0.0;
  c.devices.slave[0].load = control::LoadModel{.amplitude = model_amplitude, .phase = kHorizontal, .error_bound = error_bound};
  c.controller.slave_load[0] = c.devices.slave[0].load;
  return c;
}

struct GravityRun {
  double rms_tracking_error = 0.0;  // plant truth, q_m - q_s, after the first second
  double mean_tracking_error = 0.0;  // its mean: where a constant load shows
  double max_offset = 0.0;          // largest |q_m - q_s| after the first second
  double tank_min = 0.0;
};

// q_m - q_s is taken from where both were at the start (reference.mode relative: the slave fell
// while its drive was off during start-up, the master did not), after `settle_s`.
GravityRun run(Rig& rig, double seconds, double settle_s = 1.0) {
  rig.start();
  const auto& plant = rig.emulator->plant();
  const double offset = plant.master_position()[0] - plant.slave_position()[0];
  const long cycles = std::lround(seconds / rig.config.controller.period_s);
  const long settle = std::lround(settle_s / rig.config.controller.period_s);
  double sum_sq = 0.0;
  GravityRun r;
  for (long k = 0; k < cycles; ++k) {
    rig.step();
    if (k < settle) continue;
    const double e = plant.master_position()[0] - plant.slave_position()[0] - offset;
    sum_sq += e * e;
    r.mean_tracking_error += e;
    r.max_offset = std::max(r.max_offset, std::abs(e));
  }
  r.rms_tracking_error = std::sqrt(sum_sq / static_cast<double>(cycles - settle));
  r.mean_tracking_error /= static_cast<double>(cycles - settle);
  r.tank_min = rig.teleop->controller().energy().tank_min;
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  return r;
}

// The master held still: with the load model the slave holds within what static friction and the
// model's error allow against the slave's stiffness, (b_cs + e)/k_ps, plus the encoder noise's
// pull (5 sigma); without it (the positive control) it sags by at least (0.5 - b_cs)/k_ps = 4 mrad.
TEST(Gravity, AVerticalSlaveHoldsWithTheLoadModelAndSagsWithout) {
  const double error_bound = 0.05;
  Rig with(vertical_slave(kGravity, error_bound, /*moving=*/false));
  const GravityRun held = run(with, 4.0, 2.0);
  const double k = with.config.controller.gains.slave_stiffness[0];
  const double friction = with.config.plant.slave.coulomb;
  const double bound = (friction + error_bound) / k + 5.0 * with.config.plant.encoder.noise_sigma;
  Rig without(vertical_slave(0.0, 0.0, /*moving=*/false));
  const GravityRun sagged = run(without, 4.0, 2.0);
  std::printf("held still: |q_m - q_s| <= %.3g rad with the load model (bound %.3g), %.3g without\n", held.max_offset,
              bound, sagged.max_offset);
  EXPECT_LE(held.max_offset, bound);
  EXPECT_GE(sagged.max_offset, (kGravity - friction) / k);
  expect_no_energy_created(with, "held with the load model");
  expect_no_energy_created(without, "held without it");
}

// Disengaged (station.engage: command, never engaged) while the operator moves the master
// through §V: the slave is held at where it was when operation began by the transparency layer's
// spring and damper, and with the load model it stays within the same bound as engaged and still,
// (b_cs + e)/k_ps + 5 sigma of encoder noise; without the model (the control) it sags by at least
// (0.5 - b_cs)/k_ps. The master is free: it travels as the user moves it.
TEST(Gravity, DisengagedAVerticalSlaveHoldsWhileTheMasterMoves) {
  struct Held {
    double max_offset = 0.0;  // largest |q_s - q_s(start)| after the settle, plant truth
    double master_travel = 0.0;
  };
  const auto hold = [](double model_amplitude, double error_bound) {
    auto c = vertical_slave(model_amplitude, error_bound);
    c.engage_at_start = false;
    Rig rig(c);
    rig.start();
    const auto& plant = rig.emulator->plant();
    const double start = plant.slave_position()[0];
    const long settle = std::lround(2.0 / c.controller.period_s);
    const long cycles = std::lround(6.0 / c.controller.period_s);
    Held h;
    double master_before = plant.master_position()[0];
    for (long k = 0; k < cycles; ++k) {
      rig.step();
      EXPECT_NE(rig.teleop->station(), control::StationState::engaged);
      h.master_travel += std::abs(plant.master_position()[0] - master_before);
      master_before = plant.master_position()[0];
      if (k >= settle) h.max_offset = std::max(h.max_offset, std::abs(plant.slave_position()[0] - start));
    }
    EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
    expect_no_energy_created(rig, "disengaged, held");
    return h;
  };
  const double error_bound = 0.05;
  const auto reference = paper_config();
  const double k = reference.controller.gains.slave_stiffness[0];
  const double friction = reference.plant.slave.coulomb;
  const double bound = (friction + error_bound) / k + 5.0 * reference.plant.encoder.noise_sigma;
  const Held with = hold(kGravity, error_bound);
  const Held without = hold(0.0, 0.0);
  std::printf("disengaged, the master moving %.3g rad: the slave held within %.3g rad of its start with the load "
              "model (bound %.3g), %.3g without\n",
              with.master_travel, with.max_offset, bound, without.max_offset);
  EXPECT_GT(with.master_travel, 0.5);  // the master was not held with the slave
  EXPECT_LE(with.max_offset, bound);
  EXPECT_GE(without.max_offset, (kGravity - friction) / k);
}

// Tracking §V, the vertical slave with its load model tracks as well as the horizontal one (RMS
// of q_m - q_s, plant truth) within 20 %; without the model it does not (the control).
// In free space (the wall off): in contact the wall's force, not the load, sets the error. The
// RMS is mostly the PD's lag (k_ds v / k_ps, 25 mrad); a load adds its torque / k_ps as a bias,
// in quadrature: 0.5 N·m is 5 mrad, within the 20 % even uncompensated. The positive control is
// a load that the comparison does see: 2 N·m, tracked with its model and not without.
TEST(Gravity, AVerticalSlaveWithItsLoadModelTracksLikeAHorizontalOne) {
  const auto free_space = [](config::TeleopdConfig c) {
    c.plant.wall.enabled = false;
    return c;
  };
  // Lifting 2 N·m through the 0.5 rad of §V takes 1 J, booked like any torque's work and
  // returned on the way down: the heavy rigs' tanks start with 1.5 J (the paper's 10 mJ would
  // make the limiter hold the lift back, a cost in transparency, not in passivity).
  const auto heavy_tank = [](config::TeleopdConfig c) {
    c.controller.tank.initial_energy = 1.5;
    return c;
  };
  const double heavy = 4.0 * kGravity;
  Rig horizontal(free_space(paper_config()));
  const GravityRun flat = run(horizontal, 10.0);
  Rig vertical(free_space(vertical_slave(kGravity, 0.05)));
  const GravityRun compensated = run(vertical, 10.0);
  Rig heavy_rig(heavy_tank(free_space(vertical_slave(heavy, 0.2, true, heavy))));
  const GravityRun heavy_compensated = run(heavy_rig, 10.0);
  Rig uncompensated_rig(heavy_tank(free_space(vertical_slave(0.0, 0.0, true, heavy))));
  const GravityRun uncompensated = run(uncompensated_rig, 10.0);
  std::printf("tracking error RMS: horizontal %.4g rad; vertical with the load model %.4g (0.5 N·m), %.4g (2 N·m); "
              "2 N·m without it %.4g\n",
              flat.rms_tracking_error, compensated.rms_tracking_error, heavy_compensated.rms_tracking_error,
              uncompensated.rms_tracking_error);
  EXPECT_LE(std::abs(compensated.rms_tracking_error - flat.rms_tracking_error), 0.2 * flat.rms_tracking_error);
  EXPECT_LE(std::abs(heavy_compensated.rms_tracking_error - flat.rms_tracking_error), 0.2 * flat.rms_tracking_error);
  EXPECT_GT(uncompensated.rms_tracking_error - flat.rms_tracking_error, 0.2 * flat.rms_tracking_error);
  expect_no_energy_created(vertical, "vertical, compensated");
  expect_no_energy_created(heavy_rig, "2 N·m, compensated");
  EXPECT_GE(compensated.tank_min, 0.0);
  EXPECT_GE(heavy_compensated.tank_min, 0.0);
}

// A load model 50 % wrong either way, its error bound stated (0.25 N·m) or not (0): the plant
// gains no energy and the tank stays >= 0, since the feed-forward is booked like any torque;
// every rig's reclaim stays within what friction dissipated (Rig::~Rig). With the friction model
// 1.5 x too high the energy balance binds, and then its use of the load model is what keeps the
// reclaim honest: without its potential, or without the error bound, the lift is credited as
// dissipation (mutants 59, 60).
struct WrongLoad {
  const char* name;
  double model_amplitude;
  double error_bound;
  double friction_factor;
};

class WrongLoadModel : public ::testing::TestWithParam<WrongLoad> {};

TEST_P(WrongLoadModel, CreatesNoEnergyAndReclaimsNoMoreThanFrictionDissipated) {
  const WrongLoad& p = GetParam();
  auto c = vertical_slave(p.model_amplitude, p.error_bound);
  c.controller.slave_friction[0].coulomb *= p.friction_factor;
  c.controller.slave_friction[0].viscous *= p.friction_factor;
  Rig rig(c);
  const GravityRun r = run(rig, 20.0);
  std::printf("%s: tank min %.4g J, reclaimed %.4g J of %.4g J dissipated, excess %.3g J, created %.3g J\n", p.name,
              r.tank_min, rig.teleop->controller().energy().reclaimed, rig.peer->friction_dissipated(),
              rig.audit->max_reclaim_excess_J(), rig.audit->max_energy_created_J());
  expect_no_energy_created(rig, p.name);
  EXPECT_GE(r.tank_min, 0.0);
}

INSTANTIATE_TEST_SUITE_P(
    Gravity, WrongLoadModel,
    ::testing::Values(WrongLoad{"right", kGravity, 0.02, 1.0}, WrongLoad{"too_high", 1.5 * kGravity, 0.25, 1.0},
                      WrongLoad{"too_low", 0.5 * kGravity, 0.25, 1.0},
                      WrongLoad{"too_low_unbounded", 0.5 * kGravity, 0.0, 1.0},
                      WrongLoad{"right_friction_high", kGravity, 0.02, 1.5},
                      WrongLoad{"too_high_friction_high", 1.5 * kGravity, 0.25, 1.5},
                      WrongLoad{"too_low_friction_high", 0.5 * kGravity, 0.25, 1.5}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// The load's feed-forward is booked as the plant received it: the tank's actuator work equals the
// plant's within the books' noise bound. 2 N·m (a 1.5 J tank, as above): a feed-forward added past
// the books would differ by the potential it lifted, up to 1 J (mutant 58).
TEST(Gravity, TheLoadsFeedForwardIsBookedAsThePlantReceivedIt) {
  auto c = vertical_slave(4.0 * kGravity, 0.2, true, 4.0 * kGravity);
  c.controller.tank.initial_energy = 1.5;
  Rig rig(c);
  (void)run(rig, 5.0);
  const double difference = rig.booked_actuator_work() - rig.plant_actuator_work();
  std::printf("booked %.5g J, plant %.5g J, bound %.3g J\n", rig.booked_actuator_work(), rig.plant_actuator_work(),
              rig.books_bound());
  EXPECT_LE(std::abs(difference), rig.books_bound());
}

}  // namespace gravity

}  // namespace
}  // namespace teleop::daemon

namespace teleop::daemon {
namespace {

// Torque actual against the command in effect (drive_torque_check.hpp): a slave drive that
// compensates friction itself (the emulator's quirk: 10 per mille along its velocity, driven into
// the plant) is found and its excess measured; the same drive without the quirk, and the master,
// are not. TPDO2 (which carries torque actual) is on the bus: the drives' own mapping.
struct TorqueCheckRun {
  DriveTorqueCheck::Flag master, slave;
  double slave_along = 0.0, slave_mean = 0.0, master_along = 0.0;
  std::uint64_t slave_moving_samples = 0;
  bool slave_adds = false, master_adds = false;
  std::string warning;
};

TorqueCheckRun run_torque_check(std::uint16_t compensation_per_mille) {
  auto config = paper_config();
  config.canopen.write_pdo_mapping = false;  // TPDO2 on the bus
  for (auto& b : config.buses) b.bitrate = 0;  // five TPDOs at 1 kHz do not fit at 1 Mbit/s
  auto devices = config;
  config::SimDriveSettings drive;
  drive.node = config.devices.slave[0].node;
  drive.quirks.friction_compensation_per_mille = compensation_per_mille;
  devices.sim_drives.push_back(drive);
  Rig rig(config, 1, &devices);
  rig.start();
  for (int k = 0; k < 5000; ++k) rig.step();
  EXPECT_EQ(rig.teleop->state(), RunState::running) << rig.teleop->stop_message();
  TorqueCheckRun r;
  for (std::size_t i = 0; i < rig.teleop->axis_count(); ++i) {
    const DriveTorqueCheck& c = rig.teleop->drive_torque_check(i);
    EXPECT_GT(c.samples(), 4900U) << rig.teleop->axis_name(i);
    if (rig.teleop->axis_name(i) == "slave axis 0") {
      r.slave = c.flagged();
      r.slave_along = c.along_motion_excess_per_mille();
      r.slave_mean = c.mean_excess_per_mille();
      r.slave_moving_samples = c.moving_samples();
      r.slave_adds = c.adds_torque();
      if (r.slave.flagged) r.warning = describe(rig.teleop->axis_name(i), r.slave);
    } else {
      r.master = c.flagged();
      r.master_along = c.along_motion_excess_per_mille();
      r.master_adds = c.adds_torque();
    }
  }
  return r;
}

TEST(DaemonOverMemoryBus, ADriveThatCompensatesFrictionItselfIsFoundByItsTorqueActual) {
  const TorqueCheckRun quirk = run_torque_check(10);
  std::printf("with the quirk: along the motion %+.3f per mille, mean %+.3f; master %+.3f\n", quirk.slave_along,
              quirk.slave_mean, quirk.master_along);
  EXPECT_GT(quirk.slave_moving_samples, 3000U);
  EXPECT_TRUE(quirk.slave_adds);
  EXPECT_TRUE(quirk.slave.flagged);
  EXPECT_NEAR(quirk.slave_along, 10.0, 1.0);
  EXPECT_FALSE(quirk.master_adds);
  EXPECT_FALSE(quirk.master.flagged);
  EXPECT_NE(quirk.warning.find("slave axis 0: its torque actual (0x6077) exceeds the torque it was commanded"),
            std::string::npos)
      << quirk.warning;

  const TorqueCheckRun honest = run_torque_check(0);  // the control: a drive that adds nothing
  std::printf("without: along the motion %+.3f per mille, mean %+.3f\n", honest.slave_along, honest.slave_mean);
  EXPECT_FALSE(honest.slave_adds);
  EXPECT_FALSE(honest.slave.flagged);
  EXPECT_LT(std::abs(honest.slave_along), 1.0);
  EXPECT_LT(std::abs(honest.slave_mean), 1.0);
}

}  // namespace
}  // namespace teleop::daemon
