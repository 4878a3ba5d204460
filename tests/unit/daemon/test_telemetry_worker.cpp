#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include "teleop/daemon/telemetry_worker.hpp"
#include "teleop/daemon/trace_writer.hpp"

namespace teleop::daemon {
namespace {

struct Rings {
  SampleRing samples;
  CanLogRing frames;
};

std::filesystem::path temp_dir(const char* name) {
  auto dir = std::filesystem::temp_directory_path() /
             (std::string(name) + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::string read(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

CycleSample sample(std::uint64_t cycle, RunState state = RunState::running) {
  CycleSample s;
  s.cycle = cycle;
  s.time_ns = static_cast<std::int64_t>(cycle) * 1'000'000;
  s.state = state;
  s.wakeup_latency_ns = static_cast<std::int32_t>(1000 * (cycle % 10 + 1));  // 1..10 µs
  s.compute_ns = 20'000;
  s.missed_feedback = cycle % 100 == 0 ? 1 : 0;
  s.overrun_periods = cycle == 50 ? 3 : 0;
  s.tank = 1.0 + static_cast<double>(cycle);
  s.reclaimed = 0.5;
  return s;
}

TEST(TelemetryWorker, DrainsRingsIntoStatisticsAndFiles) {
  auto rings = std::make_unique<Rings>();
  const auto dir = temp_dir("teleop-worker");
  TelemetryOptions opt;
  opt.trace_path = (dir / "trace.csv").string();
  opt.candump_path = (dir / "can.log").string();
  opt.interfaces = {"vcan0"};
  opt.stats_period_s = 0;  // no periodic log in the test output
  {
    TelemetryWorker worker(rings->samples, rings->frames, opt);
    for (std::uint64_t c = 0; c < 200; ++c) ASSERT_TRUE(rings->samples.try_push(sample(c)));
    CanLogRecord r;
    r.frame.id = 0x80;
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(rings->frames.try_push(r));
    while (worker.drain_once() > 0) {
    }
    const TelemetryStats st = worker.snapshot();
    EXPECT_EQ(st.samples, 200u);
    EXPECT_EQ(st.cycles, 200u);
    EXPECT_EQ(st.missed_feedback, 2u);  // cycles 0 and 100
    EXPECT_EQ(st.overruns, 3u);
    EXPECT_EQ(st.frames_logged, 3u);
    EXPECT_EQ(st.wakeup_latency.samples, 200u);
    EXPECT_DOUBLE_EQ(st.wakeup_latency.p50_us, 6.0);  // 1..10 µs uniformly, values on bucket edges
    EXPECT_DOUBLE_EQ(st.wakeup_latency.max_us, 10.0);
    EXPECT_DOUBLE_EQ(st.last.tank, 200.0);

    StatusSnapshot status;
    status.state_cause = "kept";
    worker.fill_status(status);
    EXPECT_EQ(status.state, RunState::running);
    EXPECT_EQ(status.state_cause, "kept");
    EXPECT_EQ(status.cycles, 200u);
    EXPECT_EQ(status.overruns, 3u);
    EXPECT_DOUBLE_EQ(status.tank, 200.0);
    EXPECT_DOUBLE_EQ(status.reclaimed, 0.5);
    worker.stop();  // without start(): a no-op; the destructor flushes via the writers
  }
  const std::string trace = read(dir / "trace.csv");
  EXPECT_EQ(trace.rfind(TraceWriter::header(1), 0), 0u);
  EXPECT_EQ(std::count(trace.begin(), trace.end(), '\n'), 201);
  const std::string can = read(dir / "can.log");
  EXPECT_EQ(std::count(can.begin(), can.end(), '\n'), 3);
  EXPECT_NE(can.find(" vcan0 080#\n"), std::string::npos) << can;
  std::filesystem::remove_all(dir);
}

TEST(TelemetryWorker, ThreadDrainsEverythingBeforeStopReturns) {
  auto rings = std::make_unique<Rings>();
  TelemetryOptions opt;
  opt.stats_period_s = 0;
  opt.log_state_changes = false;
  TelemetryWorker worker(rings->samples, rings->frames, opt);
  worker.start();
  constexpr std::uint64_t kCount = 20'000;  // more than the ring holds: the worker must keep up
  for (std::uint64_t c = 0; c < kCount; ++c) {
    while (!rings->samples.try_push(sample(c))) std::this_thread::yield();
  }
  worker.stop();
  const TelemetryStats st = worker.snapshot();
  EXPECT_EQ(st.samples, kCount);
  EXPECT_EQ(st.cycles, kCount);
  worker.stop();  // idempotent
}

TEST(TelemetryWorker, CountsRingDrops) {
  auto rings = std::make_unique<Rings>();
  TelemetryOptions opt;
  opt.stats_period_s = 0;
  TelemetryWorker worker(rings->samples, rings->frames, opt);
  for (std::uint64_t c = 0; c < 4096 + 10; ++c) (void)rings->samples.try_push(sample(c));
  while (worker.drain_once() > 0) {
  }
  const TelemetryStats st = worker.snapshot();
  EXPECT_EQ(st.samples, 4096u);
  EXPECT_EQ(st.samples_dropped, 10u);
  StatusSnapshot status;
  worker.fill_status(status);
  EXPECT_EQ(status.telemetry_dropped, 10u);
}

TEST(TelemetryWorker, LogsPeriodicStatisticsAndStateChangesWithPriorities) {
  auto rings = std::make_unique<Rings>();
  TelemetryOptions opt;
  opt.stats_period_s = 0.05;
  TelemetryWorker worker(rings->samples, rings->frames, opt);
  // Pushed before start(): the first drain sees all of them, whatever the machine's load.
  for (std::uint64_t c = 0; c < 10; ++c) ASSERT_TRUE(rings->samples.try_push(sample(c)));
  ASSERT_TRUE(rings->samples.try_push(sample(10, RunState::safe_stop)));
  ::testing::internal::CaptureStderr();
  worker.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  worker.stop();
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("<5>teleopd: state running -> safe_stop at cycle 10\n"), std::string::npos)
      << err;
  EXPECT_NE(err.find("<6>teleopd: stats "), std::string::npos) << err;
  EXPECT_NE(err.find("state safe_stop, cycles 11 (+11), wake-up latency p50 6 us"),
            std::string::npos)
      << err;
}

TEST(TelemetryWorker, BadTracePathThrowsAtConstruction) {
  auto rings = std::make_unique<Rings>();
  TelemetryOptions opt;
  opt.trace_path = "/nonexistent-dir/trace.csv";
  EXPECT_THROW(TelemetryWorker(rings->samples, rings->frames, opt), std::system_error);
}

}  // namespace
}  // namespace teleop::daemon
