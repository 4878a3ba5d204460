#include "teleop/control/energy_balance.hpp"

#include <algorithm>
#include <cmath>

#include "teleop/control/error_bounds.hpp"
#include "teleop/control/parameter_error.hpp"
#include "teleop/control/passivity_layer.hpp"

namespace teleop::control {
void BalanceSettings::validate(const std::string& where) const {
  require_non_negative(where + ".mass", mass);
  require_non_negative(where + ".conservative_force", conservative_force);
  require_non_negative(where + ".force_error", force_error);
}

EnergyBalanceBound::EnergyBalanceBound(const BalanceSettings& settings, double position_sigma,
                                       double quantization_step, int half_window, const std::string& where)
    : settings_(settings),
      sigma_eff_(std::hypot(position_sigma, quantization_step)),
      quantization_(quantization_step),
      displacement_error_(displacement_error_bound(position_sigma, quantization_step)),
      half_(half_window) {
  settings.validate(where);
  require_non_negative(where + ": position sigma", position_sigma);
  require_non_negative(where + ": quantization step", quantization_step);
  require_in_range(where + ": half window", half_window, 0, kMaxHalfWindow);
}

void EnergyBalanceBound::set_encoder_unchecked(double position_sigma, double quantization_step) noexcept {
  sigma_eff_ = std::hypot(position_sigma, quantization_step);
  quantization_ = quantization_step;
  displacement_error_ = displacement_error_bound(position_sigma, quantization_step);
}

void EnergyBalanceBound::restart() noexcept {
  base_ += std::max(0.0, segment_max_);
  samples_ = 0;
  position_sum_ = work_ = g_spread_ = travel_ = current_ = segment_max_ = 0.0;
  have_smoothed_ = false;
}

double EnergyBalanceBound::update(const BalanceSample& s) noexcept {
  const double force = settings_.force_measured ? s.force : 0.0;
  const long span = 2L * half_ + 1;
  auto at = [](long index) { return static_cast<std::size_t>(index % static_cast<long>(kRing)); };
  const long k = samples_++;
  // The force that did work on the joint over the period ending now (none before the first sample).
  const double g = k == 0 ? 0.0 : s.applied_torque + 0.5 * (last_force_ + force);
  last_force_ = force;
  positions_[at(k)] = s.position;
  forces_g_[at(k)] = g;
  velocities_[at(k)] = s.velocity;
  velocity_errors_[at(k)] = kBoundSigmas * s.velocity_sigma;
  velocity_lags_[at(k)] = s.velocity_lag_s;
  position_sum_ += s.position;
  if (k >= span) position_sum_ -= positions_[at(k - span)];
  if (k + 1 < span) return bound();

  // The smoothed position at the window's centre c, and the work of the period ending there.
  const long c = k - half_;
  const double smoothed = position_sum_ / static_cast<double>(span);
  const double g_c = forces_g_[at(c)];
  if (!have_smoothed_) {
    have_smoothed_ = true;
    start_smoothed_ = last_smoothed_ = smoothed;
    first_g_ = g_c;
    return bound();
  }
  const double dq = smoothed - last_smoothed_;
  last_smoothed_ = smoothed;
  work_ += g_c * dq;
  travel_ += std::abs(dq);
  // Noise sample i = k - h - 1 pairs with G_i-h - G_i+h+1 = G_(k-2h-1) - G_k.
  if (k - span >= 0) {
    const double d = forces_g_[at(k - span)] - g;
    g_spread_ += d * d;
  }

  // The ends of the telescoped sum: the first and the newest window's noise times its G;
  // quantization (not white when the joint is slow) counted as a worst case there too.
  const double window_sigma = sigma_eff_ / std::sqrt(static_cast<double>(span));
  const double ends = std::abs(first_g_) + std::abs(g_c);
  const double noise = kBoundSigmas * (sigma_eff_ * std::sqrt(g_spread_) / static_cast<double>(span) + window_sigma * ends) +
                       quantization_ * ends;
  const double force_error = settings_.force_measured ? settings_.force_error * travel_ : 0.0;
  // The conservative forces: the load model's (its potential V below, |V'| <= max_torque), and
  // what its error and any other conservative force can add (docs/design.md "Gravity and
  // constant loads").
  const double unmodelled = settings_.conservative_force + load_.error_bound;
  const double conservative = load_.max_torque() + unmodelled;
  // Kinetic energy at c from above: the estimate, its noise, and its lag behind an acceleration
  // of at most (|G| + conservative)/m (friction only ever slows the joint).
  const double m = settings_.mass;
  const double lag = (std::abs(g_c) + conservative) / m * velocity_lags_[at(c)];
  const double speed = std::abs(velocities_[at(c)]) + velocity_errors_[at(c)] + lag;
  const double kinetic = 0.5 * m * speed * speed;
  // What the conservative forces stored: V's change, V's error from the positions', the rest's bound.
  const double stored = load_.potential(smoothed) - load_.potential(start_smoothed_) +
                        load_.max_torque() * displacement_error_ +
                        unmodelled * (std::abs(smoothed - start_smoothed_) + displacement_error_);
  current_ = work_ - noise - force_error - kinetic - stored;
  segment_max_ = std::max(segment_max_, current_);
  return bound();
}

}  // namespace teleop::control
