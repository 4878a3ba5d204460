#include "teleop/control/friction_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

std::string_view to_string(EstimatorKind kind) noexcept {
  switch (kind) {
    case EstimatorKind::none: return "none";
    case EstimatorKind::paper: return "paper";
    case EstimatorKind::exact: return "exact";
    case EstimatorKind::windowed: return "windowed";
  }
  return "?";
}

EstimatorKind estimator_kind_from_string(std::string_view name) {
  for (auto kind : {EstimatorKind::none, EstimatorKind::paper, EstimatorKind::exact,
                    EstimatorKind::windowed}) {
    if (name == to_string(kind)) return kind;
  }
  throw ParameterError("estimator \"" + std::string(name) +
                       "\": expected one of none, paper, exact, windowed");
}

void FrictionModel::validate(const std::string& where) const {
  require_non_negative(where + ": friction.coulomb", coulomb);
  require_non_negative(where + ": friction.viscous", viscous);
  require_non_negative(where + ": noise.quantization_step", quantization_step);
  require_non_negative(where + ": noise.sigma", noise_sigma);
}

void EstimatorSettings::validate(const std::string& where) const {
  require_in_range(where + ": estimator.window", window, 1, kMaxWindow);
  require_non_negative(where + ": estimator.noise_margin", noise_margin);
}

FrictionEnergyEstimator::FrictionEnergyEstimator(const FrictionModel& model,
                                                 const EstimatorSettings& settings,
                                                 double period_s, const std::string& where)
    : settings_(settings), period_s_(period_s) {
  require_positive(where + ": period", period_s);
  settings.validate(where);
  set_model(model, where);
}

void FrictionEnergyEstimator::set_model(const FrictionModel& model, const std::string& where) {
  model.validate(where);
  set_model_unchecked(model);
}

void FrictionEnergyEstimator::set_model_unchecked(const FrictionModel& model) noexcept {
  model_ = model;
  const double sigma = model.noise_sigma;
  switch (settings_.kind) {
    case EstimatorKind::paper:
      // Eq. 18 as printed: mu_|eta| = sigma/sqrt(2 pi); eq. 20-21 subtract 2 mu_|eta| and 2 mu_eta2.
      coulomb_noise_ = 2.0 * sigma / std::sqrt(2.0 * std::numbers::pi);
      viscous_noise_ = 2.0 * sigma * sigma;
      quantization_clamped_ = false;
      break;
    case EstimatorKind::exact:
    case EstimatorKind::windowed: {
      // eta(k) - eta(k-W) ~ N(0, 2 sigma^2): E|.| = 2 sigma/sqrt(pi), E[.^2] = 2 sigma^2.
      const double margin = settings_.kind == EstimatorKind::windowed ? 1.0 + settings_.noise_margin : 1.0;
      coulomb_noise_ = margin * 2.0 * sigma / std::sqrt(std::numbers::pi);
      viscous_noise_ = margin * 2.0 * sigma * sigma;
      quantization_clamped_ = true;
      break;
    }
    case EstimatorKind::none:
      coulomb_noise_ = viscous_noise_ = 0.0;
      break;
  }
}

void FrictionEnergyEstimator::reset() noexcept {
  samples_seen_ = 0;
  periods_ = 0;
  head_ = 0;
  compensated_ = {};
  credited_ = {};
  uncompensated_ = {};
}

double FrictionEnergyEstimator::update(double measured_position, int periods) noexcept {
  const int window = settings_.kind == EstimatorKind::windowed ? settings_.window : 1;
  const int ring = window + 1;
  const double before = credited_.total();

  if (samples_seen_ > 0) periods_ += periods < 1 ? 1 : periods;
  history_[static_cast<std::size_t>(head_)] = measured_position;
  stamps_[static_cast<std::size_t>(head_)] = periods_;
  if (samples_seen_ >= window) {
    const auto oldest = static_cast<std::size_t>((head_ + ring - window) % ring);
    const double displacement = measured_position - history_[oldest];
    account(displacement, periods_ - stamps_[oldest], 1.0 / window);
  } else {
    ++samples_seen_;
  }
  head_ = (head_ + 1) % ring;
  credited_.coulomb = std::max(credited_.coulomb, compensated_.coulomb);
  credited_.viscous = std::max(credited_.viscous, compensated_.viscous);
  return credited_.total() - before;
}

void FrictionEnergyEstimator::account(double displacement, std::int64_t periods, double weight) noexcept {
  const double span_s = static_cast<double>(periods) * period_s_;
  const double magnitude = std::abs(displacement);

  // Eq. 7 and 9 without compensation.
  uncompensated_.coulomb += weight * model_.coulomb * magnitude;
  uncompensated_.viscous += weight * model_.viscous * magnitude * magnitude / span_s;
  if (settings_.kind == EstimatorKind::none) return;

  // Eq. 12: worst-case quantization takes one step off the displacement. As printed it can go
  // negative (and then squares to a positive viscous term); the corrected form clamps at zero.
  double reduced = magnitude - model_.quantization_step;
  if (quantization_clamped_) reduced = std::max(reduced, 0.0);

  const double coulomb_step = model_.coulomb * (std::abs(reduced) - coulomb_noise_);
  const double viscous_step = model_.viscous * (reduced * reduced - viscous_noise_) / span_s;
  // Eq. 22: the running sums never go below zero.
  compensated_.coulomb = std::max(0.0, compensated_.coulomb + weight * coulomb_step);
  compensated_.viscous = std::max(0.0, compensated_.viscous + weight * viscous_step);
}

}  // namespace teleop::control
