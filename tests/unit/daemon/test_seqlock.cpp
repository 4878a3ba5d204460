// Seqlock<T>: a reader never sees a half-written value, and the writer never waits.
#include "teleop/daemon/seqlock.hpp"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <thread>

namespace teleop::daemon {
namespace {

// Written together: a reader must always see every element equal. Large enough that a write is
// many stores, which a reader without the lock does catch half done.
struct Pair {
  std::array<long, 64> v{};
  [[nodiscard]] bool whole() const {
    for (long x : v) {
      if (x != v[0]) return false;
    }
    return true;
  }
};

TEST(Seqlock, AReaderNeverSeesAHalfWrittenValue) {
  Seqlock<Pair> lock;
  std::atomic<bool> done{false};
  std::atomic<long> reads{0};
  long torn = 0;
  std::thread reader([&] {
    while (!done.load(std::memory_order_relaxed)) {
      const Pair p = lock.read();
      torn += !p.whole();
      reads.fetch_add(1, std::memory_order_relaxed);
    }
  });
  // Writes until the reader has read often while they went on (bounded, for a starved reader).
  long i = 0;
  while (reads.load(std::memory_order_relaxed) < 100'000 && i < 500'000'000) {
    ++i;
    lock.write([i](Pair& p) { p.v.fill(i); });
  }
  done = true;
  reader.join();
  EXPECT_EQ(torn, 0) << "of " << reads.load() << " reads";
  EXPECT_GE(reads.load(), 100'000);
  EXPECT_EQ(lock.read([](const Pair& p) { return p.v.back(); }), i);
}

}  // namespace
}  // namespace teleop::daemon
