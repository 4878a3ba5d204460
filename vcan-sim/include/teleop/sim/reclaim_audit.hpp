#pragma once
// The passivity promise checked against the plant's truth (docs/design.md "Units and energy
// books"): the tank may only be credited with friction energy the slave really dissipated. Fed
// the reclaimed and the physically dissipated energy after each step whose torques reached the
// plant, it keeps the worst excess of the one over the other; above 0 the books created energy.
// The one implementation of that rule for teleop-sim's experiments, teleopd's embedded emulator
// (the run summary's max_reclaim_excess_J) and the daemon's tests.
#include <algorithm>
#include <limits>

namespace teleop::sim {

class ReclaimAudit {
 public:
  void observe(double reclaimed_J, double dissipated_J) noexcept {
    max_excess_J_ = std::max(max_excess_J_, reclaimed_J - dissipated_J);
  }
  // -infinity before the first observation.
  [[nodiscard]] double max_excess_J() const noexcept { return max_excess_J_; }

 private:
  double max_excess_J_ = -std::numeric_limits<double>::infinity();
};

}  // namespace teleop::sim
