#include "teleop/daemon/telemetry_worker.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <optional>
#include <utility>

#include "teleop/daemon/realtime.hpp"
#include "teleop/daemon/candump_writer.hpp"
#include "teleop/daemon/latency_histogram.hpp"
#include "teleop/daemon/log.hpp"
#include "teleop/daemon/telemetry_stream.hpp"
#include "teleop/daemon/trace_writer.hpp"

namespace teleop::daemon {

namespace {
constexpr std::size_t kBatch =
    256;  // records popped per ring per pass: bounds the time between lock releases
}

struct TelemetryWorker::State {
  // Worker thread only.
  std::optional<TraceWriter> trace;
  std::optional<CandumpWriter> candump;
  std::array<CycleSample, kBatch> batch{};
  std::chrono::steady_clock::time_point last_stats = std::chrono::steady_clock::now();

  // Under mutex_.
  TelemetryStats stats;
  LatencyHistogram wakeup, compute, arrival, cpu;      // since start
  LatencyHistogram wakeup_interval, compute_interval;  // since the last periodic log
  std::uint64_t missed_at_last_log = 0, overruns_at_last_log = 0, cycles_at_last_log = 0;
  // Stalls in the interval: by owner, the longest, and how many were logged one by one.
  std::uint64_t stalls_host = 0, stalls_teleopd = 0;
  CycleSample longest_stall;
  int stalls_logged = 0;
  std::int32_t longest_logged_ns = 0;
};

namespace {
// A stall this long is logged on its own line with its evidence (at most kStallLinesPerInterval
// per statistics interval, then only one longer than all logged; the rest are counted in the
// stats line).
constexpr std::int32_t kStallLogNs = 5'000'000;
constexpr int kStallLinesPerInterval = 5;

std::string describe_stall(const CycleSample& s) {
  char text[320];
  std::snprintf(text, sizeof text,
                "%.1f ms, %s's: teleopd %.1f ms, host %.1f ms (cpu %.1f ms, run delay %.1f ms, woken late %.1f ms; "
                "%d voluntary, %d involuntary switches)",
                1e-6 * s.stall_ns, to_string(s.stall_owner), 1e-6 * s.stall_teleopd_ns, 1e-6 * s.stall_host_ns,
                1e-6 * s.cpu_ns, 1e-6 * s.stall_run_delay_ns, 1e-6 * s.stall_woken_late_ns,
                s.stall_voluntary_switches, s.stall_involuntary_switches);
  return text;
}
}  // namespace

TelemetryWorker::TelemetryWorker(SampleRing& samples, CanLogRing& frames, TelemetryOptions options)
    : samples_(samples),
      frames_(frames),
      options_(std::move(options)),
      state_(std::make_unique<State>()) {
  if (!options_.trace_path.empty()) state_->trace.emplace(options_.trace_path, options_.joints);
  if (!options_.candump_path.empty())
    state_->candump.emplace(options_.candump_path, options_.interfaces);
}

TelemetryWorker::~TelemetryWorker() { stop(); }

void TelemetryWorker::start() {
  if (thread_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    stop_requested_ = false;
  }
  state_->last_stats = std::chrono::steady_clock::now();
  thread_ = std::thread([this] { run(); });
}

void TelemetryWorker::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    stop_requested_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void TelemetryWorker::run() {
  if (!make_current_thread_non_realtime())
    log_warning("telemetry: could not switch to SCHED_OTHER");
  pthread_setname_np(pthread_self(), "teleopd-telem");
  using Clock = std::chrono::steady_clock;
  // Files are flushed once a second, so that a crash or `tail -f` loses or lags at most that.
  constexpr auto kFlushPeriod = std::chrono::seconds(1);
  const auto stats_period = std::chrono::duration<double>(options_.stats_period_s);
  auto last_flush = Clock::now();
  for (;;) {
    const std::size_t n = drain_once();
    const auto now = Clock::now();
    if (now - last_flush >= kFlushPeriod) {
      flush_files();
      publish_histogram();
      last_flush = now;
    }
    if (options_.stats_period_s > 0 && now - state_->last_stats >= stats_period) {
      log_stats(std::chrono::duration<double>(now - state_->last_stats).count());
      state_->last_stats = now;
    }
    std::unique_lock lock(mutex_);
    if (stop_requested_) break;
    // Full batch: more is waiting, go on at once. Otherwise sleep; the rings hold seconds.
    if (n < kBatch)
      wake_.wait_for(lock, options_.poll_interval, [this] { return stop_requested_; });
    if (stop_requested_) break;
  }
  // Final drain: what the cycle pushed before it stopped.
  while (drain_once() > 0) {
  }
  flush_files();
  if (options_.stats_period_s > 0) {
    log_stats(std::chrono::duration<double>(Clock::now() - state_->last_stats).count());
  }
}

void TelemetryWorker::flush_files() {
  State& s = *state_;
  if (s.trace && !s.trace->flush()) {
    log_error("trace %s: write failed; trace stopped", s.trace->path().c_str());
    std::lock_guard lock(mutex_);
    s.stats.trace_failed = true;
    s.trace.reset();
  }
  if (s.candump && !s.candump->flush()) {
    log_error("candump log %s: write failed; log stopped", s.candump->path().c_str());
    std::lock_guard lock(mutex_);
    s.stats.candump_failed = true;
    s.candump.reset();
  }
}

std::size_t TelemetryWorker::drain_once() {
  State& s = *state_;
  std::size_t n = 0;
  while (n < kBatch && samples_.try_pop(s.batch[n])) ++n;

  // Files first, without the lock: a slow disk must not hold up status readers.
  if (s.trace) {
    for (std::size_t i = 0; i < n; ++i) {
      if (!s.trace->write(s.batch[i])) {
        log_error("trace %s: write failed; trace stopped", s.trace->path().c_str());
        std::lock_guard lock(mutex_);
        s.stats.trace_rows = s.trace->rows();
        s.stats.trace_failed = true;
        s.trace.reset();
        break;
      }
    }
  }
  std::size_t frames = 0;
  CanLogRecord record;
  bool candump_failed = false;
  while (frames < kBatch && frames_.try_pop(record)) {
    ++frames;
    if (s.candump && !s.candump->write(record)) {
      log_error("candump log %s: write failed; log stopped", s.candump->path().c_str());
      candump_failed = true;
      std::lock_guard lock(mutex_);
      s.stats.candump_lines = s.candump->lines();
      s.candump.reset();
    }
  }

  // The live view's stream, also outside the lock (it has its own, shared with no reader of ours).
  if (options_.stream != nullptr) {
    const std::uint64_t dropped = samples_.dropped();
    for (std::size_t i = 0; i < n; ++i) options_.stream->add(s.batch[i], dropped);
  }

  std::lock_guard lock(mutex_);
  for (std::size_t i = 0; i < n; ++i) consume(s.batch[i]);
  s.stats.frames_logged += frames;
  if (candump_failed) s.stats.candump_failed = true;
  if (s.trace) s.stats.trace_rows = s.trace->rows();
  if (s.candump) s.stats.candump_lines = s.candump->lines();
  s.stats.samples_dropped = samples_.dropped();
  s.stats.frames_dropped = frames_.dropped();
  return n + frames;
}

// Under mutex_.
void TelemetryWorker::consume(const CycleSample& sample) {
  State& s = *state_;
  if (options_.log_state_changes && s.stats.have_sample && s.stats.last.state != sample.state) {
    log_notice("state %s -> %s at cycle %llu", to_string(s.stats.last.state),
               to_string(sample.state), static_cast<unsigned long long>(sample.cycle));
  }
  if (options_.log_state_changes && s.stats.have_sample && s.stats.last.station != sample.station) {
    log_notice("station %s -> %s (%s) at cycle %llu", to_string(s.stats.last.station), to_string(sample.station),
               to_string(sample.station_cause), static_cast<unsigned long long>(sample.cycle));
  }
  s.stats.last = sample;
  s.stats.have_sample = true;
  ++s.stats.samples;
  s.stats.cycles = sample.cycle + 1;
  s.stats.missed_feedback += sample.missed_feedback;
  s.stats.overruns += sample.overrun_periods;
  s.wakeup.record(sample.wakeup_latency_ns);
  s.compute.record(sample.compute_ns);
  if (sample.feedback_arrival_ns >= 0) s.arrival.record(sample.feedback_arrival_ns);
  if (sample.cpu_ns >= 0) s.cpu.record(sample.cpu_ns);
  s.wakeup_interval.record(sample.wakeup_latency_ns);
  s.compute_interval.record(sample.compute_ns);
  if (sample.stall_owner != StallOwner::none) {
    ++(sample.stall_owner == StallOwner::host ? s.stalls_host : s.stalls_teleopd);
    ++(sample.stall_owner == StallOwner::host ? s.stats.stalls_host : s.stats.stalls_teleopd);
    if (sample.stall_ns > s.longest_stall.stall_ns) s.longest_stall = sample;
    // Past the interval's quota, a stall longer than every one logged is still logged: the
    // longest (the one that may have stopped the drives) is never left out.
    if (sample.stall_ns >= kStallLogNs &&
        (s.stalls_logged < kStallLinesPerInterval || sample.stall_ns > s.longest_logged_ns)) {
      ++s.stalls_logged;
      s.longest_logged_ns = std::max(s.longest_logged_ns, sample.stall_ns);
      log_warning("stall at cycle %llu: %s", static_cast<unsigned long long>(sample.cycle),
                  describe_stall(sample).c_str());
    }
  }
}

void TelemetryWorker::log_stats(double interval_s) {
  std::unique_lock lock(mutex_);
  State& s = *state_;
  const std::string wake = to_text(s.wakeup_interval.percentiles());
  const std::string comp = to_text(s.compute_interval.percentiles());
  const TelemetryStats st = s.stats;
  const std::uint64_t d_cycles = st.cycles - s.cycles_at_last_log;
  const std::uint64_t d_missed = st.missed_feedback - s.missed_at_last_log;
  const std::uint64_t d_overruns = st.overruns - s.overruns_at_last_log;
  s.cycles_at_last_log = st.cycles;
  s.missed_at_last_log = st.missed_feedback;
  s.overruns_at_last_log = st.overruns;
  s.wakeup_interval.reset();
  s.compute_interval.reset();
  const std::uint64_t stalls_host = s.stalls_host, stalls_teleopd = s.stalls_teleopd;
  const std::string longest = stalls_host + stalls_teleopd ? ", longest " + describe_stall(s.longest_stall) : "";
  s.stalls_host = s.stalls_teleopd = 0;
  s.longest_stall = CycleSample{};
  s.stalls_logged = 0;
  s.longest_logged_ns = 0;
  lock.unlock();

  using ull = unsigned long long;
  log_info(
      "stats %.1f s: state %s, cycles %llu (+%llu), wake-up latency %s; compute %s; "
      "missed feedback %llu (+%llu), overruns %llu (+%llu), stalls +%llu (host %llu, teleopd %llu%s), "
      "dropped samples %llu frames %llu; tank %.6g J, reclaimed %.6g J, damper %.6g J",
      interval_s, st.have_sample ? to_string(st.last.state) : "no samples",
      static_cast<ull>(st.cycles), static_cast<ull>(d_cycles), wake.c_str(), comp.c_str(),
      static_cast<ull>(st.missed_feedback), static_cast<ull>(d_missed),
      static_cast<ull>(st.overruns), static_cast<ull>(d_overruns), static_cast<ull>(stalls_host + stalls_teleopd),
      static_cast<ull>(stalls_host), static_cast<ull>(stalls_teleopd), longest.c_str(),
      static_cast<ull>(st.samples_dropped), static_cast<ull>(st.frames_dropped), st.last.tank,
      st.last.reclaimed, st.last.damper_extracted);
}

void TelemetryWorker::publish_histogram() {
  if (options_.stream == nullptr) return;
  std::lock_guard lock(mutex_);
  if (state_->stats.have_sample) options_.stream->add_histogram(state_->wakeup, state_->stats.last.time_ns);
}

TelemetryStats TelemetryWorker::snapshot() const {
  std::lock_guard lock(mutex_);
  TelemetryStats st = state_->stats;
  st.wakeup_latency = state_->wakeup.percentiles();
  st.compute_time = state_->compute.percentiles();
  st.feedback_arrival = state_->arrival.percentiles();
  st.cycle_cpu_time = state_->cpu.percentiles();
  return st;
}

void TelemetryWorker::fill_status(StatusSnapshot& status) const {
  const TelemetryStats st = snapshot();
  if (st.have_sample) {
    status.state = st.last.state;
    status.station = st.last.station;
    status.station_cause = st.last.station_cause;
  }
  status.cycles = st.cycles;
  status.wakeup_latency = st.wakeup_latency;
  status.compute_time = st.compute_time;
  status.missed_feedback = st.missed_feedback;
  status.overruns = st.overruns;
  status.telemetry_dropped = st.samples_dropped + st.frames_dropped;
  status.tank = st.last.tank;
  status.reclaimed = st.last.reclaimed;
  status.damper_extracted = st.last.damper_extracted;
  status.injected_master = st.last.injected_master;
  status.injected_slave = st.last.injected_slave;
}

}  // namespace teleop::daemon
