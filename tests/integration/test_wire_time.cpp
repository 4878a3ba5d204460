// teleopd's cycle and the emulated devices on the timed MemoryBus (docs/design.md "The timed
// bus"): the wire's times against the frames' exact lengths, and late RPDOs, forced by devices that
// answer late in the period, counted by teleopd as by the plant and creating no energy.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "teleop/config/can_schedule.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/sim_bus.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/daemon/teleoperation_params.hpp"
#include "teleop/drivers/bus_load.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"
#include "teleop/sim/energy_audit.hpp"
#include "timed_bus_run.hpp"
#include "virtual_clock.hpp"

namespace teleop::daemon {
namespace {

config::TeleopdConfig paper_config() {
  auto c = config::load_teleopd_config(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
  c.telemetry.status_socket.clear();
  return c;
}

double frame_us(std::uint32_t id, std::uint8_t size) {
  drivers::CanFrame f;
  f.id = id;
  f.size = size;
  return drivers::exact_frame_bits(f) * 1.0;  // 1 Mbit/s: one bit per µs
}

// The embedded default's wire: every cyclic frame is seen, and no TPDO2 (it writes the mapping,
// and no axis reads its drive's velocity: disabled at boot), the SYNC takes at least the adapter
// and its own bits, each TPDO at least the fastest answer after the SYNC and its own bits, and no
// feedback misses the derived deadline (690 µs).
TEST(TimedBus, TheEmbeddedDefaultsFramesTakeTheirWireTimeAndArriveInTime) {
  const auto config = paper_config();
  ASSERT_GT(config.sim_bus.response.mean_us, 0.0);
  ASSERT_TRUE(config.canopen.write_pdo_mapping);
  EXPECT_EQ(config.canopen.feedback_deadline_us, 690U);
  const auto run = testing::run_timed_bus(config, 3000);
  ASSERT_EQ(run.max_sync_to_end_us.size(), 1U);
  const auto& ids = run.max_sync_to_end_us[0];
  for (const std::uint32_t id : {0x080U, 0x181U, 0x182U, 0x18AU, 0x201U, 0x202U}) {
    EXPECT_TRUE(ids.contains(id)) << std::hex << id;
  }
  for (const std::uint32_t id : {0x281U, 0x282U}) EXPECT_FALSE(ids.contains(id)) << std::hex << id;
  // A SYNC takes the adapter's latency and its own bits (less the 3 bits of intermission after
  // its end of frame), plus at most one frame in flight when it became ready (never preempted;
  // then the lowest id, its own, wins): the longest classic frame, 135 bits.
  const double sync = ids.at(0x080);
  const double sync_alone = config.sim_bus.adapter_tx_us + frame_us(0x080, 0) - 3.0;
  EXPECT_GE(sync, sync_alone);
  EXPECT_LE(sync, sync_alone + 135.0);
  const double fastest = config.sim_bus.response.mean_us - config.sim_bus.response.jitter_us;
  EXPECT_GE(ids.at(0x181), sync + fastest + frame_us(0x181, 0) - 3.0);  // at least its shortest form
  EXPECT_GT(ids.at(0x18A), sync + fastest);
  EXPECT_EQ(run.missed_feedback, 0U);
  EXPECT_GT(run.running_cycles, 2000U);
  EXPECT_EQ(run.allocations_while_running, 0U);  // the timed bus and its timeline included
  EXPECT_LE(run.energy_created_J, 0.0);
}

// Devices that answer late in the period push teleopd's RPDOs past the next SYNC (it wins
// arbitration): the drives keep the torque before for that period. teleopd sees each one by its
// echo, and the plant, whose truth the emulator keeps, gains no energy.
TEST(TimedBus, LateRpdosAreCountedAsThePlantSawThemAndCreateNoEnergy) {
  auto config = paper_config();
  // Without TPDO2 (the embedded default writes the mapping) 300 +- 100 us left every RPDO 51 us
  // before the next SYNC; 450 +- 100 us pushes some past it, with the feedback still in time.
  config.sim_bus.response = {.mean_us = 450.0, .jitter_us = 100.0};
  config.canopen.feedback_deadline_us = 980;
  const auto run = testing::run_timed_bus(config, 5000);
  ASSERT_EQ(run.timelines.size(), 1U);
  const auto& t = run.timelines[0];
  EXPECT_EQ(run.missed_feedback, 0U);
  EXPECT_GT(run.late_rpdos_plant, 10U) << "the case under test happened";
  // Every late RPDO the drives saw, teleopd counted (it also counts those of the start-up).
  EXPECT_GE(t.late_rpdos, run.late_rpdos_plant);
  EXPECT_LE(t.late_rpdos, run.late_rpdos_plant + 5);
  EXPECT_LT(t.rpdo_margin.min_us(), 0.0);
  EXPECT_GT(run.running_cycles, 4000U);
  EXPECT_LE(run.energy_created_J, 0.0);
  EXPECT_LE(run.max_delivered_net_J, config.controller.tank.initial_energy);  // less what it stored
  // Positive control: on time, nothing is late.
  auto on_time = paper_config();
  const auto calm = testing::run_timed_bus(on_time, 3000);
  EXPECT_EQ(calm.late_rpdos_plant, 0U);
}

// In real time the in-process bus keeps its own time, which the cycle's waits on it move without
// taking any of the thread's (runner.cpp): a cycle that woke late ends on the wire after the next
// cycle's wake-up. That cycle's SYNC then goes out when the bus is there, as a real bus's thread
// could not have written it before it had finished the cycle before, and its feedback deadline
// counts from that SYNC (FeedbackCollector, BusPort::timed_bus): no wake-up less than a period
// late makes feedback late. Here the cycle thread's clock is the test's, behind the bus's as the
// runner's can be; the case under test happened: RPDOs of late cycles went out after the next
// SYNC, counted and booked as late, with no energy created.
TEST(TimedBus, ALateWakeUpMakesNoFeedbackLate) {
  const auto config = paper_config();
  testing::VirtualClock clock;        // the cycle thread's
  std::int64_t bus_time = clock.now;  // the buses' own, as the runner's sim_time
  std::vector<SimBus> buses;
  std::vector<BusPort> ports;
  std::vector<drivers::CanBus*> devices;
  for (const auto& b : config.buses) {
    buses.push_back(make_sim_bus(config, b, 1, &bus_time));
    ports.push_back(buses.back().port(b.name));
    devices.push_back(buses.back().devices);
  }
  sim::DeviceEmulator emulator(sim::emulator_setup(config), devices, sim::EmulatorOptions{});
  struct Peer final : SimPeer {  // as runner.cpp's EmbeddedSim
    Peer(sim::DeviceEmulator& e, std::vector<SimBus>& b) : emulator(e), buses(b) {}
    void poll(std::int64_t now_ns) noexcept override {
      for (auto& b : buses) b.bus->set_time_ns(now_ns);
      emulator.poll(now_ns);
    }
    sim::DeviceEmulator& emulator;
    std::vector<SimBus>& buses;
  } peer(emulator, buses);
  sim::EnergyAudit audit(emulator.plant());
  Teleoperation teleop(teleoperation_params(config), ports, &peer, clock);
  const std::int64_t period = std::llround(config.controller.period_s * 1e9);
  std::int64_t scheduled = clock.now;
  teleop.begin(clock.now);
  std::uint64_t running_seen = 0, late_wakes = 0;
  for (int k = 0; k < 6000 && teleop.state() != RunState::safe_stop; ++k) {
    // Every 10th cycle in operation wakes 300, 650 or 950 us late, the next on time.
    const bool late = teleop.state() == RunState::running && k % 10 == 5;
    const std::int64_t lateness = late ? std::int64_t{300'000} + (k / 10 % 3) * 325'000 : 0;
    late_wakes += late ? 1 : 0;
    clock.now = scheduled + lateness;
    for (auto& b : buses) b.bus->set_time_ns(clock.now);  // as the runner does before each cycle
    teleop.cycle(scheduled);
    const std::uint64_t running = teleop.totals().running_cycles;
    audit.observe(emulator.plant(), teleop.energy(), running != running_seen);
    running_seen = running;
    scheduled += period;
  }
  ASSERT_EQ(teleop.state(), RunState::running) << teleop.stop_message();
  EXPECT_GT(late_wakes, 500U);
  EXPECT_EQ(teleop.totals().missed_feedback, 0U);
  ASSERT_EQ(teleop.bus_timelines().size(), 1U);
  EXPECT_GT(emulator.counters().syncs_without_rpdo, 100U) << "the case under test happened";
  EXPECT_GE(teleop.bus_timelines()[0].late_rpdos, emulator.counters().syncs_without_rpdo);
  EXPECT_LE(audit.max_energy_created_J(), 0.0);
}

// paper-sim.yaml with its sim.bus response replaced, read as teleopd reads a file (the schedule
// checked, the deadline derived from it).
config::TeleopdConfig paper_config_with_response(const std::string& response) {
  std::ifstream in(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  const std::string from = "response_us: {mean: 150, jitter: 50}";
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "paper-sim.yaml has no " << from;
  if (at != std::string::npos) text.replace(at, from.size(), "response_us: " + response);
  auto c = config::parse_teleopd_config(text, "paper-sim.yaml");
  c.telemetry.status_socket.clear();
  // Only the cyclic frames, as the analysis has them (docs/design.md "CAN schedule": heartbeats
  // are not in it): no heartbeats. The drives arm their heartbeat consumer at teleopd's first
  // heartbeat (CiA 301), so without one they do not expect any; their SYNC and RPDO monitors run.
  c.canopen.master_heartbeat_ms = 0;
  c.canopen.drive_heartbeat_ms = 0;
  return c;
}

struct FrameFigures {
  std::string label;
  config::FrameRole role;
  double analysed_us;
  double simulated_us;  // < 0: never on the wire
};

// Per cyclic frame of the bus: the analysis's latest end after teleopd's SYNC write, and the
// longest the timed bus took from the SYNC's send() to that frame's end, over `cycles` cycles of
// operation (the start-up's SDO transfers are not cyclic frames: not measured).
std::vector<FrameFigures> analysed_and_simulated(const config::TeleopdConfig& config, std::uint64_t cycles,
                                                 const char* what) {
  const config::CanScheduleReport report = config::can_schedule(config);
  const auto run = testing::run_timed_bus(config, cycles, 1, testing::Measured::from_running);
  EXPECT_EQ(run.stop_cause, StopCause::none) << what;
  EXPECT_GT(run.running_cycles, cycles - 1000) << what;
  EXPECT_EQ(run.missed_feedback, 0U) << what;
  std::vector<FrameFigures> out;
  EXPECT_EQ(report.buses.size(), run.max_sync_to_end_us.size());
  for (std::size_t b = 0; b < report.buses.size() && b < run.max_sync_to_end_us.size(); ++b) {
    std::printf("%s, bus %s (feedback deadline %lld us):\n", what, report.buses[b].bus.c_str(),
                static_cast<long long>(report.feedback_deadline_ns / 1000));
    for (const config::AnalysedFrame& f : report.buses[b].frames) {
      const auto& ids = run.max_sync_to_end_us[b];
      const auto it = ids.find(f.cob_id);
      const double simulated = it == ids.end() ? -1.0 : it->second;
      out.push_back({f.label, f.role, static_cast<double>(f.latest_end_ns) / 1e3, simulated});
      std::printf("  %-16s 0x%03X: analysed %7.3f us, simulated max %7.3f us (analysed / simulated %.3f)\n",
                  f.label.c_str(), unsigned{f.cob_id}, out.back().analysed_us, simulated,
                  simulated > 0 ? out.back().analysed_us / simulated : 0.0);
    }
  }
  return out;
}

// The analysis of --check-config (Davis et al.'s, docs/design.md "CAN schedule") against the
// timed bus's truth, per cyclic frame, over 10^5 cycles: with the drives' jitter (the embedded
// default's 150 +- 50 us) the analysed worst case is never below the longest the wire took. The
// analysis is sound, not only plausible.
TEST(TimedBus, TheAnalysedWorstCaseIsNeverBelowTheSimulatedMax) {
  const auto config = paper_config_with_response("{mean: 150, jitter: 50}");
  const auto frames = analysed_and_simulated(config, 100'000, "150 +- 50 us");
  ASSERT_FALSE(frames.empty());
  for (const FrameFigures& f : frames) {
    EXPECT_GT(f.simulated_us, 0.0) << f.label << " never on the wire";
    EXPECT_GE(f.analysed_us, f.simulated_us) << f.label;
  }
}

// Without jitter every cycle is the same, so the simulated max is the one case there is: the
// analysis is within 10 % above it for the feedback (measured: 350 / 320, 465 / 423, 560 / 511 us,
// 9.4 to 9.9 % above; the last's 49 us: the SYNC's 17 below, the TPDOs' worst-case stuffing, 10, 12
// and 7 bits more than they have, and its 3-bit intermission).
// Not for the SYNC itself: 85 against 68 us, 25 % above, all of it accounted for here: the
// analysis takes one adapter latency for both ways (a sim bus's: the slower, sim.bus's 30 us
// receive) where the SYNC waits the 20 us transmit, the worst-case formula's 55 bits against its
// real 51, and those 55 count the 3-bit intermission the bus measures its end of frame without.
// Nor for the RPDOs: the analysis queues them at the feedback deadline plus the compute budget,
// the latest a cycle with a frame missing sends them; the cycle sends them as soon as the feedback
// is complete, which it always is here (their figures are printed, and bounded).
TEST(TimedBus, WithoutJitterTheAnalysisIsWithinTenPercentOfTheSimulation) {
  const auto config = paper_config_with_response("{mean: 150, jitter: 0}");
  const auto frames = analysed_and_simulated(config, 100'000, "150 +- 0 us");
  ASSERT_FALSE(frames.empty());
  int feedback = 0;
  for (const FrameFigures& f : frames) {
    EXPECT_GT(f.simulated_us, 0.0) << f.label << " never on the wire";
    EXPECT_GE(f.analysed_us, f.simulated_us) << f.label;
    if (f.role == config::FrameRole::feedback) {
      ++feedback;
      EXPECT_LE(f.analysed_us, 1.10 * f.simulated_us) << f.label;
    }
  }
  EXPECT_EQ(feedback, 3);
  const FrameFigures& sync = frames.front();
  ASSERT_EQ(sync.role, config::FrameRole::sync);
  const double adapter_us = static_cast<double>(config::can_schedule(config).buses[0].adapter_latency_ns) / 1e3;
  const double worst_bits = drivers::worst_case_frame_bits(0, drivers::CanIdFormat::standard_11bit);
  EXPECT_EQ(adapter_us, 30.0);
  EXPECT_EQ(worst_bits - frame_us(0x080, 0), 4.0) << "stuff bits the SYNC does not have";
  EXPECT_DOUBLE_EQ(sync.analysed_us, adapter_us + worst_bits);
  EXPECT_DOUBLE_EQ(sync.simulated_us, config.sim_bus.adapter_tx_us + frame_us(0x080, 0) - drivers::kIntermissionBits);
}

}  // namespace
}  // namespace teleop::daemon

namespace teleop::daemon {
namespace {

// lab-2dof.yaml as teleopd reads it (its drives declare response_us [100, 200]: the analysis
// derives a 710 us deadline), played by emulated devices that answer `mean` +- `jitter` us after
// the SYNC, behind a host adapter of 20 us each way (the schedule's default adapter latency).
config::TeleopdConfig lab_config_answering(double mean_us, double jitter_us) {
  auto c = config::load_teleopd_config(std::string(TELEOP_SOURCE_DIR) + "/config/examples/lab-2dof.yaml");
  c.telemetry.status_socket.clear();
  c.sim_bus.adapter_tx_us = 20.0;
  c.sim_bus.adapter_rx_us = 20.0;
  c.sim_bus.response = {.mean_us = mean_us, .jitter_us = jitter_us};
  return c;
}

constexpr std::uint64_t kLabCycles = 20'000;  // 20 s of §V's motion, lab-2dof's duration

// Issue 22's case: drives that answer 150 +- 50 us after the SYNC. With the deadline derived from
// the schedule (710 us) every cycle's feedback is in time; with the old fixed 500 us, can1's last
// TPDO (two drives and the force sensor, by arbitration after ~420 us of frames) is late in nearly
// every cycle, held, and the run safe-stops after max_missed_cycles. The same drives, the same
// plant: only the deadline differs.
TEST(TimedBus, LabTwoDofAtOneFiftyMicrosecondsHoldsFeedbackOnlyWithTheDerivedDeadline) {
  const auto derived = lab_config_answering(150.0, 50.0);
  ASSERT_TRUE(derived.canopen.feedback_deadline_derived);
  ASSERT_EQ(derived.canopen.feedback_deadline_us, 710U);
  const auto run = testing::run_timed_bus(derived, kLabCycles);
  EXPECT_EQ(run.stop_cause, StopCause::none);
  EXPECT_GT(run.running_cycles, kLabCycles - 100);
  EXPECT_EQ(run.missed_feedback, 0U);
  EXPECT_LE(run.energy_created_J, 0.0);
  ASSERT_EQ(run.timelines.size(), 2U);
  EXPECT_LT(run.timelines[1].sync_to_feedback.max_us(), 710.0);
  EXPECT_GT(run.timelines[1].sync_to_feedback.max_us(), 500.0) << "the case under test: past the old deadline";

  auto fixed = derived;  // the old default
  fixed.canopen.feedback_deadline_us = 500;
  fixed.canopen.feedback_deadline_derived = false;
  const auto old = testing::run_timed_bus(fixed, kLabCycles);
  // Start-up waits for one cycle whose feedback is all in time: there is none, so it times out,
  // naming the drive whose TPDO came too late (can1's second drive, node 4, behind node 3's).
  EXPECT_EQ(old.stop_cause, StopCause::startup_timeout);
  EXPECT_EQ(old.running_cycles, 0U);
  EXPECT_EQ(old.stop_message,
            "start-up did not complete in time: slave axis 1: no feedback within the feedback deadline (500 us after "
            "the SYNC) in any cycle: silent, or answering later than that (check its response_us and "
            "canopen.feedback_deadline_us against --check-config's timeline)");
  EXPECT_LE(old.energy_created_J, 0.0);
}

// Drives at the vendors' upper figure, 300 us: declared so, lab-2dof is refused by --check-config
// (its RPDOs could end 70 us past the next SYNC: CanScheduleConfig.
// LabTwoDofWithThreeHundredMicrosecondDrivesIsRefusedByItsRpdos). Drives that take 300 us without
// jitter leave the RPDOs in time when the cycle computes at once, as here in virtual time; then the
// analysis's derived deadline (810 us) holds every cycle's feedback and the old 500 us holds none.
TEST(TimedBus, LabTwoDofAtThreeHundredMicrosecondsHoldsFeedbackOnlyWithTheDerivedDeadline) {
  auto c = lab_config_answering(300.0, 0.0);
  for (auto* side : {&c.devices.master, &c.devices.slave}) {
    for (auto& a : *side) a.response = {.best_us = 0, .worst_us = 300, .declared = true};
  }
  c.devices.force_sensor->response = {.best_us = 0, .worst_us = 300, .declared = true};
  const config::CanScheduleReport report = config::analyse_schedule(c, true);
  ASSERT_EQ(report.derived_deadline_ns, 810'000);
  c.canopen.feedback_deadline_us = 810;
  const auto run = testing::run_timed_bus(c, kLabCycles);
  EXPECT_EQ(run.stop_cause, StopCause::none);
  EXPECT_GT(run.running_cycles, kLabCycles - 100);
  EXPECT_EQ(run.missed_feedback, 0U);
  EXPECT_LE(run.energy_created_J, 0.0);
  EXPECT_EQ(run.late_rpdos_plant, 0U);

  c.canopen.feedback_deadline_us = 500;
  const auto old = testing::run_timed_bus(c, kLabCycles);
  EXPECT_EQ(old.stop_cause, StopCause::startup_timeout);
  EXPECT_EQ(old.running_cycles, 0U) << "no cycle's feedback makes 500 us";
  EXPECT_NE(old.stop_message.find("no feedback within the feedback deadline (500 us"), std::string::npos)
      << old.stop_message;
}

}  // namespace
}  // namespace teleop::daemon
