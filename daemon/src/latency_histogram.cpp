#include "teleop/daemon/latency_histogram.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace teleop::daemon {

std::size_t LatencyHistogram::bucket_of(std::int64_t ns) noexcept {
  if (ns < 0) ns = 0;
  if (ns < kFineEndNs) return static_cast<std::size_t>(ns / kFineWidthNs);
  if (ns < kMidEndNs)
    return kFineBuckets + static_cast<std::size_t>((ns - kFineEndNs) / kMidWidthNs);
  if (ns < kCoarseEndNs) {
    return kFineBuckets + kMidBuckets + static_cast<std::size_t>((ns - kMidEndNs) / kCoarseWidthNs);
  }
  return kBuckets - 1;
}

std::int64_t LatencyHistogram::upper_edge_ns(std::size_t bucket) noexcept {
  const auto b = static_cast<std::int64_t>(bucket);
  constexpr auto fine = static_cast<std::int64_t>(kFineBuckets);
  constexpr auto mid = static_cast<std::int64_t>(kMidBuckets);
  constexpr auto coarse = static_cast<std::int64_t>(kCoarseBuckets);
  if (b < fine) return (b + 1) * kFineWidthNs;
  if (b < fine + mid) return kFineEndNs + (b - fine + 1) * kMidWidthNs;
  if (b < fine + mid + coarse) return kMidEndNs + (b - fine - mid + 1) * kCoarseWidthNs;
  return INT64_MAX;  // overflow: unbounded
}

void LatencyHistogram::record(std::int64_t ns) noexcept {
  if (ns < 0) ns = 0;
  ++counts_[bucket_of(ns)];
  if (count_ == 0 || ns < min_ns_) min_ns_ = ns;
  if (count_ == 0 || ns > max_ns_) max_ns_ = ns;
  ++count_;
}

void LatencyHistogram::reset() noexcept { *this = LatencyHistogram{}; }

void LatencyHistogram::merge(const LatencyHistogram& other) noexcept {
  if (other.count_ == 0) return;
  for (std::size_t i = 0; i < kBuckets; ++i) counts_[i] += other.counts_[i];
  min_ns_ = count_ ? std::min(min_ns_, other.min_ns_) : other.min_ns_;
  max_ns_ = count_ ? std::max(max_ns_, other.max_ns_) : other.max_ns_;
  count_ += other.count_;
}

std::int64_t LatencyHistogram::percentile_ns(double q) const noexcept {
  if (count_ == 0) return 0;
  q = std::clamp(q, 0.0, 1.0);
  // Nearest rank: the ceil(q·n)-th smallest sample, at least the first.
  auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  rank = std::clamp<std::uint64_t>(rank, 1, count_);
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < kBuckets; ++i) {
    seen += counts_[i];
    if (seen >= rank) return std::min(upper_edge_ns(i), max_ns_);
  }
  return max_ns_;
}

LatencyPercentiles LatencyHistogram::percentiles() const noexcept {
  constexpr double kNsPerUs = 1e3;
  LatencyPercentiles p;
  p.samples = count_;
  if (count_ == 0) return p;
  p.p50_us = static_cast<double>(percentile_ns(0.50)) / kNsPerUs;
  p.p99_us = static_cast<double>(percentile_ns(0.99)) / kNsPerUs;
  p.p999_us = static_cast<double>(percentile_ns(0.999)) / kNsPerUs;
  p.max_us = static_cast<double>(max_ns_) / kNsPerUs;
  return p;
}

std::string to_text(const LatencyPercentiles& p) {
  if (p.samples == 0) return "no samples";
  char buf[160];
  std::snprintf(buf, sizeof buf, "p50 %.0f us, p99 %.0f us, p99.9 %.0f us, max %.0f us (n %llu)",
                p.p50_us, p.p99_us, p.p999_us, p.max_us,
                static_cast<unsigned long long>(p.samples));
  return buf;
}

}  // namespace teleop::daemon
