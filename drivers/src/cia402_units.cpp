#include <cmath>
#include <limits>
#include <string>

#include "teleop/drivers/cia402/units.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers::cia402 {
namespace {

void require(bool ok, const char* field, double value, const char* expectation) {
  if (!ok) {
    throw Error(ErrorKind::parameter, std::string("axis units: ") + field + " = " +
                                          std::to_string(value) + ": " + expectation);
  }
}

// 1 ‰ of a rated motor torque (mN·m) in N·m, times the gear ratio on the joint side.
double joint_torque_per_mille(double rated_torque_mnm, double gear_ratio) noexcept {
  return rated_torque_mnm * 1e-6 * gear_ratio;
}

// A rounded value as an i32 object: NaN is 0, the rest saturates.
std::int32_t saturate_i32(double rounded) noexcept {
  if (std::isnan(rounded)) return 0;
  constexpr double kMin = std::numeric_limits<std::int32_t>::min();
  constexpr double kMax = std::numeric_limits<std::int32_t>::max();
  if (rounded <= kMin) return std::numeric_limits<std::int32_t>::min();
  if (rounded >= kMax) return std::numeric_limits<std::int32_t>::max();
  return static_cast<std::int32_t>(rounded);
}

}  // namespace

UnitConverter::UnitConverter(const AxisUnits& units) : units_(units) {
  require(std::isfinite(units.counts_per_unit) && units.counts_per_unit > 0, "counts_per_unit",
          units.counts_per_unit, "expected a finite value > 0");
  require(std::isfinite(units.velocity_counts_per_unit) && units.velocity_counts_per_unit >= 0,
          "velocity_counts_per_unit", units.velocity_counts_per_unit,
          "expected a finite value > 0 (or 0 for counts_per_unit)");
  require(std::isfinite(units.gear_ratio) && units.gear_ratio != 0, "gear_ratio", units.gear_ratio,
          "expected a finite, non-zero value");
  require(std::isfinite(units.rated_torque_mnm) && units.rated_torque_mnm > 0, "rated_torque_mnm",
          units.rated_torque_mnm, "expected a finite value > 0 (object 0x6076, mN·m)");
  require(units.torque_limit_per_mille >= 1 && units.torque_limit_per_mille <= 32767,
          "torque_limit_per_mille", units.torque_limit_per_mille, "expected 1..32767");
  velocity_counts_per_unit_ =
      units.velocity_counts_per_unit > 0 ? units.velocity_counts_per_unit : units.counts_per_unit;
  joint_units_per_count_ = 1.0 / (units.counts_per_unit * units.gear_ratio);
  joint_velocity_per_unit_ = 1.0 / (velocity_counts_per_unit_ * units.gear_ratio);
  joint_torque_per_mille_ = joint_torque_per_mille(units.rated_torque_mnm, units.gear_ratio);
  limit_per_mille_ = std::floor(units.torque_limit_per_mille);
}

double UnitConverter::position(std::int32_t counts) const noexcept {
  return static_cast<double>(counts) * joint_units_per_count_;
}

double UnitConverter::displacement(std::int32_t now, std::int32_t before) const noexcept {
  // Modular difference: a 0x6064 roll-over from INT32_MAX to INT32_MIN is a step of +1 count.
  const auto step = static_cast<std::int32_t>(static_cast<std::uint32_t>(now) -
                                              static_cast<std::uint32_t>(before));
  return static_cast<double>(step) * joint_units_per_count_;
}

std::int32_t UnitConverter::counts(double position) const noexcept {
  return saturate_i32(std::round(position / joint_units_per_count_));
}

double UnitConverter::velocity(std::int32_t velocity_actual) const noexcept {
  return static_cast<double>(velocity_actual) * joint_velocity_per_unit_;
}

std::int32_t UnitConverter::velocity_actual(double joint_velocity) const noexcept {
  return saturate_i32(std::round(joint_velocity * units_.gear_ratio * velocity_counts_per_unit_));
}

double UnitConverter::torque(std::int16_t per_mille) const noexcept {
  return static_cast<double>(per_mille) * joint_torque_per_mille_;
}

double UnitConverter::torque(std::int16_t per_mille, std::uint32_t rated_torque_mnm) const noexcept {
  return static_cast<double>(per_mille) *
         joint_torque_per_mille(static_cast<double>(rated_torque_mnm), units_.gear_ratio);
}

TorqueCommand UnitConverter::torque_command(double joint_torque) const noexcept {
  if (!std::isfinite(joint_torque)) return {0, TorqueConversion::not_finite};
  const double rounded = std::round(joint_torque / joint_torque_per_mille_);
  if (rounded > limit_per_mille_) {
    return {static_cast<std::int16_t>(limit_per_mille_), TorqueConversion::saturated};
  }
  if (rounded < -limit_per_mille_) {
    return {static_cast<std::int16_t>(-limit_per_mille_), TorqueConversion::saturated};
  }
  return {static_cast<std::int16_t>(rounded), TorqueConversion::exact};
}

double UnitConverter::torque_limit() const noexcept {
  return std::abs(limit_per_mille_ * joint_torque_per_mille_);
}

}  // namespace teleop::drivers::cia402
