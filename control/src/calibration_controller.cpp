#include "teleop/control/calibration_controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "teleop/control/calibration_fit.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::control {
namespace {

// The default list tops out below the stop limit: the loop overshoots at a reversal and the
// filtered velocity carries noise.
constexpr double kTopFraction = 0.8;
constexpr double kGentleHold = 0.2;
constexpr double kMinMeasure_s = 0.25;  // per pass at the top velocity, after settling  // phase 1 hold gains, as a fraction of the loop's

}  // namespace

std::string_view to_string(CalibrationPhase phase) noexcept {
  switch (phase) {
    case CalibrationPhase::standstill: return "standstill";
    case CalibrationPhase::friction: return "friction";
    case CalibrationPhase::done: return "done";
    case CalibrationPhase::stopped: return "stopped";
  }
  return "?";
}

std::string_view to_string(CalibrationStop stop) noexcept {
  switch (stop) {
    case CalibrationStop::none: return "none";
    case CalibrationStop::travel: return "left the travel window";
    case CalibrationStop::velocity: return "exceeded calibration.max_velocity";
    case CalibrationStop::torque: return "reached calibration.max_torque";
    case CalibrationStop::non_finite: return "non-finite measurement";
  }
  return "?";
}

CalibrationSettings CalibrationSettings::quick() const {
  CalibrationSettings q = *this;
  q.standstill_s = quick_standstill_s;
  q.segment_s = quick_segment_s;
  q.levels = quick_levels;
  if (q.velocity_count > quick_levels) {
    // Keep the ends of a given list and thin the middle.
    std::array<double, kMaxLevels> v{};
    for (int i = 0; i < quick_levels; ++i) {
      const int from = quick_levels == 1 ? velocity_count - 1
                                         : static_cast<int>(std::lround(i * (velocity_count - 1.0) / (quick_levels - 1.0)));
      v[static_cast<std::size_t>(i)] = velocities[static_cast<std::size_t>(from)];
    }
    q.velocities = v;
    q.velocity_count = quick_levels;
  }
  return q;
}

void CalibrationSettings::validate(const std::string& where) const {
  require_positive(where + ".standstill_s", standstill_s);
  require_finite(where + ".travel[0]", travel_min);
  require_finite(where + ".travel[1]", travel_max);
  if (!(travel_max > travel_min)) {
    std::ostringstream m;
    m << where << ".travel: [" << travel_min << ", " << travel_max << "]: expected [min, max] with max > min";
    throw ParameterError(m.str());
  }
  require_positive(where + ".max_velocity", max_velocity);
  require_positive(where + ".max_torque", max_torque);
  require_in_range(where + ".velocities: count", velocity_count, 0, kMaxLevels);
  for (int i = 0; i < velocity_count; ++i) {
    const double v = velocities[static_cast<std::size_t>(i)];
    const std::string name = where + ".velocities[" + std::to_string(i) + "]";
    require_positive(name, v);
    if (i > 0 && !(v > velocities[static_cast<std::size_t>(i - 1)])) {
      throw ParameterError(name + ": expected a list of increasing velocities");
    }
    if (v >= max_velocity) {
      std::ostringstream m;
      m << name << " = " << v << ": expected a velocity below max_velocity (" << max_velocity << ")";
      throw ParameterError(m.str());
    }
  }
  require_in_range(where + ".levels", levels, 2, kMaxLevels);
  require_in_range(where + ".quick.levels", quick_levels, 2, kMaxLevels);
  require_positive(where + ".quick.standstill_s", quick_standstill_s);
  require_positive(where + ".segment_s", segment_s);
  require_positive(where + ".quick.segment_s", quick_segment_s);
  require_non_negative(where + ".settle_s", settle_s);
  if (!(segment_s > settle_s && quick_segment_s > settle_s)) {
    throw ParameterError(where + ".segment_s: expected longer than settle_s (and quick.segment_s too)");
  }
  require_positive(where + ".acceleration", acceleration);
  require_positive(where + ".stiffness", stiffness);
  require_non_negative(where + ".damping", damping);
  require_positive(where + ".velocity_cutoff_hz", velocity_cutoff_hz);
  require_positive(where + ".contact_force", contact_force);
  // The fastest level must cruise settle_s and then measure for a while between the reversal
  // points (90 % of the window less the ramps).
  const double top = velocity_count > 0 ? velocities[static_cast<std::size_t>(velocity_count - 1)]
                                        : kTopFraction * max_velocity;
  const double usable = 0.9 * (travel_max - travel_min) - top * top / acceleration;
  if (usable < top * (settle_s + kMinMeasure_s)) {
    std::ostringstream m;
    m << where << ".max_velocity = " << max_velocity << ": expected a top velocity (" << top
      << ") that cruises settle_s + " << kMinMeasure_s << " s inside the travel window (" << travel_max - travel_min
      << "): lower it, widen the travel or raise acceleration";
    throw ParameterError(m.str());
  }
}

