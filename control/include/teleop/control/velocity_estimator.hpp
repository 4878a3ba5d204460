#pragma once
// Velocity from positions by filtered differentiation: a first-order low-pass on the finite
// difference. Used when a drive reports no velocity of its own.
#include <array>
#include <string>

#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

class VelocityEstimator {
 public:
  // cutoff_hz must be > 0 and below the Nyquist frequency 1/(2 period).
  VelocityEstimator(int joints, double period_s, double cutoff_hz, const std::string& where = "velocity");

  // Real-time. The first call sets the reference and returns zero velocity.
  // `periods`: control periods since the previous call (more than 1 after an overrun).
  // `held`: joints whose position is held (their feedback is missing): their estimate stays, and
  // the next real sample is differentiated over the whole time since the last one, rather than
  // a zero step followed by a double one.
  using HeldMask = std::array<bool, kMaxJoints>;
  [[nodiscard]] const JointVector& update(const JointVector& position, int periods = 1,
                                          const HeldMask& held = {}) noexcept;
  [[nodiscard]] const JointVector& velocity() const noexcept { return velocity_; }

  // The filter's step towards a new difference: 1 - exp(-2 pi f_c T).
  [[nodiscard]] static double smoothing(double period_s, double cutoff_hz) noexcept;
  // Standard deviation of the estimate's response to white position noise of position_sigma:
  // the estimate is s/T·(n_k - s·sum (1-s)^(i-1) n_k-i), so (s sigma/T)·sqrt(2/(2 - s)).
  [[nodiscard]] static double noise_sigma(double position_sigma, double period_s, double cutoff_hz) noexcept;
  // How far the estimate lags the velocity: the filter's time constant T/s, plus half a period
  // (a difference is the mean velocity over the period).
  [[nodiscard]] static double lag_s(double period_s, double cutoff_hz) noexcept;
  // Forget the reference (a new start): the next update() returns zero velocity again.
  void restart() noexcept {
    started_ = false;
    velocity_.setZero();
    elapsed_periods_.fill(0);
  }

 private:
  double period_s_;
  double smoothing_;  // 1 - exp(-2 pi f_c T): the filter's step towards the new difference
  bool started_ = false;
  JointVector last_position_;  // of each joint's last real sample
  JointVector velocity_;
  std::array<int, kMaxJoints> elapsed_periods_{};  // since each joint's last real sample
};

}  // namespace teleop::control
