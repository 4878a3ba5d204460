#include "teleop/config/teleopd_config.hpp"

#include "teleop/config/rules.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <ostream>
#include <sstream>

#include "control_sections.hpp"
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

// %g with 6 significant digits: 1e-07, 0.01, 1000.
std::string num(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

std::string hex(long v) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%03lX", static_cast<unsigned long>(v));
  return text;
}

std::string joined(const std::vector<std::string>& items, const char* separator = ", ") {
  std::string out;
  for (const auto& item : items) out += (out.empty() ? "" : separator) + item;
  return out;
}

// Linux dev_valid_name(): 1..15 bytes, not "." or "..", no '/', ':' or white space.
bool valid_interface(const std::string& name) {
  if (name == "sim") return true;
  if (name.empty() || name.size() > kMaxInterfaceName || name == "." || name == "..") return false;
  return std::none_of(name.begin(), name.end(), [](char c) {
    return c == '/' || c == ':' || static_cast<unsigned char>(c) <= ' ' || c == 0x7F;
  });
}

std::string side_name(bool master) { return master ? "master" : "slave"; }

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
  s.allow_only({"enforce", "priority", "cpu", "lock_memory"});
  r.enforce = s.boolean_or("enforce", r.enforce);
  r.priority = static_cast<int>(s.integer_in_or("priority", 1, 99, r.priority));
  r.cpu = static_cast<int>(s.integer_in_or("cpu", -1, 1023, r.cpu));
  r.lock_memory = s.boolean_or("lock_memory", r.lock_memory);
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
    s.allow_only({"name", "interface", "bitrate", "max_load", "restart_ms"});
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
    buses.push_back(std::move(b));
  }
  return buses;
}

void read_bus_name(const Section& s, const std::vector<BusConfig>& buses, std::string& out) {
  out = s.text("bus");
  std::vector<std::string> names;
  for (const auto& b : buses) names.push_back(b.name);
  s.require("bus", std::find(names.begin(), names.end(), out) != names.end(),
            "one of the buses: " + joined(names));
}

AxisConfig read_axis(const Section& s, const std::vector<BusConfig>& buses) {
  s.allow_only({"bus", "node", "counts_per_unit", "velocity_counts_per_unit", "gear_ratio", "rated_torque_mnm",
                "torque_limit_per_mille", "use_drive_velocity", "position_offset"});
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
  a.position_offset = s.ruled_or("position_offset", a.position_offset);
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
  for (const Section& s : sources) axes.push_back(read_axis(s, buses));
  return axes;
}

ForceSensorDeviceConfig read_force_sensor(const Section& s, int joints, const std::vector<BusConfig>& buses) {
  s.allow_only({"bus", "node", "axes", "raw_type", "first_tpdo", "scale", "offset"});
  ForceSensorDeviceConfig f;
  auto& c = f.sensor;
  read_bus_name(s, buses, f.bus);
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
  return f;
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
  // Absent: 500 us, or half the period when that is shorter (a fast rate must not trip on a default).
  c.feedback_deadline_us = static_cast<std::uint32_t>(std::min(500.0, std::floor(period_us / 2)));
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
  c.feedback_deadline_us = static_cast<std::uint32_t>(s.integer_in_or("feedback_deadline_us", 1, 1'000'000, c.feedback_deadline_us));
  s.require("feedback_deadline_us", c.feedback_deadline_us < period_us,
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
                "max_acceleration", "emcy_warnings"});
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
  if (s.has("emcy_warnings")) {
    for (const long v : s.integers_in("emcy_warnings", 0x01, 0xFF)) c.emcy_warning_classes.push_back(static_cast<std::uint8_t>(v));
  }
  return c;
}

