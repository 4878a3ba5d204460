#pragma once
// The control socket's `subscribe` stream: decimated telemetry for live views (teleopctl view).
//
// The telemetry thread (TelemetryWorker) hands every CycleSample it pops to add(); the samples of
// one window of `window_cycles` cycles (by the cycle counter, so a sample the ring dropped leaves
// its window short, never shifts it) become one JSON line holding each quantity's min, max and
// last value: a spike inside a window is never lost to the decimation. Once a second the worker
// adds the wake-up latency histogram as a line of its own.
//
// Lines go into a fixed ring of `capacity` lines (the newest overwrite the oldest); the control
// server's thread copies them out to each subscriber from its own cursor. Neither side ever waits
// for a subscriber: a subscriber that falls behind by more than the ring skips the lines it lost,
// counts them, and is told in every line it gets ("skipped"). The cycle never sees any of this:
// it only fills the telemetry ring, as before (docs/design.md "The live view's stream").
//
// Thread-safety: add()/add_histogram() from one thread (the telemetry worker); read(),
// subscribe()/unsubscribe() from any other (the control server). One mutex guards the ring, held
// only to copy a line in or out.
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "teleop/daemon/telemetry.hpp"

namespace teleop::daemon {

class LatencyHistogram;

struct StreamOptions {
  int window_cycles = 10;      // cycles per line: 100 lines/s at 1 kHz
  std::size_t capacity = 512;  // lines kept for subscribers: 5 s at 100 lines/s
};

// A subscriber's place in the stream (the control server keeps one per subscriber).
struct StreamCursor {
  std::uint64_t next = 0;     // sequence number of the next line it gets
  std::uint64_t skipped = 0;  // lines it lost by falling behind
};

class TelemetryStream {
 public:
  // Throws std::system_error when the eventfd cannot be made.
  explicit TelemetryStream(StreamOptions options = {});
  ~TelemetryStream();
  TelemetryStream(const TelemetryStream&) = delete;
  TelemetryStream& operator=(const TelemetryStream&) = delete;

  // --- telemetry thread ---
  // One popped sample; `ring_dropped`: the telemetry ring's drop counter (said in every line).
  void add(const CycleSample& sample, std::uint64_t ring_dropped);
  // The wake-up latency histogram since start, as a line of its own.
  void add_histogram(const LatencyHistogram& wakeup, std::int64_t time_ns);

  // --- control server thread ---
  // Readable (EFD_NONBLOCK, level) when lines were published while someone subscribed; drain()
  // clears it.
  [[nodiscard]] int event_fd() const noexcept { return event_fd_; }
  void drain() const noexcept;
  // A new subscriber's cursor: the lines still in the ring first (a view starts with history).
  [[nodiscard]] StreamCursor subscribe();
  void unsubscribe() noexcept;
  // Appends whole lines, each ending in ,"skipped":N}\n, while `out` is shorter than `max_bytes`;
  // returns how many it appended.
  std::size_t read(StreamCursor& cursor, std::string& out, std::size_t max_bytes);

  [[nodiscard]] const StreamOptions& options() const noexcept { return options_; }
  [[nodiscard]] std::uint64_t published() const;  // lines since start

 private:
  void flush_window(std::uint64_t ring_dropped);
  void publish(const std::string& line);

  StreamOptions options_;
  int event_fd_ = -1;

  // Telemetry thread only.
  struct Accumulator {
    bool open = false;
    std::uint64_t index = 0;  // cycle / window_cycles
    std::uint64_t first_cycle = 0, last_cycle = 0;
    int samples = 0;
    CycleSample last;
    std::uint64_t saturated_before = 0;  // the cumulative count at the window's start
    // min and max per quantity, in the order of kQuantities (telemetry_stream.cpp).
    std::vector<double> min, max, last_values;
    bool have_previous = false;
    CycleSample previous;  // for the damper's power, a difference of the cumulative books
  } acc_;
  std::string scratch_;

  // Under mutex_.
  mutable std::mutex mutex_;
  std::vector<std::string> ring_;
  std::uint64_t sequence_ = 0;  // lines published
  int subscribers_ = 0;
};

}  // namespace teleop::daemon
