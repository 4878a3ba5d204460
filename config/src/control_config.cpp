#include "control_sections.hpp"

#include <array>
#include <cstdio>

#include "teleop/control/parameter_error.hpp"

namespace teleop::config {
namespace {

using control::ControllerParameters;
using control::JointVector;

std::string hz(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

// Transparency gains: one number for all joints or a list, each under its rule (rules.hpp).
JointVector gain_vector(const Section& s, const std::string& key, int joints, double fallback) {
  const auto values = s.has(key) ? s.ruled_numbers(key, joints) : std::vector<double>(static_cast<std::size_t>(joints), fallback);
  JointVector v(joints);
  for (int i = 0; i < joints; ++i) v[i] = values[static_cast<std::size_t>(i)];
  return v;
}

control::FrictionModel read_friction(const Section& s, const control::FrictionModel& fallback) {
  // calibrated_on: the drive's identity, read by teleopd's reader (teleopd_config.cpp).
  s.allow_only({"coulomb", "coulomb_negative", "viscous", "quantization_step", "noise_sigma", "calibrated_on"});
  control::FrictionModel m{.coulomb = s.ruled_or("coulomb", fallback.coulomb),
                           .viscous = s.ruled_or("viscous", fallback.viscous),
                           .quantization_step = s.ruled_or("quantization_step", fallback.quantization_step),
                           .noise_sigma = s.ruled_or("noise_sigma", fallback.noise_sigma)};
  // Absent: equal to this entry's coulomb; joint 0's only when the entry gives no coulomb either
  // (a negative side left over from another joint's higher friction would overclaim).
  if (s.has("coulomb_negative")) {
    m.coulomb_negative = s.ruled("coulomb_negative");
  } else if (!s.has("coulomb")) {
    m.coulomb_negative = fallback.coulomb_negative;
  }
  s.check("", [&] { m.validate("friction"); });
  return m;
}

control::EncoderNoise read_encoder(const Section& s) {
  s.allow_only({"quantization_step", "noise_sigma"});
  return {.quantization_step = s.ruled_or("quantization_step", 0.0), .noise_sigma = s.ruled_or("noise_sigma", 0.0)};
}

// A per-joint section: one map for every joint, or a list with one entry per joint. `whose` names
// the joints in the message ("slave", "master"). Returns false, leaving `out` alone, when absent.
template <typename T, typename Read>
bool read_per_joint(const Section& p, const std::string& key, int joints, const std::string& whose,
                    std::array<T, control::kMaxJoints>& out, Read read) {
  if (!p.has(key)) return false;
  if (p.node()[key].IsSequence()) {
    const auto entries = p.sequence(key);
    if (static_cast<int>(entries.size()) != joints) {
      p.fail_at(key, "a list of " + std::to_string(entries.size()),
                "one entry per " + whose + " joint (" + std::to_string(joints) + ") or a single map for all");
    }
    for (int i = 0; i < joints; ++i) out[static_cast<std::size_t>(i)] = read(entries[static_cast<std::size_t>(i)]);
  } else {
    const T one = read(p.child(key));
    for (int i = 0; i < joints; ++i) out[static_cast<std::size_t>(i)] = one;
  }
  return true;
}

// Joint 0's value for every joint (a section that was absent).
template <typename T>
void copy_joint_zero(std::array<T, control::kMaxJoints>& values, int joints) {
  for (int i = 1; i < joints; ++i) values[static_cast<std::size_t>(i)] = values[0];
}

control::BalanceSettings read_balance(const Section& s) {
  s.allow_only({"slave_mass", "conservative_force"});
  return {.mass = s.ruled("slave_mass"), .conservative_force = s.ruled_or("conservative_force", 0.0)};
}

void read_passivity(const Section& p, ControllerParameters& c) {
  p.allow_only({"tank", "damper", "estimator", "friction", "master_encoder", "balance"});
  if (p.has("tank")) {
    const Section t = p.child("tank");
    t.allow_only({"initial_energy", "desired_energy", "limit_torques", "prediction_margin"});
    c.tank.initial_energy = t.ruled_or("initial_energy", c.tank.initial_energy);
    c.tank.desired_energy = t.ruled_or("desired_energy", c.tank.desired_energy);
    c.tank.limit_torques = t.boolean_or("limit_torques", c.tank.limit_torques);
    c.tank.prediction_margin = t.ruled_or("prediction_margin", c.tank.prediction_margin);
  }
  if (p.has("damper")) {
    const Section d = p.child("damper");
    d.allow_only({"alpha", "max_damping"});
    c.tank.damper_gain = d.ruled_or("alpha", c.tank.damper_gain);
    c.tank.max_damping = d.ruled_or("max_damping", c.tank.max_damping);
  }
  p.check("", [&] { c.tank.validate("passivity"); });
  if (p.has("estimator")) {
    const Section e = p.child("estimator");
    e.allow_only({"kind", "window", "noise_margin", "windows", "confidence", "tolerance"});
    if (e.has("kind")) {
      try {
        c.estimator.kind = control::estimator_kind_from_string(e.text("kind"));
      } catch (const control::ParameterError&) {
        e.require("kind", false, "one of none, paper, exact, windowed, multiwindow");
      }
    }
    c.estimator.window = static_cast<int>(
        e.integer_in_or("window", 1, control::EstimatorSettings::kMaxWindow, c.estimator.window));
    c.estimator.noise_margin = e.ruled_or("noise_margin", c.estimator.noise_margin);
    if (e.has("windows")) {  // multiwindow: samples, strictly increasing
      const auto windows = e.integers_in("windows", 1, control::EstimatorSettings::kMaxLongWindow);
      const auto capacity = c.estimator.windows.size();
      bool increasing = true;
      for (std::size_t i = 1; i < windows.size(); ++i) increasing = increasing && windows[i] > windows[i - 1];
      e.require("windows", !windows.empty() && windows.size() <= capacity && increasing,
                "a strictly increasing list of 1 to " + std::to_string(capacity) + " window lengths in samples");
      c.estimator.window_count = static_cast<int>(windows.size());
      for (std::size_t i = 0; i < windows.size(); ++i) c.estimator.windows[i] = static_cast<int>(windows[i]);
    }
    c.estimator.confidence = e.ruled_or("confidence", c.estimator.confidence);
    c.estimator.tolerance = e.ruled_or("tolerance", c.estimator.tolerance);
    e.check("", [&] { c.estimator.validate("passivity.estimator"); });
  }
  // Absent: the paper's (Table I) for every joint. A list entry takes what it does not give from
  // joint 0's.
  const bool friction = read_per_joint(p, "friction", c.joints, "slave", c.slave_friction,
                                       [&c](const Section& s) { return read_friction(s, c.slave_friction[0]); });
  if (!friction) copy_joint_zero(c.slave_friction, c.joints);
  // The master's encoders, for the torque limiter's noise bound; absent, each joint is taken to
  // have the slave's encoder (passivity.friction).
  for (int i = 0; i < c.joints; ++i) {
    const auto& f = c.slave_friction[static_cast<std::size_t>(i)];
    c.master_encoder[static_cast<std::size_t>(i)] = {.quantization_step = f.quantization_step, .noise_sigma = f.noise_sigma};
  }
  c.master_encoder_from_slave = !read_per_joint(p, "master_encoder", c.joints, "master", c.master_encoder, read_encoder);
  // The energy balance bound (energy_balance.hpp); absent, the paper's slave (m_s = 0.1 kg, no
  // conservative force) for every joint.
  if (!read_per_joint(p, "balance", c.joints, "slave", c.slave_balance, read_balance)) {
    copy_joint_zero(c.slave_balance, c.joints);
  }
}

}  // namespace

ControllerParameters read_controller(const Section& root) {
  ControllerParameters c = ControllerParameters::paper_table1();
  c.joints = static_cast<int>(root.integer_in_or("joints", 1, control::kMaxJoints, 1));
  const double rate = root.ruled_or("rate_hz", 1.0 / c.period_s);
  c.period_s = 1.0 / rate;

  if (root.has("velocity")) {
    const Section v = root.child("velocity");
    v.allow_only({"cutoff_hz", "slow_cutoff_hz"});
    c.velocity_cutoff_hz = v.ruled_or("cutoff_hz", c.velocity_cutoff_hz);
    v.require("cutoff_hz", c.velocity_cutoff_hz < 0.5 * rate, "a cutoff below half the rate (" + hz(0.5 * rate) + " Hz)");
    c.velocity_slow_cutoff_hz = v.ruled_or("slow_cutoff_hz", c.velocity_slow_cutoff_hz);
    v.require("slow_cutoff_hz", c.velocity_slow_cutoff_hz < c.velocity_cutoff_hz,
              "off, or a cutoff below cutoff_hz (" + hz(c.velocity_cutoff_hz) + " Hz)");
  }

  c.gains = control::TransparencyGains::uniform(c.joints, 100.0, 10.0);
  if (root.has("transparency")) {
    const Section t = root.child("transparency");
    t.allow_only({"slave_stiffness", "slave_damping", "force_scale", "position_scale"});
    c.gains.slave_stiffness = gain_vector(t, "slave_stiffness", c.joints, 100.0);
    c.gains.slave_damping = gain_vector(t, "slave_damping", c.joints, 10.0);
    c.gains.force_scale = gain_vector(t, "force_scale", c.joints, 1.0);
    c.gains.position_scale = gain_vector(t, "position_scale", c.joints, 1.0);
    t.check("", [&] { c.gains.validate(c.joints); });
  }
  if (root.has("passivity")) {
    read_passivity(root.child("passivity"), c);
  } else {
    copy_joint_zero(c.slave_friction, c.joints);
    copy_joint_zero(c.master_encoder, c.joints);
    copy_joint_zero(c.slave_balance, c.joints);
  }
  root.check("", [&] { c.validate(); });
  return c;
}

PlantModel read_plant(const Section& root, int joints) {
  PlantModel m = PlantModel::paper_table1();
  m.joints = joints;
  if (!root.has("sim")) return m;
  const Section s = root.child("sim");
  s.allow_only({"duration_s", "substeps", "master", "slave", "environment", "user", "encoder", "drives", "bus",
                "force_sensor", "inputs"});
  m.substeps = static_cast<int>(s.integer_or("substeps", m.substeps));
  auto device = [&](const char* key, DeviceModel& d) {
    if (!s.has(key)) return;
    const Section ds = s.child(key);
    ds.allow_only({"mass", "coulomb", "viscous", "stribeck", "coulomb_negative", "ripple", "offset", "end_stops",
                   "gravity", "initial_position"});
    d.mass = ds.number_or("mass", d.mass);
    d.coulomb = ds.number_or("coulomb", d.coulomb);
    d.viscous = ds.number_or("viscous", d.viscous);
    // The optional friction terms: each map needs both of its keys (half a model is a typo).
    if (ds.has("stribeck")) {
      const Section st = ds.child("stribeck");
      st.allow_only({"breakaway", "velocity"});
      d.stribeck_breakaway = st.number("breakaway");
      d.stribeck_velocity = st.number("velocity");
      st.require("breakaway", d.stribeck_breakaway >= d.coulomb, "a force >= coulomb (" + hz(d.coulomb) + " N)");
      st.require("velocity", d.stribeck_velocity > 0.0, "a velocity > 0 m/s");
    }
    if (ds.has("coulomb_negative")) {
      d.coulomb_negative = ds.number("coulomb_negative");
      ds.require("coulomb_negative", *d.coulomb_negative >= 0.0, "a force >= 0 N");
    }
    if (ds.has("ripple")) {
      const Section r = ds.child("ripple");
      r.allow_only({"amplitude", "period"});
      d.ripple_amplitude = r.number("amplitude");
      d.ripple_period = r.number("period");
      r.require("amplitude", d.ripple_amplitude >= 0.0, "a force >= 0 N");
      r.require("period", d.ripple_period > 0.0, "a length > 0 m");
    }
    d.offset = ds.number_or("offset", d.offset);
    if (ds.has("end_stops")) {
      ds.require("end_stops", std::string(key) == "slave", "end_stops on sim.slave only (the master is a position source)");
      const Section e = ds.child("end_stops");
      e.allow_only({"min", "max", "stiffness"});
      d.end_stops = true;
      d.end_stop_min = e.number("min");
      d.end_stop_max = e.number("max");
      d.end_stop_stiffness = e.number("stiffness");
      e.require("max", d.end_stop_max > d.end_stop_min, "a position above min");
      e.require("stiffness", d.end_stop_stiffness > 0.0, "a stiffness > 0 N/m");
    }
    if (ds.has("gravity")) {
      const Section g = ds.child("gravity");
      g.allow_only({"amplitude", "phase"});
      d.gravity_amplitude = g.number("amplitude");
      d.gravity_phase = g.number_or("phase", 0.0);
    }
    d.initial_position = ds.number_or("initial_position", d.initial_position);
    ds.check("", [&] { d.validate(std::string("sim.") + key); });
  };
  device("master", m.master);
  device("slave", m.slave);
  if (s.has("environment")) {
    const Section e = s.child("environment");
    e.allow_only({"enabled", "wall_position", "stiffness", "damping"});
    m.wall.enabled = e.boolean_or("enabled", m.wall.enabled);
    m.wall.position = e.number_or("wall_position", m.wall.position);
    m.wall.stiffness = e.number_or("stiffness", m.wall.stiffness);
    m.wall.damping = e.number_or("damping", m.wall.damping);
  }
  if (s.has("user")) {
    const Section u = s.child("user");
    u.allow_only({"amplitude", "omega"});
    m.user.amplitude = u.number_or("amplitude", m.user.amplitude);
    m.user.omega = u.number_or("omega", m.user.omega);
  }
  if (s.has("encoder")) {
    const Section e = s.child("encoder");
    e.allow_only({"quantization_step", "noise_sigma"});
    m.encoder.quantization_step = e.number_or("quantization_step", m.encoder.quantization_step);
    m.encoder.noise_sigma = e.number_or("noise_sigma", m.encoder.noise_sigma);
  }
  s.check("", [&] { m.validate(); });
  return m;
}

// station: the align rule and the master's damping belong to the controller (teleop-sim reads
// them too); `engage` is teleopd's (read_engage_at_start).
void read_station(const Section& root, ControllerParameters& p) {
  if (!root.has("station")) return;
  const Section s = root.child("station");
  s.allow_only({"engage", "align", "master_damping", "inputs"});
  p.align.master_damping = s.ruled_or("master_damping", p.align.master_damping);
  if (s.has("align")) {
    const Section a = s.child("align");
    a.allow_only({"max_velocity", "max_acceleration", "tolerance"});
    p.align.max_velocity = a.ruled_or("max_velocity", p.align.max_velocity);
    p.align.max_acceleration = a.ruled_or("max_acceleration", p.align.max_acceleration);
    p.align.tolerance = a.ruled_or("tolerance", p.align.tolerance);
  }
}

bool read_engage_at_start(const Section& root) {
  if (!root.has("station")) return true;
  const Section s = root.child("station");
  const std::string engage = s.text_or("engage", "at_start");
  // input: the dead-man input engages (station_inputs.cpp checks it is there).
  s.require("engage", engage == "at_start" || engage == "command" || engage == "input", "at_start, command or input");
  return engage == "at_start";
}

SimConfig read_sim_config(const Section& root) {
  // teleopd's own sections are accepted and ignored, so that one file serves both programs
  // (teleopd checks them; see teleopd_config.hpp).
  root.allow_only({"rate_hz", "joints", "velocity", "transparency", "passivity", "sim", "realtime", "buses",
                   "devices", "canopen", "reference", "safety", "telemetry", "calibration", "role", "network",
                   "station"});
  SimConfig cfg;
  cfg.controller = read_controller(root);
  read_station(root, cfg.controller);
  cfg.plant = read_plant(root, cfg.controller.joints);
  if (root.has("sim")) {
    const Section s = root.child("sim");
    cfg.duration_s = s.number_or("duration_s", cfg.duration_s);
    if (!(cfg.duration_s > 0.0)) s.fail_at("duration_s", std::to_string(cfg.duration_s), "a duration > 0 s");
  }
  return cfg;
}

SimConfig parse_sim_config(const std::string& text, const std::string& name) {
  return read_sim_config(parse_document(text, name));
}

SimConfig load_sim_config(const std::string& file) { return read_sim_config(load_document(file)); }

}  // namespace teleop::config
