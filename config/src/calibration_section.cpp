// The `calibration:` section (calibration_config.hpp), read by parse_teleopd_config.
#include <cmath>
#include <cstdio>

#include "calibration_section.hpp"
#include "config_text.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::config {

std::optional<CalibrationConfig> read_calibration(const Section& root) {
  if (!root.has("calibration")) return std::nullopt;
  const Section s = root.child("calibration");
  s.allow_only({"travel", "max_velocity", "max_torque", "standstill_s", "hold", "velocities", "levels", "segment_s",
                "settle_s", "acceleration", "stiffness", "damping", "contact_force", "quick", "gravity"});
  CalibrationConfig c;
  auto& k = c.settings;
  const std::string travel = "[min, max] in m or rad, the window the axis stays in (required)";
  if (!s.has("travel")) s.fail_at("travel", "nothing", travel);
  if (!s.node()["travel"].IsSequence() || s.node()["travel"].size() != 2) s.fail_at("travel", s.found("travel"), travel);
  const auto window = s.ruled_numbers("travel", 2);
  k.travel_min = window[0];
  k.travel_max = window[1];
  s.require("travel", k.travel_max > k.travel_min, "[min, max] with max > min");
  for (const char* key : {"max_velocity", "max_torque"}) {
    if (!s.has(key)) s.fail_at(key, "nothing", "a limit (required: reaching it stops the calibration)");
  }
  k.max_velocity = s.ruled("max_velocity");
  k.max_torque = s.ruled("max_torque");
  k.standstill_s = s.ruled_or("standstill_s", k.standstill_s);
  k.hold = s.boolean_or("hold", k.hold);
  k.gravity = s.boolean_or("gravity", k.gravity);  // the load fit's sine term (calibration_fit.hpp)
  if (s.has("velocities")) {
    const YAML::Node v = s.node()["velocities"];
    const std::size_t n = v.IsSequence() ? v.size() : 0;
    s.require("velocities", v.IsSequence() && n >= 2 && n <= control::CalibrationSettings::kMaxLevels,
              "a list of 2 to " + std::to_string(control::CalibrationSettings::kMaxLevels) +
                  " increasing velocities below max_velocity");
    const auto values = s.ruled_numbers("velocities", static_cast<int>(n));
    for (std::size_t i = 0; i < n; ++i) {
      k.velocities[i] = values[i];
      if (i > 0) s.require("velocities", values[i] > values[i - 1], "a list of increasing velocities");
    }
    s.require("velocities", values.back() < k.max_velocity, "velocities below max_velocity (" + num(k.max_velocity) + ")");
    k.velocity_count = static_cast<int>(n);
  }
  k.levels = static_cast<int>(s.integer_in_or("levels", 2, control::CalibrationSettings::kMaxLevels, k.levels));
  k.segment_s = s.ruled_or("segment_s", k.segment_s);
  k.settle_s = s.ruled_or("settle_s", k.settle_s);
  k.acceleration = s.ruled_or("acceleration", k.acceleration);
  k.stiffness = s.ruled_or("stiffness", k.stiffness);
  k.damping = s.ruled_or("damping", k.damping);
  k.contact_force = s.ruled_or("contact_force", k.contact_force);
  if (s.has("quick")) {
    const Section q = s.child("quick");
    q.allow_only({"standstill_s", "segment_s", "levels"});
    k.quick_standstill_s = q.ruled_or("standstill_s", k.quick_standstill_s);
    k.quick_segment_s = q.ruled_or("segment_s", k.quick_segment_s);
    k.quick_levels = static_cast<int>(q.integer_in_or("levels", 2, control::CalibrationSettings::kMaxLevels, k.quick_levels));
  }
  // The cross-checks (segments longer than the settling, the top velocity fits the window).
  s.check("", [&] {
    k.validate("calibration");
    k.quick().validate("calibration (quick)");
  });
  return c;
}

control::CalibrationSettings calibration_settings(const TeleopdConfig& config, bool quick) {
  if (!config.calibration) {
    throw ConfigError(config.source + ": calibration: found nothing, expected a calibration section with travel, "
                      "max_velocity and max_torque (teleopd calibrate needs it)");
  }
  return quick ? config.calibration->settings.quick() : config.calibration->settings;
}

double quantization_step(const AxisConfig& axis) {
  return 1.0 / (axis.units.counts_per_unit * std::abs(axis.units.gear_ratio));
}

double velocity_quantization_step(const AxisConfig& axis) {
  return std::abs(drivers::cia402::UnitConverter(axis.units).velocity(1));
}

std::string calibrated_drive_mismatch(const AxisConfig& axis, int joint, const drivers::cia402::DeviceIdentity& found) {
  if (!axis.calibrated_on.any()) return {};
  const auto hex = [](std::optional<std::uint32_t> v) {
    if (!v) return std::string("none");
    char text[16];
    std::snprintf(text, sizeof text, "0x%08X", *v);
    return std::string(text);
  };
  std::string expected, seen, differs;
  for (std::size_t f = 0; f < axis.calibrated_on.fields.size(); ++f) {
    const auto& want = axis.calibrated_on.fields[f];
    if (!want) continue;
    const std::string name(drivers::cia402::identity_field_name(static_cast<drivers::cia402::IdentityField>(f)));
    const std::optional<std::uint32_t> got = found.identity_read ? found.fields[f] : std::nullopt;
    expected += " " + name + " " + hex(want);
    seen += " " + name + " " + hex(got);
    if (got != want) differs += (differs.empty() ? "" : ", ") + name;
  }
  if (differs.empty()) return {};
  return "slave axis " + std::to_string(joint) + ": passivity.friction was calibrated on the drive with" + expected +
         ", but this drive has" + seen + " (" + differs +
         " differ): calibrate again, or its friction may be too high for this drive "
         "(safety.require_calibrated_drive: true refuses it)";
}

}  // namespace teleop::config
