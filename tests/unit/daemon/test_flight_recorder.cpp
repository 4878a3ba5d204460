// The flight recorder's ring and its file (flight_recorder.hpp, flight_recorder_file.hpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "allocation_counter.hpp"
#include "teleop/daemon/flight_recorder.hpp"
#include "teleop/daemon/flight_recorder_file.hpp"

namespace teleop::daemon {
namespace {

// Records cycles first..last (1 ms apart), the last with `cause`.
void record(FlightRecorder& r, std::uint64_t first, std::uint64_t last, StopCause cause = StopCause::none) {
  for (std::uint64_t c = first; c <= last; ++c) {
    FlightRow* row = r.begin_row();
    ASSERT_NE(row, nullptr) << "cycle " << c;
    row->cycle = c;
    row->time_ns = static_cast<std::int64_t>(c) * 1'000'000;
    row->joints = 1;
    row->master_axes = row->slave_axes = 1;
    row->slave_position[0] = 1e-3 * static_cast<double>(c);
    if (c == last) row->cause = cause;
    r.commit();
  }
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  for (std::string f; std::getline(s, f, ',');) out.push_back(f);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

TEST(FlightRecorder, KeepsTheLastCyclesUpToTheStopOldestFirst) {
  FlightRecorder r(3);
  record(r, 1, 4);
  EXPECT_FALSE(r.frozen());
  EXPECT_EQ(r.rows().size(), 0u) << "nothing to read while the cycle records";
  record(r, 5, 5, StopCause::bus_off);
  ASSERT_TRUE(r.frozen());
  const auto rows = r.rows();
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].cycle, 3u);
  EXPECT_EQ(rows[1].cycle, 4u);
  EXPECT_EQ(rows[2].cycle, 5u);
  EXPECT_EQ(rows[2].cause, StopCause::bus_off);
  EXPECT_EQ(r.origin_ns(), 1'000'000) << "the first row ever";
}

TEST(FlightRecorder, FrozenItRecordsNothingUntilReleasedThenStartsEmpty) {
  FlightRecorder r(4);
  record(r, 1, 2, StopCause::operator_stop);
  testing::AllocationScope scope;
  EXPECT_EQ(r.begin_row(), nullptr);
  r.commit();
  EXPECT_EQ(r.begin_row(), nullptr);
  EXPECT_EQ(r.missed(), 2u);
  EXPECT_EQ(r.rows().size(), 2u) << "the frozen rows stay as they were";
  r.release();
  EXPECT_FALSE(r.frozen());
  record(r, 10, 11, StopCause::shutdown);
  EXPECT_EQ(scope.count(), 0u) << "recording allocates nothing";
  ASSERT_EQ(r.rows().size(), 2u);
  EXPECT_EQ(r.rows()[0].cycle, 10u);
}

TEST(FlightRecorder, NoCapacityRecordsNothing) {
  FlightRecorder r(0);
  EXPECT_EQ(r.begin_row(), nullptr);
  r.commit();
  EXPECT_FALSE(r.frozen());
}

TEST(FlightRecorderFile, OneRowPerCycleUnderTheHeaderAndItsColumns) {
  FlightRecorder r(8);
  record(r, 1, 4);
  {
    FlightRow* row = r.begin_row();
    row->cycle = 5;
    row->time_ns = 5'500'000;
    row->joints = 1;
    row->master_axes = row->slave_axes = 1;
    row->state = RunState::safe_stop;
    row->station = control::StationState::aligning;
    row->held_cycles = {0, 4};
    row->cause = StopCause::feedback_lost;
    row->cause_axis = 1;  // the slave's
    r.commit();
  }
  const std::string header = last_stop_header(r, "feedback lost: slave axis 0");
  EXPECT_EQ(header.rfind("# {\"cause\": \"feedback lost\", \"cycle\": 5, \"time_s\": 0.0045, \"axis\": \"slave axis 0\", "
                         "\"message\": \"feedback lost: slave axis 0\", \"rows\": 5, \"joints\": 1, \"missed_cycles\": 0, "
                         "\"written_utc\": \"",
                         0),
            0u)
      << header;
  const auto names = fields(last_stop_columns(1).substr(0, last_stop_columns(1).size() - 1));
  std::string text = last_stop_row(r.rows()[4], 1, r.origin_ns());
  ASSERT_EQ(text.back(), '\n');
  text.pop_back();
  const auto row = fields(text);
  ASSERT_EQ(names.size(), row.size());
  auto at = [&](const std::string& name) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] == name) return row[i];
    }
    ADD_FAILURE() << "no column " << name;
    return std::string();
  };
  EXPECT_EQ(at("time_s"), "0.0045");
  EXPECT_EQ(at("cycle"), "5");
  EXPECT_EQ(at("state"), "safe_stop");
  EXPECT_EQ(at("station"), "aligning");
  EXPECT_EQ(at("master_held_cycles"), "0");
  EXPECT_EQ(at("slave_held_cycles"), "4");
  EXPECT_EQ(at("stop_cause"), "feedback lost");
  EXPECT_EQ(at("stop_axis"), "slave axis 0");
}

