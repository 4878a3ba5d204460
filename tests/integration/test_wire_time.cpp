// teleopd's cycle and the emulated devices on the timed MemoryBus (docs/design.md "The timed
// bus"): the wire's times against the frames' exact lengths, and late RPDOs, forced by devices that
// answer late in the period, counted by teleopd as by the plant and creating no energy.
#include <gtest/gtest.h>

#include <string>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/bus_load.hpp"
#include "timed_bus_run.hpp"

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

// The embedded default's wire: every cyclic frame is seen, the SYNC takes at least the adapter
// and its own bits, each TPDO at least the fastest answer after the SYNC and its own bits, and no
// feedback misses the 800 µs deadline.
TEST(TimedBus, TheEmbeddedDefaultsFramesTakeTheirWireTimeAndArriveInTime) {
  const auto config = paper_config();
  ASSERT_GT(config.sim_bus.response.mean_us, 0.0);
  const auto run = testing::run_timed_bus(config, 3000);
  ASSERT_EQ(run.max_sync_to_end_us.size(), 1U);
  const auto& ids = run.max_sync_to_end_us[0];
  for (const std::uint32_t id : {0x080U, 0x181U, 0x182U, 0x281U, 0x282U, 0x18AU, 0x201U, 0x202U}) {
    EXPECT_TRUE(ids.contains(id)) << std::hex << id;
  }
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
  config.sim_bus.response = {.mean_us = 300.0, .jitter_us = 100.0};
  config.canopen.feedback_deadline_us = 980;
  const auto run = testing::run_timed_bus(config, 5000);
  ASSERT_EQ(run.timelines.size(), 1U);
  const auto& t = run.timelines[0];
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

}  // namespace
}  // namespace teleop::daemon
