// The reader of each section of a teleopd file and the checks across sections. One file, above
// 500 lines, because they share the record of where each parsed item came from (Sources), which
// every check's error message points at. The summary is in describe.cpp, reload and set in reload.cpp.
#include "teleop/config/teleopd_config.hpp"

#include "teleop/config/rules.hpp"
#include "sim_drives.hpp"
#include "station_inputs.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "calibration_section.hpp"
#include "config_text.hpp"
#include "control_sections.hpp"
#include "drive_setup.hpp"
#include "network_section.hpp"
#include "required_keys.hpp"
#include "teleop/control/parameter_error.hpp"
#include "teleop/drivers/canopen/node_ids.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::config {
namespace {

using drivers::canopen::NodeId;

constexpr std::size_t kMaxInterfaceName = 15;  // IFNAMSIZ - 1
constexpr std::size_t kMaxSocketPath = 107;    // sizeof(sockaddr_un::sun_path) - 1
constexpr long kMaxCobId = 0x7FF;              // 11-bit identifiers
constexpr long kMaxTimeoutMs = 600'000;

}  // namespace

// Linux dev_valid_name(): 1..15 bytes, not "." or "..", no '/', ':' or white space.
bool valid_interface(const std::string& name) {
  if (name == "sim") return true;
  if (name.empty() || name.size() > kMaxInterfaceName || name == "." || name == "..") return false;
  return std::none_of(name.begin(), name.end(), [](char c) {
    return c == '/' || c == ':' || static_cast<unsigned char>(c) <= ' ' || c == 0x7F;
  });
}

