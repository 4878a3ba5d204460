// Reload (SIGHUP) and `teleopctl set`: what may change while running, checked against the rule
// table and the controller's list of fixed parameters.
#include <algorithm>
#include <charconv>
#include <cmath>

#include "config_text.hpp"
#include "teleop/config/rules.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/parameter_error.hpp"

namespace teleop::config {

// ---- reload and set ------------------------------------------------------------------------------------

control::ControllerParameters tunables_from(const TeleopdConfig& running, const TeleopdConfig& reloaded) {
  std::vector<std::string> changed;
  auto note = [&](bool differs, const std::string& what) {
    if (differs) changed.push_back(what);
  };
  const auto& a = running.controller;
  const auto& b = reloaded.controller;
  // What needs a new controller: the one list, control's. The devices and safety sections (which
  // the actuators and stall bounds come from) are compared whole below as well.
  for (const auto& key : control::fixed_parameter_changes(a, b)) {
    if (key.starts_with("devices") || key.starts_with("safety")) continue;
    changed.push_back(key);
  }

  const auto& ra = running.realtime;
  const auto& rb = reloaded.realtime;
  // Whole structs compared (operator== = default): a field added later cannot be forgotten here.
  note(ra != rb, "realtime");
  note(running.buses != reloaded.buses, "buses");
  for (bool master : {true, false}) {
    const auto& xs = master ? running.devices.master : running.devices.slave;
    const auto& ys = master ? reloaded.devices.master : reloaded.devices.slave;
    for (std::size_t i = 0; i < std::min(xs.size(), ys.size()); ++i) {
      note(xs[i] != ys[i], "devices." + side_name(master) + ".axes[" + std::to_string(i) + "]");
    }
  }
  note(running.devices.force_sensor != reloaded.devices.force_sensor, "devices.force_sensor");
  note(running.canopen != reloaded.canopen, "canopen");
  note(running.reference != reloaded.reference, "reference.mode");
  note(running.engage_at_start != reloaded.engage_at_start || running.engage_by_input != reloaded.engage_by_input,
       "station.engage");
  note(running.station_inputs != reloaded.station_inputs, "station.inputs");
  const auto& sa = running.safety;
  const auto& sb = reloaded.safety;
  note(sa != sb, "safety");
  note(running.telemetry != reloaded.telemetry, "telemetry");
  note(running.role != reloaded.role, "role");
  note(running.network != reloaded.network, "network");
  note(running.plant != reloaded.plant || running.sim_duration_s != reloaded.sim_duration_s ||
           running.sim_drives != reloaded.sim_drives || running.sim_inputs != reloaded.sim_inputs,
       "sim");
  if (!changed.empty()) {
    throw ConfigError(reloaded.source + ": reload refused: " + joined(changed) +
                      (changed.size() == 1 ? " changed and needs" : " changed and need") +
                      " a restart (only passivity.friction, transparency gains, passivity.tank and "
                      "passivity.damper can change while running)");
  }
  try {
    b.validate();
  } catch (const control::ParameterError& e) {
    throw ConfigError(reloaded.source + ": reload refused: " + e.what());
  }
  return b;
}

const std::vector<std::string>& setting_keys() {
  // The tunable rules (rules.cpp), and the one tunable switch.
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k;
    for (const NumberRule& r : number_rules()) {
      if (r.tunable) k.emplace_back(r.key);
    }
    k.emplace_back("passivity.tank.limit_torques");
    return k;
  }();
  return keys;
}

control::ControllerParameters apply_setting(const control::ControllerParameters& current, const std::string& key,
                                            const std::string& value) {
  auto refuse = [&](const std::string& expected) -> ConfigError {
    return ConfigError("set " + key + ": found '" + value + "', expected " + expected);
  };
  auto unknown = [&] {
    return ConfigError("set: unknown key '" + key + "', expected one of: " + joined(setting_keys()) +
                       " (friction and transparency keys also take [i] for joint i alone, e.g. "
                       "passivity.friction[0].noise_sigma)");
  };
  // "passivity.friction[1].coulomb" -> base "passivity.friction.coulomb", joint 1.
  std::string base = key;
  int joint = -1;
  const auto open = key.find('[');
  if (open != std::string::npos) {
    const auto close = key.find(']', open);
    if (close == std::string::npos || close == open + 1) throw unknown();
    const char* first = key.data() + open + 1;
    const char* last = key.data() + close;
    const auto [end, ec] = std::from_chars(first, last, joint);
    if (ec != std::errc() || end != last) throw unknown();
    base = key.substr(0, open) + key.substr(close + 1);
    if (base.starts_with("transparency.") && close + 1 != key.size()) throw unknown();
    if (base.starts_with("passivity.friction") && key.compare(close + 1, 1, ".") != 0) throw unknown();
    if (!base.starts_with("transparency.") && !base.starts_with("passivity.friction.")) throw unknown();
    if (joint < 0 || joint >= current.joints) {
      throw ConfigError("set " + key + ": found joint " + std::to_string(joint) + ", expected a joint in [0, " +
                        std::to_string(current.joints - 1) + "]");
    }
  }
  const auto& keys = setting_keys();
  if (std::find(keys.begin(), keys.end(), base) == keys.end()) throw unknown();

  control::ControllerParameters p = current;
  if (base == "passivity.tank.limit_torques") {
    if (value != "true" && value != "false") throw refuse("true or false");
    p.tank.limit_torques = value == "true";
    return p;
  }
  double v = 0;
  const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (ec != std::errc() || end != value.data() + value.size() || !std::isfinite(v)) throw refuse("a finite number");

  const NumberRule& rule = *find_rule(base);  // every numeric settable key is a tunable rule
  if (!rule.admits(v)) throw refuse(rule.expected());
  const int from = joint < 0 ? 0 : joint;
  const int to = rule.per_joint() ? (joint < 0 ? current.joints : joint + 1) : 1;
  for (int j = from; j < to; ++j) rule.field(p, j) = v;
  try {
    p.validate();
  } catch (const control::ParameterError& e) {
    throw ConfigError("set " + key + ": found '" + value + "', refused: " + e.what());
  }
  return p;
}

}  // namespace teleop::config
