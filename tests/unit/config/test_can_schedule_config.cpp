// The configuration's CAN schedule (can_schedule.hpp): lab-2dof's figures by hand, the derived
// feedback deadline, and the refusals, each next to a config that passes (the positive control).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "teleop/config/can_schedule.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/cia402/boot_plan.hpp"

namespace teleop::config {
namespace {

const std::filesystem::path kExamples = TELEOP_CONFIG_EXAMPLES_DIR;
constexpr std::int64_t kUs = 1000;

std::string lab_text() {
  std::ifstream in(kExamples / "lab-2dof.yaml");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Every occurrence of `from` replaced (at least one).
std::string replaced_all(std::string text, const std::string& from, const std::string& to) {
  std::size_t count = 0;
  for (std::size_t at = 0; (at = text.find(from, at)) != std::string::npos; at += to.size(), ++count) {
    text.replace(at, from.size(), to);
  }
  EXPECT_GT(count, 0U) << from;
  return text;
}

std::string error_of(const std::string& text) {
  try {
    (void)parse_teleopd_config(text, "lab.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

const AnalysedFrame& frame(const BusSchedule& bus, const std::string& label) {
  for (const auto& f : bus.frames) {
    if (f.label == label) return f;
  }
  ADD_FAILURE() << "no frame " << label << " on " << bus.bus;
  return bus.frames.front();
}

// lab-2dof's can1 at 1 Mbit/s (1 us per bit), drives and sensor answering 100..200 us after the
// SYNC's end, adapter latency 20 us (the default). By hand:
//   SYNC (55 bits) queued 0..20: ends by 75.
//   From the SYNC's end, TPDOs queued 100..200:
//     node 3 TPDO1 0x183: blocked by the force TPDO (135, queued as early):  200 + 135 + 115       = 450 -> 525
//     node 4 TPDO1 0x184: the same, node 3's ahead:                          200 + 135 + 115 + 115 = 565 -> 640
//     force TPDO1 0x18A: nothing below it yet, both TPDO1 ahead:            200 + 230 + 135       = 565 -> 640
//   feedback complete: 640 + 20 = 660; derived deadline 660 + 50 = 710; RPDOs queued 760..780:
//     node 3 RPDO1 0x203: blocked by node 4's (queued in the same window):  780 + 95 + 95 = 970
//     node 4 RPDO1 0x204: node 3's ahead:                                    780 + 95 + 95 = 970
//   30 us before the next SYNC.
TEST(CanScheduleConfig, LabTwoDofAtOneFiftyPlusMinusFiftyMatchesTheHandAnalysis) {
  const TeleopdConfig c = parse_teleopd_config(lab_text(), "lab.yaml");
  const CanScheduleReport r = can_schedule(c);
  ASSERT_EQ(r.buses.size(), 2U);
  const BusSchedule& can1 = r.buses[1];
  EXPECT_EQ(frame(can1, "SYNC").latest_end_ns, 75 * kUs);
  EXPECT_EQ(frame(can1, "node 3 TPDO1").latest_end_ns, 525 * kUs);
  EXPECT_EQ(frame(can1, "node 4 TPDO1").latest_end_ns, 640 * kUs);
  EXPECT_EQ(frame(can1, "node 10 force TPDO1").latest_end_ns, 640 * kUs);
  EXPECT_EQ(can1.feedback_complete_ns, 660 * kUs);
  EXPECT_TRUE(r.deadline_derived);
  EXPECT_EQ(r.feedback_deadline_ns, 710 * kUs);
  EXPECT_EQ(c.canopen.feedback_deadline_us, 710U);  // what the cycle uses
  EXPECT_EQ(frame(can1, "node 3 RPDO1").latest_end_ns, 970 * kUs);
  EXPECT_EQ(frame(can1, "node 4 RPDO1").latest_end_ns, 970 * kUs);
  EXPECT_EQ(r.period_ns - can1.last_end_ns(), 30 * kUs);
  // No TPDO2: nobody reads the drives' velocity and the mapping is written.
  for (const auto& f : can1.frames) EXPECT_EQ(f.label.find("TPDO2"), std::string::npos) << f.label;
}

// Drives that take up to 300 us (the vendors' upper figure): by hand on can1, the TPDOs queued
// 0..300 after the SYNC's end give 75 + 300 + 230 + 135 = 740, + 20 = 760, + 50: a derived
// deadline of 810 us. The RPDOs, queued at 860..880, then end at 880 + 95 + 95 = 1070, 70 us into
// the next period: refused, naming the frame and the margin.
TEST(CanScheduleConfig, LabTwoDofWithThreeHundredMicrosecondDrivesIsRefusedByItsRpdos) {
  TeleopdConfig c = parse_teleopd_config(lab_text(), "lab.yaml");
  for (auto* side : {&c.devices.master, &c.devices.slave}) {
    for (auto& a : *side) a.response = {.best_us = 0, .worst_us = 300, .declared = true};
  }
  c.devices.force_sensor->response = {.best_us = 0, .worst_us = 300, .declared = true};
  const CanScheduleReport r = analyse_schedule(c, true);
  EXPECT_EQ(r.derived_deadline_ns, 810 * kUs);
  EXPECT_EQ(r.buses[0].last_end_ns(), 1070 * kUs);

  const std::string text = replaced_all(lab_text(), "response_us: [100, 200]", "response_us: 300");
  EXPECT_EQ(error_of(text),
            "lab.yaml:91:5: buses[0]: found node 1 RPDO1 on the wire until 1070 us after the SYNC, 70 us after the "
            "next SYNC (period 1000 us; feedback deadline 810 us, derived, + 50 us compute), expected every cyclic "
            "frame off the wire before the next SYNC (declare the devices' response_us if they answer faster, put "
            "fewer devices on a bus, raise the bitrate or lower rate_hz)");
}

// A configured deadline is kept when the feedback can make it (660 us: exactly the latest) and
// refused 1 us earlier, naming the frame and by how much.
TEST(CanScheduleConfig, AConfiguredDeadlineBelowTheLatestFeedbackIsRefused) {
  const std::string derived = "  # feedback_deadline_us: absent, derived from the bus schedule";
  const std::string at_latest = replaced_all(lab_text(), derived, "  feedback_deadline_us: 660\n  #");
  const TeleopdConfig c = parse_teleopd_config(at_latest, "lab.yaml");
  EXPECT_FALSE(c.canopen.feedback_deadline_derived);
  EXPECT_EQ(c.canopen.feedback_deadline_us, 660U);
  EXPECT_EQ(can_schedule(c).derived_deadline_ns, 710 * kUs);

  const std::string early = replaced_all(lab_text(), derived, "  feedback_deadline_us: 659\n  #");
  EXPECT_EQ(error_of(early),
            "lab.yaml:159:25: canopen.feedback_deadline_us: found '659', expected a deadline at or after the latest "
            "feedback: on bus can1, node 4 TPDO1 is read at most 660 us after the SYNC, 1 us after this deadline "
            "(leave the key out to derive it: 710 us)");
}

// Feedback that cannot be complete within the period leaves no deadline to derive: a force sensor
// answering up to 900 us after the SYNC's end (75) meets the two TPDO1 of this period and the two
// of the next (queued from 1100): 75 + 900 + 4 x 115 + 135 + 20 (adapter) = 1590 us. Positive
// control: up to 200 us is accepted.
TEST(CanScheduleConfig, FeedbackThatCannotBeCompleteWithinThePeriodIsRefused) {
  const std::string sensor = "node: 10                 # SET\n    response_us: [100, 200]";
  const std::string late = replaced_all(lab_text(), sensor, "node: 10                 # SET\n    response_us: 900");
  EXPECT_EQ(error_of(late),
            "lab.yaml:92:5: buses[1]: found feedback complete at 1590 us after the SYNC (node 10 force TPDO1 + "
            "adapter latency), 640 us past the derived feedback deadline's limit, the period (1000 us at rate_hz "
            "1000); expected feedback that can be complete within the period (declare the devices' response_us if "
            "they answer faster, put fewer devices on a bus, raise the bitrate or lower rate_hz)");
  const std::string fine = replaced_all(lab_text(), sensor, "node: 10                 # SET\n    response_us: 200");
  EXPECT_EQ(error_of(fine), "accepted");
}

// TPDO2 is on the bus where a drive's velocity is used (then it is feedback, and the analysis
// waits for it), or where teleopd does not write the mapping (then nobody reads it, but it is
// counted); off otherwise. The boot plan disables it through 0x1801:01 bit 31.
TEST(CanScheduleConfig, Tpdo2IsOnTheBusOnlyWhereItIsReadOrCannotBeTurnedOff) {
  // With 150 +- 50 us drives a third TPDO on can1 pushes its RPDOs past the next SYNC: faster ones.
  const std::string fast = replaced_all(lab_text(), "response_us: [100, 200]", "response_us: [50, 100]");
  const std::string velocity = replaced_all(
      fast, "      - {bus: can1, node: 3, counts_per_unit: 2607.594,",
      "      - {bus: can1, node: 3, use_drive_velocity: true, counts_per_unit: 2607.594,");
  const TeleopdConfig c = parse_teleopd_config(velocity, "lab.yaml");
  EXPECT_EQ(bus_load(c, c.buses[1]).bits_per_cycle, 610U + 115U);
  const BusSchedule can1 = can_schedule(c).buses[1];
  EXPECT_EQ(frame(can1, "node 3 TPDO2").role, FrameRole::feedback);
  EXPECT_TRUE(c.drive_config(false, 0).tpdo2);
  EXPECT_FALSE(c.drive_config(false, 1).tpdo2);

  const auto tpdo2_writes = [](const drivers::cia402::DriveConfig& d) {
    std::vector<std::uint32_t> values;
    for (const auto& t : drivers::cia402::make_boot_plan(d).transfers) {
      if (t.index == drivers::cia402::object::tpdo_communication_of(2) && t.subindex == 1) values.push_back(t.value);
    }
    return values;
  };
  EXPECT_EQ(tpdo2_writes(c.drive_config(false, 1)), std::vector<std::uint32_t>{0x80000284U});  // disabled, only
  EXPECT_EQ(tpdo2_writes(c.drive_config(false, 0)), (std::vector<std::uint32_t>{0x80000283U, 0x283U}));

  const std::string own_mapping = replaced_all(fast, "write_pdo_mapping: true ", "write_pdo_mapping: false");
  const TeleopdConfig o = parse_teleopd_config(own_mapping, "lab.yaml");
  EXPECT_EQ(bus_load(o, o.buses[1]).bits_per_cycle, 840U);
  EXPECT_EQ(frame(can_schedule(o).buses[1], "node 4 TPDO2").role, FrameRole::unread);
  EXPECT_NE(describe(o).find("node 4 TPDO2: on the bus, read by nobody: write_pdo_mapping is false"), std::string::npos);
}

TEST(CanScheduleConfig, AResponseRangeMustBeOrdered) {
  const std::string text = replaced_all(lab_text(), "node: 10                 # SET\n    response_us: [100, 200]",
                                        "node: 10                 # SET\n    response_us: [200, 100]");
  EXPECT_EQ(error_of(text), "lab.yaml:100:18: devices.force_sensor.response_us: found a list, expected [best, "
                            "worst] with best <= worst");
}

}  // namespace
}  // namespace teleop::config
