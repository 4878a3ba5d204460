#include "teleop/control/friction_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

// The smallest block length s dividing W with W/s <= kMaxBlocks block means.
int block_length(int window) noexcept {
  for (int s = (window + EstimatorSettings::kMaxBlocks - 1) / EstimatorSettings::kMaxBlocks; s < window; ++s) {
    if (window % s == 0) return s;
  }
  return window;
}

// Bound on the probability that, over any stretch of consecutive terms ending at one of `ends`
// end points, the noise gains more than `eps`: each term's noise has a mean <= -mu, and a sum of
// n terms is sub-gamma with variance factor n*v and scale b (design.md "Several windows").
double stretch_probability(double mu, double v, double b, double eps, double ends) noexcept {
  if (v <= 0.0 && b <= 0.0) return 0.0;  // no noise
  if (!(mu > 0.0)) return 1.0;           // no drift: some stretch gains anything eventually
  const double f = v >= b * mu ? 2.0 * v * eps * mu / ((v + b * mu) * (v + b * mu)) : eps / (2.0 * b);
  const double a = v / mu + b;
  const double longest = std::max(0.0, (2.0 * a * f - eps) / mu);  // longer stretches: geometric tail
  const double log_p = std::log(ends) + std::log(longest + 1.0 + 2.0 * a / mu) - f;
  return log_p >= 0.0 ? 1.0 : std::exp(log_p);
}

}  // namespace

std::string_view to_string(EstimatorKind kind) noexcept {
  switch (kind) {
    case EstimatorKind::none: return "none";
    case EstimatorKind::paper: return "paper";
    case EstimatorKind::exact: return "exact";
    case EstimatorKind::windowed: return "windowed";
    case EstimatorKind::multiwindow: return "multiwindow";
  }
  return "?";
}

EstimatorKind estimator_kind_from_string(std::string_view name) {
  for (auto kind : {EstimatorKind::none, EstimatorKind::paper, EstimatorKind::exact, EstimatorKind::windowed,
                    EstimatorKind::multiwindow}) {
    if (name == to_string(kind)) return kind;
  }
  throw ParameterError("estimator \"" + std::string(name) +
                       "\": expected one of none, paper, exact, windowed, multiwindow");
}

void FrictionModel::validate(const std::string& where) const {
  require_non_negative(where + ": friction.coulomb", coulomb);
  if (coulomb_negative) require_non_negative(where + ": friction.coulomb_negative", *coulomb_negative);
  require_non_negative(where + ": friction.viscous", viscous);
  require_non_negative(where + ": noise.quantization_step", quantization_step);
  require_non_negative(where + ": noise.sigma", noise_sigma);
}

void EstimatorSettings::validate(const std::string& where) const {
  require_in_range(where + ": estimator.window", window, 1, kMaxWindow);
  require_non_negative(where + ": estimator.noise_margin", noise_margin);
  if (kind != EstimatorKind::multiwindow) return;
  // Without a margin the noise has no negative drift and some stretch overclaims eventually.
  require_positive(where + ": estimator.noise_margin (multiwindow)", noise_margin);
  require_in_range(where + ": estimator.windows: count", window_count, 1, kMaxWindows);
  for (int i = 0; i < window_count; ++i) {
    const int w = windows[static_cast<std::size_t>(i)];
    const std::string name = where + ": estimator.windows[" + std::to_string(i) + "]";
    require_in_range(name, w, i == 0 ? 1 : windows[static_cast<std::size_t>(i - 1)] + 1, kMaxLongWindow);
  }
  if (!(confidence >= 0.5 && confidence < 1.0)) {
    std::ostringstream message;
    message << where << ": estimator.confidence = " << confidence << ": expected a probability in [0.5, 1)";
    throw ParameterError(message.str());
  }
  require_positive(where + ": estimator.tolerance", tolerance);
}

