#include "teleop/daemon/stall_account.hpp"

#include <fcntl.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>

namespace teleop::daemon {

const char* to_string(StallOwner owner) noexcept {
  switch (owner) {
    case StallOwner::none: return "none";
    case StallOwner::host: return "host";
    case StallOwner::teleopd: return "teleopd";
  }
  return "?";
}

KernelThreadTimes::KernelThreadTimes() : schedstat_fd_(::open("/proc/thread-self/schedstat", O_RDONLY | O_CLOEXEC)) {}

KernelThreadTimes::~KernelThreadTimes() {
  if (schedstat_fd_ >= 0) ::close(schedstat_fd_);
}

bool KernelThreadTimes::read(ThreadTimes& out) noexcept {
  timespec ts{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0) return false;
  out.cpu_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
  rusage r{};
  if (getrusage(RUSAGE_THREAD, &r) != 0) return false;
  out.voluntary_switches = r.ru_nvcsw;
  out.involuntary_switches = r.ru_nivcsw;
  out.run_delay_ns = 0;
  if (schedstat_fd_ >= 0) {
    // "cpu_ns run_delay_ns timeslices\n": a pread from the start gives the current values.
    char text[96];
    const ssize_t n = ::pread(schedstat_fd_, text, sizeof text - 1, 0);
    if (n <= 0) return false;
    text[n] = '\0';
    char* rest = nullptr;
    (void)std::strtoll(text, &rest, 10);
    out.run_delay_ns = std::strtoll(rest, nullptr, 10);
  }
  return true;
}

Stall StallAccounting::end_cycle(const CycleTimeline& cycle, const ThreadTimes& at_end) noexcept {
  Stall s;
  s.cpu_ns = -1;  // unknown until there is a cycle before to count from
  if (have_previous_) {
    // The window of this cycle's own doing: from when it could start (a cycle that begins late
    // because the one before ran long inherits that lateness; it is the previous cycle's) to the
    // end of its work.
    const std::int64_t start = std::max(cycle.scheduled_ns, previous_end_ns_);
    s.length_ns = cycle.end_ns - start;
    s.cpu_ns = at_end.cpu_ns - previous_.cpu_ns;  // every cycle: it sleeps on none
    if (s.length_ns >= period_ns_) {
      s.run_delay_ns = at_end.run_delay_ns - previous_.run_delay_ns;
      s.voluntary_switches = at_end.voluntary_switches - previous_.voluntary_switches;
      s.involuntary_switches = at_end.involuntary_switches - previous_.involuntary_switches;
      s.woken_late_ns = std::max<std::int64_t>(0, cycle.wake_ns - start) + cycle.waited_late_ns;
      s.waited_ns = std::clamp<std::int64_t>(cycle.waited_ns, 0, s.length_ns);
      s.host_ns = std::clamp<std::int64_t>(std::max(s.run_delay_ns, s.woken_late_ns), 0, s.length_ns - s.waited_ns);
      s.teleopd_ns = s.length_ns - s.waited_ns - s.host_ns;
      s.owner = s.host_ns >= s.teleopd_ns ? StallOwner::host : StallOwner::teleopd;
    }
  }
  have_previous_ = true;
  previous_end_ns_ = cycle.end_ns;
  previous_ = at_end;
  return s;
}

Stall CycleAccountant::end_cycle(const CycleTimeline& cycle) noexcept {
  ThreadTimes now;
  if (!source_.read(now)) {
    ++totals_.unread;
    Stall unknown;
    unknown.cpu_ns = -1;
    return unknown;
  }
  const Stall s = stalls_.end_cycle(cycle, now);
  if (s.owner == StallOwner::host) {
    ++totals_.host;
    if (s.length_ns > totals_.longest_host.length_ns) totals_.longest_host = s;
  } else if (s.owner == StallOwner::teleopd) {
    ++totals_.teleopd;
    if (s.length_ns > totals_.longest_teleopd.length_ns) totals_.longest_teleopd = s;
  }
  return s;
}

}  // namespace teleop::daemon
