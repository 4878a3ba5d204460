#pragma once
// What every safety trigger's test asks of the flight recorder (daemon/flight_recorder.hpp): that
// it froze on the stop and holds the cycles up to and including the one that saw the cause, that
// row naming the cause and no row before it, and that last-stop.csv says the same.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "teleop/daemon/flight_recorder.hpp"
#include "teleop/daemon/flight_recorder_file.hpp"

namespace teleop::testing {

// `stop_cycle`: the cycle the test saw the run state change to a stop in (totals().cycles after
// it); `cycles`: every cycle run so far (the recorder was attached before the first).
inline void expect_recorder_ends_at_the_stop(const daemon::FlightRecorder& recorder, std::uint64_t stop_cycle,
                                             std::uint64_t cycles, daemon::StopCause cause, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_TRUE(recorder.frozen()) << "the recorder did not freeze on the stop";
  const auto rows = recorder.rows();
  ASSERT_GT(rows.size(), 0U);
  EXPECT_EQ(rows.size(), std::min<std::uint64_t>(recorder.capacity(), stop_cycle)) << "rows kept";
  const daemon::FlightRow& last = rows[rows.size() - 1];
  EXPECT_EQ(last.cycle, stop_cycle) << "the last row is not the stop's cycle";
  EXPECT_EQ(last.cause, cause) << daemon::to_string(last.cause);
  EXPECT_GE(cycles, stop_cycle);
  EXPECT_EQ(recorder.missed(), cycles - stop_cycle) << "cycles after the stop are not recorded while frozen";
  for (std::size_t i = 0; i + 1 < rows.size(); ++i) {
    EXPECT_EQ(rows[i].cycle + 1, rows[i + 1].cycle) << "row " << i << ": not consecutive";
    EXPECT_EQ(rows[i].cause, daemon::StopCause::none) << "row " << i << " (cycle " << rows[i].cycle << ")";
    if (rows[i].cycle + 1 != rows[i + 1].cycle || rows[i].cause != daemon::StopCause::none) break;
  }
}

// last-stop.csv of the same recorder, read back: its header's cause and cycle, its last row's
// cycle and stop_cause column.
inline void expect_last_stop_file_ends_at_the_stop(const daemon::FlightRecorder& recorder, std::uint64_t stop_cycle,
                                                   daemon::StopCause cause, const std::string& what) {
  SCOPED_TRACE(what);
  const auto path = std::filesystem::temp_directory_path() /
                    ("teleop-last-stop-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "-" +
                     what + ".csv");
  std::string error;
  ASSERT_TRUE(daemon::write_last_stop(path.string(), recorder, "a test's stop", error)) << error;
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  std::filesystem::remove(path);
  ASSERT_GE(lines.size(), 3U);
  const std::string cause_text = daemon::to_string(cause);
  EXPECT_EQ(lines[0].rfind("# {\"cause\": \"" + cause_text + "\", \"cycle\": " + std::to_string(stop_cycle) + ",", 0),
            0U)
      << lines[0];
  EXPECT_EQ(lines.size() - 2, recorder.rows().size());
  // The columns by name: cycle and stop_cause of the last row.
  auto split = [](const std::string& line) {
    std::vector<std::string> out;
    std::stringstream s(line);
    for (std::string field; std::getline(s, field, ',');) out.push_back(field);
    if (!line.empty() && line.back() == ',') out.emplace_back();
    return out;
  };
  const auto names = split(lines[1]);
  const auto last = split(lines.back());
  ASSERT_EQ(names.size(), last.size()) << lines.back();
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == "cycle") {
      EXPECT_EQ(last[i], std::to_string(stop_cycle));
    }
    if (names[i] == "stop_cause") {
      EXPECT_EQ(last[i], cause_text);
    }
  }
  const auto before = split(lines[lines.size() - 2]);
  ASSERT_EQ(names.size(), before.size());
  EXPECT_EQ(before[names.size() - 2], "") << "the row before the stop names no cause";
}

}  // namespace teleop::testing