FrictionEnergyEstimator::FrictionEnergyEstimator(const FrictionModel& model,
                                                 const EstimatorSettings& settings,
                                                 double period_s, const std::string& where)
    : settings_(settings), period_s_(period_s) {
  require_positive(where + ": period", period_s);
  settings.validate(where);
  // The windows and their slices of the ring pool are fixed here, for the estimator's life.
  const bool multi = settings.kind == EstimatorKind::multiwindow;
  window_count_ = multi ? settings.window_count : 1;
  int offset = 0;
  for (int i = 0; i < window_count_; ++i) {
    Window& w = windows_[static_cast<std::size_t>(i)];
    w.length = multi ? settings.windows[static_cast<std::size_t>(i)]
                     : (settings.kind == EstimatorKind::windowed ? settings.window : 1);
    w.block = multi ? block_length(w.length) : 1;
    w.blocks = w.length / w.block;
    w.inv_block = 1.0 / w.block;
    w.weight = 1.0 / w.blocks;
    w.offset = offset;
    offset += w.blocks + 1;
  }
  set_model(model, where);
}

void FrictionEnergyEstimator::set_model(const FrictionModel& model, const std::string& where) {
  model.validate(where);
  set_model_unchecked(model);
}

void FrictionEnergyEstimator::set_model_unchecked(const FrictionModel& model) noexcept {
  model_ = model;
  const double sigma = model.noise_sigma;
  Window& first = windows_[0];
  switch (settings_.kind) {
    case EstimatorKind::paper:
      // Eq. 18 as printed: mu_|eta| = sigma/sqrt(2 pi); eq. 20-21 subtract 2 mu_|eta| and 2 mu_eta2.
      first.coulomb_noise = 2.0 * sigma / std::sqrt(2.0 * std::numbers::pi);
      first.viscous_noise = 2.0 * sigma * sigma;
      quantization_clamped_ = false;
      break;
    case EstimatorKind::exact:
    case EstimatorKind::windowed: {
      // eta(k) - eta(k-W) ~ N(0, 2 sigma^2): E|.| = 2 sigma/sqrt(pi), E[.^2] = 2 sigma^2.
      const double margin = settings_.kind == EstimatorKind::windowed ? 1.0 + settings_.noise_margin : 1.0;
      first.coulomb_noise = margin * 2.0 * sigma / std::sqrt(std::numbers::pi);
      first.viscous_noise = margin * 2.0 * sigma * sigma;
      quantization_clamped_ = true;
      break;
    }
    case EstimatorKind::multiwindow: {
      quantization_clamped_ = true;
      const double m = settings_.noise_margin;
      const double budget = 1.0 - settings_.confidence;
      const double eps = 0.5 * settings_.tolerance;  // per component
      double spent = 0.0;
      for (int i = 0; i < window_count_; ++i) {
        Window& w = windows_[static_cast<std::size_t>(i)];
        // A block mean of s samples carries sigma^2/s of noise variance.
        const double sigma_b2 = sigma * sigma / w.block;
        const double mean_abs = 2.0 * std::sqrt(sigma_b2 / std::numbers::pi);  // E|difference|
        const double mean_sq = 2.0 * sigma_b2;                                   // E[difference^2]
        w.coulomb_noise = (1.0 + m) * mean_abs;
        w.viscous_noise = (1.0 + m) * mean_sq;
        // Per block term, in J: drift, variance factor and scale of each component's noise.
        const double ends = 3600.0 / (period_s_ * w.block);
        const double r = w.blocks;
        const double kc = model.coulomb_max() / r;  // the larger side's: a bound for either
        const double kv = model.viscous / (r * w.length * period_s_);
        const double coulomb = stretch_probability(kc * m * mean_abs, 4.0 * kc * kc * sigma_b2, 0.0, eps, ends);
        const double viscous = stretch_probability(kv * m * mean_sq, 4.0 * kv * kv * mean_sq * mean_sq,
                                                   4.0 * kv * mean_sq, eps, ends);
        w.failure_probability = std::min(1.0, coulomb + viscous);
        w.admitted = spent + w.failure_probability <= budget;
        if (w.admitted) spent += w.failure_probability;
      }
      break;
    }
    case EstimatorKind::none:
      first.coulomb_noise = first.viscous_noise = 0.0;
      break;
  }
}

