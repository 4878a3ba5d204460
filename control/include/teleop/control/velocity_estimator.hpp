#pragma once
// Velocity from positions by filtered differentiation, used when a drive reports no velocity of
// its own. Two paths run on the same finite difference:
//   fast: one first-order low-pass at `cutoff_hz` (little lag, for quick motion);
//   slow: two first-order stages at `slow_cutoff_hz` (far less noise, and its per-period
//         change, which the PD and the damper turn into torque jitter, is smaller still).
// The estimate blends them by the slow path's speed in units of the fast path's noise sigma_f:
// all slow below 1 sigma_f, all fast above 3 sigma_f. Slow motion, where the fast path's noise
// would dominate, gets the quiet estimate; quick motion, where lag matters, the fast one. Each
// path's error behind a bounded acceleration is at most acceleration x its lag (both impulse
// responses are non-negative), and its noise has a known sigma, so a blend (a convex
// combination) has at most the same blend of the two: noise_sigma() and lag_s() per joint.
// Without slow_cutoff_hz (0) the estimate is the fast path alone. docs/design.md "Velocity".
#include <array>
#include <string>

#include "teleop/control/joint_motion.hpp"
#include "teleop/control/joint_vector.hpp"

namespace teleop::control {

class VelocityEstimator {
 public:
  // cutoff_hz, slow_cutoff_hz (0 = none) must be > 0 and below the Nyquist frequency 1/(2 period).
  // position_sigma: each joint's position noise as white noise (sqrt(sigma² + step²)).
  VelocityEstimator(int joints, double period_s, double cutoff_hz, double slow_cutoff_hz = 0.0,
                    const std::array<double, kMaxJoints>& position_sigma = {},
                    const std::string& where = "velocity");

  // Real-time. Each joint with a new real sample differentiates its displacement over the span
  // since its last one; a held joint keeps its estimate (MotionTracker: a held sample followed by
  // a catch-up is one difference, not a zero step and a double one). No motion yet: zero.
  [[nodiscard]] const JointVector& update(const JointMotion& motion) noexcept;
  [[nodiscard]] const JointVector& velocity() const noexcept { return velocity_; }
  // The fast path alone (little lag, for predicting the coming displacement).
  [[nodiscard]] const JointVector& fast_velocity() const noexcept { return fast_estimate_; }
  // Per joint, of the estimate now: the standard deviation of its noise, and how far it can lag
  // the true velocity per unit of acceleration (s).
  [[nodiscard]] double noise_sigma(int joint) const noexcept;
  [[nodiscard]] double lag_s(int joint) const noexcept;

  // A first-order stage's step towards its input: 1 - exp(-2 pi f_c T).
  [[nodiscard]] static double smoothing(double period_s, double cutoff_hz) noexcept;
  // Standard deviation of one path's response to white position noise of position_sigma:
  // `stages` first-order stages at cutoff_hz on the finite difference (summed impulse response).
  [[nodiscard]] static double noise_sigma(double position_sigma, double period_s, double cutoff_hz,
                                          int stages = 1) noexcept;
  // How far a path lags the velocity: its stages' time constants T/s, plus half a period (a
  // difference is the mean velocity over the period).
  [[nodiscard]] static double lag_s(double period_s, double cutoff_hz, int stages = 1) noexcept;
  // The most either path can have: the fast path's noise (the larger) and the slow path's lag.
  [[nodiscard]] double largest_noise_sigma(int joint) const noexcept {
    return fast_sigma_[static_cast<std::size_t>(joint)];
  }
  [[nodiscard]] double largest_lag_s() const noexcept { return slow_ > 0.0 ? slow_lag_s_ : fast_lag_s_; }

  // A new start: the estimates back to zero.
  void restart() noexcept;
  // A retuned encoder noise (real-time: each path's sigma is proportional to it).
  void set_position_sigma(const std::array<double, kMaxJoints>& position_sigma) noexcept;

 private:
  [[nodiscard]] double fast_weight(int joint) const noexcept;

  double period_s_;
  double fast_;  // each path's step per period (smoothing())
  double slow_;  // 0: no slow path
  double fast_lag_s_, slow_lag_s_;
  double fast_gain_, slow_gain_;  // each path's noise sigma per unit of position sigma
  std::array<double, kMaxJoints> fast_sigma_{}, slow_sigma_{};
  JointVector fast_estimate_, slow_stage_, slow_estimate_;
  JointVector velocity_;
  std::array<double, kMaxJoints> weight_{};  // the fast path's share in the estimate now
};

}  // namespace teleop::control
