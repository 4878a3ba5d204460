#pragma once
// Whose stall was it? The cycle thread accounts for its own time each period, from the kernel:
// CPU time (CLOCK_THREAD_CPUTIME_ID), run delay (/proc/thread-self/schedstat: runnable but not
// running) and context switches (getrusage RUSAGE_THREAD), and the cycle measures how long its
// intended waits (the sleep to the next period, the feedback wait up to its deadline) overran
// their deadlines. A stall then has an owner by evidence, not by its length alone:
//   - the host: time the thread was runnable and not running, or woken late from a wait that had
//     already reached its deadline (nothing ran it: the machine, or the VM, stood still);
//   - teleopd itself: everything else, i.e. its own CPU time and any blocking outside an intended
//     wait (a lock, a page fault, I/O).
// The host's share is a lower bound (run delay and a late wake-up may overlap: the larger counts),
// teleopd's an upper bound: a stall is the host's only when the evidence says so.
// docs/design.md "Stalls", "Whose stall".
#include <cstdint>

namespace teleop::daemon {

// The cycle thread's cumulative kernel counters at one instant.
struct ThreadTimes {
  std::int64_t cpu_ns = 0;        // CLOCK_THREAD_CPUTIME_ID
  std::int64_t run_delay_ns = 0;  // schedstat field 2; stays 0 where the kernel has no schedstat
  std::int64_t voluntary_switches = 0, involuntary_switches = 0;  // ru_nvcsw, ru_nivcsw
};

// Where ThreadTimes come from: the kernel for the real cycle, a script in tests.
class ThreadTimesSource {
 public:
  virtual ~ThreadTimesSource() = default;
  // Real-time safe (reads only). False when a reading failed: that cycle is not accounted.
  [[nodiscard]] virtual bool read(ThreadTimes& out) noexcept = 0;
};

// The calling thread's counters from the kernel. Construct it on the thread it is to watch (it
// opens /proc/thread-self/schedstat, which names the opening thread).
class KernelThreadTimes final : public ThreadTimesSource {
 public:
  KernelThreadTimes();
  ~KernelThreadTimes() override;
  KernelThreadTimes(const KernelThreadTimes&) = delete;
  KernelThreadTimes& operator=(const KernelThreadTimes&) = delete;
  [[nodiscard]] bool read(ThreadTimes& out) noexcept override;
  // False on a kernel without schedstat: run delay then reads 0, so no stall is the host's by it.
  [[nodiscard]] bool has_run_delay() const noexcept { return schedstat_fd_ >= 0; }

 private:
  int schedstat_fd_ = -1;
};

// One cycle's timeline, as the cycle measured it (CLOCK_MONOTONIC or virtual time, ns).
struct CycleTimeline {
  std::int64_t scheduled_ns = 0;    // when the period was due to start
  std::int64_t wake_ns = 0;         // when the cycle woke
  std::int64_t end_ns = 0;          // when its work was done (RPDOs sent, sample taken)
  std::int64_t waited_ns = 0;       // feedback waits: time spent in them up to their deadline
  std::int64_t waited_late_ns = 0;  // ... and past it
};

enum class StallOwner : std::uint8_t { none, host, teleopd };
[[nodiscard]] const char* to_string(StallOwner owner) noexcept;

// A cycle that ran past the start of the next period, and the evidence of where its time went.
struct Stall {
  std::int64_t length_ns = 0;      // from when the cycle could start (its schedule, or the end of
                                   // the one before, whichever is later) to the end of its work
  std::int64_t cpu_ns = 0;         // the thread's CPU time in that window (set for every cycle,
                                   // a stall or not: the cycle's own cost; -1 when unknown: the
                                   // first cycle, or counters that could not be read)
  std::int64_t run_delay_ns = 0;   // runnable, not running
  std::int64_t woken_late_ns = 0;  // in an intended wait past its deadline (sleep + feedback waits)
  std::int64_t host_ns = 0;        // max(run delay, woken late): the host's, at least
  std::int64_t waited_ns = 0;      // in the feedback wait up to its deadline: nobody's stall
  std::int64_t teleopd_ns = 0;     // the rest: teleopd's, at most
  std::int64_t voluntary_switches = 0, involuntary_switches = 0;
  StallOwner owner = StallOwner::none;  // host when host_ns >= teleopd_ns
};

// Pure: fed each cycle's timeline and the thread's counters at its end, it says whether the cycle
// stalled and whose the stall was. Real-time safe.
class StallAccounting {
 public:
  explicit StallAccounting(std::int64_t period_ns) noexcept : period_ns_(period_ns) {}
  // At the end of each cycle. Returns the stall (owner none when the cycle kept to its period).
  // The first call only takes the readings.
  [[nodiscard]] Stall end_cycle(const CycleTimeline& cycle, const ThreadTimes& at_end) noexcept;

 private:
  std::int64_t period_ns_;
  bool have_previous_ = false;
  std::int64_t previous_end_ns_ = 0;
  ThreadTimes previous_{};
};

// The cycle thread's accountant: reads its ThreadTimes at the end of each cycle, attributes each
// stall, and keeps the run's totals. Cycle thread only (read the totals once the cycle has ended).
struct StallTotals {
  std::uint64_t host = 0, teleopd = 0;  // stalls by owner
  Stall longest_host, longest_teleopd;  // with their evidence
  std::uint64_t unread = 0;             // cycles whose counters could not be read (not accounted)
};
class CycleAccountant {
 public:
  CycleAccountant(ThreadTimesSource& source, std::int64_t period_ns) noexcept : source_(source), stalls_(period_ns) {}
  [[nodiscard]] Stall end_cycle(const CycleTimeline& cycle) noexcept;
  [[nodiscard]] const StallTotals& totals() const noexcept { return totals_; }

 private:
  ThreadTimesSource& source_;
  StallAccounting stalls_;
  StallTotals totals_;
};

}  // namespace teleop::daemon
