// Helper threads leave the cycle's CPU and its scheduling (they inherit both: the cycle thread is
// set up before any other thread exists).
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>

#include "teleop/daemon/realtime.hpp"

namespace teleop::daemon {
namespace {

TEST(Realtime, AHelperThreadLeavesThePinnedCyclesCpuAndPolicy) {
  if (sysconf(_SC_NPROCESSORS_ONLN) < 2) GTEST_SKIP() << "needs two CPUs";
  std::thread cycle([] {
    config::RealtimeConfig rt;
    rt.enforce = false;
    rt.lock_memory = false;
    rt.priority = 1;  // SCHED_FIFO if allowed (root), the lowest; a warning otherwise
    rt.cpu = 0;
    const RealtimeReport report = setup_realtime(rt);
    ASSERT_TRUE(report.pinned) << (report.warnings.empty() ? "" : report.warnings.front());
    std::thread helper([] {
      cpu_set_t inherited;
      ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof inherited, &inherited), 0);
      EXPECT_EQ(CPU_COUNT(&inherited), 1);  // what it gets from the cycle thread: CPU 0 only
      EXPECT_TRUE(make_current_thread_non_realtime());
      cpu_set_t now;
      ASSERT_EQ(pthread_getaffinity_np(pthread_self(), sizeof now, &now), 0);
      EXPECT_FALSE(CPU_ISSET(0, &now));
      EXPECT_GE(CPU_COUNT(&now), 1);
      int policy = -1;
      sched_param param{};
      ASSERT_EQ(pthread_getschedparam(pthread_self(), &policy, &param), 0);
      EXPECT_EQ(policy, SCHED_OTHER);
    });
    helper.join();
  });
  cycle.join();
}

// The PM QoS file takes a binary s32 and holds it while the descriptor is open: the value written
// is the configured one, and a file that cannot be opened is a clear reason (positive control).
TEST(Realtime, CpuDmaLatencyIsWrittenAsAnS32AndHeldOpen) {
  const std::string path = ::testing::TempDir() + "cpu_dma_latency";
  { std::ofstream create(path, std::ios::trunc); }
  std::string why;
  const int fd = hold_cpu_dma_latency(7, path.c_str(), why);
  ASSERT_GE(fd, 0) << why;
  std::ifstream in(path, std::ios::binary);
  std::int32_t value = -1;
  in.read(reinterpret_cast<char*>(&value), sizeof value);
  EXPECT_EQ(in.gcount(), 4);
  EXPECT_EQ(value, 7);
  ::close(fd);
  std::remove(path.c_str());

  const int missing = hold_cpu_dma_latency(0, "/nonexistent/cpu_dma_latency", why);
  EXPECT_EQ(missing, -1);
  EXPECT_NE(why.find("cannot open /nonexistent/cpu_dma_latency"), std::string::npos) << why;
  EXPECT_NE(why.find("C-states"), std::string::npos) << why;
}

}  // namespace
}  // namespace teleop::daemon
