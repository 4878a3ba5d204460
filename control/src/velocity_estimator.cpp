#include "teleop/control/velocity_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

void require_below_nyquist(const std::string& where, const char* name, double cutoff_hz, double period_s) {
  if (cutoff_hz >= 0.5 / period_s) {
    throw ParameterError(where + ": " + name + " = " + std::to_string(cutoff_hz) +
                         ": expected below the Nyquist frequency " + std::to_string(0.5 / period_s) + " Hz");
  }
}

// A stage's step over n periods: 1 - (1 - s)^n, the first-order low-pass's own response.
double step_over(double s, int n) noexcept { return n == 1 ? s : 1.0 - std::pow(1.0 - s, n); }

}  // namespace

VelocityEstimator::VelocityEstimator(int joints, double period_s, double cutoff_hz, double slow_cutoff_hz,
                                     const std::array<double, kMaxJoints>& position_sigma,
                                     const std::string& where)
    : period_s_(period_s) {
  require_in_range(where + ": joints", joints, 1, kMaxJoints);
  require_positive(where + ": period", period_s);
  require_positive(where + ": velocity_cutoff_hz", cutoff_hz);
  require_non_negative(where + ": velocity_slow_cutoff_hz", slow_cutoff_hz);
  require_below_nyquist(where, "velocity_cutoff_hz", cutoff_hz, period_s);
  require_below_nyquist(where, "velocity_slow_cutoff_hz", slow_cutoff_hz, period_s);
  fast_ = smoothing(period_s, cutoff_hz);
  slow_ = slow_cutoff_hz > 0.0 ? smoothing(period_s, slow_cutoff_hz) : 0.0;
  fast_lag_s_ = lag_s(period_s, cutoff_hz, 1);
  slow_lag_s_ = slow_cutoff_hz > 0.0 ? lag_s(period_s, slow_cutoff_hz, 2) : fast_lag_s_;
  fast_gain_ = noise_sigma(1.0, period_s, cutoff_hz, 1);
  slow_gain_ = slow_cutoff_hz > 0.0 ? noise_sigma(1.0, period_s, slow_cutoff_hz, 2) : fast_gain_;
  for (std::size_t j = 0; j < kMaxJoints; ++j) require_non_negative(where + ": position sigma", position_sigma[j]);
  set_position_sigma(position_sigma);
  for (JointVector* v : {&fast_estimate_, &slow_stage_, &slow_estimate_, &velocity_}) {
    v->setZero(joints);
  }
  weight_.fill(slow_ > 0.0 ? 0.0 : 1.0);
}

double VelocityEstimator::smoothing(double period_s, double cutoff_hz) noexcept {
  return 1.0 - std::exp(-2.0 * std::numbers::pi * cutoff_hz * period_s);
}

double VelocityEstimator::noise_sigma(double position_sigma, double period_s, double cutoff_hz,
                                      int stages) noexcept {
  if (position_sigma <= 0.0) return 0.0;
  const double s = smoothing(period_s, cutoff_hz);
  if (stages <= 1) {
    // The estimate is s/T·(n_k - s·sum (1-s)^(i-1) n_k-i): (s sigma/T)·sqrt(2/(2 - s)).
    return s * position_sigma / period_s * std::sqrt(2.0 / (2.0 - s));
  }
  // Sum the squared impulse response of difference -> stages, until it has died away.
  std::array<double, 4> state{};
  double sum_sq = 0.0;
  const int n = static_cast<int>(std::ceil(60.0 * stages / s)) + 2;
  for (int k = 0; k < n; ++k) {
    double x = (k == 0 ? 1.0 : k == 1 ? -1.0 : 0.0) / period_s;
    for (int i = 0; i < std::min(stages, 4); ++i) {
      state[static_cast<std::size_t>(i)] += s * (x - state[static_cast<std::size_t>(i)]);
      x = state[static_cast<std::size_t>(i)];
    }
    sum_sq += x * x;
  }
  return position_sigma * std::sqrt(sum_sq);
}

double VelocityEstimator::lag_s(double period_s, double cutoff_hz, int stages) noexcept {
  return stages * period_s / smoothing(period_s, cutoff_hz) + 0.5 * period_s;
}

double VelocityEstimator::fast_weight(int joint) const noexcept {
  if (slow_ <= 0.0) return 1.0;
  const double sigma = fast_sigma_[static_cast<std::size_t>(joint)];
  if (sigma <= 0.0) return 1.0;  // no noise: nothing to gain from the slow path
  // The speed as the slow path sees it, or as the fast path does beyond its noise: the fast
  // path notices an acceleration out of a reversal long before the slow path does.
  const double speed = std::max(std::abs(slow_estimate_[joint]), std::abs(fast_estimate_[joint]) - 3.0 * sigma);
  return std::clamp((speed - sigma) / (2.0 * sigma), 0.0, 1.0);
}

double VelocityEstimator::noise_sigma(int joint) const noexcept {
  const double w = weight_[static_cast<std::size_t>(joint)];
  const auto j = static_cast<std::size_t>(joint);
  return w * fast_sigma_[j] + (1.0 - w) * slow_sigma_[j];
}

double VelocityEstimator::lag_s(int joint) const noexcept {
  const double w = weight_[static_cast<std::size_t>(joint)];
  return w * fast_lag_s_ + (1.0 - w) * slow_lag_s_;
}

void VelocityEstimator::set_position_sigma(const std::array<double, kMaxJoints>& position_sigma) noexcept {
  for (std::size_t j = 0; j < kMaxJoints; ++j) {
    fast_sigma_[j] = fast_gain_ * position_sigma[j];
    slow_sigma_[j] = slow_gain_ * position_sigma[j];
  }
}

void VelocityEstimator::restart() noexcept {
  for (JointVector* v : {&fast_estimate_, &slow_stage_, &slow_estimate_, &velocity_}) v->setZero();
  weight_.fill(slow_ > 0.0 ? 0.0 : 1.0);
}

const JointVector& VelocityEstimator::update(const JointMotion& motion) noexcept {
  for (int i = 0; i < velocity_.size(); ++i) {
    const auto j = static_cast<std::size_t>(i);
    const int n = motion.span[j];
    if (n <= 0) continue;  // held, or no reference yet
    const double difference = motion.displacement[i] / (n * period_s_);
    fast_estimate_[i] += step_over(fast_, n) * (difference - fast_estimate_[i]);
    if (slow_ > 0.0) {
      const double s = step_over(slow_, n);
      slow_stage_[i] += s * (difference - slow_stage_[i]);
      slow_estimate_[i] += s * (slow_stage_[i] - slow_estimate_[i]);
    }
    const double w = weight_[j] = fast_weight(i);
    velocity_[i] = w * fast_estimate_[i] + (1.0 - w) * slow_estimate_[i];
  }
  return velocity_;
}

}  // namespace teleop::control