double CalibrationController::planned_duration_s(const CalibrationSettings& s) noexcept {
  const int levels = s.velocity_count > 0 ? s.velocity_count : s.levels;
  // A level ends once both directions had segment_s and the settled samples the fit needs, or
  // kSegmentStretch x segment_s each without them; its last pass can run past by one pass.
  return s.standstill_s + levels * (2.0 * kSegmentStretch + 1.0) * s.segment_s;
}

CalibrationController::CalibrationController(const CalibrationSettings& settings, double period_s)
    : settings_(settings), period_s_(period_s) {
  require_positive("calibration: period", period_s);
  settings.validate("calibration");
  alpha_ = 1.0 - std::exp(-2.0 * std::numbers::pi * settings.velocity_cutoff_hz * period_s);
  record_.reserve(static_cast<std::size_t>(planned_duration_s(settings) / period_s * 1.1) + 1000);
  status_.time_left_s = settings.standstill_s + (settings.velocity_count > 0 ? settings.velocity_count : settings.levels) *
                                                    2.0 * settings.segment_s;
}

double CalibrationController::standstill_sigma() const noexcept {
  return n_ > 1 ? std::sqrt(m2_ / static_cast<double>(n_ - 1)) : 0.0;
}

void CalibrationController::push(double position, double torque, double force, bool held,
                                 double drive_velocity) noexcept {
  if (record_.size() == record_.capacity()) {
    ++dropped_;  // never reallocate in the cycle
    return;
  }
  const bool friction = status_.phase == CalibrationPhase::friction;
  const double target = direction_ * plan_[static_cast<std::size_t>(2 * level_)].velocity;
  const bool settled = friction ? (reference_velocity_ == target && cruise_time_ >= settings_.settle_s)
                                : time_ >= std::min(0.5, 0.2 * settings_.standstill_s);
  if (friction && settled) ++settled_samples_[direction_ < 0 ? 1 : 0];
  record_.push_back({.time = time_, .position = position, .torque = torque, .force = force,
                     .reference_velocity = friction ? reference_velocity_ : 0.0,
                     .drive_velocity = drive_velocity,
                     .segment = static_cast<std::int16_t>(friction ? 2 * level_ + (direction_ < 0 ? 1 : 0) : -1),
                     .settled = settled,
                     .held = held});
}

CalibrationStatus CalibrationController::stop(CalibrationStop why, double value) noexcept {
  status_.phase = CalibrationPhase::stopped;
  status_.stop = why;
  status_.stop_value = value;
  status_.torque = 0.0;
  status_.time_left_s = 0.0;
  return status_;
}

void CalibrationController::abort() noexcept {
  if (!status_.finished()) (void)stop(CalibrationStop::none, 0.0);
}

void CalibrationController::begin_friction() noexcept {
  const double sigma = standstill_sigma();
  const CalibrationSettings& s = settings_;
  level_count_ = s.velocity_count > 0 ? s.velocity_count : s.levels;
  const double top = kTopFraction * s.max_velocity;
  // 10 sigma per second, but at least 1/100 of the top (a noiseless encoder gives sigma = 0).
  const double low = std::clamp(10.0 * sigma, top / 100.0, top / 2.0);
  for (int l = 0; l < level_count_; ++l) {
    const double v = s.velocity_count > 0 ? s.velocities[static_cast<std::size_t>(l)]
                                          : low * std::pow(top / low, l / (level_count_ - 1.0));
    plan_[static_cast<std::size_t>(2 * l)].velocity = v;
    plan_[static_cast<std::size_t>(2 * l + 1)].velocity = -v;
  }
  // Reversal points for the reference: 10 sigma and 5 % of the window from each edge.
  const double margin = 10.0 * sigma + 0.05 * (s.travel_max - s.travel_min);
  reverse_low_ = s.travel_min + margin;
  reverse_high_ = s.travel_max - margin;
  reference_ = s.hold ? hold_position_ : mean_;
  reference_velocity_ = 0.0;
  level_ = 0;
  direction_ = (reverse_high_ - reference_) >= (reference_ - reverse_low_) ? 1 : -1;
  direction_time_[0] = direction_time_[1] = 0.0;
  cruise_time_ = 0.0;
  status_.phase = CalibrationPhase::friction;
  status_.segments = 2 * level_count_;
}

