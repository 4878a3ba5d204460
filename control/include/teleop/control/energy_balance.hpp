#pragma once
// A second, model-free lower bound on the energy friction dissipated in one slave joint, from the
// joint's own energy balance (docs/design.md "The energy balance bound"):
//   dissipated = W_actuator + W_environment + W_conservative - (KE(now) - KE(start))
// with each term bounded against its measurement error:
//   W_actuator + W_environment = sum G·Δq̃, G = the torque that acted over the period (as booked)
//     plus the measured interaction force (trapezoid), q̃ the measured position smoothed by a
//     centred moving average of 2h+1 samples (the bound lags h samples). Against raw positions
//     the error is sum n_j·(G_j - G_j+1) (n: position noise), whose spread grows with the
//     noise-driven jitter of G; against q̃ it telescopes to sum n_i·(G_i-h - G_i+h+1)/(2h+1),
//     standard deviation sigma/(2h+1)·sqrt(sum (G_i-h - G_i+h+1)²): subtract five of them, plus
//     the force sensor's resolution over the distance moved. Assumed: white noise, and a motion
//     smooth over the window (the average of the true position is the true position);
//   KE(now) <= ½ m (|v̂| + 5 sigma_v + lag)², KE(start) >= 0, m an upper bound on the mass;
//   W_conservative >= -(V(q) - V(q_start)) - V's error - (F_c + e)·(|q - q_start| + error), V the load
//     model's potential (load_model.hpp; none: V = 0), e its error bound, and F_c a bound on any
//     other conservative force: what the load stored is not counted as dissipated.
// The friction model's estimate and this bound are lower bounds under different assumptions; the
// controller credits the smaller. Without a force sensor the balance counts the environment's
// dissipation too: it is then only a ceiling on friction (the controller says so at start-up).
#include <array>
#include <string>

#include "teleop/control/load_model.hpp"

namespace teleop::control {

struct BalanceSettings {
  double mass = 0.0;                // kg or kg·m²: an upper bound on the joint's moving mass; 0 = no balance
  double conservative_force = 0.0;  // N or N·m: bound on a conservative force no load model describes
  bool force_measured = true;       // a force sensor measures the environment's force on the joint
  double force_error = 0.0;         // N or N·m: the force sensor's worst error (half its resolution)

  [[nodiscard]] bool enabled() const noexcept { return mass > 0.0; }
  void validate(const std::string& where) const;
  bool operator==(const BalanceSettings&) const = default;
};

// What one balance step needs, measured at this sample.
struct BalanceSample {
  double position;         // measured
  double velocity;         // estimate
  double velocity_sigma;   // the standard deviation of its noise
  double velocity_lag_s;   // how far it can lag the velocity per unit of acceleration
  double applied_torque;   // what acted during the period that just ended (booked)
  double force;            // measured interaction force (environment on joint); ignored without sensor
};

class EnergyBalanceBound {
 public:
  // position_sigma and quantization_step: the joint's encoder. half_window: h, samples (the
  // moving average spans 2h+1).
  EnergyBalanceBound(const BalanceSettings& settings, double position_sigma, double quantization_step,
                     int half_window, const std::string& where = "energy balance");
  static constexpr int kMaxHalfWindow = 512;

  // Real-time. Returns the current bound (J, may be negative early on). The first call after
  // construction or restart() only sets the reference.
  double update(const BalanceSample& s) noexcept;
  [[nodiscard]] double bound() const noexcept { return base_ + current_; }

  // A new start after a stop: what the past segment certified (its largest bound: dissipation
  // only grows) is kept, the balance starts over from the new state.
  void restart() noexcept;
  void set_settings_unchecked(const BalanceSettings& settings) noexcept { settings_ = settings; }
  // The joint's load model (validated by the caller); none by default. Before the first update.
  void set_load_unchecked(const LoadModel& load) noexcept { load_ = load; }
  [[nodiscard]] const LoadModel& load() const noexcept { return load_; }
  // A retuned encoder (real-time; validated by the caller): the noise terms use it from now on.
  void set_encoder_unchecked(double position_sigma, double quantization_step) noexcept;
  // The force sensor's error from now on (a tare: force_tare.hpp); it weighs the whole travel.
  void set_force_error_unchecked(double force_error) noexcept { settings_.force_error = force_error; }
  [[nodiscard]] const BalanceSettings& settings() const noexcept { return settings_; }

 private:
  BalanceSettings settings_;
  LoadModel load_;
  double sigma_eff_;       // position error as noise: sqrt(sigma² + Δ²)
  double quantization_;
  double displacement_error_;
  int half_;

  static constexpr std::size_t kRing = 2 * kMaxHalfWindow + 2;
  std::array<double, kRing> positions_{};   // measured, last 2h+1
  std::array<double, kRing> forces_g_{};    // G of the period ending at each sample, last 2h+2
  std::array<double, kRing> velocities_{};  // estimates, last h+1
  std::array<double, kRing> velocity_errors_{};  // their five sigma
  std::array<double, kRing> velocity_lags_{};
  long samples_ = 0;          // since the (re)start
  double position_sum_ = 0.0; // of the last 2h+1 positions
  double last_force_ = 0.0;
  bool have_smoothed_ = false;
  double start_smoothed_ = 0.0, last_smoothed_ = 0.0;
  double first_g_ = 0.0;
  double work_ = 0.0;         // sum G·Δq̃
  double g_spread_ = 0.0;     // sum (G_i-h - G_i+h+1)²
  double travel_ = 0.0;       // sum |Δq̃| (for the force error)
  double current_ = 0.0;       // this segment's bound now
  double segment_max_ = 0.0;   // its largest so far
  double base_ = 0.0;          // certified by past segments
};

}  // namespace teleop::control
