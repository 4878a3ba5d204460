// Helper threads leave the cycle's CPU and its scheduling (they inherit both: the cycle thread is
// set up before any other thread exists).
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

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

}  // namespace
}  // namespace teleop::daemon