TelemetryConfig read_telemetry(const Section& root) {
  TelemetryConfig c;
  if (!root.has("telemetry")) return c;
  const Section s = root.child("telemetry");
  s.allow_only({"csv", "candump", "stats_period_s", "status_socket"});
  c.csv = s.text_or("csv", c.csv);
  c.candump = s.text_or("candump", c.candump);
  c.stats_period_s = s.ruled_or("stats_period_s", c.stats_period_s);  // off: no statistics
  c.status_socket = s.text_or("status_socket", c.status_socket);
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
// node ids they cannot.
void check_cob_ids(const TeleopdConfig& cfg, const Sources& src) {
  const auto& ids = cfg.canopen.cob_ids;
  for (const BusConfig& bus : cfg.buses) {
    std::map<long, std::string> used;
    auto claim = [&](long id, const std::string& what) {
      const auto [it, fresh] = used.emplace(id, what);
      if (fresh) return;
      const std::string message = "found COB-ID " + hex(id) + " on bus " + bus.name + " for both " + it->second +
                                  " and " + what + ", expected distinct identifiers";
      if (src.cob_ids) throw ConfigError(src.cob_ids->location() + ": " + message);
      throw ConfigError(src.buses->location() + ": " + message);
    };
    claim(ids.nmt, "NMT");
    claim(ids.sync, "SYNC");
    auto device = [&](NodeId n, const std::string& who) {
      claim(ids.emcy_base + n, who + " EMCY");
      for (std::size_t i = 0; i < 4; ++i) {
        claim(ids.tpdo_base[i] + n, who + " TPDO" + std::to_string(i + 1));
        claim(ids.rpdo_base[i] + n, who + " RPDO" + std::to_string(i + 1));
      }
      claim(ids.sdo_request_base + n, who + " SDO request");
      claim(ids.sdo_response_base + n, who + " SDO response");
      claim(ids.heartbeat_base + n, who + " heartbeat");
    };
    for (bool master : {true, false}) {
      const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
      for (const auto& a : axes) {
        if (a.bus == bus.name) device(a.node, "node " + std::to_string(a.node));
      }
    }
    if (cfg.devices.force_sensor && cfg.devices.force_sensor->bus == bus.name) {
      device(cfg.devices.force_sensor->sensor.node, "node " + std::to_string(cfg.devices.force_sensor->sensor.node));
    }
    claim(ids.heartbeat_base + cfg.canopen.master_node,
          "teleopd (node " + std::to_string(cfg.canopen.master_node) + ") heartbeat");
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

// The driver clients validate their own settings too; everything they check was checked above,
// so this only guards against the two drifting apart.
void check_driver_settings(const TeleopdConfig& cfg, const Section& root) {
  root.check("devices", [&] {
    for (bool master : {true, false}) {
      for (int j = 0; j < cfg.controller.joints; ++j) {
        const drivers::cia402::DriveClient client(cfg.drive_config(master, j));
        const drivers::cia402::UnitConverter units(
            (master ? cfg.devices.master : cfg.devices.slave)[static_cast<std::size_t>(j)].units);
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
  d.boot_up_timeout_ns = std::int64_t{canopen.boot_timeout_ms} * 1'000'000;
  d.sdo_timeout_ns = std::int64_t{canopen.sdo_timeout_ms} * 1'000'000;
  d.state_timeout_ns = std::int64_t{canopen.state_timeout_ms} * 1'000'000;
  d.rpdo_deadline_ms = static_cast<std::uint16_t>(safety.drive_deadline_ms);  // 0x1400:05, at most 1000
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

TeleopdConfig parse_teleopd_config(const std::string& text, const std::string& name) {
  const Section root = parse_document(text, name);
  root.allow_only({"rate_hz", "joints", "velocity", "transparency", "passivity", "realtime", "buses", "devices",
                   "canopen", "reference", "safety", "telemetry", "sim"});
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
  if (!root.has("devices")) root.fail_at("devices", "nothing", "a map {master, slave, force_sensor} (required)");
  const Section devices = root.child("devices");
  devices.allow_only({"master", "slave", "force_sensor"});
  cfg.devices.master = read_side(devices, true, joints, cfg.buses, src.master_axes);
  cfg.devices.slave = read_side(devices, false, joints, cfg.buses, src.slave_axes);
  if (devices.has("force_sensor")) {
    src.sensor = devices.child("force_sensor");
    cfg.devices.force_sensor = read_force_sensor(*src.sensor, joints, cfg.buses);
  }
  cfg.canopen = read_canopen(root, cfg.controller.period_s, src);
  if (cfg.devices.force_sensor) cfg.devices.force_sensor->sensor.cob_ids = cfg.canopen.cob_ids;
  cfg.reference = read_reference(root);
  cfg.safety = read_safety(root, cfg.controller.period_s);
  cfg.telemetry = read_telemetry(root);

  check_nodes(cfg, src);
  check_cob_ids(cfg, src);
  check_bus_loads(cfg, src);
  check_driver_settings(cfg, root);
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    cfg.controller.actuators.master[i] = actuator_model(cfg.devices.master[i].units);
    cfg.controller.actuators.slave[i] = actuator_model(cfg.devices.slave[i].units);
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

// ---- derived figures ---------------------------------------------------------------------------------

namespace {
std::uint32_t drives_on(const TeleopdConfig& config, const BusConfig& bus) {
  std::uint32_t drives = 0;
  for (const auto* side : {&config.devices.master, &config.devices.slave}) {
    for (const auto& a : *side) drives += a.bus == bus.name ? 1 : 0;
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
    in.frames.push_back({6, drives, kStandard, "TPDO1"});  // statusword + position actual
    in.frames.push_back({6, drives, kStandard, "TPDO2"});  // velocity actual + torque actual
    in.frames.push_back({4, drives, kStandard, "RPDO1"});  // controlword + target torque
  }
  if (config.devices.force_sensor && config.devices.force_sensor->bus == bus.name) {
    const auto& s = config.devices.force_sensor->sensor;
    const std::uint32_t bytes = s.raw_type == drivers::ForceRawType::i16 ? 2 : 4;
    const std::uint32_t per_frame = 8 / bytes;
    for (std::uint32_t first = 0; first < s.axes; first += per_frame) {
      in.frames.push_back({std::min<std::uint32_t>(per_frame, s.axes - first) * bytes, 1, kStandard, "force TPDO"});
    }
  }
  return in;
}

drivers::BusLoadReport bus_load(const TeleopdConfig& config, const BusConfig& bus) {
  return drivers::check_bus_load(bus_load_input(config, bus));
}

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
  o << "realtime: " << (cfg.realtime.enforce ? "enforced" : "not enforced (warnings only)") << ", SCHED_FIFO priority "
    << cfg.realtime.priority << ", cpu " << (cfg.realtime.cpu < 0 ? "not pinned" : std::to_string(cfg.realtime.cpu))
    << ", lock memory " << (cfg.realtime.lock_memory ? "yes" : "no") << "\n";

  const auto& co = cfg.canopen;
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
  }

  for (bool master : {true, false}) {
    const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const AxisConfig& a = axes[j];
      const drivers::cia402::UnitConverter u(a.units);
      o << side_name(master) << " axis " << j << ": bus " << a.bus << " node " << int{a.node} << ": "
        << num(u.position(1)) << " per count, velocity " << num(u.velocity(1)) << " per unit of 0x606C"
        << (a.use_drive_velocity ? " (used)" : " (differentiated instead)") << ", torque " << num(u.torque(1))
        << " per mille, limit +-" << num(a.units.torque_limit_per_mille) << " per mille = +-" << num(u.torque_limit())
        << ", offset " << num(a.position_offset) << "\n";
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
  } else {
    o << "force sensor: none (interaction force taken as zero)\n";
  }
  o << "canopen: teleopd node " << int{co.master_node} << " heartbeat " << co.master_heartbeat_ms
    << " ms (drives stop after " << co.drive_consumer_timeout_ms << " ms without it); drive heartbeat "
    << co.drive_heartbeat_ms << " ms, lost after " << co.drive_heartbeat_timeout_ms << " ms; feedback deadline "
    << co.feedback_deadline_us << " us into the period; timeouts boot " << co.boot_timeout_ms << " ms, SDO "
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
    o << "  slave joint " << j << ": coulomb " << num(m.coulomb) << ", viscous " << num(m.viscous)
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
  for (int j = 0; j < c.joints; ++j) {
    o << "transparency joint " << j << ": slave stiffness " << num(c.gains.slave_stiffness[j]) << ", damping "
      << num(c.gains.slave_damping[j]) << ", force scale " << num(c.gains.force_scale[j]) << "\n";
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
    << file(tl.status_socket) << "\n";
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
    out << file << ": valid\n" << describe(config);
    return 0;
  } catch (const ConfigError& e) {
    err << e.what() << "\n";
    return 1;
  }
}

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
  // The tank level is running state: the initial energy only matters at start.
  note(a.tank.initial_energy != b.tank.initial_energy, "passivity.tank.initial_energy");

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
  const auto& sa = running.safety;
  const auto& sb = reloaded.safety;
  note(sa != sb, "safety");
  note(running.telemetry != reloaded.telemetry, "telemetry");
  note(running.plant != reloaded.plant || running.sim_duration_s != reloaded.sim_duration_s, "sim");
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
