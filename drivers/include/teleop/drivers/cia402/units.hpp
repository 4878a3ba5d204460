#pragma once
// Counts and per-mille torque exist only inside drivers/: this converts them to the SI joint-side
// quantities the control uses (rad or m, rad/s or m/s, N·m or N). Construction validates and may
// throw; every conversion is noexcept and allocation-free (called per cycle).
#include <cstdint>

namespace teleop::drivers::cia402 {

struct AxisUnits {
  double counts_per_unit = 0.0;           // encoder counts per motor-side unit (rad or m)
  double velocity_counts_per_unit = 0.0;  // 0x606C units per motor unit/s; 0 = counts_per_unit
  double gear_ratio = 1.0;                // motor units per joint unit; negative reverses the axis
  double rated_torque_mnm = 0.0;          // 0x6076, mN·m (or mN for a linear motor)
  double torque_limit_per_mille = 1000;   // commands saturate here (and at the i16 range)
  bool operator==(const AxisUnits&) const = default;
};

enum class TorqueConversion : std::uint8_t {
  exact,       // within the limit (rounded to the nearest per mille)
  saturated,   // clamped to ±limit
  not_finite,  // NaN or infinite input: the command is 0
};

struct TorqueCommand {
  std::int16_t per_mille = 0;
  TorqueConversion status = TorqueConversion::exact;
};

class UnitConverter {
 public:
  // Throws a parameter Error naming the field and its value.
  explicit UnitConverter(const AxisUnits& units);

  // Joint position of an absolute count value.
  [[nodiscard]] double position(std::int32_t counts) const noexcept;
  // Joint displacement from `before` to `now`, correct across the i32 wrap-around of 0x6064.
  [[nodiscard]] double displacement(std::int32_t now, std::int32_t before) const noexcept;
  // Nearest count value of a joint position, saturated to the i32 range.
  [[nodiscard]] std::int32_t counts(double position) const noexcept;
  [[nodiscard]] double velocity(std::int32_t velocity_actual) const noexcept;
  // Nearest 0x606C value of a joint velocity, saturated to the i32 range (NaN: 0); what an
  // emulated drive reports.
  [[nodiscard]] std::int32_t velocity_actual(double joint_velocity) const noexcept;
  // Joint torque (or force) of a per-mille value (0x6071 / 0x6077).
  [[nodiscard]] double torque(std::int16_t per_mille) const noexcept;
  // The same for a drive whose 0x6076 now holds `rated_torque_mnm` (an emulated drive honours
  // an SDO write of it); bit for bit torque(per_mille) when that is the configured value.
  [[nodiscard]] double torque(std::int16_t per_mille, std::uint32_t rated_torque_mnm) const noexcept;
  [[nodiscard]] TorqueCommand torque_command(double joint_torque) const noexcept;

  // The joint torque that corresponds to the configured limit.
  [[nodiscard]] double torque_limit() const noexcept;
  [[nodiscard]] const AxisUnits& units() const noexcept { return units_; }

 private:
  AxisUnits units_;
  double joint_units_per_count_;
  double velocity_counts_per_unit_;  // 0x606C units per motor unit/s (the default resolved)
  double joint_velocity_per_unit_;
  double joint_torque_per_mille_;  // N·m (joint side) per 1 ‰ of rated motor torque
  double limit_per_mille_;
};

}  // namespace teleop::drivers::cia402
