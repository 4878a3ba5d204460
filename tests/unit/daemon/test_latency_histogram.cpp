#include <gtest/gtest.h>

#include <memory>

#include "allocation_counter.hpp"
#include "teleop/daemon/latency_histogram.hpp"

namespace teleop::daemon {
namespace {

TEST(LatencyHistogram, EmptyGivesZeros) {
  auto h = std::make_unique<LatencyHistogram>();
  const LatencyPercentiles p = h->percentiles();
  EXPECT_EQ(p.samples, 0u);
  EXPECT_EQ(p.p50_us, 0.0);
  EXPECT_EQ(p.max_us, 0.0);
  EXPECT_EQ(to_text(p), "no samples");
}

TEST(LatencyHistogram, BucketEdges) {
  using H = LatencyHistogram;
  EXPECT_EQ(H::bucket_of(-5), 0u);
  EXPECT_EQ(H::bucket_of(0), 0u);
  EXPECT_EQ(H::bucket_of(999), 0u);
  EXPECT_EQ(H::bucket_of(1000), 1u);
  EXPECT_EQ(H::upper_edge_ns(0), 1000);
  EXPECT_EQ(H::bucket_of(1'999'999), 1999u);
  EXPECT_EQ(H::bucket_of(2'000'000), 2000u);  // first 100 µs bucket
  EXPECT_EQ(H::upper_edge_ns(2000), 2'100'000);
  EXPECT_EQ(H::bucket_of(99'999'999), 2000u + 979u);
  EXPECT_EQ(H::bucket_of(100'000'000), 2980u);  // first 10 ms bucket
  EXPECT_EQ(H::upper_edge_ns(2980), 110'000'000);
  EXPECT_EQ(H::bucket_of(999'999'999), H::kBuckets - 2);
  EXPECT_EQ(H::upper_edge_ns(H::kBuckets - 2), 1'000'000'000);
  EXPECT_EQ(H::bucket_of(1'000'000'000), H::kBuckets - 1);
  EXPECT_EQ(H::bucket_of(INT64_MAX), H::kBuckets - 1);
}

// 1000 samples: 1, 2, ..., 1000 µs, each recorded at x µs - 0.5 µs (inside bucket x-1, whose
// upper edge is x µs). Nearest rank: p50 = 500th sample, p99 = 990th, p99.9 = 999th.
TEST(LatencyHistogram, PercentilesOfKnownInput) {
  auto h = std::make_unique<LatencyHistogram>();
  for (int x = 1; x <= 1000; ++x) h->record(std::int64_t{x} * 1000 - 500);
  const LatencyPercentiles p = h->percentiles();
  EXPECT_EQ(p.samples, 1000u);
  EXPECT_DOUBLE_EQ(p.p50_us, 500.0);
  EXPECT_DOUBLE_EQ(p.p99_us, 990.0);
  EXPECT_DOUBLE_EQ(p.p999_us, 999.0);
  EXPECT_DOUBLE_EQ(p.max_us, 999.5);  // exact maximum, and percentiles never exceed it
  EXPECT_EQ(h->min_ns(), 500);
  EXPECT_EQ(h->percentile_ns(1.0), 999'500);
  EXPECT_EQ(h->percentile_ns(0.0), 1000);  // rank 1: the first bucket's edge
  EXPECT_EQ(to_text(p), "p50 500 us, p99 990 us, p99.9 999 us, max 1000 us (n 1000)");
}

TEST(LatencyHistogram, TailInCoarseBucketsAndOverflow) {
  auto h = std::make_unique<LatencyHistogram>();
  for (int i = 0; i < 998; ++i) h->record(50'000);  // 50 µs
  h->record(2'345'678);                             // 2.35 ms: 100 µs bucket [2.3, 2.4) ms
  h->record(5'000'000'000);                         // 5 s: overflow
  EXPECT_EQ(h->percentile_ns(0.5), 51'000);
  EXPECT_EQ(h->percentile_ns(0.999), 2'400'000);
  EXPECT_EQ(h->percentile_ns(1.0), 5'000'000'000);  // overflow reports the maximum
  EXPECT_DOUBLE_EQ(h->percentiles().max_us, 5'000'000.0);
}

TEST(LatencyHistogram, ResetAndMerge) {
  auto a = std::make_unique<LatencyHistogram>();
  auto b = std::make_unique<LatencyHistogram>();
  a->record(10'000);
  b->record(20'000);
  b->record(30'000);
  a->merge(*b);
  EXPECT_EQ(a->count(), 3u);
  EXPECT_EQ(a->min_ns(), 10'000);
  EXPECT_EQ(a->max_ns(), 30'000);
  EXPECT_EQ(a->percentile_ns(0.5), 21'000);
  a->reset();
  EXPECT_EQ(a->count(), 0u);
  EXPECT_EQ(a->max_ns(), 0);
}

TEST(LatencyHistogram, RecordDoesNotAllocate) {
  auto h = std::make_unique<LatencyHistogram>();
  const testing::AllocationScope scope;
  for (std::int64_t ns = 0; ns < 3'000'000'000; ns += 997'003) h->record(ns);
  (void)h->percentiles();
  EXPECT_EQ(scope.count(), 0u);
}

}  // namespace
}  // namespace teleop::daemon
