// An axis's boot-time setup of a real drive: the identity it must have (0x1018), the vendor
// objects teleopd writes at boot (`sdo:`), and the EDS that --check-config checks both and the PDO
// mapping against (`eds:`). The drive client does the boot itself (drivers/cia402/drive.hpp).
#include "drive_setup.hpp"

#include <filesystem>
#include <string>

#include "config_text.hpp"
#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/canopen/eds.hpp"
#include "teleop/drivers/canopen/sdo_types.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/drivers/cia402/statusword.hpp"

namespace teleop::config {
namespace {

using drivers::canopen::DataType;
using drivers::cia402::IdentityField;

std::string object_text(std::uint16_t index, std::uint8_t sub) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%04X:%02X", unsigned{index}, unsigned{sub});
  return text;
}

std::string hex32(std::uint32_t v) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%08X", v);
  return text;
}

}  // namespace

drivers::cia402::ExpectedIdentity read_identity(const Section& s, const std::string& key) {
  drivers::cia402::ExpectedIdentity identity;
  const Section id = s.child(key);
  id.allow_only({"vendor", "product", "revision", "serial"});
  for (std::size_t f = 0; f < drivers::cia402::kIdentityFields; ++f) {
    const std::string field(drivers::cia402::identity_field_name(static_cast<IdentityField>(f)));
    if (id.has(field)) identity.fields[f] = static_cast<std::uint32_t>(id.integer_in(field, 0, 0xFFFF'FFFFL));
  }
  if (!identity.any()) s.require(key, false, "at least one of vendor, product, revision, serial");
  return identity;
}

void read_drive_setup(const Section& s, AxisConfig& a) {
  if (s.has("identity")) a.identity = read_identity(s, "identity");
  if (s.has("sdo")) {
    for (const Section& e : s.sequence("sdo")) {
      e.allow_only({"index", "sub", "type", "value"});
      SdoEntry entry;
      entry.where = e.location();
      entry.index = static_cast<std::uint16_t>(e.integer_in("index", drivers::canopen::object::communication_area_first, 0xFFFF));
      entry.subindex = static_cast<std::uint8_t>(e.integer_in_or("sub", 0, 0xFF, 0));
      const std::string type = e.text("type");
      const drivers::canopen::SdoTypeName* found = drivers::canopen::find_sdo_integer_type(type);
      e.require("type", found != nullptr, "an integer type of at most 4 bytes: " + drivers::canopen::sdo_integer_type_names());
      entry.type = found->type;
      const std::int64_t lo = *drivers::canopen::data_type_min(entry.type);
      const std::int64_t hi = *drivers::canopen::data_type_max(entry.type);
      entry.value = e.integer_in("value", static_cast<long>(lo), static_cast<long>(hi));
      // The drive client's own objects are not for `sdo:` (it would overwrite them, or they it).
      const bool own = entry.index == drivers::cia402::object::modes_of_operation ||
                       entry.index == drivers::cia402::object::controlword ||
                       entry.index == drivers::cia402::object::consumer_heartbeat_time ||
                       entry.index == drivers::cia402::object::producer_heartbeat_time ||
                       (entry.index >= drivers::canopen::object::pdo_parameters_first &&
                        entry.index <= drivers::canopen::object::pdo_parameters_last);
      e.require("index", !own,
                "an object teleopd does not set itself (not 0x6040, 0x6060, 0x1016, 0x1017 or the PDO "
                "parameters 0x1400-0x1BFF, which come from the canopen section)");
      a.sdo.push_back(std::move(entry));
    }
    s.require("sdo", a.sdo.size() <= 24, "at most 24 entries");
  }
  if (s.has("eds")) {
    std::filesystem::path path(s.text("eds"));
    s.require("eds", !path.empty(), "the path of the drive's EDS file");
    // Relative to the configuration file, like any path a file names.
    if (path.is_relative()) path = std::filesystem::path(s.file()).parent_path() / path;
    a.eds = path.lexically_normal().string();
    a.eds_where = s.location("eds");
  }
}

std::vector<drivers::cia402::SdoWrite> sdo_writes(const AxisConfig& a) {
  std::vector<drivers::cia402::SdoWrite> writes;
  for (const SdoEntry& e : a.sdo) {
    drivers::cia402::SdoWrite w;
    w.index = e.index;
    w.subindex = e.subindex;
    w.value = static_cast<std::uint32_t>(e.value);  // two's complement for the signed types
    w.size = drivers::canopen::data_type_size(e.type);
    // "lab.yaml:31:9 (devices.master.axes[0].sdo[1])": the drive client names it in its errors.
    const auto colon = e.where.rfind(": ");
    w.origin = colon == std::string::npos ? e.where
                                          : e.where.substr(0, colon) + " (" + e.where.substr(colon + 2) + ")";
    writes.push_back(std::move(w));
  }
  return writes;
}

// ---- --check-config: the EDS ---------------------------------------------------------------------

namespace {

using drivers::canopen::EdsEntry;
using drivers::canopen::EdsFile;
namespace co_object = drivers::canopen::object;

// One object teleopd uses on a drive and how.
struct Use {
  std::uint16_t index;
  std::uint8_t subindex;
  std::string what;  // "TPDO1 statusword", "the mode of operation"
  bool read = false, write = false, map = false;
  std::uint8_t bits = 0;  // expected size in bits, 0 = any
};

std::vector<Use> uses(const TeleopdConfig& cfg, const AxisConfig& a) {
  std::vector<Use> u;
  const auto mapped = [&](const drivers::canopen::PdoMapping& m, const std::string& pdo, bool rx) {
    for (std::uint8_t i = 0; i < m.count; ++i) {
      const auto& e = m.entries[i];
      u.push_back({e.index, e.subindex, pdo + " entry " + std::to_string(i + 1), !rx, rx, true, e.bits});
    }
  };
  const auto& ids = cfg.canopen.cob_ids;
  mapped(drivers::cia402::default_tpdo1(a.node, ids), "TPDO1", false);
  mapped(drivers::cia402::default_tpdo2(a.node, ids), "TPDO2", false);
  // A drive that carries a station input sends 0x60FD in TPDO3.
  bool inputs = false;
  for (const bool master : {true, false}) {
    const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) inputs |= &axes[j] == &a && cfg.station_inputs.on(master, static_cast<int>(j));
  }
  if (inputs) mapped(drivers::cia402::default_tpdo3(a.node, ids), "TPDO3", false);
  mapped(drivers::cia402::default_rpdo1(a.node, ids), "RPDO1", true);
  u.push_back({drivers::canopen::object::device_type, 0, "the device type (checked at boot)", true, false, false, 32});
  u.push_back({drivers::cia402::object::modes_of_operation, 0, "the mode of operation", false, true, false, 8});
  u.push_back({drivers::cia402::object::producer_heartbeat_time, 0, "the heartbeat producer time", false, true, false, 16});
  u.push_back({drivers::cia402::object::consumer_heartbeat_time, 1, "the heartbeat consumer time", false, true, false, 32});
  if (cfg.safety.drive_deadline_ms != 0) u.push_back({co_object::rpdo_communication_of(1), drivers::canopen::sub::pdo_event_timer, "RPDO1's deadline (event timer)", false, true, false, 16});
  if (cfg.canopen.write_pdo_mapping) {
    const auto pdo_objects = [&](std::uint16_t comm, std::uint16_t map, const std::string& pdo, std::uint8_t count) {
      u.push_back({comm, drivers::canopen::sub::pdo_cob_id, pdo + " COB-ID", false, true, false, 32});
      u.push_back({comm, drivers::canopen::sub::pdo_transmission_type, pdo + " transmission type", false, true, false, 8});
      u.push_back({map, 0, pdo + " mapping count", false, true, false, 8});
      for (std::uint8_t i = 1; i <= count; ++i) u.push_back({map, i, pdo + " mapping entry", false, true, false, 32});
    };
    pdo_objects(co_object::tpdo_communication_of(1), co_object::tpdo_mapping_of(1), "TPDO1", drivers::cia402::default_tpdo1(a.node, ids).count);
    pdo_objects(co_object::tpdo_communication_of(2), co_object::tpdo_mapping_of(2), "TPDO2", drivers::cia402::default_tpdo2(a.node, ids).count);
    if (inputs) pdo_objects(co_object::tpdo_communication_of(3), co_object::tpdo_mapping_of(3), "TPDO3", drivers::cia402::default_tpdo3(a.node, ids).count);
    pdo_objects(co_object::rpdo_communication_of(1), co_object::rpdo_mapping_of(1), "RPDO1", drivers::cia402::default_rpdo1(a.node, ids).count);
  }
  return u;
}

// "drive.eds:88: [6077]": where in the EDS a key of the entry is (its section when absent).
std::string in_eds(const EdsFile& eds, const EdsEntry& e, int line) {
  char name[24];
  if (e.subindex == 0 && e.object_type == drivers::canopen::ObjectType::var) {
    std::snprintf(name, sizeof name, "[%04X]", unsigned{e.index});
  } else {
    std::snprintf(name, sizeof name, "[%04Xsub%X]", unsigned{e.index}, unsigned{e.subindex});
  }
  return eds.where(line ? line : e.lines.section) + ": " + name;
}

void check_axis(const TeleopdConfig& cfg, const AxisConfig& a, const std::string& axis_name,
                std::vector<std::string>& problems, std::string& summary) {
  EdsFile eds;
  try {
    eds = drivers::canopen::load_eds(a.eds);
  } catch (const Error& e) {
    problems.push_back(a.eds_where + ": found an EDS that cannot be used (" + e.what() + "), expected the drive's EDS");
    return;
  }
  std::size_t before = problems.size();
  for (const Use& u : uses(cfg, a)) {
    const EdsEntry* e = eds.find(u.index, u.subindex);
    const std::string head = a.eds_where + ": " + axis_name + " uses " + object_text(u.index, u.subindex) + " (" + u.what + "): ";
    if (!e) {
      problems.push_back(head + "found no such object in " + eds.source + ", expected it to exist");
      continue;
    }
    if (u.read && !drivers::canopen::access_readable(e->access)) {
      problems.push_back(head + "found AccessType=" + std::string(access_type_name(e->access)) + " at " +
                         in_eds(eds, *e, e->lines.access_type) + ", expected a readable object");
    }
    if (u.write && !drivers::canopen::access_writable(e->access)) {
      problems.push_back(head + "found AccessType=" + std::string(access_type_name(e->access)) + " at " +
                         in_eds(eds, *e, e->lines.access_type) + ", expected a writable object");
    }
    if (u.bits != 0 && drivers::canopen::data_type_size(e->data_type) * 8U != u.bits) {
      problems.push_back(head + "found DataType " + std::string(data_type_name(e->data_type)) + " at " +
                         in_eds(eds, *e, e->lines.data_type) + ", expected " + std::to_string(u.bits) + " bits");
    }
    if (u.map && !e->pdo_mapping) {
      problems.push_back(head + "found PDOMapping=0 at " + in_eds(eds, *e, e->lines.pdo_mapping) +
                         ", expected a PDO-mappable object");
    }
  }
  for (const SdoEntry& s : a.sdo) {
    const EdsEntry* e = eds.find(s.index, s.subindex);
    const std::string head = s.where + ": found " + object_text(s.index, s.subindex) + " " +
                             std::string(data_type_name(s.type)) + " = " + std::to_string(s.value);
    if (!e) {
      problems.push_back(head + ", expected an object of " + eds.source + " (it has no " +
                         object_text(s.index, s.subindex) + ")");
      continue;
    }
    if (!drivers::canopen::access_writable(e->access) || !drivers::canopen::access_readable(e->access)) {
      problems.push_back(head + ", expected a read-write object (each entry is written, then read back); " +
                         in_eds(eds, *e, e->lines.access_type) + " has AccessType=" +
                         std::string(access_type_name(e->access)));
    }
    if (e->data_type != s.type) {
      problems.push_back(head + ", expected type " + std::string(data_type_name(e->data_type)) + " (" +
                         in_eds(eds, *e, e->lines.data_type) + ")");
    }
    const std::int64_t lo = e->low_limit.value_or(drivers::canopen::data_type_min(e->data_type).value_or(s.value));
    const std::int64_t hi = e->high_limit.value_or(drivers::canopen::data_type_max(e->data_type).value_or(s.value));
    if (s.value < lo || s.value > hi) {
      const int line = s.value < lo ? e->lines.low_limit : e->lines.high_limit;
      problems.push_back(head + ", expected a value in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (" +
                         in_eds(eds, *e, line) + ")");
    }
  }
  // The identity a lab expects, where the EDS states it ([DeviceInfo] has no serial).
  const auto& info = eds.device_info;
  const std::optional<std::uint32_t> stated[] = {info.vendor_number, info.product_number, info.revision_number};
  for (std::size_t f = 0; f < 3; ++f) {
    const auto& want = a.identity.fields[f];
    if (want && stated[f] && *want != *stated[f]) {
      const std::string field(drivers::cia402::identity_field_name(static_cast<IdentityField>(f)));
      problems.push_back(a.eds_where + ": " + axis_name + " identity." + field + " is " + hex32(*want) + " but " +
                         eds.where(info.line) + ": [DeviceInfo] states " + hex32(*stated[f]) +
                         ", expected the same (the EDS of another drive?)");
    }
  }
  if (problems.size() == before) {
    summary += axis_name + ": " + a.eds + ": PDO mapping and " + std::to_string(a.sdo.size()) +
               " sdo entries match the EDS\n";
  }
}

}  // namespace

std::string check_eds_files(const TeleopdConfig& cfg) {
  std::vector<std::string> problems;
  std::string summary;
  for (bool master : {true, false}) {
    const auto& axes = master ? cfg.devices.master : cfg.devices.slave;
    for (std::size_t i = 0; i < axes.size(); ++i) {
      if (axes[i].eds.empty()) continue;
      check_axis(cfg, axes[i], side_name(master) + " axis " + std::to_string(i), problems, summary);
    }
  }
  if (!problems.empty()) throw ConfigError(joined(problems, "\n"));
  return summary;
}

}  // namespace teleop::config
