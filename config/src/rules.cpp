#include "teleop/config/rules.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace teleop::config {
namespace {

using P = control::ControllerParameters;

// Ranges: what a real device or a sane setting can be, wide enough for any lab (a 10 kN·m joint,
// a 1e12-count encoder), narrow enough that a slip of the keyboard (1e308, 1e-300) is refused.
constexpr std::array kRules{
    NumberRule{"rate_hz", "Hz", 1.0, 10'000.0, false, false, false, "control rate"},
    NumberRule{"velocity.cutoff_hz", "Hz", 0.01, 5'000.0, false, false, false,
               "velocity filter cutoff (also below half the rate)"},
    NumberRule{"velocity.slow_cutoff_hz", "Hz", 0.01, 5'000.0, false, false, true,
               "the quiet path for slow motion, two stages (off: the cutoff_hz filter alone)"},
    NumberRule{"transparency.slave_stiffness", "N/m or N·m/rad", 0.0, 1e6, false, true, false, "k_ps, eq. 26", [](P& p, int j) -> double& { return p.gains.slave_stiffness[j]; }},
    NumberRule{"transparency.slave_damping", "N·s/m or N·m·s/rad", 0.0, 1e5, false, true, false, "k_ds, eq. 26", [](P& p, int j) -> double& { return p.gains.slave_damping[j]; }},
    NumberRule{"transparency.force_scale", "(ratio)", 0.0, 1'000.0, false, true, false,
               "master force per measured interaction force", [](P& p, int j) -> double& { return p.gains.force_scale[j]; }},
    // Not tunable: a new scale while running would step the slave's reference (scale change × q_m).
    NumberRule{"transparency.position_scale", "(ratio)", 1e-3, 1'000.0, false, false, false,
               "slave reference per master position (motion scaling; needs a restart)"},
    NumberRule{"passivity.tank.initial_energy", "J", 0.0, 10.0, false, false, false, "H(0)"},
    NumberRule{"passivity.tank.desired_energy", "J", 0.0, 10.0, false, true, false, "H_d, eq. 1", [](P& p, int) -> double& { return p.tank.desired_energy; }},
    NumberRule{"passivity.tank.prediction_margin", "(factor)", 1.0, 100.0, false, true, false,
               "the limiter's margin on a predicted displacement", [](P& p, int) -> double& { return p.tank.prediction_margin; }},
    NumberRule{"passivity.damper.alpha", "N·s/(m·J)", 0.0, 1e5, false, true, false, "alpha, eq. 1", [](P& p, int) -> double& { return p.tank.damper_gain; }},
    NumberRule{"passivity.damper.max_damping", "N·s/m or N·m·s/rad", 0.0, 1e5, false, true, false,
               "cap on d(k); 0 = alpha·H_d", [](P& p, int) -> double& { return p.tank.max_damping; }},
    NumberRule{"passivity.estimator.noise_margin", "(factor)", 0.0, 100.0, false, false, false,
               "noise terms scaled by 1 + this"},
    NumberRule{"passivity.estimator.confidence", "(probability per hour)", 0.5, 0.999999, false, false, false,
               "multiwindow: no overclaim beyond the tolerance, per joint and hour of running"},
    NumberRule{"passivity.estimator.tolerance", "J", 1e-9, 1.0, false, false, false,
               "multiwindow: the friction credit's allowed excess over what was dissipated, per joint"},
    NumberRule{"passivity.friction.coulomb", "N or N·m", 0.0, 1e4, false, true, false, "b_c of the slave", [](P& p, int j) -> double& { return p.slave_friction[static_cast<std::size_t>(j)].coulomb; }},
    // No field: it may be absent (it then follows coulomb). SIGHUP reloads it with the friction
    // section; `teleopctl set` does not take it.
    NumberRule{"passivity.friction.coulomb_negative", "N or N·m", 0.0, 1e4, false, false, false,
               "b_c of the slave for negative velocity; absent: coulomb (SIGHUP reloads it, teleopctl set does not)"},
    NumberRule{"passivity.friction.viscous", "N·s/m or N·m·s/rad", 0.0, 1e5, false, true, false, "b_v of the slave", [](P& p, int j) -> double& { return p.slave_friction[static_cast<std::size_t>(j)].viscous; }},
    NumberRule{"passivity.friction.quantization_step", "m or rad", 0.0, 0.1, false, true, false,
               "slave encoder resolution Delta_SZ", [](P& p, int j) -> double& { return p.slave_friction[static_cast<std::size_t>(j)].quantization_step; }},
    NumberRule{"passivity.balance.slave_mass", "kg or kg·m²", 1e-6, 1e4, false, false, false,
               "upper bound on the slave joint's moving mass (energy balance bound)"},
    NumberRule{"passivity.balance.conservative_force", "N or N·m", 0.0, 1e4, false, false, false,
               "bound on a conservative force on the slave joint (gravity, a spring)"},
    NumberRule{"passivity.friction.noise_sigma", "m or rad", 0.0, 0.1, false, true, false,
               "slave encoder noise sigma", [](P& p, int j) -> double& { return p.slave_friction[static_cast<std::size_t>(j)].noise_sigma; }},
    NumberRule{"passivity.master_encoder.quantization_step", "m or rad", 0.0, 0.1, false, false, false,
               "master encoder resolution"},
    NumberRule{"passivity.master_encoder.noise_sigma", "m or rad", 0.0, 0.1, false, false, false,
               "master encoder noise sigma"},
    NumberRule{"devices.<side>.axes.counts_per_unit", "counts per m or rad (motor side)", 1e-3, 1e12, false, false,
               false, "encoder resolution"},
    NumberRule{"devices.<side>.axes.velocity_counts_per_unit", "0x606C units per m/s or rad/s", 1e-3, 1e12, false,
               false, false, "velocity actual scale; absent: counts_per_unit"},
    NumberRule{"devices.<side>.axes.gear_ratio", "motor units per joint unit", 1e-3, 1e4, true, false, false,
               "negative reverses the axis"},
    NumberRule{"devices.<side>.axes.rated_torque_mnm", "mN·m or mN", 1.0, 1e7, false, false, false,
               "the drive's 0x6076"},
    NumberRule{"devices.<side>.axes.velocity_noise_sigma", "m/s or rad/s", 0.0, 1e3, false, false, false,
               "an upper bound of the noise sigma of the drive's velocity actual (slave, with use_drive_velocity)"},
    NumberRule{"devices.<side>.axes.velocity_lag_ms", "ms", 0.0, 1'000.0, false, false, false,
               "an upper bound of how far the drive's velocity actual lags the true velocity (its filter)"},
    NumberRule{"devices.<side>.axes.response_us", "us", 0.0, 100'000.0, false, false, false,
               "SYNC to the drive's TPDOs: its worst case, or [best, worst] (CAN schedule; absent: the default --check-config names)"},
    NumberRule{"devices.<side>.axes.load.offset", "N or N·m", -1e4, 1e4, false, false, false,
               "the load's constant torque on the joint, along +q (its feed-forward holds it)"},
    NumberRule{"devices.<side>.axes.load.gravity.amplitude", "N or N·m", -1e4, 1e4, false, false, false,
               "the load's torque amplitude sin(q + phase) on the joint (gravity)"},
    NumberRule{"devices.<side>.axes.load.gravity.phase", "rad", -10.0, 10.0, false, false, false,
               "q + phase = pi/2: the arm horizontal, the gravity torque largest along +q"},
    NumberRule{"devices.<side>.axes.load.error_bound", "N or N·m", 0.0, 1e4, false, false, false,
               "the largest |true load - model| on the travel (the slave's energy balance subtracts it)"},
    NumberRule{"devices.<side>.axes.position_offset", "m or rad", -1e3, 1e3, false, false, false,
               "added to the measured position (absolute reference)"},
    NumberRule{"devices.<side>.axes.limits.min", "m or rad", -1e3, 1e3, false, false, false,
               "the joint's lower limit (as the controller sees the position)"},
    NumberRule{"devices.<side>.axes.limits.max", "m or rad", -1e3, 1e3, false, false, false,
               "the joint's upper limit, above min"},
    NumberRule{"devices.<side>.axes.limits.wall_margin", "m or rad", 0.0, 1e3, false, false, false,
               "the soft wall starts this far inside each limit"},
    NumberRule{"devices.<side>.axes.limits.wall_stiffness", "N/m or N·m/rad", 0.0, 1e7, false, false, false,
               "the wall's spring"},
    NumberRule{"devices.<side>.axes.limits.wall_damping", "N·s/m or N·m·s/rad", 0.0, 1e5, false, false, false,
               "the wall's damper (inside the wall only)"},
    NumberRule{"devices.<side>.axes.limits.overtravel", "m or rad", 0.0, 1e3, false, false, false,
               "past a limit by more: safe stop (joint_limit)"},
    NumberRule{"devices.force_sensor.scale", "N or N·m per raw count", 1e-12, 1e6, true, false, false,
               "force = scale x raw + offset"},
    NumberRule{"devices.force_sensor.response_us", "us", 0.0, 100'000.0, false, false, false,
               "SYNC to the sensor's TPDOs: its worst case, or [best, worst] (CAN schedule; absent: the default --check-config names)"},
    NumberRule{"buses.adapter_latency_us", "us", 0.0, 100'000.0, false, false, false,
               "the interface's latency each way, write to wire and wire to read (CAN schedule; absent: the default --check-config names)"},
    NumberRule{"devices.force_sensor.offset", "N or N·m", -1e6, 1e6, false, false, false, "force at raw 0"},
    NumberRule{"devices.force_sensor.max_tare", "N or N·m", 0.0, 1e6, false, false, false,
               "the largest offset a tare may remove, per axis (absent or 0: tares off)"},
    NumberRule{"devices.force_sensor.tare_window_ms", "ms", 1.0, 60'000.0, false, false, false,
               "the tare's standstill window: the sensor averaged over it"},
    NumberRule{"devices.force_sensor.tare_max_velocity", "m/s or rad/s", 1e-6, 10.0, false, false, false,
               "standstill: every slave joint's |velocity| stays below it through the tare's window"},
    NumberRule{"sim.force_sensor.offset", "N or N·m", -1e4, 1e4, false, false, false,
               "the emulated sensor reads this much on top of the plant's force, per axis"},
    NumberRule{"safety.max_position_error", "m or rad", 1e-6, 100.0, false, false, true,
               "|q_m - q_s| per joint, then safe stop"},
    NumberRule{"safety.max_velocity", "m/s or rad/s", 1e-6, 1e4, false, false, true, "per joint, then safe stop"},
    NumberRule{"safety.min_tank_energy", "J", 0.0, 10.0, false, false, false, "tank below this: safe stop"},
    // Integer ms (the drives' 0x1400:05 is UNSIGNED16 ms); the reader also wants >= 2 periods.
    NumberRule{"safety.drive_deadline_ms", "ms", 1.0, 1'000.0, false, false, false,
               "RPDO deadline in each drive (0x1400:05; an integer, >= 2 periods): torque off when no RPDO comes for longer"},
    NumberRule{"safety.max_acceleration", "m/s² or rad/s²", 1e-3, 1e6, false, false, true,
               "per joint, the user's hand included: bounds the limiter's stall reserve; off = unknown"},
    // teleopd calibrate (calibration_config.hpp).
    NumberRule{"calibration.travel", "m or rad", -1e3, 1e3, false, false, false, "[min, max]: the window each axis stays in"},
    NumberRule{"calibration.max_velocity", "m/s or rad/s", 1e-6, 1e3, false, false, false,
               "stop above it; the default velocities top at 0.8 of it"},
    NumberRule{"calibration.max_torque", "N or N·m", 1e-6, 1e5, false, false, false, "stop when the command reaches it"},
    NumberRule{"calibration.standstill_s", "s", 0.5, 3'600.0, false, false, false, "phase 1: noise and drift"},
    NumberRule{"calibration.velocities", "m/s or rad/s", 1e-9, 1e3, false, false, false,
               "phase 2 levels; absent: log-spaced from 10 sigma/s"},
    NumberRule{"calibration.segment_s", "s", 0.1, 3'600.0, false, false, false, "per level and direction"},
    NumberRule{"calibration.settle_s", "s", 0.0, 60.0, false, false, false, "after a reversal, before samples count"},
    NumberRule{"calibration.acceleration", "m/s² or rad/s²", 1e-3, 1e6, false, false, false, "of the reference's ramps"},
    NumberRule{"calibration.stiffness", "N/m or N·m/rad", 1e-3, 1e6, false, false, false, "the velocity loop's P"},
    NumberRule{"calibration.damping", "N·s/m or N·m·s/rad", 0.0, 1e5, false, false, false, "the velocity loop's D"},
    NumberRule{"calibration.contact_force", "N or N·m", 1e-9, 1e6, false, false, false,
               "force sensor above it: the segment is excluded"},
    NumberRule{"calibration.quick.standstill_s", "s", 0.5, 3'600.0, false, false, false, "--quick: phase 1"},
    NumberRule{"calibration.quick.segment_s", "s", 0.1, 3'600.0, false, false, false, "--quick: per level and direction"},
    // The operator's station (control/engage_gate.hpp).
    NumberRule{"station.align.max_velocity", "m/s or rad/s", 1e-6, 100.0, false, false, false,
               "the slave's reference speed while it aligns to the master"},
    NumberRule{"station.align.max_acceleration", "m/s² or rad/s²", 1e-6, 1e4, false, false, false,
               "the slave's reference acceleration while it aligns"},
    NumberRule{"station.align.tolerance", "m or rad", 1e-9, 1.0, false, false, false,
               "tracking starts when every joint's offset is within this"},
    NumberRule{"station.master_damping", "N·s/m or N·m·s/rad", 0.0, 1e3, false, false, false,
               "the master's damping while not engaged (0: free)"},
    // The in-process emulator's timing (the timed MemoryBus: docs/design.md "The timed bus").
    NumberRule{"sim.bus.adapter_tx_us", "us", 0.0, 100'000.0, false, false, false,
               "the host adapter's latency from send() to the frame ready on the wire"},
    NumberRule{"sim.bus.adapter_rx_us", "us", 0.0, 100'000.0, false, false, false,
               "the host adapter's latency from a frame's end on the wire to its receive timestamp"},
    NumberRule{"sim.bus.response_us.mean", "us", 0.0, 100'000.0, false, false, false,
               "every emulated device's mean time from SYNC to its TPDOs (unless its own entry says)"},
    NumberRule{"sim.bus.response_us.jitter", "us", 0.0, 100'000.0, false, false, false,
               "half-width of the uniform jitter on that response time"},
    NumberRule{"sim.drives.response_us.mean", "us", 0.0, 100'000.0, false, false, false,
               "the emulated drive's mean time from SYNC to its TPDOs"},
    NumberRule{"sim.drives.response_us.jitter", "us", 0.0, 100'000.0, false, false, false,
               "half-width of the uniform jitter on that response time"},
    NumberRule{"sim.force_sensor.response_us.mean", "us", 0.0, 100'000.0, false, false, false,
               "the emulated force sensor's mean time from SYNC to its TPDOs"},
    NumberRule{"sim.force_sensor.response_us.jitter", "us", 0.0, 100'000.0, false, false, false,
               "half-width of the uniform jitter on that response time"},
    NumberRule{"telemetry.stats_period_s", "s", 0.1, 86'400.0, false, false, true, "statistics to the journal"},
    // An integer; about 0.9 kB a cycle, locked in memory with the rest (60000: a minute at 1 kHz).
    NumberRule{"telemetry.flight_recorder_cycles", "cycles", 0.0, 60'000.0, false, false, true,
               "the last cycles kept in memory for last-stop.csv (an integer; 0 or off: none)"},
};

// Required with real buses (rules.hpp): the example configs' SET values and every scale that
// turns counts into SI. Parents before their keys' siblings only matter for the order of errors.
constexpr std::array kRequired{
    RequiredKey{"realtime.cpu", "",
                "the isolated core the cycle runs on (isolcpus= and nohz_full= on the kernel command line), or -1 "
                "for no pinning"},
    RequiredKey{"transparency.slave_stiffness", "",
                "k_ps per joint for this arm: start low on the real pair and raise it while it stays stable"},
    RequiredKey{"passivity.friction.coulomb", "",
                "the slave joint's Coulomb friction, joint side: measure it with `teleopd calibrate` (README "
                "\"Tuning friction and noise\"; 0 until then: nothing is reclaimed); too high credits the tank "
                "with energy never dissipated"},
    RequiredKey{"passivity.friction.viscous", "",
                "the slave joint's viscous friction, joint side: measure it with `teleopd calibrate` (0 until then); "
                "too high credits the tank with energy never dissipated"},
    RequiredKey{"passivity.friction.quantization_step", "",
                "the slave joint's encoder step: 1 / (counts_per_unit x |gear_ratio|) of its axis (teleopd "
                "--check-config prints it)"},
    RequiredKey{"passivity.friction.noise_sigma", "",
                "the standard deviation of the slave joint's position at standstill, drives enabled at zero torque "
                "(`teleopd calibrate` measures it)"},
    RequiredKey{"passivity.balance.slave_mass", "",
                "an upper bound of the slave joint's moving mass or inertia, joint side (the motor's x gear² "
                "included), from the arm's data or CAD"},
    RequiredKey{"passivity.balance.conservative_force", "",
                "an upper bound of gravity or a spring acting on the slave joint, joint side (0 when there is none)"},
    RequiredKey{"calibration.stiffness", "calibration",
                "the P of the calibration's velocity loop for this arm: start low, raise it while the axis "
                "follows its reference"},
    RequiredKey{"calibration.damping", "calibration", "the D of the calibration's velocity loop for this arm"},
    RequiredKey{"devices.<side>.axes.counts_per_unit", "devices.<side>",
                "encoder counts per motor rad (or m): the encoder's counts per revolution / 2π, from the drive's "
                "or encoder's data sheet"},
    RequiredKey{"devices.<side>.axes.velocity_counts_per_unit", "devices.<side>",
                "the drive's velocity actual (0x606C) in units per motor rad/s (or m/s), from its manual: "
                "counts_per_unit when it reports counts/s, 60/2π = 9.549 when it reports rpm"},
    RequiredKey{"devices.<side>.axes.gear_ratio", "devices.<side>",
                "motor turns per joint turn, from the gearbox's data sheet (negative reverses the axis)"},
    RequiredKey{"devices.<side>.axes.rated_torque_mnm", "devices.<side>",
                "the drive's rated torque, object 0x6076 in mN·m (motor side), from its data sheet or read from "
                "the drive"},
    RequiredKey{"devices.force_sensor.raw_type", "devices.force_sensor",
                "the type of the sensor's raw values in its TPDOs, from its data sheet or EDS"},
    RequiredKey{"devices.force_sensor.first_tpdo", "devices.force_sensor",
                "the sensor's first TPDO that carries the forces, from its PDO mapping"},
    RequiredKey{"devices.force_sensor.scale", "devices.force_sensor",
                "N or N·m per raw count, per axis, from the sensor's calibration sheet"},
    RequiredKey{"devices.force_sensor.offset", "devices.force_sensor",
                "N or N·m at raw 0, per axis: the reading at no load, from the calibration sheet or a zero "
                "measurement"},
};

// %g without its exponent's padding: 1e+06 -> 1e6, 1e-06 -> 1e-6.
std::string number_text(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  std::string out(text);
  const auto e = out.find('e');
  if (e == std::string::npos) return out;
  std::string exponent = out.substr(e + 1);
  const bool negative = exponent[0] == '-';
  if (exponent[0] == '+' || exponent[0] == '-') exponent.erase(0, 1);
  while (exponent.size() > 1 && exponent[0] == '0') exponent.erase(0, 1);
  return out.substr(0, e + 1) + (negative ? "-" : "") + exponent;
}

}  // namespace

bool NumberRule::admits(double value) const noexcept {
  if (!std::isfinite(value)) return false;
  const double v = magnitude ? std::abs(value) : value;
  return v >= min && v <= max;
}

std::string NumberRule::expected() const {
  std::string range = "[" + number_text(min) + ", " + number_text(max) + "]";
  if (magnitude) range = "+-" + range;
  std::string text = range + " " + std::string(unit);
  return may_be_off ? "off, or " + text : text;
}

std::span<const NumberRule> number_rules() noexcept { return kRules; }
std::span<const RequiredKey> required_with_real_buses() noexcept { return kRequired; }

std::string rule_key(std::string_view key_path) {
  std::string out;
  out.reserve(key_path.size());
  int depth = 0;
  for (const char c : key_path) {
    if (c == '[') ++depth;
    else if (c == ']') --depth;
    else if (depth == 0) out += c;
  }
  // Both sides' axes follow one rule.
  for (const std::string_view side : {"devices.master.", "devices.slave."}) {
    if (out.starts_with(side)) out.replace(0, side.size(), "devices.<side>.");
  }
  return out;
}

const NumberRule* find_rule(std::string_view key_path) noexcept {
  std::string key;
  try {
    key = rule_key(key_path);
  } catch (...) {
    return nullptr;
  }
  for (const NumberRule& r : kRules) {
    if (r.key == key) return &r;
  }
  return nullptr;
}

std::string TunableChange::text() const { return key + ": " + number_text(before) + " → " + number_text(after); }

bool TunableChange::raises_friction() const noexcept {
  return after > before && key.starts_with("passivity.friction") &&
         (key.ends_with(".coulomb") || key.ends_with(".viscous"));
}

std::vector<TunableChange> tunable_changes(const control::ControllerParameters& before,
                                           const control::ControllerParameters& after) {
  std::vector<TunableChange> changes;
  auto a = before;  // field() takes a mutable reference; these are copies
  auto b = after;
  for (const NumberRule& r : kRules) {
    if (r.field == nullptr) continue;
    const bool per_joint = r.per_joint();
    const int joints = per_joint ? a.joints : 1;
    for (int j = 0; j < joints; ++j) {
      const double old_value = r.field(a, j);
      const double new_value = r.field(b, j);
      if (old_value == new_value) continue;
      std::string key(r.key);
      if (per_joint && a.joints > 1) {
        const auto dot = key.rfind('.');
        key = r.key.starts_with("transparency.") ? key + "[" + std::to_string(j) + "]"
                                                  : key.substr(0, dot) + "[" + std::to_string(j) + "]" + key.substr(dot);
      }
      changes.push_back({key, old_value, new_value});
    }
  }
  return changes;
}

std::string list_keys() {
  std::string out = "key\tunit\trange\tat run time\tmeaning\n";
  for (const NumberRule& r : kRules) {
    std::string range = "[" + number_text(r.min) + ", " + number_text(r.max) + "]";
    if (r.magnitude) range = "+-" + range;
    if (r.may_be_off) range = "off | " + range;
    out += std::string(r.key) + "\t" + std::string(r.unit) + "\t" + range + "\t" +
           (r.tunable ? "SIGHUP, teleopctl set" : "restart") + "\t" + std::string(r.what) + "\n";
  }
  return out;
}

}  // namespace teleop::config
