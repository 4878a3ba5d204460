// fifo_hog CPU PRIORITY MS [DELAY_MS]: after DELAY_MS (default 0), a busy loop of MS ms at
// SCHED_FIFO PRIORITY pinned to CPU. A stall made by the host, for realtime_run.sh: a real-time
// thread of lower priority on that CPU is runnable and not running for that long (its run delay),
// and teleopd's stall accounting must say the stall was the host's. Needs CAP_SYS_NICE.
#include <sched.h>
#include <time.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace {
long long now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<long long>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: fifo_hog CPU PRIORITY MS [DELAY_MS]\n");
    return 2;
  }
  const int cpu = std::atoi(argv[1]), priority = std::atoi(argv[2]);
  const long long ms = std::atoll(argv[3]), delay_ms = argc > 4 ? std::atoll(argv[4]) : 0;
  const timespec delay{static_cast<time_t>(delay_ms / 1000), static_cast<long>(delay_ms % 1000) * 1'000'000};
  nanosleep(&delay, nullptr);
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  if (sched_setaffinity(0, sizeof set, &set) != 0) {
    std::fprintf(stderr, "fifo_hog: sched_setaffinity(%d): %s\n", cpu, std::strerror(errno));
    return 1;
  }
  const sched_param param{priority};
  if (sched_setscheduler(0, SCHED_FIFO, &param) != 0) {
    std::fprintf(stderr, "fifo_hog: SCHED_FIFO %d: %s\n", priority, std::strerror(errno));
    return 1;
  }
  const long long start = now_ns(), end = start + ms * 1'000'000;
  while (now_ns() < end) {
  }
  std::printf("fifo_hog: %lld ms busy on CPU %d at SCHED_FIFO %d\n", (now_ns() - start) / 1'000'000, cpu, priority);
  return 0;
}
