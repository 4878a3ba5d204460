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
  smoothing_ = 1.0 - std::exp(-2.0 * std::numbers::pi * cutoff_hz * period_s);
  last_position_.setZero(joints);
  velocity_.setZero(joints);
}

const JointVector& VelocityEstimator::update(const JointVector& position, int periods) noexcept {
  if (started_) {
    const double elapsed_s = (periods < 1 ? 1 : periods) * period_s_;
    velocity_ += smoothing_ * ((position - last_position_) / elapsed_s - velocity_);
  }
  started_ = true;
  last_position_ = position;
  return velocity_;
}

}  // namespace teleop::control
