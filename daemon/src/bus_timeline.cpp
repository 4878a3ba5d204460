#include "teleop/daemon/bus_timeline.hpp"

#include <algorithm>
#include <cmath>

namespace teleop::daemon {

MicrosecondHistogram::MicrosecondHistogram(int min_us, int max_us)
    : min_us_(min_us), bins_(static_cast<std::size_t>(max_us - min_us + 1), 0) {}

void MicrosecondHistogram::add(std::int64_t ns) noexcept {
  const auto us = static_cast<std::int64_t>(std::floor(static_cast<double>(ns) / 1e3));
  const std::int64_t bin = std::clamp<std::int64_t>(us - min_us_, 0, static_cast<std::int64_t>(bins_.size()) - 1);
  ++bins_[static_cast<std::size_t>(bin)];
  ++samples_;
  min_ns_ = std::min(min_ns_, ns);
  max_ns_ = std::max(max_ns_, ns);
}

double MicrosecondHistogram::quantile_us(double q) const noexcept {
  if (samples_ == 0) return NAN;
  const auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(samples_)));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < bins_.size(); ++i) {
    seen += bins_[i];
    if (seen >= std::max<std::uint64_t>(rank, 1)) {
      const double us = static_cast<double>(min_us_) + static_cast<double>(i);
      return std::clamp(us, min_us(), max_us());
    }
  }
  return max_us();
}

double MicrosecondHistogram::max_us() const noexcept { return samples_ ? static_cast<double>(max_ns_) / 1e3 : NAN; }
double MicrosecondHistogram::min_us() const noexcept { return samples_ ? static_cast<double>(min_ns_) / 1e3 : NAN; }

}  // namespace teleop::daemon