FrictionEnergyEstimator::WindowInfo FrictionEnergyEstimator::window(int i) const noexcept {
  const Window& w = windows_[static_cast<std::size_t>(std::clamp(i, 0, window_count_ - 1))];
  return {.length = w.length, .block = w.block, .failure_probability = w.failure_probability,
          .admitted = w.admitted, .compensated = w.compensated};
}

void FrictionEnergyEstimator::restart() noexcept {
  started_ = false;
  periods_ = 0;
  for (Window& w : windows_) {
    w.position_sum = w.stamp_sum = 0.0;
    w.filled = w.stored = w.head = 0;
  }
}

void FrictionEnergyEstimator::reset() noexcept {
  restart();
  for (Window& w : windows_) w.compensated = {};
  compensated_ = {};
  credited_ = {};
  uncompensated_ = {};
}

double FrictionEnergyEstimator::update(double measured_position, int periods) noexcept {
  const double before = credited_.total();
  if (started_) periods_ += periods < 1 ? 1 : periods;
  started_ = true;
  const auto stamp = static_cast<double>(periods_);

  FrictionEnergy best;
  for (int i = 0; i < window_count_; ++i) {
    Window& w = windows_[static_cast<std::size_t>(i)];
    w.position_sum += measured_position;
    w.stamp_sum += stamp;
    if (++w.filled == w.block) {
      const double position = w.position_sum * w.inv_block;
      const double mean_stamp = w.stamp_sum * w.inv_block;
      w.position_sum = w.stamp_sum = 0.0;
      w.filled = 0;
      const int ring = w.blocks + 1;
      const auto slot = static_cast<std::size_t>(w.offset + w.head);
      ring_position_[slot] = position;
      ring_stamp_[slot] = mean_stamp;
      if (++w.head == ring) w.head = 0;
      if (w.stored == w.blocks) {
        // After the push the oldest entry, R blocks back, is the next slot to be written.
        const auto oldest = static_cast<std::size_t>(w.offset + w.head);
        account(w, i == 0, position - ring_position_[oldest], mean_stamp - ring_stamp_[oldest]);
      } else {
        ++w.stored;
      }
    }
    if (w.admitted) {
      best.coulomb = std::max(best.coulomb, w.compensated.coulomb);
      best.viscous = std::max(best.viscous, w.compensated.viscous);
    }
  }
  compensated_ = best;
  credited_.coulomb = std::max(credited_.coulomb, compensated_.coulomb);
  credited_.viscous = std::max(credited_.viscous, compensated_.viscous);
  return credited_.total() - before;
}

void FrictionEnergyEstimator::account(Window& w, bool first, double displacement, double span_periods) noexcept {
  // The mean of the block's stamps: the viscous bound holds for the mean span (design.md).
  const double span_s = span_periods * period_s_;
  const double magnitude = std::abs(displacement);

  // Eq. 7 and 9 without compensation.
  if (first) {
    uncompensated_.coulomb += w.weight * model_.coulomb_for(displacement) * magnitude;
    uncompensated_.viscous += w.weight * model_.viscous * magnitude * magnitude / span_s;
  }
  if (settings_.kind == EstimatorKind::none) return;

  // Eq. 12: worst-case quantization takes one step off the displacement. As printed it can go
  // negative (and then squares to a positive viscous term); the corrected form clamps at zero.
  double reduced = magnitude - model_.quantization_step;
  if (quantization_clamped_) reduced = std::max(reduced, 0.0);

  const double coulomb_step = model_.coulomb_for(displacement) * (std::abs(reduced) - w.coulomb_noise);
  const double viscous_step = model_.viscous * (reduced * reduced - w.viscous_noise) / span_s;
  // Eq. 22: the running sums never go below zero.
  w.compensated.coulomb = std::max(0.0, w.compensated.coulomb + w.weight * coulomb_step);
  w.compensated.viscous = std::max(0.0, w.compensated.viscous + w.weight * viscous_step);
}

}  // namespace teleop::control