namespace {

// Where each parsed item came from, for the consistency checks that follow the reading.
struct Sources {
  std::optional<Section> buses;
  std::vector<Section> bus;
  std::vector<Section> master_axes, slave_axes;
  std::optional<Section> sensor;
  std::optional<Section> canopen;
  std::optional<Section> cob_ids;
};

RealtimeConfig read_realtime(const Section& root) {
  RealtimeConfig r;
  if (!root.has("realtime")) return r;
  const Section s = root.child("realtime");
  s.allow_only({"enforce", "priority", "cpu", "lock_memory", "cpu_dma_latency_us"});
  r.enforce = s.boolean_or("enforce", r.enforce);
  r.priority = static_cast<int>(s.integer_in_or("priority", 1, 99, r.priority));
  r.cpu = static_cast<int>(s.integer_in_or("cpu", -1, 1023, r.cpu));
  r.lock_memory = s.boolean_or("lock_memory", r.lock_memory);
  if (s.has("cpu_dma_latency_us")) {
    r.cpu_dma_latency_us = s.text("cpu_dma_latency_us") == "off"
                               ? -1
                               : static_cast<int>(s.integer_in("cpu_dma_latency_us", 0, 1'000'000));
  }
  s.require("lock_memory", r.lock_memory || !r.enforce,
            "true when enforce is true (a page fault in the cycle is a missed deadline)");
  return r;
}

std::vector<BusConfig> read_buses(const Section& root, Sources& src) {
  if (!root.has("buses")) root.fail_at("buses", "nothing", "a list of CAN buses [{name, interface, ...}] (required)");
  src.buses = root;
  std::vector<BusConfig> buses;
  src.bus = root.sequence("buses");
  if (src.bus.empty()) root.require("buses", false, "at least one bus");
  for (const Section& s : src.bus) {
    s.allow_only({"name", "interface", "bitrate", "max_load", "restart_ms", "adapter_latency_us"});
    BusConfig b;
    b.name = s.text("name");
    s.require("name", !b.name.empty() && std::none_of(b.name.begin(), b.name.end(), [](char c) {
      return static_cast<unsigned char>(c) <= ' ';
    }), "a name without spaces");
    for (std::size_t i = 0; i < buses.size(); ++i) {
      s.require("name", buses[i].name != b.name, "a name not used by buses[" + std::to_string(i) + "]");
    }
    b.interface = s.text("interface");
    s.require("interface", valid_interface(b.interface),
              "'sim' or a network interface name (1..15 characters, no '/', ':' or spaces)");
    for (std::size_t i = 0; i < buses.size(); ++i) {
      s.require("interface", b.is_sim() || buses[i].interface != b.interface,
                "an interface not used by buses[" + std::to_string(i) + "]");
      // The in-process emulator and real interfaces do not share a run (the emulated drives live
      // on MemoryBuses only): refused here, before any link is checked or opened.
      s.require("interface", b.is_sim() == buses[i].is_sim(),
                std::string(buses[i].is_sim() ? "'sim'" : "a real interface") + " like buses[" + std::to_string(i) +
                    "] (interface 'sim' and real interfaces cannot be mixed in one run)");
    }
    b.bitrate = static_cast<std::uint32_t>(s.integer_in_or("bitrate", 10'000, 1'000'000, b.bitrate));
    b.max_load = s.number_or("max_load", b.max_load);
    s.require("max_load", b.max_load > 0.0 && b.max_load <= 1.0, "a fraction of the bitrate in (0, 1]");
    b.restart_ms = static_cast<std::uint32_t>(s.integer_in_or("restart_ms", 0, 60'000, b.restart_ms));
    if (s.has("adapter_latency_us")) b.adapter_latency_us = s.ruled("adapter_latency_us");
    buses.push_back(std::move(b));
  }
  return buses;
}

// A device's SYNC-to-TPDO time (can_schedule.hpp): its worst case, or [best, worst].
ResponseTime read_response(const Section& s) {
  if (!s.has("response_us")) return {};
  if (s.node()["response_us"].IsSequence()) {
    const auto range = s.ruled_numbers("response_us", 2);
    s.require("response_us", range[0] <= range[1], "[best, worst] with best <= worst");
    return {.best_us = range[0], .worst_us = range[1], .declared = true};
  }
  return {.best_us = 0.0, .worst_us = s.ruled("response_us"), .declared = true};
}

void read_bus_name(const Section& s, const std::vector<BusConfig>& buses, std::string& out) {
  out = s.text("bus");
  std::vector<std::string> names;
  for (const auto& b : buses) names.push_back(b.name);
  s.require("bus", std::find(names.begin(), names.end(), out) != names.end(),
            "one of the buses: " + joined(names));
}

// What the slave's energy balance takes a drive's velocity error to be (control::DriveVelocityNoise):
// both keys or neither, only where that velocity is used, and only on the slave (the master's
// velocity enters no bound that a declaration would change).
control::DriveVelocityNoise read_drive_velocity_noise(const Section& s, bool master, bool use_drive_velocity) {
  const bool sigma = s.has("velocity_noise_sigma"), lag = s.has("velocity_lag_ms");
  if (!sigma && !lag) return {};
  const std::string key = sigma ? "velocity_noise_sigma" : "velocity_lag_ms";
  s.require(key, !master, "it on slave axes only (only the slave's energy balance uses it)");
  s.require(key, use_drive_velocity, "use_drive_velocity: true beside it (it describes the drive's velocity)");
  s.require(key, sigma && lag,
            std::string(sigma ? "velocity_lag_ms" : "velocity_noise_sigma") + " beside it (the two bound the drive's velocity error)");
  return {.declared = true, .noise_sigma = s.ruled("velocity_noise_sigma"), .lag_s = s.ruled("velocity_lag_ms") * 1e-3};
}

// limits: off, or a map of the joint's limits and its walls (control/joint_walls.hpp), in joint
// units as the controller sees the position (after position_offset; from the start in relative mode).
void read_limits(const Section& axis, AxisConfig& a) {
  if (!axis.has("limits")) return;
  a.limits_declared = true;
  const YAML::Node n = axis.node()["limits"];
  if (n.IsScalar() && n.as<std::string>() == "off") return;
  axis.require("limits", n.IsMap(),
               "off, or a map {min, max, wall_margin, wall_stiffness, wall_damping, overtravel}");
  const Section l = axis.child("limits");
  l.allow_only({"min", "max", "wall_margin", "wall_stiffness", "wall_damping", "overtravel"});
  control::JointWall& w = a.limits;
  w.enabled = true;
  w.min = l.ruled("min");
  w.max = l.ruled("max");
  w.margin = l.ruled("wall_margin");
  w.stiffness = l.ruled("wall_stiffness");
  w.damping = l.ruled("wall_damping");
  w.overtravel = l.ruled("overtravel");
  l.require("max", w.max > w.min, "a limit above min");
  l.require("wall_margin", 2.0 * w.margin <= w.max - w.min, "at most half of max - min (the walls may not overlap)");
}

// An axis's load model (control/load_model.hpp): offset + gravity.amplitude sin(q + gravity.phase)
// and the bound on its error, which the slave's energy balance uses; a model needs its bound said.
control::LoadModel read_load(const Section& s) {
  s.allow_only({"offset", "gravity", "error_bound"});
  control::LoadModel m;
  m.offset = s.ruled_or("offset", 0.0);
  if (s.has("gravity")) {
    const Section g = s.child("gravity");
    g.allow_only({"amplitude", "phase"});
    m.amplitude = g.ruled("amplitude");
    m.phase = g.ruled_or("phase", 0.0);
  }
  m.error_bound = s.ruled("error_bound");
  return m;
}

AxisConfig read_axis(const Section& s, const std::vector<BusConfig>& buses, bool master) {
  s.allow_only({"bus", "node", "counts_per_unit", "velocity_counts_per_unit", "gear_ratio", "rated_torque_mnm",
                "torque_limit_per_mille", "use_drive_velocity", "velocity_noise_sigma", "velocity_lag_ms",
                "position_offset", "load", "identity", "sdo", "eds", "response_us", "limits"});
  AxisConfig a;
  read_bus_name(s, buses, a.bus);
  a.node = static_cast<NodeId>(s.integer_in("node", 1, 127));
  auto& u = a.units;
  u.counts_per_unit = s.ruled("counts_per_unit");
  u.velocity_counts_per_unit = s.ruled_or("velocity_counts_per_unit", 0.0);  // absent: counts_per_unit
  u.gear_ratio = s.ruled_or("gear_ratio", u.gear_ratio);
  u.rated_torque_mnm = s.ruled("rated_torque_mnm");
  u.torque_limit_per_mille = static_cast<double>(s.integer_in_or("torque_limit_per_mille", 1, 32767, 1000));
  a.use_drive_velocity = s.boolean_or("use_drive_velocity", a.use_drive_velocity);
  a.velocity_noise = read_drive_velocity_noise(s, master, a.use_drive_velocity);
  a.position_offset = s.ruled_or("position_offset", a.position_offset);
  if (s.has("load")) a.load = read_load(s.child("load"));
  a.response = read_response(s);
  read_limits(s, a);
  read_drive_setup(s, a);  // identity, sdo, eds (drive_setup.cpp)
  return a;
}

std::vector<AxisConfig> read_side(const Section& devices, bool master, int joints, const std::vector<BusConfig>& buses,
                                  std::vector<Section>& sources) {
  const Section side = devices.child(side_name(master));
  side.allow_only({"axes"});
  sources = side.sequence("axes");
  const auto axes_text = [](std::size_t n) { return std::to_string(n) + (n == 1 ? " axis" : " axes"); };
  if (static_cast<int>(sources.size()) != joints) {
    side.fail_at("axes", "a list of " + axes_text(sources.size()),
                 axes_text(static_cast<std::size_t>(joints)) + " (one per joint, joints: " + std::to_string(joints) + ")");
  }
  std::vector<AxisConfig> axes;
  for (const Section& s : sources) axes.push_back(read_axis(s, buses, master));
  return axes;
}

// The tare (control/force_tare.hpp): one max_tare for every axis (the sensor's axes share a
// range), the window in ms rounded to whole periods.
void read_tare(const Section& s, control::TareSettings& tare, double period_s) {
  tare.max_offset = s.ruled_or("max_tare", 0.0);
  const double window_ms = s.ruled_or("tare_window_ms", 200.0);
  tare.window_samples = std::max(1, static_cast<int>(std::lround(window_ms * 1e-3 / period_s)));
  tare.max_velocity = s.ruled_or("tare_max_velocity", tare.max_velocity);
  tare.at_start = s.boolean_or("tare_at_start", true);
  s.require("tare_at_start", !(s.has("tare_at_start") && tare.at_start && !tare.enabled()),
            "false, or a max_tare above 0 (a tare at the start needs tares on)");
  tare.at_engage = s.boolean_or("tare_at_engage", true);
  s.require("tare_at_engage", !(s.has("tare_at_engage") && tare.at_engage && !tare.enabled()),
            "false, or a max_tare above 0 (a tare at engage needs tares on)");
}

ForceSensorDeviceConfig read_force_sensor(const Section& s, int joints, const std::vector<BusConfig>& buses,
                                          double period_s) {
  s.allow_only({"bus", "node", "axes", "raw_type", "first_tpdo", "scale", "offset", "response_us", "max_tare",
                "tare_window_ms", "tare_max_velocity", "tare_at_start", "tare_at_engage"});
  ForceSensorDeviceConfig f;
  auto& c = f.sensor;
  read_bus_name(s, buses, f.bus);
  f.response = read_response(s);
  c.node = static_cast<NodeId>(s.integer_in("node", 1, 127));
  c.axes = static_cast<std::uint8_t>(s.integer_in_or("axes", 1, drivers::ForceSensorConfig::kMaxAxes, c.axes));
  s.require("axes", c.axes == joints, std::to_string(joints) + " (one force axis per joint)");
  const std::string raw = s.text_or("raw_type", "i32");
  s.require("raw_type", raw == "i16" || raw == "i32", "i16 or i32");
  c.raw_type = raw == "i16" ? drivers::ForceRawType::i16 : drivers::ForceRawType::i32;
  c.first_tpdo = static_cast<std::uint8_t>(s.integer_in_or("first_tpdo", 1, 4, c.first_tpdo));
  const int per_frame = c.raw_type == drivers::ForceRawType::i16 ? 4 : 2;
  const int frames = (c.axes + per_frame - 1) / per_frame;
  s.require("first_tpdo", c.first_tpdo - 1 + frames <= 4,
            "a first TPDO that leaves room for " + std::to_string(frames) + " TPDOs (" + std::to_string(c.axes) +
                " " + raw + " axes) up to TPDO4");
  if (s.has("scale")) {
    const auto scale = s.ruled_numbers("scale", c.axes);
    std::copy(scale.begin(), scale.end(), c.scale.begin());
  }
  if (s.has("offset")) {
    const auto offset = s.ruled_numbers("offset", c.axes);
    std::copy(offset.begin(), offset.end(), c.offset.begin());
  }
  read_tare(s, f.tare, period_s);
  return f;
}

// devices: both sides with role local; with master or slave only that side's (the force sensor is
// the slave's). The other side's devices are refused, not ignored: they belong in the other
// teleopd's config, and a config that lists them here would suggest this one drives them.
void read_devices(const Section& root, TeleopdConfig& cfg, Sources& src) {
  const int joints = cfg.controller.joints;
  const bool has_master = drives_side(cfg.role, /*master=*/true);
  const bool has_slave = drives_side(cfg.role, /*master=*/false);
  if (!root.has("devices")) {
    root.fail_at("devices", "nothing",
                 cfg.role == Role::local ? "a map {master, slave, force_sensor} (required)"
                 : has_master            ? "a map {master} (required with role master)"
                                         : "a map {slave, force_sensor} (required with role slave)");
  }
  const Section devices = root.child("devices");
  devices.allow_only({"master", "slave", "force_sensor"});
  const std::string role = to_string(cfg.role);
  const auto refuse = [&](const char* key, const std::string& what) {
    devices.fail_at(key, devices.found(key),
                    "no " + what + " with role " + role + " (this teleopd drives only the " + role +
                        "'s devices; the other side's belong in the other teleopd's config)");
  };
  if (!has_master && devices.has("master")) refuse("master", "master device");
  if (!has_slave && devices.has("slave")) refuse("slave", "slave device");
  if (!has_slave && devices.has("force_sensor")) refuse("force_sensor", "force sensor (it is the slave's)");
  if (has_master) cfg.devices.master = read_side(devices, true, joints, cfg.buses, src.master_axes);
  if (has_slave) cfg.devices.slave = read_side(devices, false, joints, cfg.buses, src.slave_axes);
  if (devices.has("force_sensor")) {
    src.sensor = devices.child("force_sensor");
    cfg.devices.force_sensor = read_force_sensor(*src.sensor, joints, cfg.buses, cfg.controller.period_s);
  }
}

drivers::canopen::CobIds read_cob_ids(const Section& s) {
  s.allow_only({"nmt", "sync", "emcy", "tpdo1", "tpdo2", "tpdo3", "tpdo4", "rpdo1", "rpdo2", "rpdo3", "rpdo4",
                "sdo_request", "sdo_response", "heartbeat"});
  drivers::canopen::CobIds ids;
  auto fixed = [&](const char* key, std::uint16_t& v) {
    const long id = s.integer_or(key, v);
    s.require(key, id >= 0 && id <= kMaxCobId, "an 11-bit COB-ID in [0x000, 0x7FF]");
    v = static_cast<std::uint16_t>(id);
  };
  // A base plus node 127 must still be an 11-bit identifier.
  auto base = [&](const char* key, std::uint16_t& v) {
    const long id = s.integer_or(key, v);
    s.require(key, id >= 0 && id <= kMaxCobId - 127,
              "a COB-ID base in [0x000, " + hex(kMaxCobId - 127) + "] (base + node 127 <= 0x7FF)");
    v = static_cast<std::uint16_t>(id);
  };
  fixed("nmt", ids.nmt);
  fixed("sync", ids.sync);
  base("emcy", ids.emcy_base);
  const char* tpdo[] = {"tpdo1", "tpdo2", "tpdo3", "tpdo4"};
  const char* rpdo[] = {"rpdo1", "rpdo2", "rpdo3", "rpdo4"};
  for (std::size_t i = 0; i < 4; ++i) {
    base(tpdo[i], ids.tpdo_base[i]);
    base(rpdo[i], ids.rpdo_base[i]);
  }
  base("sdo_request", ids.sdo_request_base);
  base("sdo_response", ids.sdo_response_base);
  base("heartbeat", ids.heartbeat_base);
  return ids;
}

CanopenConfig read_canopen(const Section& root, double period_s, Sources& src) {
  CanopenConfig c;
  const double period_us = period_s * 1e6;
  // Absent: derived from the bus schedule once the devices are known (check_can_schedule).
  c.feedback_deadline_derived = true;
  if (!root.has("canopen")) return c;
  const Section s = root.child("canopen");
  src.canopen = s;
  s.allow_only({"master_node", "master_heartbeat_ms", "drive_heartbeat_ms", "drive_heartbeat_timeout_ms",
                "drive_consumer_timeout_ms", "sync_timeout_ms", "boot_timeout_ms", "sdo_timeout_ms", "state_timeout_ms",
                "feedback_deadline_us", "write_pdo_mapping", "cob_ids"});
  auto ms16 = [&](const char* key, std::uint16_t& v) { v = static_cast<std::uint16_t>(s.integer_in_or(key, 1, 65535, v)); };
  auto ms32 = [&](const char* key, std::uint32_t& v) {
    v = static_cast<std::uint32_t>(s.integer_in_or(key, 1, kMaxTimeoutMs, v));
  };
  c.master_node = static_cast<NodeId>(s.integer_in_or("master_node", 1, 127, c.master_node));
  ms16("master_heartbeat_ms", c.master_heartbeat_ms);
  ms16("drive_heartbeat_ms", c.drive_heartbeat_ms);
  ms16("drive_heartbeat_timeout_ms", c.drive_heartbeat_timeout_ms);
  s.require("drive_heartbeat_timeout_ms", c.drive_heartbeat_timeout_ms > c.drive_heartbeat_ms,
            "more than drive_heartbeat_ms (" + std::to_string(c.drive_heartbeat_ms) + ")");
  ms16("drive_consumer_timeout_ms", c.drive_consumer_timeout_ms);
  s.require("drive_consumer_timeout_ms", c.drive_consumer_timeout_ms > c.master_heartbeat_ms,
            "more than master_heartbeat_ms (" + std::to_string(c.master_heartbeat_ms) + ")");
  ms16("sync_timeout_ms", c.sync_timeout_ms);
  s.require("sync_timeout_ms", c.sync_timeout_ms * 1000.0 > period_us,
            "more than the period (" + num(period_us / 1000.0) + " ms)");
  ms32("boot_timeout_ms", c.boot_timeout_ms);
  ms32("sdo_timeout_ms", c.sdo_timeout_ms);
  ms32("state_timeout_ms", c.state_timeout_ms);
  c.feedback_deadline_derived = !s.has("feedback_deadline_us");
  c.feedback_deadline_us = static_cast<std::uint32_t>(s.integer_in_or("feedback_deadline_us", 1, 1'000'000, c.feedback_deadline_us));
  s.require("feedback_deadline_us", c.feedback_deadline_derived || c.feedback_deadline_us < period_us,
            "a deadline below the period (" + num(period_us) + " us at rate_hz " + num(1.0 / period_s) + ")");
  c.write_pdo_mapping = s.boolean_or("write_pdo_mapping", c.write_pdo_mapping);
  if (s.has("cob_ids")) {
    src.cob_ids = s.child("cob_ids");
    c.cob_ids = read_cob_ids(*src.cob_ids);
  }
  return c;
}

ReferenceMode read_reference(const Section& root) {
  if (!root.has("reference")) return ReferenceMode::relative;
  const Section s = root.child("reference");
  s.allow_only({"mode"});
  const std::string mode = s.text_or("mode", "relative");
  s.require("mode", mode == "relative" || mode == "absolute", "relative or absolute");
  return mode == "absolute" ? ReferenceMode::absolute : ReferenceMode::relative;
}

SafetyConfig read_safety(const Section& root, double period_s) {
  SafetyConfig c;
  // Safety limits have no silent defaults: a file cut short, or a section forgotten, is refused
  // rather than run with limits nobody chose. A limit that is not to be checked says `off`.
  if (!root.has("safety")) {
    root.fail_at("safety", "nothing",
                 "a map {max_missed_cycles, max_position_error, max_velocity, min_tank_energy, drive_deadline_ms} "
                 "(required)");
  }
  const Section s = root.child("safety");
  s.allow_only({"max_missed_cycles", "max_position_error", "max_velocity", "min_tank_energy", "drive_deadline_ms",
                "max_acceleration", "emcy_warnings", "max_foreign_frames", "require_calibrated_drive"});
  c.max_missed_cycles = static_cast<std::uint32_t>(s.integer_in("max_missed_cycles", 0, 1000));
  c.max_position_error = s.ruled("max_position_error");
  c.max_velocity = s.ruled("max_velocity");
  c.min_tank_energy = s.ruled("min_tank_energy");
  // The drives' RPDO deadline (0x1400:05, UNSIGNED16 ms). One RPDO comes per period, and an
  // overrun skips whole periods: below 2 periods a single late cycle would cut the torque.
  const double deadline_ms = s.ruled("drive_deadline_ms");
  s.require("drive_deadline_ms", deadline_ms == std::floor(deadline_ms), "an integer number of ms in [1, 1000]");
  s.require("drive_deadline_ms", deadline_ms * 1e3 + 1e-6 >= 2.0 * period_s * 1e6,
            "at least 2 control periods (" + num(2.0 * period_s * 1e3) + " ms at rate_hz " + num(1.0 / period_s) +
                "): one late cycle must not cut the drives' torque");
  c.drive_deadline_ms = static_cast<std::uint32_t>(deadline_ms);
  c.max_acceleration = s.ruled_or("max_acceleration", 0.0);  // absent or off: unknown
  c.max_foreign_frames = static_cast<std::uint32_t>(s.integer_in_or("max_foreign_frames", 0, 1'000'000, 3));
  c.require_calibrated_drive = s.boolean_or("require_calibrated_drive", false);
  if (s.has("emcy_warnings")) {
    for (const long v : s.integers_in("emcy_warnings", 0x01, 0xFF)) c.emcy_warning_classes.push_back(static_cast<std::uint8_t>(v));
  }
  return c;
}

TelemetryConfig read_telemetry(const Section& root) {
  TelemetryConfig c;
  if (!root.has("telemetry")) return c;
  const Section s = root.child("telemetry");
  s.allow_only({"csv", "candump", "stats_period_s", "status_socket", "flight_recorder_cycles"});
  c.csv = s.text_or("csv", c.csv);
  c.candump = s.text_or("candump", c.candump);
  c.stats_period_s = s.ruled_or("stats_period_s", c.stats_period_s);  // off: no statistics
  c.status_socket = s.text_or("status_socket", c.status_socket);
  const double recorder = s.ruled_or("flight_recorder_cycles", static_cast<double>(c.flight_recorder_cycles));
  s.require("flight_recorder_cycles", recorder == std::floor(recorder),
            "an integer, " + find_rule("telemetry.flight_recorder_cycles")->expected());
  c.flight_recorder_cycles = static_cast<std::uint32_t>(recorder);
  s.require("status_socket", c.status_socket.size() <= kMaxSocketPath,
            "a socket path of at most " + std::to_string(kMaxSocketPath) + " characters");
  if (!c.csv.empty() && c.csv == c.candump) s.require("candump", false, "a file other than csv's");
  return c;
}

// ---- consistency across sections ----------------------------------------------------------------

void check_nodes(const TeleopdConfig& cfg, const Sources& src) {
  using drivers::canopen::NodeClaim;
  for (std::size_t b = 0; b < cfg.buses.size(); ++b) {
    const BusConfig& bus = cfg.buses[b];
    // The one uniqueness rule (drivers' find_node_clash), checked claim by claim so that the
    // error points at the device that repeats a node.
    std::vector<NodeClaim> claims;
    std::vector<const Section*> at;  // the device section of each claim
    auto claim = [&](int node, const Section& section) {
      claims.push_back({b, static_cast<drivers::canopen::NodeId>(node)});
      at.push_back(&section);
      if (const auto clash = drivers::canopen::find_node_clash(claims)) {
        section.require("node", false, "a node id not yet used on bus " + bus.name + " (" + at[clash->first]->path() +
                                           " has " + std::to_string(node) + ")");
      }
    };
    for (bool master : {true, false}) {
      const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
      const auto& where = master ? src.master_axes : src.slave_axes;
      for (std::size_t i = 0; i < axes.size(); ++i) {
        if (axes[i].bus == bus.name) claim(axes[i].node, where[i]);
      }
    }
    if (cfg.devices.force_sensor && cfg.devices.force_sensor->bus == bus.name) {
      claim(cfg.devices.force_sensor->sensor.node, *src.sensor);
    }
    if (claims.empty()) src.bus[b].require("name", false, "a bus that carries at least one device (remove unused buses)");
    // teleopd's own heartbeat goes out on every bus.
    const int own = cfg.canopen.master_node;
    claims.push_back({b, static_cast<drivers::canopen::NodeId>(own)});
    const auto clash = drivers::canopen::find_node_clash(claims);
    if (!clash) continue;
    const Section& device = *at[clash->first];
    if (src.canopen && src.canopen->has("master_node")) {
      src.canopen->require("master_node", false, "a node id used by no device (" + device.path() + " on bus " +
                                                     bus.name + " has " + std::to_string(own) + ")");
    }
    device.require("node", false, "a node id other than teleopd's own (canopen.master_node, default " +
                                      std::to_string(own) + ")");
  }
}

// With custom COB-ID bases two objects can land on one identifier; with the defaults and unique
// node ids they cannot. The one rule (drivers' find_cob_clash) over the bus's objects, each
// device's and teleopd's own heartbeat.
void check_cob_ids(const TeleopdConfig& cfg, const Sources& src) {
  namespace canopen = drivers::canopen;
  const auto& ids = cfg.canopen.cob_ids;
  const NodeId own = static_cast<NodeId>(cfg.canopen.master_node);
  for (std::size_t b = 0; b < cfg.buses.size(); ++b) {
    const BusConfig& bus = cfg.buses[b];
    // Owners: 0 the bus (its NMT and SYNC), then the node of each device, then teleopd.
    std::vector<canopen::CobClaim> claims;
    std::vector<NodeId> nodes{0};
    const auto bus_objects = canopen::cob_claims_of_bus(b, 0, ids);
    claims.insert(claims.end(), bus_objects.begin(), bus_objects.end());
    auto device = [&](NodeId n) {
      const auto objects = canopen::cob_claims_of_node(b, nodes.size(), n, ids);
      claims.insert(claims.end(), objects.begin(), objects.end());
      nodes.push_back(n);
    };
    for (bool master : {true, false}) {
      for (const auto& a : master ? cfg.devices.master : cfg.devices.slave) {
        if (a.bus == bus.name) device(a.node);
      }
    }
    if (cfg.devices.force_sensor && cfg.devices.force_sensor->bus == bus.name) {
      device(cfg.devices.force_sensor->sensor.node);
    }
    const std::size_t teleopd = nodes.size();
    claims.push_back({b, teleopd, canopen::CobObject::heartbeat, canopen::cob_id_of(canopen::CobObject::heartbeat, own, ids)});
    const auto clash = canopen::find_cob_clash(claims);
    if (!clash) continue;
    const auto what = [&](const canopen::CobClaim& c) {
      const std::string object(canopen::cob_object_name(c.object));
      if (c.owner == 0) return object;
      if (c.owner == teleopd) return "teleopd (node " + std::to_string(own) + ") " + object;
      return "node " + std::to_string(nodes[c.owner]) + " " + object;
    };
    const canopen::CobClaim& first = claims[clash->first];
    const std::string message = "found COB-ID " + hex(first.id) + " on bus " + bus.name + " for both " + what(first) +
                                " and " + what(claims[clash->second]) + ", expected distinct identifiers";
    if (src.cob_ids) throw ConfigError(src.cob_ids->location() + ": " + message);
    throw ConfigError(src.buses->location() + ": " + message);
  }
}

void check_bus_loads(const TeleopdConfig& cfg, const Sources& src) {
  for (std::size_t i = 0; i < cfg.buses.size(); ++i) {
    const drivers::BusLoadReport report = bus_load(cfg, cfg.buses[i]);
    if (!report.ok) {
      throw ConfigError(src.bus[i].location() + ": found too much cyclic traffic: " + report.message +
                        "; expected a load within max_load (move devices to another bus, raise the bitrate "
                        "or lower rate_hz)");
    }
  }
}

// The schedule of every bus (can_schedule.hpp): the derived deadline filled in, then refused when
// feedback cannot be complete by the deadline or a frame is still on the wire at the next SYNC.
void check_can_schedule(TeleopdConfig& cfg, const Sources& src) {
  const CanScheduleReport r = can_schedule(cfg);
  const auto us = [](std::int64_t ns) { return num(static_cast<double>(ns) / 1000.0); };
  const double period_us = cfg.controller.period_s * 1e6;
  const std::string advice =
      " (declare the devices' response_us if they answer faster, put fewer devices on a bus, raise the bitrate or lower "
      "rate_hz)";
  for (std::size_t b = 0; b < r.buses.size(); ++b) {
    const BusSchedule& bus = r.buses[b];
    const AnalysedFrame& last = bus.frames[bus.last_frame];
    if (last.latest_end_ns == drivers::kNoBound) {
      throw ConfigError(src.bus[b].location() + ": found cyclic frames that do not fit in the period (" + last.label +
                        " has no bounded response: the frames above it load the bus to 100 % or more), expected a "
                        "schedule that ends within each period" + advice);
    }
  }
  const std::int64_t period = r.period_ns;
  if (r.deadline_derived) {
    if (r.derived_deadline_ns >= period) {
      std::size_t b = 0;
      for (std::size_t i = 1; i < r.buses.size(); ++i) {
        if (r.buses[i].feedback_alone_ns > r.buses[b].feedback_alone_ns) b = i;
      }
      const BusSchedule& bus = r.buses[b];
      throw ConfigError(src.bus[b].location() + ": found feedback complete at " + us(bus.feedback_alone_ns) +
                        " us after the SYNC (" + bus.frames[bus.latest_feedback].label + " + adapter latency), " +
                        us(r.derived_deadline_ns - period) + " us past the derived feedback deadline's limit, the period (" +
                        num(period_us) + " us at rate_hz " + num(1.0 / cfg.controller.period_s) +
                        "); expected feedback that can be complete within the period" + advice);
    }
    cfg.canopen.feedback_deadline_us = static_cast<std::uint32_t>(r.feedback_deadline_ns / 1000);
  } else {
    for (const BusSchedule& bus : r.buses) {
      if (bus.feedback_complete_ns <= r.feedback_deadline_ns) continue;
      src.canopen->fail_at("feedback_deadline_us", src.canopen->found("feedback_deadline_us"),
                           "a deadline at or after the latest feedback: on bus " + bus.bus + ", " +
                               bus.frames[bus.latest_feedback].label + " is read at most " +
                               us(bus.feedback_complete_ns) + " us after the SYNC, " +
                               us(bus.feedback_complete_ns - r.feedback_deadline_ns) +
                               " us after this deadline (leave the key out to derive it: " +
                               us(r.derived_deadline_ns) + " us)");
    }
  }
  for (std::size_t b = 0; b < r.buses.size(); ++b) {
    const BusSchedule& bus = r.buses[b];
    if (bus.last_end_ns() <= period) continue;
    throw ConfigError(src.bus[b].location() + ": found " + bus.frames[bus.last_frame].label + " on the wire until " +
                      us(bus.last_end_ns()) + " us after the SYNC, " + us(bus.last_end_ns() - period) +
                      " us after the next SYNC (period " + num(period_us) + " us; feedback deadline " +
                      us(r.feedback_deadline_ns) + " us" + (r.deadline_derived ? ", derived" : "") + ", + " +
                      num(schedule_default::compute_us) +
                      " us compute), expected every cyclic frame off the wire before the next SYNC" + advice);
  }
}

// The driver clients validate their own settings too; everything they check was checked above,
// so this only guards against the two drifting apart.
void check_driver_settings(const TeleopdConfig& cfg, const Section& root) {
  root.check("devices", [&] {
    for (bool master : {true, false}) {
      const auto& axes = master ? cfg.devices.master : cfg.devices.slave;  // empty: the other teleopd's side
      for (std::size_t j = 0; j < axes.size(); ++j) {
        const drivers::cia402::DriveClient client(cfg.drive_config(master, static_cast<int>(j)));
        const drivers::cia402::UnitConverter units(axes[j].units);
      }
    }
    if (cfg.devices.force_sensor) {
      const drivers::ForceSensorClient sensor(cfg.devices.force_sensor->sensor);
    }
  });
}

}  // namespace

// ---- TeleopdConfig ---------------------------------------------------------------------------------

const BusConfig& TeleopdConfig::bus(const std::string& name) const {
  for (const auto& b : buses) {
    if (b.name == name) return b;
  }
  throw ConfigError(source + ": no bus named '" + name + "'");
}

drivers::cia402::DriveConfig TeleopdConfig::drive_config(bool master, int joint) const {
  const auto& axes = master ? devices.master : devices.slave;
  if (joint < 0 || static_cast<std::size_t>(joint) >= axes.size()) {
    throw ConfigError(source + ": no " + side_name(master) + " axis " + std::to_string(joint));
  }
  const AxisConfig& a = axes[static_cast<std::size_t>(joint)];
  drivers::cia402::DriveConfig d;
  d.node = a.node;
  d.name = side_name(master) + " axis " + std::to_string(joint);
  d.cob_ids = canopen.cob_ids;
  d.heartbeat_producer_ms = canopen.drive_heartbeat_ms;
  d.heartbeat_timeout_ns = std::int64_t{canopen.drive_heartbeat_timeout_ms} * 1'000'000;
  d.consumer_heartbeat_node = canopen.master_node;
  d.consumer_heartbeat_ms = canopen.drive_consumer_timeout_ms;
  d.write_pdo_mapping = canopen.write_pdo_mapping;
  d.tpdo2 = sends_tpdo2(a, canopen);
  d.tpdo3 = station_inputs.on(master, joint);
  d.boot_up_timeout_ns = std::int64_t{canopen.boot_timeout_ms} * 1'000'000;
  d.sdo_timeout_ns = std::int64_t{canopen.sdo_timeout_ms} * 1'000'000;
  d.state_timeout_ns = std::int64_t{canopen.state_timeout_ms} * 1'000'000;
  d.rpdo_deadline_ms = static_cast<std::uint16_t>(safety.drive_deadline_ms);  // 0x1400:05, at most 1000
  d.check_device = true;  // 0x1000, 0x6502, 0x1018 at boot
  d.identity = a.identity;
  // Friction calibrated on another drive overclaims on this one: with require_calibrated_drive,
  // its identity is one the drive must have (the fields identity: does not set already).
  if (!master && safety.require_calibrated_drive) {
    for (std::size_t f = 0; f < d.identity.fields.size(); ++f) {
      if (!d.identity.fields[f]) d.identity.fields[f] = a.calibrated_on.fields[f];
    }
  }
  d.extra_sdo_writes = sdo_writes(a);
  return d;
}

namespace {
// The controller books torques as the drive realizes them (passivity_layer.hpp): one per-mille
// step of the rated torque, clamped to the axis's limit, both joint side, from the one codec.
control::ActuatorModel actuator_model(const drivers::cia402::AxisUnits& units) {
  const drivers::cia402::UnitConverter converter(units);
  return {.torque_step = std::abs(converter.torque(1)), .torque_limit = converter.torque_limit()};
}
}  // namespace

namespace {
// passivity.friction.calibrated_on (teleopd calibrate writes it): one map for every slave joint,
// or per entry of a friction list. The friction values themselves are read with the controller.
void read_calibrated_on(const Section& root, std::vector<AxisConfig>& slave) {
  if (!root.has("passivity")) return;
  const Section p = root.child("passivity");
  if (!p.has("friction")) return;
  if (p.node()["friction"].IsSequence()) {
    const auto entries = p.sequence("friction");
    for (std::size_t j = 0; j < entries.size() && j < slave.size(); ++j) {
      if (entries[j].has("calibrated_on")) slave[j].calibrated_on = read_identity(entries[j], "calibrated_on");
    }
  } else if (const Section f = p.child("friction"); f.has("calibrated_on")) {
    const auto identity = read_identity(f, "calibrated_on");
    for (auto& axis : slave) axis.calibrated_on = identity;
  }
}
}  // namespace

TeleopdConfig parse_teleopd_config(const std::string& text, const std::string& name) {
  const Section root = parse_document(text, name);
  root.allow_only({"rate_hz", "joints", "velocity", "transparency", "passivity", "realtime", "buses", "devices",
                   "canopen", "reference", "safety", "telemetry", "sim", "calibration", "role", "network",
                   "station"});
  TeleopdConfig cfg;
  cfg.source = name;
  // The control and sim sections, read exactly as teleop-sim reads them.
  const SimConfig sim = read_sim_config(root);
  cfg.controller = sim.controller;
  cfg.plant = sim.plant;
  cfg.sim_duration_s = sim.duration_s;
  const int joints = cfg.controller.joints;

  Sources src;
  cfg.realtime = read_realtime(root);
  cfg.buses = read_buses(root, src);
  // The role first: with master or slave, devices: holds only that side's (network_config.hpp).
  cfg.role = read_role(root);
  // Real drives' constants before any reader takes a default for one (rules.hpp, RequiredKey).
  require_real_bus_keys(root, cfg.buses, cfg.role);
  cfg.network = read_network(root, cfg.role, cfg.controller.period_s);
  read_devices(root, cfg, src);
  cfg.canopen = read_canopen(root, cfg.controller.period_s, src);
  if (cfg.devices.force_sensor) cfg.devices.force_sensor->sensor.cob_ids = cfg.canopen.cob_ids;
  cfg.reference = read_reference(root);
  cfg.engage_at_start = read_engage_at_start(root);
  read_station_inputs(root, cfg);
  cfg.safety = read_safety(root, cfg.controller.period_s);
  cfg.telemetry = read_telemetry(root);
  cfg.calibration = read_calibration(root);
  cfg.sim_drives = read_sim_drives(root, cfg);
  cfg.sim_inputs = read_sim_inputs(root, cfg);
  read_sim_timing(root, cfg);
  read_calibrated_on(root, cfg.devices.slave);

  check_nodes(cfg, src);
  check_cob_ids(cfg, src);
  check_bus_loads(cfg, src);
  check_can_schedule(cfg, src);
  check_driver_settings(cfg, root);
  // A side another teleopd drives keeps the default model: this one never commands its torques.
  for (std::size_t i = 0; i < cfg.devices.master.size(); ++i) {
    cfg.controller.actuators.master[i] = actuator_model(cfg.devices.master[i].units);
    cfg.controller.master_walls[i] = cfg.devices.master[i].limits;
    cfg.controller.master_load[i] = cfg.devices.master[i].load;
  }
  for (std::size_t i = 0; i < cfg.devices.slave.size(); ++i) {
    cfg.controller.actuators.slave[i] = actuator_model(cfg.devices.slave[i].units);
    cfg.controller.slave_drive_velocity[i] = cfg.devices.slave[i].velocity_noise;
    cfg.controller.slave_walls[i] = cfg.devices.slave[i].limits;
    cfg.controller.slave_load[i] = cfg.devices.slave[i].load;
  }
  // Last, so that any other error in a file is named first: a slave that touches the world has
  // end stops, and the config says where (or says plainly that it has none to declare).
  for (std::size_t i = 0; i < cfg.devices.slave.size(); ++i) {
    if (cfg.devices.slave[i].limits_declared) continue;
    src.slave_axes[i].fail_at("limits", "nothing",
                              "limits: {min, max, wall_margin, wall_stiffness, wall_damping, overtravel} in joint "
                              "units, or limits: off (required on every slave axis: the soft walls and the hard "
                              "limit that keep the slave off its end stops)");
  }
  // The energy balance counts the environment's work only where a sensor measures it; its error
  // is half a count of the sensor.
  for (int j = 0; j < joints; ++j) {
    auto& b = cfg.controller.slave_balance[static_cast<std::size_t>(j)];
    b.force_measured = cfg.devices.force_sensor.has_value();
    b.force_error = b.force_measured ? 0.5 * std::abs(cfg.devices.force_sensor->sensor.scale[static_cast<std::size_t>(j)]) : 0.0;
  }
  // How long a torque can act if teleopd stalls (the drives cut it at their RPDO deadline) and how
  // fast the joints can be meanwhile: the limiter's stall reserve (docs/design.md "Stalls").
  cfg.controller.stall = {.drive_deadline_s = cfg.safety.drive_deadline_ms * 1e-3,
                          .max_velocity = cfg.safety.max_velocity,
                          .max_acceleration = cfg.safety.max_acceleration};
  return cfg;
}

TeleopdConfig load_teleopd_config(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw ConfigError(file + ": cannot open the configuration file");
  std::stringstream text;
  text << in.rdbuf();
  return parse_teleopd_config(text.str(), file);
}

TeleopdConfig default_teleopd_config() { return parse_teleopd_config(default_config_text(), "<built-in default>"); }

}  // namespace teleop::config
