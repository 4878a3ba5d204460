#pragma once
// Counts heap allocations made by this thread, for the zero-allocation tests. Linking
// allocation_counter.cpp into a test executable replaces the global operator new/delete.
#include <cstddef>

namespace teleop::testing {

[[nodiscard]] std::size_t allocations_on_this_thread() noexcept;

// Allocations made while an instance is alive.
class AllocationScope {
 public:
  AllocationScope() noexcept : start_(allocations_on_this_thread()) {}
  [[nodiscard]] std::size_t count() const noexcept { return allocations_on_this_thread() - start_; }

 private:
  std::size_t start_;
};

}  // namespace teleop::testing
