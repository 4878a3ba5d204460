#include "teleop/control/force_tare.hpp"

#include <cmath>
#include <cstdio>

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

void TareSettings::validate(const std::string& where) const {
  require_non_negative(where + ".max_tare", max_offset);
  require_in_range(where + ".tare_window (samples)", window_samples, 1, 1'000'000);
  require_positive(where + ".tare_max_velocity", max_velocity);
}

std::string describe_tare(const TareResult& r, int joints) {
  char text[256];
  auto offsets = [&] {
    std::string s;
    for (int j = 0; j < joints; ++j) {
      char v[32];
      std::snprintf(v, sizeof v, "%s%.4g", j ? ", " : "", r.offset[static_cast<std::size_t>(j)]);
      s += v;
    }
    return s;
  };
  switch (r.outcome) {
    case TareOutcome::none: return "no tare yet";
    case TareOutcome::measuring: return "tare: measuring";
    case TareOutcome::applied: return "tare applied: offset [" + offsets() + "] N or N·m subtracted";
    case TareOutcome::refused_off: return "tare refused: no devices.force_sensor.max_tare configured (tares are off)";
    case TareOutcome::refused_motion:
      std::snprintf(text, sizeof text,
                    "tare refused: the slave moved (joint %d at %.3g m/s or rad/s; standstill is below "
                    "devices.force_sensor.tare_max_velocity = %g); offset kept",
                    r.joint, r.value, r.limit);
      return text;
    case TareOutcome::refused_offset:
      std::snprintf(text, sizeof text,
                    "tare refused: axis %d reads %.4g N or N·m at standstill, beyond devices.force_sensor.max_tare "
                    "= %g (a load or a contact, not an offset); offset kept",
                    r.joint, r.value, r.limit);
      return text;
    case TareOutcome::refused_sensor: return "tare refused: the force sensor's sample was missing in the window; offset kept";
    case TareOutcome::refused_state: return "tare refused: not operating (no standstill to measure); offset kept";
  }
  return "tare: unknown outcome";
}

ForceTare::ForceTare(int axes, const TareSettings& settings) : axes_(axes), settings_(settings) {
  require_in_range("force sensor axes", axes, 1, kMaxJoints);
  settings.validate("devices.force_sensor");
  offset_.setZero(axes);
  sum_.setZero(axes);
}

void ForceTare::finish(TareOutcome outcome, int joint, double value, double limit) noexcept {
  count_ = -1;
  result_.outcome = outcome;
  result_.joint = joint;
  result_.value = value;
  result_.limit = limit;
  for (int j = 0; j < axes_; ++j) result_.offset[static_cast<std::size_t>(j)] = offset_[j];
  ++result_.sequence;
}

void ForceTare::begin() noexcept {
  if (!settings_.enabled()) {
    finish(TareOutcome::refused_off, -1, 0.0, 0.0);
    return;
  }
  sum_.setZero();
  count_ = 0;
  result_.outcome = TareOutcome::measuring;
}

void ForceTare::refuse(TareOutcome why) noexcept { finish(why, -1, 0.0, 0.0); }

void ForceTare::sample(const JointVector& reading, const JointVector& slave_velocity, bool fresh) noexcept {
  if (count_ < 0) return;
  if (!fresh || !reading.head(axes_).allFinite()) {
    finish(TareOutcome::refused_sensor, -1, 0.0, 0.0);
    return;
  }
  for (int j = 0; j < axes_ && j < slave_velocity.size(); ++j) {
    if (!(std::abs(slave_velocity[j]) <= settings_.max_velocity)) {
      finish(TareOutcome::refused_motion, j, slave_velocity[j], settings_.max_velocity);
      return;
    }
  }
  sum_ += reading.head(axes_);
  if (++count_ < settings_.window_samples) return;
  const JointVector mean = sum_ / static_cast<double>(count_);
  for (int j = 0; j < axes_; ++j) {
    if (std::abs(mean[j]) > settings_.max_offset) {
      finish(TareOutcome::refused_offset, j, mean[j], settings_.max_offset);
      return;
    }
  }
  offset_ = mean;
  finish(TareOutcome::applied, -1, 0.0, 0.0);
}

void ForceTare::apply(const JointVector& reading, JointVector& out) const noexcept {
  for (int j = 0; j < axes_; ++j) out[j] = reading[j] - offset_[j];
}

}  // namespace teleop::control
