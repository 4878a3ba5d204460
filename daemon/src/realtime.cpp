#include "teleop/daemon/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <fcntl.h>
#include <sys/mman.h>

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstring>

#include "teleop/error.hpp"

namespace teleop::daemon {
namespace {
// The CPU the cycle thread is pinned to, once setup_realtime() pinned it; helper threads leave it.
std::atomic<int> g_cycle_cpu{-1};

std::string errno_text(int error) { return std::strerror(error); }

}  // namespace

void prefault_stack(std::size_t bytes) noexcept {
  // A volatile buffer the compiler cannot elide; one write per page is enough.
  constexpr std::size_t kPage = 4096;
  auto* stack = static_cast<volatile char*>(__builtin_alloca(bytes));
  for (std::size_t i = 0; i < bytes; i += kPage) stack[i] = 0;
}

int hold_cpu_dma_latency(int us, const char* path, std::string& why) noexcept {
  const int fd = ::open(path, O_WRONLY | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    why = std::string("cannot open ") + path + ": " + errno_text(e) +
          (e == EACCES || e == EPERM ? " (needs root; under systemd DeviceAllow=/dev/cpu_dma_latency rw)" : "") +
          ": the cycle wakes with the C-states' exit latency";
    return -1;
  }
  const std::int32_t value = us;
  if (::write(fd, &value, sizeof value) != static_cast<ssize_t>(sizeof value)) {
    const int e = errno;
    why = std::string("writing ") + path + " failed: " + errno_text(e);
    ::close(fd);
    return -1;
  }
  return fd;
}

RealtimeReport setup_realtime(const config::RealtimeConfig& config) {
  RealtimeReport report;
  if (config.cpu_dma_latency_us >= 0) {
    std::string why;
    report.cpu_dma_latency_fd = hold_cpu_dma_latency(config.cpu_dma_latency_us, "/dev/cpu_dma_latency", why);
    if (report.cpu_dma_latency_fd < 0) report.warnings.push_back("realtime.cpu_dma_latency_us: " + why);
  }
  auto problem = [&](const std::string& what) {
    if (config.enforce) throw Error(ErrorKind::system, "realtime (enforce: true): " + what);
    report.warnings.push_back(what);
  };

  if (config.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      report.memory_locked = true;
    } else {
      const int e = errno;
      problem("mlockall failed: " + errno_text(e) +
              (e == ENOMEM || e == EPERM ? " (needs LimitMEMLOCK=infinity or CAP_IPC_LOCK)" : ""));
    }
  }
  prefault_stack();

  sched_param param{};
  param.sched_priority = config.priority;
  if (const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); e == 0) {
    report.fifo = true;
  } else {
    problem("SCHED_FIFO priority " + std::to_string(config.priority) + " refused: " + errno_text(e) +
            (e == EPERM ? " (needs CAP_SYS_NICE or LimitRTPRIO)" : ""));
  }

  if (config.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<unsigned>(config.cpu), &set);
    if (const int e = pthread_setaffinity_np(pthread_self(), sizeof set, &set); e == 0) {
      report.pinned = true;
      g_cycle_cpu.store(config.cpu);
    } else {
      problem("pinning to CPU " + std::to_string(config.cpu) + " failed: " + errno_text(e));
    }
  }
  return report;
}

bool make_current_thread_non_realtime() noexcept {
  sched_param param{};
  param.sched_priority = 0;
  bool ok = pthread_setschedparam(pthread_self(), SCHED_OTHER, &param) == 0;
  const int cycle_cpu = g_cycle_cpu.load();
  if (cycle_cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (long cpu = 0, n = sysconf(_SC_NPROCESSORS_ONLN); cpu < n && cpu < CPU_SETSIZE; ++cpu) {
      if (cpu != cycle_cpu) CPU_SET(static_cast<unsigned>(cpu), &set);
    }
    if (CPU_COUNT(&set) > 0) ok = pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0 && ok;
  }
  return ok;
}

}  // namespace teleop::daemon
