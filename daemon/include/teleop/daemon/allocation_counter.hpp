#pragma once
// Counts the heap allocations each thread makes, to prove that the real-time paths make none.
// Linking allocation_counter.cpp into an executable replaces the global operator new/delete with
// counting versions (one thread_local increment per allocation). teleopd links it, so every run's
// summary says how often the cycle allocated; so do the zero-allocation tests.
#include <cstdint>

namespace teleop::daemon {

[[nodiscard]] std::uint64_t allocations_on_this_thread() noexcept;

// Allocations made on this thread while an instance is alive.
class AllocationScope {
 public:
  AllocationScope() noexcept : start_(allocations_on_this_thread()) {}
  [[nodiscard]] std::uint64_t count() const noexcept { return allocations_on_this_thread() - start_; }

 private:
  std::uint64_t start_;
};

}  // namespace teleop::daemon
