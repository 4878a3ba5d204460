#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleop/daemon/trace_writer.hpp"

namespace teleop::daemon {
namespace {

CycleSample sample() {
  CycleSample s;
  s.cycle = 41;
  s.time_ns = 5'012'345'678;
  s.state = RunState::running;
  s.station = control::StationState::engaged;
  s.joints = 1;
  s.master_position[0] = 0.125;
  s.slave_position[0] = -0.0625;
  s.interaction_force[0] = 1.5;
  s.master_torque[0] = -0.25;
  s.slave_torque[0] = 0.75;
  s.tank = 2.0;
  s.damping = 0.0;
  s.torque_scale = 1.0;
  s.reclaimed = 0.001;
  s.damper_extracted = 0.5;
  s.injected_master = 0.2;
  s.injected_slave = 0.3;
  s.wakeup_latency_ns = 12'345;
  s.compute_ns = 7'001;
  s.feedback_arrival_ns = 250'000;
  s.missed_feedback = 1;
  s.overrun_periods = 2;
  return s;
}

TEST(TraceWriter, HeaderForOneJointUsesSec5Names) {
  EXPECT_EQ(
      TraceWriter::header(1),
      "time_s,master_position_m,slave_position_m,environment_force_N,master_force_N,slave_force_N,"
      "tank_J,damping,torque_scale,reclaimed_J,damper_energy_J,injected_master_J,injected_slave_J,"
      "wakeup_latency_us,compute_us,feedback_arrival_us,missed_feedback,overrun_periods,state,"
      "cycle,station\n");
}

TEST(TraceWriter, HeaderForTwoJointsHasSuffixes) {
  const std::string h = TraceWriter::header(2);
  EXPECT_EQ(
      h.rfind(
          "time_s,master_position_m_0,master_position_m_1,slave_position_m_0,slave_position_m_1,"
          "environment_force_N_0,environment_force_N_1,master_force_N_0,master_force_N_1,"
          "slave_force_N_0,slave_force_N_1,tank_J,",
          0),
      0u)
      << h;
}

TEST(TraceWriter, Row) {
  EXPECT_EQ(TraceWriter::row(sample(), 1, 4'000'000'000),
            "1.012345,0.125,-0.0625,1.5,-0.25,0.75,2,0,1,0.001,0.5,0.2,0.3,12.345,7.001,250.000,1,"
            "2,running,41,engaged\n");
  CycleSample s = sample();
  s.feedback_arrival_ns = -1;
  s.state = RunState::safe_stop;
  s.station = control::StationState::disengaged;
  const std::string r = TraceWriter::row(s, 1, 5'012'345'678);
  EXPECT_EQ(r.substr(0, 9), "0.000000,");
  EXPECT_NE(r.find(",-1,1,2,safe_stop,41,disengaged\n"), std::string::npos) << r;
}

TEST(TraceWriter, RowWithFewerJointsLeavesCellsEmpty) {
  CycleSample s = sample();
  const std::string r = TraceWriter::row(s, 2, s.time_ns);
  EXPECT_EQ(r.rfind("0.000000,0.125,,-0.0625,,1.5,,-0.25,,0.75,,2,", 0), 0u) << r;
}

TEST(TraceWriter, WritesHeaderAndRowsRelativeToFirstSample) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("teleop-trace-" + std::to_string(::getpid()) + ".csv");
  {
    TraceWriter w(path.string(), 1);
    CycleSample s = sample();
    ASSERT_TRUE(w.write(s));
    s.time_ns += 1'000'000;
    s.cycle += 1;
    ASSERT_TRUE(w.write(s));
    ASSERT_TRUE(w.flush());
    EXPECT_EQ(w.rows(), 2u);
  }
  std::ifstream in(path);
  std::string header, row1, row2, extra;
  std::getline(in, header);
  std::getline(in, row1);
  std::getline(in, row2);
  EXPECT_FALSE(std::getline(in, extra));
  EXPECT_EQ(header + "\n", TraceWriter::header(1));
  EXPECT_EQ(row1.substr(0, 9), "0.000000,");
  EXPECT_EQ(row2.substr(0, 9), "0.001000,");
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace teleop::daemon