CalibrationStatus CalibrationController::step(double position, double force, int periods, bool held,
                                              double drive_velocity) noexcept {
  if (status_.finished()) {
    status_.torque = 0.0;
    return status_;
  }
  const double dt = period_s_ * std::max(periods, 1);
  if (!std::isfinite(position) || !std::isfinite(force)) return stop(CalibrationStop::non_finite, position);
  // A held sample (feedback missing: the last real position again) moves nothing: the next real
  // one is differentiated over the whole time since the last, and held ones are not recorded.
  if (started_) {
    time_ += dt;
    since_real_ += dt;
    if (!held) velocity_ += alpha_ * ((position - last_position_) / since_real_ - velocity_);
  } else {
    hold_position_ = position;
  }
  started_ = true;
  if (!held) {
    last_position_ = position;
    since_real_ = 0.0;
  }
  const CalibrationSettings& s = settings_;
  if (position < s.travel_min || position > s.travel_max) return stop(CalibrationStop::travel, position);
  if (std::abs(velocity_) > s.max_velocity) return stop(CalibrationStop::velocity, velocity_);

  double torque = 0.0;
  if (status_.phase == CalibrationPhase::standstill && !held) {
    ++n_;
    const double d = position - mean_;
    mean_ += d / static_cast<double>(n_);
    m2_ += d * (position - mean_);
  }
  if (status_.phase == CalibrationPhase::standstill) {
    if (s.hold) torque = kGentleHold * (s.stiffness * (hold_position_ - position) - s.damping * velocity_);
    status_.time_left_s = (s.standstill_s - time_) + level_count_plan() * 2.0 * s.segment_s;
    if (time_ >= s.standstill_s) begin_friction();
  }
  if (status_.phase == CalibrationPhase::friction) {
    const double speed = plan_[static_cast<std::size_t>(2 * level_)].velocity;
    const auto dir = static_cast<std::size_t>(direction_ < 0 ? 1 : 0);
    direction_time_[dir] += dt;
    pass_time_ += dt;
    const double target = direction_ * speed;
    const double dv = s.acceleration * dt;
    const double before = reference_velocity_;
    reference_velocity_ = std::clamp(target, reference_velocity_ - dv, reference_velocity_ + dv);
    reference_ += 0.5 * (before + reference_velocity_) * dt;
    cruise_time_ = reference_velocity_ == target ? cruise_time_ + dt : 0.0;
    torque = s.stiffness * (reference_ - position) + s.damping * (reference_velocity_ - velocity_);

    // A pass ends where the reference can still stop before its reversal point, or after
    // segment_s; the level once both directions had segment_s.
    const double stopping = reference_velocity_ * std::abs(reference_velocity_) / (2.0 * s.acceleration);
    const bool edge = direction_ > 0 ? reference_ + stopping >= reverse_high_ : reference_ + stopping <= reverse_low_;
    // A loaded host holds or skips samples: a direction goes on past segment_s until it has the
    // settled samples the fit needs (calibration_fit.hpp), up to kSegmentStretch x segment_s.
    const auto direction_done = [&](std::size_t d) {
      return direction_time_[d] >= s.segment_s &&
             (settled_samples_[d] >= kCalibrationMinSegmentSamples || direction_time_[d] >= kSegmentStretch * s.segment_s);
    };
    const bool both = direction_done(0) && direction_done(1);
    if (both) {
      if (++level_ == level_count_) {
        status_.phase = CalibrationPhase::done;
        status_.torque = 0.0;
        status_.time_left_s = 0.0;
        status_.segment = status_.segments;
        return status_;
      }
      direction_time_[0] = direction_time_[1] = 0.0;
      settled_samples_[0] = settled_samples_[1] = 0;
      pass_time_ = 0.0;
      cruise_time_ = 0.0;
      // The next level starts towards the side with more room.
      direction_ = (reverse_high_ - reference_) >= (reference_ - reverse_low_) ? 1 : -1;
    } else if (edge || pass_time_ >= s.segment_s) {
      direction_ = -direction_;
      pass_time_ = 0.0;
      cruise_time_ = 0.0;
    }
    status_.segment = 2 * level_ + (direction_ < 0 ? 2 : 1);
    double left = 0.0;
    for (const double t : direction_time_) left += std::max(0.0, s.segment_s - t);
    status_.time_left_s = left + (level_count_ - level_ - 1) * 2.0 * s.segment_s;
  }
  if (std::abs(torque) >= s.max_torque) return stop(CalibrationStop::torque, torque);
  status_.torque = torque;
  push(position, torque, force, held, drive_velocity);
  return status_;
}

}  // namespace teleop::control
