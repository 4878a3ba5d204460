// Whose stall: the attribution from the cycle's timeline and the thread's kernel counters
// (stall_account.hpp), on scripted readings, and the kernel's own counters for a thread that
// spins and one that sleeps.
#include "teleop/daemon/stall_account.hpp"

#include <gtest/gtest.h>
#include <time.h>

#include <chrono>
#include <thread>

namespace teleop::daemon {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kPeriod = 1 * kMs;

// Cycle k scheduled at k ms, waking 20 us late, 50 us of work.
CycleTimeline normal_cycle(std::int64_t k) {
  return {.scheduled_ns = k * kPeriod, .wake_ns = k * kPeriod + 20'000, .end_ns = k * kPeriod + 70'000};
}

struct Script {
  StallAccounting stalls{kPeriod};
  ThreadTimes t;
  std::int64_t k = 0;
  // A run of normal cycles, each with 50 us of CPU and one sleep.
  void normal(int n) {
    for (int i = 0; i < n; ++i, ++k) {
      t.cpu_ns += 50'000;
      t.voluntary_switches += 1;
      EXPECT_EQ(stalls.end_cycle(normal_cycle(k), t).owner, StallOwner::none) << "cycle " << k;
    }
  }
};

TEST(StallAccounting, CyclesThatKeepTheirPeriodAreNoStall) {
  Script s;
  s.normal(100);
}

TEST(StallAccounting, TheFirstCycleHasNoCpuTimeToCountFrom) {
  StallAccounting stalls(kPeriod);
  ThreadTimes t;
  t.cpu_ns = 5 * kMs;  // the thread's CPU time since it began: not the cycle's
  EXPECT_EQ(stalls.end_cycle(normal_cycle(0), t).cpu_ns, -1);
  t.cpu_ns += 50'000;
  EXPECT_EQ(stalls.end_cycle(normal_cycle(1), t).cpu_ns, 50'000);
}

TEST(StallAccounting, CpuTimeOfItsOwnIsTeleopds) {
  Script s;
  s.normal(10);
  CycleTimeline c = normal_cycle(s.k);
  c.end_ns = c.wake_ns + 30 * kMs;  // 30 ms of computing
  s.t.cpu_ns += 30 * kMs;
  s.t.voluntary_switches += 1;
  const Stall st = s.stalls.end_cycle(c, s.t);
  EXPECT_EQ(st.owner, StallOwner::teleopd);
  EXPECT_EQ(st.length_ns, 30 * kMs + 20'000);
  EXPECT_EQ(st.teleopd_ns, 30 * kMs + 20'000 - st.host_ns);
  EXPECT_EQ(st.host_ns, 20'000);  // its wake-up was 20 us late
  EXPECT_EQ(st.cpu_ns, 30 * kMs);
}

TEST(StallAccounting, BlockingOutsideAnIntendedWaitIsTeleopds) {
  Script s;
  s.normal(10);
  CycleTimeline c = normal_cycle(s.k);
  c.end_ns = c.wake_ns + 30 * kMs;  // asleep on a lock: no CPU, not runnable
  s.t.cpu_ns += 50'000;
  s.t.voluntary_switches += 2;
  const Stall st = s.stalls.end_cycle(c, s.t);
  EXPECT_EQ(st.owner, StallOwner::teleopd);
  EXPECT_GT(st.teleopd_ns, 29 * kMs);
  EXPECT_EQ(st.voluntary_switches, 2);
}

TEST(StallAccounting, RunnableAndNotRunningIsTheHosts) {
  Script s;
  s.normal(10);
  CycleTimeline c = normal_cycle(s.k);
  c.end_ns = c.wake_ns + 30 * kMs;  // preempted inside the cycle by a higher-priority thread
  s.t.cpu_ns += 50'000;
  s.t.run_delay_ns += 30 * kMs - 50'000;
  s.t.involuntary_switches += 1;
  const Stall st = s.stalls.end_cycle(c, s.t);
  EXPECT_EQ(st.owner, StallOwner::host);
  EXPECT_EQ(st.host_ns, 30 * kMs - 50'000);
}

TEST(StallAccounting, AWakeUpLateFromTheSleepIsTheHosts) {
  Script s;
  s.normal(10);
  CycleTimeline c = normal_cycle(s.k);
  c.wake_ns = c.scheduled_ns + 40 * kMs;  // the timer fired 40 ms late (the machine stood still)
  c.end_ns = c.wake_ns + 50'000;
  s.t.cpu_ns += 50'000;
  s.t.voluntary_switches += 1;
  const Stall st = s.stalls.end_cycle(c, s.t);
  EXPECT_EQ(st.owner, StallOwner::host);
  EXPECT_EQ(st.woken_late_ns, 40 * kMs);
  EXPECT_EQ(st.teleopd_ns, 50'000);
}

TEST(StallAccounting, AFeedbackWaitUpToItsDeadlineIsNobodysAndPastItTheHosts) {
  Script s;
  s.normal(10);
  CycleTimeline c = normal_cycle(s.k);
  c.end_ns = c.wake_ns + 25 * kMs;
  c.waited_ns = 500'000;          // waited to the feedback deadline
  c.waited_late_ns = 24 * kMs;    // and the kernel returned 24 ms after it
  s.t.cpu_ns += 100'000;
  s.t.voluntary_switches += 2;
  const Stall st = s.stalls.end_cycle(c, s.t);
  EXPECT_EQ(st.owner, StallOwner::host);
  EXPECT_EQ(st.waited_ns, 500'000);
  EXPECT_EQ(st.length_ns, st.waited_ns + st.host_ns + st.teleopd_ns);
}

TEST(StallAccounting, TheCycleAfterALongOneInheritsItsLatenessAndIsNoStallOfItsOwn) {
  Script s;
  s.normal(10);
  CycleTimeline c = normal_cycle(s.k);
  c.end_ns = c.wake_ns + 30 * kMs;
  s.t.cpu_ns += 30 * kMs;
  EXPECT_EQ(s.stalls.end_cycle(c, s.t).owner, StallOwner::teleopd);
  ++s.k;
  // The next cycle was due 1 ms after the last; it starts at once when the long one ends.
  CycleTimeline next{.scheduled_ns = s.k * kPeriod, .wake_ns = c.end_ns + 5'000, .end_ns = c.end_ns + 60'000};
  s.t.cpu_ns += 55'000;
  EXPECT_EQ(s.stalls.end_cycle(next, s.t).owner, StallOwner::none);
}

TEST(StallAccounting, RunDelayAndALateWakeUpOverlapSoTheHostGetsTheLargerNotTheSum) {
  Script s;
  s.normal(10);
  CycleTimeline c = normal_cycle(s.k);
  c.wake_ns = c.scheduled_ns + 10 * kMs;  // woken late because it was runnable and not running
  c.end_ns = c.wake_ns + 50'000;
  s.t.cpu_ns += 50'000;
  s.t.run_delay_ns += 10 * kMs;
  const Stall st = s.stalls.end_cycle(c, s.t);
  EXPECT_EQ(st.host_ns, 10 * kMs);
  EXPECT_EQ(st.length_ns, st.host_ns + st.teleopd_ns);
}

// The kernel's counters for this thread: spinning is CPU time, sleeping a voluntary switch.
TEST(KernelThreadTimes, SpinningIsCpuTimeAndSleepingAVoluntarySwitch) {
  KernelThreadTimes times;
  ThreadTimes a, b, c;
  ASSERT_TRUE(times.read(a));
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(20);
  while (std::chrono::steady_clock::now() < until) {
  }
  ASSERT_TRUE(times.read(b));
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_TRUE(times.read(c));
  // A loaded machine may take some of the 20 ms away (then it is run delay, not CPU time).
  EXPECT_GT(b.cpu_ns - a.cpu_ns + (b.run_delay_ns - a.run_delay_ns), 5 * kMs);
  EXPECT_LT(c.cpu_ns - b.cpu_ns, 2 * kMs);
  EXPECT_GE(c.voluntary_switches - b.voluntary_switches, 1);
  EXPECT_GE(b.run_delay_ns, a.run_delay_ns);
}

TEST(CycleAccountant, KeepsTheLongestStallOfEachOwnerWithItsEvidence) {
  struct Scripted final : ThreadTimesSource {
    ThreadTimes t;
    bool ok = true;
    bool read(ThreadTimes& out) noexcept override {
      out = t;
      return ok;
    }
  } source;
  CycleAccountant accountant(source, kPeriod);
  (void)accountant.end_cycle(normal_cycle(0));
  CycleTimeline own = normal_cycle(1);
  own.end_ns = own.wake_ns + 8 * kMs;
  source.t.cpu_ns += 8 * kMs;
  EXPECT_EQ(accountant.end_cycle(own).owner, StallOwner::teleopd);
  CycleTimeline host{.scheduled_ns = 20 * kMs, .wake_ns = 32 * kMs, .end_ns = 32 * kMs + 50'000};
  source.t.cpu_ns += 50'000;
  EXPECT_EQ(accountant.end_cycle(host).owner, StallOwner::host);
  source.ok = false;
  const Stall unread = accountant.end_cycle(normal_cycle(40));
  EXPECT_EQ(unread.owner, StallOwner::none);
  EXPECT_EQ(unread.cpu_ns, -1);  // not a cycle of zero CPU time in the statistics
  EXPECT_EQ(accountant.totals().teleopd, 1U);
  EXPECT_EQ(accountant.totals().host, 1U);
  EXPECT_EQ(accountant.totals().unread, 1U);
  EXPECT_EQ(accountant.totals().longest_teleopd.cpu_ns, 8 * kMs);
  EXPECT_EQ(accountant.totals().longest_host.woken_late_ns, 12 * kMs);
}

}  // namespace
}  // namespace teleop::daemon
