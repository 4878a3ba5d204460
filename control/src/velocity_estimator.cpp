#include "teleop/control/velocity_estimator.hpp"

#include <cmath>
#include <numbers>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

VelocityEstimator::VelocityEstimator(int joints, double period_s, double cutoff_hz,
                                     const std::string& where)
    : period_s_(period_s) {
  require_in_range(where + ": joints", joints, 1, kMaxJoints);
  require_positive(where + ": period", period_s);
  require_positive(where + ": velocity_cutoff_hz", cutoff_hz);
  if (cutoff_hz >= 0.5 / period_s) {
    throw ParameterError(where + ": velocity_cutoff_hz = " + std::to_string(cutoff_hz) +
                         ": expected below the Nyquist frequency " + std::to_string(0.5 / period_s) + " Hz");
  }
  smoothing_ = smoothing(period_s, cutoff_hz);
  last_position_.setZero(joints);
  velocity_.setZero(joints);
}

double VelocityEstimator::smoothing(double period_s, double cutoff_hz) noexcept {
  return 1.0 - std::exp(-2.0 * std::numbers::pi * cutoff_hz * period_s);
}

double VelocityEstimator::noise_sigma(double position_sigma, double period_s, double cutoff_hz) noexcept {
  const double s = smoothing(period_s, cutoff_hz);
  return s * position_sigma / period_s * std::sqrt(2.0 / (2.0 - s));
}

double VelocityEstimator::lag_s(double period_s, double cutoff_hz) noexcept {
  return period_s / smoothing(period_s, cutoff_hz) + 0.5 * period_s;
}

const JointVector& VelocityEstimator::update(const JointVector& position, int periods,
                                            const HeldMask& held) noexcept {
  const int step = periods < 1 ? 1 : periods;
  for (int i = 0; i < position.size(); ++i) {
    const auto j = static_cast<std::size_t>(i);
    if (!started_) {
      last_position_[i] = position[i];
      elapsed_periods_[j] = 0;
      continue;
    }
    elapsed_periods_[j] += step;
    if (held[j]) continue;
    const int n = elapsed_periods_[j];
    // The filter's step over n periods: 1 - (1 - s)^n, the first-order low-pass's own response.
    const double smoothing = n == 1 ? smoothing_ : 1.0 - std::pow(1.0 - smoothing_, n);
    velocity_[i] += smoothing * ((position[i] - last_position_[i]) / (n * period_s_) - velocity_[i]);
    last_position_[i] = position[i];
    elapsed_periods_[j] = 0;
  }
  started_ = true;
  return velocity_;
}

}  // namespace teleop::control
