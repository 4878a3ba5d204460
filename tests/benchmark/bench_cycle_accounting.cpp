// What the cycle's own accounting costs it per period (stall_account.hpp): the kernel reads of the
// thread's CPU time, run delay and context switches, taken once at the end of every cycle.
//   build/dev/tests/benchmark/bench_cycle_accounting
#include <benchmark/benchmark.h>

#include "teleop/daemon/stall_account.hpp"

namespace {

void kernel_thread_times_read(benchmark::State& state) {
  teleop::daemon::KernelThreadTimes times;
  teleop::daemon::ThreadTimes t;
  for (auto _ : state) {
    benchmark::DoNotOptimize(times.read(t));
  }
}
BENCHMARK(kernel_thread_times_read);

}  // namespace

BENCHMARK_MAIN();
