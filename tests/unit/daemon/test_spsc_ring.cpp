#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <thread>

#include "allocation_counter.hpp"
#include "teleop/daemon/telemetry.hpp"

namespace teleop::daemon {
namespace {

TEST(SpscRing, FillDrainAndCountDrops) {
  SpscRing<int, 8> ring;
  int out = 0;
  EXPECT_FALSE(ring.try_pop(out));
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(ring.try_push(i));
  EXPECT_FALSE(ring.try_push(100));
  EXPECT_FALSE(ring.try_push(101));
  EXPECT_EQ(ring.dropped(), 2u);
  for (int i = 0; i < 8; ++i) {
    ASSERT_TRUE(ring.try_pop(out));
    EXPECT_EQ(out, i);  // the dropped items never appear
  }
  EXPECT_FALSE(ring.try_pop(out));
  // Wrap-around: indices keep counting past the capacity.
  for (int round = 0; round < 5; ++round) {
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(ring.try_push(round * 10 + i));
    for (int i = 0; i < 5; ++i) {
      ASSERT_TRUE(ring.try_pop(out));
      EXPECT_EQ(out, round * 10 + i);
    }
  }
  EXPECT_EQ(ring.dropped(), 2u);
}

// One producer, one consumer, a fixed count: every item arrives exactly once and in order.
// The producer retries when the ring is full; each failed push is counted as a drop, so the
// ring's counter must equal the producer's own count of failures.
TEST(SpscRing, TwoThreadStressKeepsOrder) {
  constexpr std::uint64_t kCount = 1'000'000;
  struct Item {
    std::uint64_t seq;
    std::uint64_t check;  // a second word, so that a torn copy would show
  };
  auto ring_storage = std::make_unique<SpscRing<Item, 1024>>();  // off the test's stack
  auto& ring = *ring_storage;
  std::uint64_t full = 0;
  std::thread producer([&full, &ring] {
    for (std::uint64_t i = 0; i < kCount; ++i) {
      while (!ring.try_push(Item{i, ~i})) {
        ++full;
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 0;
  Item item{};
  while (expected < kCount) {
    if (!ring.try_pop(item)) {
      std::this_thread::yield();
      continue;
    }
    ASSERT_EQ(item.seq, expected);
    ASSERT_EQ(item.check, ~expected);
    ++expected;
  }
  producer.join();
  EXPECT_FALSE(ring.try_pop(item));
  EXPECT_EQ(ring.dropped(), full);
}

TEST(SpscRing, PushAndPopDoNotAllocate) {
  auto ring_storage = std::make_unique<SampleRing>();  // ~1.5 MB: not on the stack
  auto& ring = *ring_storage;
  CycleSample s, out;
  const testing::AllocationScope scope;
  for (int i = 0; i < 10'000; ++i) {
    s.cycle = static_cast<std::uint64_t>(i);
    (void)ring.try_push(s);
    if (i % 2 == 0) (void)ring.try_pop(out);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GT(ring.dropped(), 0u);  // it did fill up
}

}  // namespace
}  // namespace teleop::daemon
