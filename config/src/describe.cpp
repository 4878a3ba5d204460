// The derived figures (bus loads) and the configuration summary (teleopd --check-config).
#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>

#include "config_text.hpp"
#include "teleop/config/can_schedule.hpp"
#include "teleop/config/rules.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/bus_load.hpp"
#include "teleop/drivers/can_frame.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"

namespace teleop::config {

// ---- derived figures ---------------------------------------------------------------------------------

namespace {
std::uint32_t drives_on(const TeleopdConfig& config, const BusConfig& bus, bool only_sending_tpdo2 = false) {
  std::uint32_t drives = 0;
  for (const auto* side : {&config.devices.master, &config.devices.slave}) {
    for (const auto& a : *side) {
      drives += a.bus == bus.name && (!only_sending_tpdo2 || sends_tpdo2(a, config.canopen)) ? 1 : 0;
    }
  }
  return drives;
}
// Those that send TPDO3: they carry a station input.
std::uint32_t drives_with_inputs(const TeleopdConfig& config, const BusConfig& bus) {
  std::uint32_t drives = 0;
  for (const bool master : {true, false}) {
    const auto& axes = master ? config.devices.master : config.devices.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) {
      drives += axes[j].bus == bus.name && config.station_inputs.on(master, static_cast<int>(j)) ? 1 : 0;
    }
  }
  return drives;
}
}  // namespace

drivers::BusLoadInput bus_load_input(const TeleopdConfig& config, const BusConfig& bus) {
  drivers::BusLoadInput in;
  in.bus_name = bus.name;
  in.cycle_rate_hz = 1.0 / config.controller.period_s;
  in.bitrate = bus.bitrate;
  in.limit_fraction = bus.max_load;
  const std::uint32_t drives = drives_on(config, bus);
  constexpr auto kStandard = drivers::CanIdFormat::standard_11bit;
  in.frames.push_back({0, 1, kStandard, "SYNC"});
  if (drives > 0) {
    // The sizes of the mappings the drive client uses (the same for every node).
    const auto bytes_of = [](const drivers::canopen::PdoMapping& m) { return static_cast<std::uint32_t>(m.byte_size()); };
    in.frames.push_back({bytes_of(drivers::cia402::default_tpdo1(1)), drives, kStandard, "TPDO1"});
    if (const std::uint32_t tpdo2 = drives_on(config, bus, true); tpdo2 > 0) {
      in.frames.push_back({bytes_of(drivers::cia402::default_tpdo2(1)), tpdo2, kStandard, "TPDO2"});
    }
    if (const std::uint32_t tpdo3 = drives_with_inputs(config, bus); tpdo3 > 0) {
      in.frames.push_back({bytes_of(drivers::cia402::default_tpdo3(1)), tpdo3, kStandard, "TPDO3"});
    }
    in.frames.push_back({bytes_of(drivers::cia402::default_rpdo1(1)), drives, kStandard, "RPDO1"});
  }
  if (config.devices.force_sensor && config.devices.force_sensor->bus == bus.name) {
    const auto& s = config.devices.force_sensor->sensor;
    const std::uint32_t bytes = s.raw_type == drivers::ForceRawType::i16 ? 2 : 4;
    const auto per_frame = static_cast<std::uint32_t>(drivers::CanFrame::kClassicMaxData) / bytes;
    for (std::uint32_t first = 0; first < s.axes; first += per_frame) {
      in.frames.push_back({std::min<std::uint32_t>(per_frame, s.axes - first) * bytes, 1, kStandard, "force TPDO"});
    }
  }
  return in;
}

drivers::BusLoadReport bus_load(const TeleopdConfig& config, const BusConfig& bus) {
  return drivers::check_bus_load(bus_load_input(config, bus));
}

