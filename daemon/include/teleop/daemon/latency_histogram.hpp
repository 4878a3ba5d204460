#pragma once
// Fixed-bucket latency histogram for the periodic statistics and teleopctl status.
//
// Buckets: 1 µs wide up to 2 ms (where a 1 kHz cycle lives), 100 µs wide up to 100 ms, 10 ms
// wide up to 1 s, then one overflow bucket. Storage is a fixed array inside the object, so
// record() never allocates and is noexcept (safe even in the cycle, though the daemon only uses it
// on the telemetry thread). Not thread-safe: one owner, or a lock around it.
//
// Percentiles use the nearest-rank rule (the smallest value v such that at least q·n samples
// are <= v) and report the upper edge of the bucket holding that sample, clamped to the largest
// value seen: a conservative figure that is never more than one bucket width too high. In the
// overflow bucket the only known bound is the maximum, which is reported.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "teleop/daemon/control_api.hpp"

namespace teleop::daemon {

class LatencyHistogram {
 public:
  static constexpr std::int64_t kFineWidthNs = 1'000;          // 1 µs
  static constexpr std::int64_t kFineEndNs = 2'000'000;        // 2 ms
  static constexpr std::int64_t kMidWidthNs = 100'000;         // 100 µs
  static constexpr std::int64_t kMidEndNs = 100'000'000;       // 100 ms
  static constexpr std::int64_t kCoarseWidthNs = 10'000'000;   // 10 ms
  static constexpr std::int64_t kCoarseEndNs = 1'000'000'000;  // 1 s
  static constexpr std::size_t kFineBuckets = kFineEndNs / kFineWidthNs;
  static constexpr std::size_t kMidBuckets = (kMidEndNs - kFineEndNs) / kMidWidthNs;
  static constexpr std::size_t kCoarseBuckets = (kCoarseEndNs - kMidEndNs) / kCoarseWidthNs;
  static constexpr std::size_t kBuckets = kFineBuckets + kMidBuckets + kCoarseBuckets + 1;

  // Negative values (a clock that stepped, virtual time) count as 0.
  void record(std::int64_t ns) noexcept;
  void reset() noexcept;
  // Adds another histogram's counts (e.g. an interval into a since-start total).
  void merge(const LatencyHistogram& other) noexcept;

  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] std::uint64_t bucket_count(std::size_t bucket) const noexcept {
    return bucket < kBuckets ? counts_[bucket] : 0;
  }
  [[nodiscard]] std::int64_t min_ns() const noexcept { return count_ ? min_ns_ : 0; }
  [[nodiscard]] std::int64_t max_ns() const noexcept { return max_ns_; }
  // q in [0, 1]; 0 when empty.
  [[nodiscard]] std::int64_t percentile_ns(double q) const noexcept;
  [[nodiscard]] LatencyPercentiles percentiles() const noexcept;

  // Bucket index of a value and the bucket's upper edge (exclusive) in ns; exposed for tests.
  [[nodiscard]] static std::size_t bucket_of(std::int64_t ns) noexcept;
  [[nodiscard]] static std::int64_t upper_edge_ns(std::size_t bucket) noexcept;

 private:
  std::array<std::uint64_t, kBuckets> counts_{};
  std::uint64_t count_ = 0;
  std::int64_t min_ns_ = 0, max_ns_ = 0;
};

// "p50 3 us, p99 12 us, p99.9 40 us, max 55 us (n 10000)"; "no samples" when empty.
[[nodiscard]] std::string to_text(const LatencyPercentiles& p);

}  // namespace teleop::daemon
