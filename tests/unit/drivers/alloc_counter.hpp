#pragma once
// The drivers tests' spelling of the daemon's allocation counter (daemon/src/allocation_counter.cpp,
// linked into test_drivers):
//   teleop::test::AllocationCounter counter;   // starts counting
//   bus.send(frame);
//   EXPECT_EQ(counter.allocations(), 0U);
#include <cstdint>

#include "teleop/daemon/allocation_counter.hpp"

namespace teleop::test {

class AllocationCounter {
 public:
  [[nodiscard]] std::uint64_t allocations() const noexcept { return scope_.count(); }

 private:
  daemon::AllocationScope scope_;
};

}  // namespace teleop::test