namespace {
std::string response_text(const ResponseTime& declared, const BusConfig& bus, const SimResponseTime& emulated) {
  if (declared.declared) {
    return declared.best_us == 0.0 ? "<= " + num(declared.worst_us) + " us (declared)"
                                   : num(declared.best_us) + ".." + num(declared.worst_us) + " us (declared)";
  }
  return bus.is_sim() ? num(emulated.mean_us) + " +- " + num(emulated.jitter_us) + " us (the emulator's, sim.bus.response_us)"
                      : "<= " + num(schedule_default::response_us) + " us (default: none declared, response_us)";
}
}  // namespace

std::string describe(const TeleopdConfig& cfg) {
  std::ostringstream o;
  const auto& c = cfg.controller;
  const double rate = 1.0 / c.period_s;
  o << "units: positions in m (linear joints) or rad (rotary), forces in N or N·m\n";
  o << "control: " << c.joints << (c.joints == 1 ? " joint" : " joints") << " at " << num(rate) << " Hz (period "
    << num(c.period_s * 1e6) << " us), velocity cutoff " << num(c.velocity_cutoff_hz) << " Hz"
    << (c.velocity_slow_cutoff_hz > 0.0 ? ", slow-motion path 2 stages at " + num(c.velocity_slow_cutoff_hz) + " Hz" : "")
    << ", reference "
    << (cfg.reference == ReferenceMode::absolute ? "absolute" : "relative") << "\n";
  const auto& al = c.align;
  const auto input_text = [](const StationInput& in) {
    return (in.master ? "master " : "slave ") + std::to_string(in.joint) + " 0x60FD bit " + std::to_string(in.bit) + " (TPDO3)";
  };
  o << "station: engage "
    << (cfg.engage_by_input ? "by the dead-man input, " + input_text(*cfg.station_inputs.deadman)
                            : cfg.engage_at_start ? std::string("at_start") : std::string("by teleopctl engage"))
    << "; aligns at <= " << num(al.max_velocity) << " m/s (rad/s), " << num(al.max_acceleration)
    << " m/s², tracks within " << num(al.tolerance) << " m (rad); master damping "
    << (al.master_damping > 0.0 ? num(al.master_damping) : std::string("none")) << " while not engaged\n";
  if (cfg.station_inputs.clutch) o << "station: clutch input " << input_text(*cfg.station_inputs.clutch) << " (held: clutched; its TPDO3 lost: clutched)\n";
  o << "realtime: " << (cfg.realtime.enforce ? "enforced" : "not enforced (warnings only)") << ", SCHED_FIFO priority "
    << cfg.realtime.priority << ", cpu " << (cfg.realtime.cpu < 0 ? "not pinned" : std::to_string(cfg.realtime.cpu))
    << ", lock memory " << (cfg.realtime.lock_memory ? "yes" : "no") << "\n";

  const auto& co = cfg.canopen;
  const CanScheduleReport schedule = can_schedule(cfg);
  constexpr double kHeartbeatBits = drivers::worst_case_frame_bits(1, drivers::CanIdFormat::standard_11bit);
  for (const BusConfig& bus : cfg.buses) {
    o << "bus " << bus.name << ": " << (bus.is_sim() ? "in-process emulator (sim)" : "interface " + bus.interface)
      << ", " << (bus.bitrate >= 1'000'000 ? num(bus.bitrate / 1e6) + " Mbit/s" : num(bus.bitrate / 1e3) + " kbit/s")
      << ", restart after bus-off "
      << (bus.restart_ms == 0 ? std::string("manual") : std::to_string(bus.restart_ms) + " ms") << "\n";
    const drivers::BusLoadInput in = bus_load_input(cfg, bus);
    std::uint32_t frames = 0;
    std::vector<std::string> parts;
    for (const auto& f : in.frames) {
      frames += f.count_per_cycle;
      parts.push_back((f.count_per_cycle > 1 ? std::to_string(f.count_per_cycle) + " x " : "") + f.label + " (" +
                      std::to_string(f.data_bytes) + " B, " +
                      std::to_string(drivers::worst_case_frame_bits(f.data_bytes, f.format)) + " bits)");
    }
    o << "  per cycle: " << frames << " frames: " << joined(parts) << "\n";
    o << "  load: " << bus_load(cfg, bus).message << "\n";
    for (bool master : {true, false}) {
      for (const AxisConfig& a : master ? cfg.devices.master : cfg.devices.slave) {
        if (a.bus == bus.name) o << "  node " << int{a.node} << " TPDO2: " << tpdo2_reason(a, co) << "\n";
      }
    }
    // Heartbeats are not cyclic per period; their share is shown, not checked.
    const std::uint32_t drives = drives_on(cfg, bus);
    const double hb_bps = kHeartbeatBits * (1000.0 / co.master_heartbeat_ms + drives * 1000.0 / co.drive_heartbeat_ms);
    o << "  heartbeats (not in the load above): " << num(hb_bps / 1000.0) << " kbit/s = "
      << num(100.0 * hb_bps / bus.bitrate) << " % of the bitrate\n";
    std::vector<std::string> nodes;
    for (bool master : {true, false}) {
      const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
      for (std::size_t j = 0; j < axes.size(); ++j) {
        if (axes[j].bus == bus.name) nodes.push_back(std::to_string(axes[j].node) + " " + side_name(master) + " axis " + std::to_string(j));
      }
    }
    if (cfg.devices.force_sensor && cfg.devices.force_sensor->bus == bus.name) {
      nodes.push_back(std::to_string(cfg.devices.force_sensor->sensor.node) + " force sensor");
    }
    nodes.push_back(std::to_string(co.master_node) + " teleopd");
    o << "  nodes: " << joined(nodes) << "\n";
    std::vector<std::string> responses;
    for (bool master : {true, false}) {
      for (const AxisConfig& a : master ? cfg.devices.master : cfg.devices.slave) {
        if (a.bus == bus.name) responses.push_back("node " + std::to_string(a.node) + " " + response_text(a.response, bus, sim_response_of(cfg, a)));
      }
    }
    if (cfg.devices.force_sensor && cfg.devices.force_sensor->bus == bus.name) {
      responses.push_back("node " + std::to_string(cfg.devices.force_sensor->sensor.node) + " " +
                          response_text(cfg.devices.force_sensor->response, bus, sim_force_sensor_response_of(cfg)));
    }
    o << "  SYNC to TPDO: " << joined(responses) << "\n";
    const auto& r = schedule.buses[static_cast<std::size_t>(&bus - cfg.buses.data())];
    o << describe_schedule(schedule, r);
  }

  for (bool master : {true, false}) {
    const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const AxisConfig& a = axes[j];
      const drivers::cia402::UnitConverter u(a.units);
      o << side_name(master) << " axis " << j << ": bus " << a.bus << " node " << int{a.node} << ": "
        << num(u.position(1)) << " per count, velocity " << num(u.velocity(1)) << " per unit of 0x606C"
        << (a.use_drive_velocity ? " (used)" : " (differentiated instead)")
        << (!a.use_drive_velocity       ? ""
            : a.velocity_noise.declared ? ", its noise sigma <= " + num(a.velocity_noise.noise_sigma) + ", lag <= " +
                                              num(a.velocity_noise.lag_s * 1e3) + " ms (declared)"
            : master                    ? ""
                                        : ", its error taken as the worst estimate's (velocity_noise_sigma not given)")
        << ", torque " << num(u.torque(1))
        << " per mille, limit +-" << num(a.units.torque_limit_per_mille) << " per mille = +-" << num(u.torque_limit())
        << ", offset " << num(a.position_offset) << "\n";
      const control::JointWall& w = a.limits;
      if (!w.enabled) {
        o << (a.limits_declared ? "  limits: off" : "  no limits") << " (no walls, no hard limit)\n";
        continue;
      }
      o << "  limits [" << num(w.min) << ", " << num(w.max) << "]: walls from " << num(w.min + w.margin) << " and "
        << num(w.max - w.margin) << " (stiffness " << num(w.stiffness) << ", damping " << num(w.damping)
        << "), safe stop outside [" << num(w.min - w.overtravel) << ", " << num(w.max + w.overtravel) << "]";
      const double mass = master ? 0.0 : cfg.controller.slave_balance[j].mass;
      if (!master && mass > 0.0 && cfg.safety.max_velocity > 0.0) {
        const double push = u.torque_limit() + cfg.controller.slave_balance[j].conservative_force;
        o << "; under the full torque at max_velocity the overtravel stays <= "
          << num(control::wall_overtravel_bound(w, push, mass, cfg.safety.max_velocity))
          << " (docs/design.md \"Walls at the joint limits\")";
      }
      o << "\n";
    }
  }
  if (const auto& f = cfg.devices.force_sensor) {
    const auto& s = f->sensor;
    std::vector<std::string> scales;
    for (std::size_t i = 0; i < s.axes; ++i) scales.push_back(num(s.scale[i]) + " x raw + " + num(s.offset[i]));
    o << "force sensor: bus " << f->bus << " node " << int{s.node} << ", " << int{s.axes}
      << (s.raw_type == drivers::ForceRawType::i16 ? " i16" : " i32") << (s.axes == 1 ? " axis" : " axes")
      << " from TPDO" << int{s.first_tpdo} << " (" << hex(s.cob_ids.tpdo_base[s.first_tpdo - 1U] + s.node)
      << "), force = " << joined(scales, "; ") << "\n";
    if (const auto& t = f->tare; t.enabled()) {
      o << "  tare: " << (t.at_start ? "at the start, " : "") << (t.at_engage ? "before each engage (the slave held), " : "")
        << "on teleopctl tare, mean over " << t.window_samples
        << " periods with every slave |velocity| <= " << num(t.max_velocity) << ", at most " << num(t.max_offset)
        << " per axis (the offset removed widens the energy balance's sensor error)\n";
    }
  } else if (cfg.role == Role::master) {
    o << "force sensor: none at the master (the slave's, if any, is the slave teleopd's)\n";
  } else {
    o << "force sensor: none (interaction force taken as zero)\n";
  }
  if (cfg.role != Role::local) {
    o << "devices: the " << to_string(cfg.role) << "'s only (role " << to_string(cfg.role) << "; the "
      << (cfg.role == Role::master ? "slave" : "master") << "'s are driven by the other teleopd)\n";
  }
  o << "canopen: teleopd node " << int{co.master_node} << " heartbeat " << co.master_heartbeat_ms
    << " ms (drives stop after " << co.drive_consumer_timeout_ms << " ms without it); drive heartbeat "
    << co.drive_heartbeat_ms << " ms, lost after " << co.drive_heartbeat_timeout_ms << " ms; feedback deadline "
    << co.feedback_deadline_us << " us into the period (" << (co.feedback_deadline_derived ? "derived" : "configured")
    << "); timeouts boot " << co.boot_timeout_ms << " ms, SDO "
    << co.sdo_timeout_ms << " ms, state " << co.state_timeout_ms << " ms; PDO mapping "
    << (co.write_pdo_mapping ? "written" : "as configured in the drives") << "\n";

  const auto& e = c.estimator;
  o << "estimator: " << control::to_string(e.kind);
  if (e.kind == control::EstimatorKind::windowed) {
    o << ", window " << e.window << " samples (" << num(e.window * c.period_s * 1e3) << " ms), noise margin "
      << num(e.noise_margin) << " (noise terms x " << num(1.0 + e.noise_margin) << ")";
  } else if (e.kind == control::EstimatorKind::multiwindow) {
    o << ", windows";
    for (int i = 0; i < e.window_count; ++i) {
      const int w = e.windows[static_cast<std::size_t>(i)];
      o << (i == 0 ? " " : ", ") << w << " (" << num(w * c.period_s) << " s)";
    }
    o << " samples, noise margin " << num(e.noise_margin) << ", confidence " << num(e.confidence)
      << " per hour and joint within " << num(e.tolerance) << " J";
  }
  o << "\n";
  for (int j = 0; j < c.joints; ++j) {
    const auto& m = c.slave_friction[static_cast<std::size_t>(j)];
    o << "  slave joint " << j << ": coulomb " << num(m.coulomb);
    if (m.coulomb_negative) o << " (negative direction " << num(*m.coulomb_negative) << ")";
    o << ", viscous " << num(m.viscous)
      << ", quantization step " << num(m.quantization_step) << ", noise sigma " << num(m.noise_sigma) << "\n";
  }
  for (int j = 0; j < c.joints; ++j) {
    const auto& b = c.slave_balance[static_cast<std::size_t>(j)];
    o << "  energy balance joint " << j << ": ";
    if (!b.enabled()) {
      o << "off (the reclaim rests on the friction model alone)\n";
      continue;
    }
    o << "slave mass <= " << num(b.mass) << ", conservative force <= " << num(b.conservative_force) << "; "
      << (b.force_measured ? "force sensor error " + num(b.force_error) + ": a lower bound, the reclaim is the smaller"
                           : "no force sensor: only a ceiling on friction (friction + environment), the reclaim is "
                             "the friction model's, capped by it")
      << "\n";
  }
  const auto describe_load = [&](const char* side, const control::LoadModel& l, int j) {
    if (!l.compensates() && l.error_bound == 0.0) return;
    o << "  " << side << " joint " << j << " load: " << num(l.offset) << " + " << num(l.amplitude) << " sin(q + "
      << num(l.phase) << "), error <= " << num(l.error_bound) << ": its feed-forward is booked in the tank"
      << (std::string(side) == "slave" ? "; the energy balance counts its potential, less the error bound" : "")
      << "\n";
  };
  for (int j = 0; j < c.joints; ++j) {
    describe_load("master", c.master_load[static_cast<std::size_t>(j)], j);
    describe_load("slave", c.slave_load[static_cast<std::size_t>(j)], j);
  }
  for (int j = 0; j < c.joints; ++j) {
    o << "transparency joint " << j << ": slave stiffness " << num(c.gains.slave_stiffness[j]) << ", damping "
      << num(c.gains.slave_damping[j]) << ", force scale " << num(c.gains.force_scale[j])
      << (c.gains.position_scale[j] != 1.0 ? ", position scale " + num(c.gains.position_scale[j]) : std::string())
      << "\n";
  }
  const auto& t = c.tank;
  o << "tank: initial " << num(t.initial_energy) << " J, desired " << num(t.desired_energy) << " J, limit torques "
    << (t.limit_torques ? "yes" : "no") << ", prediction margin " << num(t.prediction_margin) << "; damper alpha "
    << num(t.damper_gain) << ", max damping "
    << num(t.max_damping > 0 ? t.max_damping : t.damper_gain * t.desired_energy) << "\n";
  const auto errors = control::BilateralController::measurement_errors(c);
  for (int j = 0; j < c.joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    const auto& me = c.master_encoder[i];
    o << "limiter joint " << j << ": a measured displacement is off by at most " << num(errors.master[i])
      << " at the master, " << num(errors.slave[i]) << " at the slave (5 sqrt(2) sigma + step); master encoder step "
      << num(me.quantization_step) << ", sigma " << num(me.noise_sigma)
      << (c.master_encoder_from_slave ? " (the slave's: passivity.master_encoder not given)" : "") << "\n";
  }
  const auto& sf = cfg.safety;
  auto limit = [](double v) { return v > 0 ? num(v) : std::string("unchecked"); };
  o << "safety: feedback held at most " << sf.max_missed_cycles << " cycles, max position error "
    << limit(sf.max_position_error) << ", max velocity " << limit(sf.max_velocity) << ", min tank energy "
    << num(sf.min_tank_energy) << " J; drive RPDO deadline " << sf.drive_deadline_ms
    << " ms (0x1400:05: no RPDO for longer, torque off), max acceleration "
    << (sf.max_acceleration > 0 ? num(sf.max_acceleration) : std::string("unknown"))
    << "; EMCY while running: safe stop";
  if (!sf.emcy_warning_classes.empty()) {
    o << ", except classes";
    for (const std::uint8_t cls : sf.emcy_warning_classes) {
      char text[8];
      std::snprintf(text, sizeof text, " 0x%02X", static_cast<unsigned>(cls));
      o << text;
    }
    o << " (warnings)";
  }
  o << "\n";
  const auto& tl = cfg.telemetry;
  auto file = [](const std::string& f) { return f.empty() ? std::string("off") : f; };
  o << "telemetry: csv " << file(tl.csv) << ", candump " << file(tl.candump) << ", statistics "
    << (tl.stats_period_s > 0 ? "every " + num(tl.stats_period_s) + " s" : std::string("off")) << ", status socket "
    << file(tl.status_socket) << ", flight recorder "
    << (tl.flight_recorder_cycles > 0 ? std::to_string(tl.flight_recorder_cycles) + " cycles" : std::string("off"))
    << "\n";
  if (const auto role = link_role(cfg.role)) {
    const auto& n = cfg.network;
    const auto qos = [](const drivers::TopicQos& q) {
      return std::string(drivers::to_string(q.reliability)) + ", keep last " + std::to_string(q.depth);
    };
    char hash[24];
    std::snprintf(hash, sizeof hash, "0x%016llx", static_cast<unsigned long long>(network_config_hash(cfg)));
    o << "network: role " << to_string(cfg.role) << ", DDS domain " << n.domain_id << ", partition "
      << (n.partition.empty() ? std::string("(default)") : "'" + n.partition + "'") << "; sends "
      << drivers::state_topic(n, *role) << " (" << qos(n.state) << ") and " << drivers::energy_topic(n, *role) << " ("
      << qos(n.energy) << "), reads the " << drivers::to_string(drivers::peer_of(*role)) << "'s; peer timeout "
      << n.timeout_ms << " ms; config hash " << hash << " (the peer's must be the same)\n";
  }
  const bool any_sim = std::any_of(cfg.buses.begin(), cfg.buses.end(), [](const BusConfig& b) { return b.is_sim(); });
  if (any_sim) {
    const auto& p = cfg.plant;
    std::string extra;  // the slave's optional friction terms and offset, only those set
    if (p.slave.stribeck_breakaway > 0.0) {
      extra += " breakaway " + num(p.slave.stribeck_breakaway) + " (Stribeck " + num(p.slave.stribeck_velocity) + " m/s)";
    }
    if (p.slave.coulomb_negative) extra += " coulomb_negative " + num(*p.slave.coulomb_negative);
    if (p.slave.ripple_amplitude > 0.0) {
      extra += " ripple " + num(p.slave.ripple_amplitude) + " per " + num(p.slave.ripple_period) + " m";
    }
    if (p.slave.offset != 0.0) extra += " offset " + num(p.slave.offset);
    o << "sim: master mass " << num(p.master.mass) << ", slave mass " << num(p.slave.mass) << " coulomb "
      << num(p.slave.coulomb) << " viscous " << num(p.slave.viscous) << extra << "; wall at " << num(p.wall.position)
      << (p.wall.enabled ? "" : " (disabled)") << "; user " << num(p.user.amplitude) << " sin(" << num(p.user.omega)
      << " t); encoder step " << num(p.encoder.quantization_step) << " sigma " << num(p.encoder.noise_sigma)
      << "; duration " << num(cfg.sim_duration_s) << " s\n";
  }
  return o.str();
}

int check_config_command(const std::string& file, std::ostream& out, std::ostream& err) {
  try {
    const TeleopdConfig config = load_teleopd_config(file);
    const std::string eds = check_eds_files(config);  // the axes' `eds:` files (drive_setup.cpp)
    out << file << ": valid\n" << eds << describe(config);
    return 0;
  } catch (const ConfigError& e) {
    err << e.what() << "\n";
    return 1;
  }
}

}  // namespace teleop::config
