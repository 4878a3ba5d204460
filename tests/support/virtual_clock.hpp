#pragma once
// The daemon's Clock in virtual time, for tests that step the cycle by hand: now_ns() is what the
// test sets (realtime_ns() follows it), so a run is deterministic and takes no wall time.
#include <cstdint>

#include "teleop/daemon/feedback_collector.hpp"

namespace teleop::testing {

class VirtualClock final : public daemon::Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() const noexcept override { return now; }
  std::int64_t now = 1'000'000'000;
};

}  // namespace teleop::testing
