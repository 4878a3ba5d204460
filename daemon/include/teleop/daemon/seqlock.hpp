#pragma once
// A value that one thread writes and others read without a lock: the writer never waits (the
// cycle may write it), a reader retries while a write was under way. For small plain records the
// cycle publishes now and then (its stop record, the calibrations' status). Reading allocates
// nothing; what the reader does with its copy is its own business.
#include <atomic>
#include <cstdint>

namespace teleop::daemon {

template <typename T>
class Seqlock {
 public:
  // The one writer: `modify(T&)` changes the value in place; readers meanwhile retry.
  template <typename Modify>
  void write(Modify&& modify) noexcept {
    sequence_.fetch_add(1, std::memory_order_relaxed);  // odd: writing
    std::atomic_thread_fence(std::memory_order_release);
    modify(value_);
    sequence_.fetch_add(1, std::memory_order_release);  // even: done
  }
  // Any thread: `project(const T&)` of a consistent value (a copy of what it needs).
  template <typename Project>
  [[nodiscard]] auto read(Project&& project) const noexcept {
    for (;;) {
      const std::uint32_t before = sequence_.load(std::memory_order_acquire);
      if (before & 1U) continue;
      auto copy = project(value_);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (sequence_.load(std::memory_order_relaxed) == before) return copy;
    }
  }
  [[nodiscard]] T read() const noexcept {
    return read([](const T& v) { return v; });
  }

 private:
  T value_{};
  std::atomic<std::uint32_t> sequence_{0};
};

}  // namespace teleop::daemon
