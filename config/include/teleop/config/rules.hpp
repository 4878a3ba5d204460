#pragma once
// Every real-valued number the configuration accepts, with its unit and a physically meaningful
// range, in one table: the file reader (start and SIGHUP), `teleopctl set`, `teleopd
// --check-config` and `teleopd --list-keys` all use it. Keys are paths with list indices left
// out and both sides' axes under one rule: "devices.<side>.axes.gear_ratio" covers
// devices.master.axes[1].gear_ratio, and "passivity.friction.coulomb" covers
// passivity.friction[0].coulomb.
//
// Integers (node ids, timeouts in ms, counts) keep the [min, max] their reader states.
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "teleop/control/bilateral_controller.hpp"

namespace teleop::config {

struct NumberRule {
  std::string_view key;
  std::string_view unit;
  double min = 0.0;  // accepted: min <= value <= max; with `magnitude`, min <= |value| <= max
  double max = 0.0;
  bool magnitude = false;   // either sign (a gear ratio: negative reverses the axis)
  bool tunable = false;     // SIGHUP and `teleopctl set` may change it while running
  bool may_be_off = false;  // the word `off` turns it off (a limit not checked); 0 never does
  std::string_view what;
  // For a tunable key: its field in the controller's parameters, of joint j (per-joint keys) or
  // of the whole controller (j ignored). What `set` writes and what a reload compares.
  double& (*field)(control::ControllerParameters&, int joint) = nullptr;

  [[nodiscard]] bool admits(double value) const noexcept;
  // A value per joint (transparency gains, the slave's friction), `set` takes KEY[i] for one joint.
  [[nodiscard]] bool per_joint() const noexcept {
    return key.starts_with("transparency.") || key.starts_with("passivity.friction.");
  }
  // What the refusal says after "expected": "[0, 1e+04] N or N·m", "off, or [1e-06, 100] m or rad".
  [[nodiscard]] std::string expected() const;
};

[[nodiscard]] std::span<const NumberRule> number_rules() noexcept;
// The rule of a key path ("devices.slave.axes[0].gear_ratio"); nullptr when the key has none.
[[nodiscard]] const NumberRule* find_rule(std::string_view key_path) noexcept;
// The key path with its [i] indices removed and devices.master/slave as devices.<side>.
[[nodiscard]] std::string rule_key(std::string_view key_path);
// The tunable rules' values that differ between two parameter sets (per-joint keys with [j] when
// the controller has several joints): for the log of a reload or a `set`.
struct TunableChange {
  std::string key;
  double before = 0.0;
  double after = 0.0;
  [[nodiscard]] std::string text() const;  // "key: old → new"
  [[nodiscard]] bool raises_friction() const noexcept;  // coulomb or viscous, up
};
[[nodiscard]] std::vector<TunableChange> tunable_changes(const control::ControllerParameters& before,
                                                         const control::ControllerParameters& after);
// What a real drive, gearbox, sensor or arm fixes and no default can know: each key is required
// when the buses are real CAN interfaces (not `sim`), and refused when absent with `how`: what to
// measure, or where to find it. Keys as in NumberRule ("devices.<side>.axes.gear_ratio"); a list
// along the path (axes, a friction list) requires the key in every entry. `within`: the optional
// section the requirement lives in (a config without a calibration section needs no calibration
// gains), empty when the path itself is required. The ranges stay in the NumberRule of the key.
//
// With `interface: sim` none of this is required: the emulated drives and sensor are built from
// these same values (vcan-sim's UnitConverter is the daemon's), so a default there converts a
// torque to counts and back by one factor and cannot disagree with the device.
struct RequiredKey {
  std::string_view key;
  std::string_view within;
  std::string_view how;
};
[[nodiscard]] std::span<const RequiredKey> required_with_real_buses() noexcept;

// `teleopd --list-keys`: one line per rule: key, unit, range, tunable at run time or not.
[[nodiscard]] std::string list_keys();

}  // namespace teleop::config