TEST(FlightRecorderFile, SeveralJointsAndAMissingSideKeepEveryRowAsWideAsItsColumns) {
  FlightRecorder r(2);
  FlightRow* row = r.begin_row();
  row->cycle = 1;
  row->joints = 2;
  row->master_axes = 2;  // role master: no slave drive here
  row->cause = StopCause::peer_lost;
  r.commit();
  const std::string columns = last_stop_columns(2);
  EXPECT_NE(columns.find("master_position_m_0,master_position_m_1,"), std::string::npos) << columns;
  const auto names = fields(columns.substr(0, columns.size() - 1));
  const auto values = fields(last_stop_row(r.rows()[0], 2, 0).substr(0, last_stop_row(r.rows()[0], 2, 0).size() - 1));
  ASSERT_EQ(names.size(), values.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i].rfind("slave_held_cycles", 0) == 0 || names[i].rfind("slave_force_actual_N", 0) == 0) {
      EXPECT_EQ(values[i], "") << names[i];
    }
    if (names[i].rfind("master_held_cycles", 0) == 0) {
      EXPECT_EQ(values[i], "0") << names[i];
    }
  }
  EXPECT_EQ(values.back(), "") << "peer lost names no axis";
}

// A drive that sends no TPDO2 (its velocity read by nobody, the mapping written) reports no torque
// actual: its cell is empty, not a torque of 0; the other side's, which came, is written.
TEST(FlightRecorderFile, ATorqueActualThatDidNotComeIsAnEmptyCell) {
  FlightRecorder r(2);
  FlightRow* row = r.begin_row();
  row->cycle = 1;
  row->joints = 1;
  row->master_axes = row->slave_axes = 1;
  row->master_torque_actual[0] = std::numeric_limits<double>::quiet_NaN();
  row->slave_torque_actual[0] = 0.25;
  row->cause = StopCause::operator_stop;
  r.commit();
  const std::string columns = last_stop_columns(1);
  const auto names = fields(columns.substr(0, columns.size() - 1));
  const std::string text = last_stop_row(r.rows()[0], 1, 0);
  const auto values = fields(text.substr(0, text.size() - 1));
  ASSERT_EQ(names.size(), values.size());
  const auto value_of = [&](const std::string& name) {
    const auto at = std::find(names.begin(), names.end(), name);
    EXPECT_NE(at, names.end()) << name;
    return at == names.end() ? std::string("(no column)") : values[static_cast<std::size_t>(at - names.begin())];
  };
  EXPECT_EQ(value_of("master_force_actual_N"), "");
  EXPECT_EQ(value_of("slave_force_actual_N"), "0.25");
}

// The writer puts a cause's text in its column unquoted: every cause's text must keep the row
// as wide as its columns (no comma, no quote, no line break).
TEST(FlightRecorderFile, EveryCausesTextFitsItsColumnUnquoted) {
  const auto width = fields(last_stop_columns(1).substr(0, last_stop_columns(1).size() - 1)).size();
  // Positive control: a cause with a comma in its text would widen the row by one.
  EXPECT_EQ(fields(std::string(width - 2, ',') + "a cause, with a comma,").size(), width + 1);
  for (auto c = static_cast<std::uint8_t>(StopCause::startup_failed);
       c <= static_cast<std::uint8_t>(StopCause::joint_limit); ++c) {
    FlightRow row;
    row.joints = 1;
    row.cause = static_cast<StopCause>(c);
    std::string text = last_stop_row(row, 1, 0);
    text.pop_back();
    const auto values = fields(text);
    EXPECT_EQ(values.size(), width) << to_string(row.cause);
    EXPECT_EQ(values[width - 2], to_string(row.cause));
    EXPECT_EQ(std::string(to_string(row.cause)).find_first_of("\"\n"), std::string::npos) << to_string(row.cause);
  }
}

TEST(FlightRecorderFile, WritesAFrozenRecorderAndRefusesOneWithoutAStop) {
  const auto dir = std::filesystem::temp_directory_path() / ("teleop-flight-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "last-stop.csv").string();
  FlightRecorder r(4);
  record(r, 1, 3);
  std::string error;
  EXPECT_FALSE(write_last_stop(path, r, "", error));
  EXPECT_EQ(error, "the flight recorder holds no stop");
  EXPECT_FALSE(std::filesystem::exists(path));
  record(r, 4, 4, StopCause::tank_violation);
  ASSERT_TRUE(write_last_stop(path, r, "energy tank below its minimum", error)) << error;
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 2u + 4u);
  EXPECT_EQ(lines[1], last_stop_columns(1).substr(0, last_stop_columns(1).size() - 1));
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  EXPECT_FALSE(write_last_stop((dir / "no-such-dir" / "last-stop.csv").string(), r, "", error));
  EXPECT_NE(error.find("cannot create "), std::string::npos) << error;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace teleop::daemon
