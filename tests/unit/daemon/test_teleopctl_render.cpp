#include <gtest/gtest.h>

#include "teleop/daemon/control_client.hpp"

namespace teleop::daemon {
namespace {

TEST(TeleopctlRender, Status) {
  StatusSnapshot s;
  s.state = RunState::degraded;
  s.state_cause = "feedback late on can1";
  s.rate_hz = 1000;
  s.cycles = 60000;
  s.wakeup_latency = {3, 12, 40, 55.5, 60000};
  s.missed_feedback = 4;
  s.overruns = 1;
  s.tank = 0.8;
  s.reclaimed = 0.25;
  s.damper_extracted = 0.125;
  s.injected_master = 0.5;
  s.injected_slave = 0.75;
  EXPECT_EQ(
      render_status(s),
      "state:             degraded\n"
      "cause:             feedback late on can1\n"
      "station:           disengaged (start)\n"
      "rate:              1000 Hz\n"
      "cycles:            60000\n"
      "wake-up latency:   p50 3.0, p99 12.0, p99.9 40.0, max 55.5 µs (60000 samples)\n"
      "compute time:      no samples\n"
      "missed feedback:   4 frames\n"
      "overruns:          1 periods\n"
      "telemetry drops:   0 records\n"
      "tank:              0.8 J\n"
      "energies:          reclaimed 0.25 J, damper 0.125 J, injected master 0.5 J, slave 0.75 J\n");
}

TEST(TeleopctlRender, NoCauseLineWhenRunning) {
  StatusSnapshot s;
  s.state = RunState::running;
  const std::string text = render_status(s);
  EXPECT_EQ(text.find("cause:"), std::string::npos);
  EXPECT_EQ(text.rfind("state:             running\n", 0), 0u);
  EXPECT_EQ(text.find("last stop file:"), std::string::npos);
}

TEST(TeleopctlRender, TheLastStopFileOnceWritten) {
  StatusSnapshot s;
  s.state = RunState::safe_stop;
  s.state_cause = "operator stop";
  s.last_stop_file = "/var/log/teleopd/last-stop.csv";
  EXPECT_NE(render_status(s).find("cause:             operator stop\n"
                                  "last stop file:    /var/log/teleopd/last-stop.csv\n"),
            std::string::npos)
      << render_status(s);
}

}  // namespace
}  // namespace teleop::daemon
