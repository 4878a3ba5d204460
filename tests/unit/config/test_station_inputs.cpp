// station.engage: input with station.inputs (a bit of a drive's 0x60FD in its TPDO3) and
// sim.inputs: what the reader accepts, what it refuses and how it says so (file:line:col, key,
// found, expected), and that the drive's boot plan, the CAN schedule and the bus load count the
// new frame on that drive only.
#include <gtest/gtest.h>

#include <algorithm>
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

std::string lab_text() {
  std::ifstream in(kExamples / "lab-2dof.yaml");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// lab-2dof with its station's engage line replaced by `station` (indented two spaces per line).
std::string with_station(const std::string& station, const std::string& sim = "") {
  std::string text = lab_text();
  const std::string from = "  engage: at_start ";
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos);
  text.replace(at, from.size(), station + "\n  #");
  return text + sim;
}

std::string error_of(const std::string& text) {
  try {
    (void)parse_teleopd_config(text, "lab.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

constexpr const char* kDeadman = "  engage: input\n  inputs:\n    deadman: {axis: master 1, bit: 16}";

TEST(StationInputs, ADeadmanOnAMasterDriveIsReadAndItsDriveSendsTpdo3) {
  const TeleopdConfig c = parse_teleopd_config(with_station(kDeadman), "lab.yaml");
  EXPECT_TRUE(c.engage_by_input);
  ASSERT_TRUE(c.station_inputs.deadman);
  EXPECT_EQ(*c.station_inputs.deadman, (StationInput{.master = true, .joint = 1, .bit = 16}));
  EXPECT_FALSE(c.station_inputs.clutch);
  EXPECT_TRUE(c.drive_config(true, 1).tpdo3);
  EXPECT_FALSE(c.drive_config(true, 0).tpdo3);
  EXPECT_FALSE(c.drive_config(false, 1).tpdo3);
  // The boot plan maps 0x60FD into TPDO3 (0x1A02) on that drive only, COB-ID 0x380 + node.
  const auto tpdo3_writes = [](const drivers::cia402::DriveConfig& d) {
    std::vector<std::uint32_t> out;
    for (const auto& t : drivers::cia402::make_boot_plan(d).transfers) {
      if (t.index == drivers::canopen::object::tpdo_mapping_of(3) && t.subindex == 1) out.push_back(t.value);
      if (t.index == drivers::canopen::object::tpdo_communication_of(3) && t.subindex == 1) out.push_back(t.value);
    }
    return out;
  };
  EXPECT_EQ(tpdo3_writes(c.drive_config(true, 1)), (std::vector<std::uint32_t>{0x80000382U, 0x60FD0020U, 0x382U}));
  EXPECT_TRUE(tpdo3_writes(c.drive_config(true, 0)).empty());
}

// The schedule and the bus load count the drive's TPDO3 (8 + 4 bytes' worth of bits) as feedback:
// the bus's feedback ends later than without it.
TEST(StationInputs, TheScheduleAndTheBusLoadCountTheTpdo3) {
  const TeleopdConfig with = parse_teleopd_config(with_station(kDeadman), "lab.yaml");
  const TeleopdConfig without = parse_teleopd_config(lab_text(), "lab.yaml");
  const auto schedule = analyse_schedule(with, true), plain = analyse_schedule(without, true);
  const BusSchedule& can0 = schedule.buses[0];
  ASSERT_EQ(can0.bus, "can0");
  const auto t3 = std::find_if(can0.frames.begin(), can0.frames.end(), [](const AnalysedFrame& f) { return f.label == "node 2 TPDO3"; });
  ASSERT_NE(t3, can0.frames.end()) << "the schedule has no TPDO3 for node 2";
  EXPECT_EQ(t3->cob_id, 0x382U);
  EXPECT_EQ(t3->role, FrameRole::feedback);
  EXPECT_EQ(can0.frames.size(), plain.buses[0].frames.size() + 1);
  EXPECT_GT(can0.feedback_alone_ns, plain.buses[0].feedback_alone_ns) << "TPDO3 is feedback the cycle waits for";
  EXPECT_EQ(schedule.buses[1].frames.size(), plain.buses[1].frames.size()) << "no TPDO3 on can1 (no input there)";
  const auto load = bus_load(with, with.buses[0]), plain_load = bus_load(without, without.buses[0]);
  EXPECT_GT(load.load_fraction, plain_load.load_fraction);
}

TEST(StationInputs, AClutchIsReadWithTheSameShape) {
  const TeleopdConfig c = parse_teleopd_config(
      with_station(std::string(kDeadman) + "\n    clutch: {axis: master 1, bit: 17}"), "lab.yaml");
  ASSERT_TRUE(c.station_inputs.clutch);
  EXPECT_EQ(*c.station_inputs.clutch, (StationInput{.master = true, .joint = 1, .bit = 17}));
}

// The clutch is one teleopd's only for now: its pedal with role master is refused, naming it.
TEST(StationInputs, AClutchPedalWithARoleIsRefused) {
  std::ifstream in(kExamples / "lab-2pc-master.yaml");
  std::stringstream text;
  text << in.rdbuf();
  const std::string with_pedal = text.str() + "station:\n  inputs:\n    clutch: {axis: master 0, bit: 17}\n";
  const std::string error = error_of(with_pedal);
  EXPECT_NE(error.find("station.inputs.clutch.axis"), std::string::npos) << error;
  EXPECT_NE(error.find("no clutch input with role master or slave"), std::string::npos) << error;
  // The control: the same pedal on one teleopd (lab-2dof) is taken.
  EXPECT_EQ(error_of(with_station("  inputs:\n    clutch: {axis: master 0, bit: 17}")), "accepted");
}

TEST(StationInputs, RefusalsNameTheKeyWhereAndWhatWasExpected) {
  const auto refused = [](const std::string& station, const std::string& sim = "") { return error_of(with_station(station, sim)); };
  EXPECT_EQ(refused("  engage: input"),
            "lab.yaml:168:11: station.engage: found 'input', expected at_start or command, or "
            "station.inputs.deadman: {axis, bit} with input");
  EXPECT_EQ(refused("  engage: command\n  inputs:\n    deadman: {axis: master 1, bit: 16}"),
            "lab.yaml:168:11: station.engage: found 'command', expected input (a dead-man input is configured: "
            "station.inputs.deadman)");
  EXPECT_EQ(refused("  engage: input\n  inputs:\n    deadman: {axis: master 2, bit: 16}"),
            "lab.yaml:170:21: station.inputs.deadman.axis: found 'master 2', expected master N or slave N, an axis "
            "whose drive this teleopd has (master 0..1 or slave 0..1)");
  EXPECT_EQ(refused("  engage: input\n  inputs:\n    deadman: {axis: left 0, bit: 16}"),
            "lab.yaml:170:21: station.inputs.deadman.axis: found 'left 0', expected master N or slave N, an axis "
            "whose drive this teleopd has (master 0..1 or slave 0..1)");
  EXPECT_EQ(refused("  engage: input\n  inputs:\n    deadman: {axis: master 0, bit: 32}"),
            "lab.yaml:170:36: station.inputs.deadman.bit: found '32', expected an integer in [0, 31]");
  EXPECT_EQ(refused("  engage: input\n  inputs:\n    deadman: {axis: master 0, bit: 1}\n    clutch: {axis: master 0, bit: 1}"),
            "lab.yaml:171:35: station.inputs.clutch.bit: found '1', expected another bit than the dead-man input's");
  EXPECT_NE(refused("  engage: input\n  inputs:\n    pedal: {axis: master 0, bit: 1}").find("station.inputs.pedal"),
            std::string::npos);
  EXPECT_EQ(refused(kDeadman, "sim:\n  inputs: [{at_s: -1, axis: master 0, bit: 16, value: true}]\n"),
            "lab.yaml:192:19: sim.inputs[0].at_s: found '-1', expected a plant time >= 0 s");
  EXPECT_EQ(refused(kDeadman, "sim:\n  inputs: [{at_s: 1, axis: slave 2, bit: 16, value: true}]\n"),
            "lab.yaml:192:28: sim.inputs[0].axis: found 'slave 2', expected master N or slave N, an axis whose drive "
            "this teleopd has (master 0..1 or slave 0..1)");
}

TEST(StationInputs, SimInputsAreReadInTimeOrder) {
  const TeleopdConfig c = parse_teleopd_config(
      with_station(kDeadman, "sim:\n  inputs:\n    - {at_s: 2, axis: master 1, bit: 16, value: false}\n"
                             "    - {at_s: 1, axis: master 1, bit: 16, value: true}\n"),
      "lab.yaml");
  ASSERT_EQ(c.sim_inputs.size(), 2u);
  EXPECT_EQ(c.sim_inputs[0], (SimInputEvent{.at_s = 1, .master = true, .joint = 1, .bit = 16, .value = true}));
  EXPECT_EQ(c.sim_inputs[1].at_s, 2.0);
}

}  // namespace
}  // namespace teleop::config
