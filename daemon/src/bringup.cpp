// `teleopd scan` and `teleopd sdo` (bringup.hpp): their command lines, the instance lock, the
// value types, and what they print. The buses and the transfer loops are in bringup_bus.cpp.
#include "teleop/daemon/bringup.hpp"

#include <charconv>
#include <cstdio>
#include <ostream>

#include "teleop/daemon/instance_lock.hpp"
#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/canopen/sdo_types.hpp"
#include "teleop/drivers/cia402/boot_plan.hpp"
#include "teleop/drivers/cia402/failure.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {
namespace {

using drivers::canopen::DataType;
using drivers::canopen::NodeReport;
using drivers::canopen::ScannedObject;
using drivers::canopen::SdoResult;
using drivers::canopen::SdoStatus;

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08X", v);
  return buf;
}

std::string hex16(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X", v);
  return buf;
}

Error usage_error(const std::string& what) { return Error(ErrorKind::usage, what); }

// An integer in decimal or 0x-hex, optionally negative; nullopt when the text is not one.
std::optional<std::int64_t> parse_integer(const std::string& text) {
  std::string_view s = text;
  const bool negative = !s.empty() && s.front() == '-';
  if (negative) s.remove_prefix(1);
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    s.remove_prefix(2);
    base = 16;
  }
  if (s.empty()) return std::nullopt;
  std::uint64_t magnitude = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), magnitude, base);
  if (ec != std::errc() || end != s.data() + s.size() || magnitude > (std::uint64_t{1} << 62)) return std::nullopt;
  const auto value = static_cast<std::int64_t>(magnitude);
  return negative ? -value : value;
}

// A whole number in [lo, hi] for OPTION, or a usage error naming what was expected.
std::int64_t integer_option(const std::string& option, const std::string& text, std::int64_t lo, std::int64_t hi,
                            const std::string& what) {
  const auto v = parse_integer(text);
  if (!v || *v < lo || *v > hi) throw usage_error(option + ": found '" + text + "', expected " + what);
  return *v;
}

struct CommonOptions {
  std::string bus;
  std::string config_path;
  std::optional<std::int64_t> timeout_ms;
};

// Takes the options both commands have; false when `args[i]` is none of them.
bool common_option(std::span<const std::string> args, std::size_t& i, CommonOptions& o) {
  const std::string& arg = args[i];
  if (arg != "--bus" && arg != "--config" && arg != "--timeout-ms") return false;
  if (i + 1 >= args.size()) throw usage_error(arg + " needs a value");
  const std::string& v = args[++i];
  if (arg == "--bus") o.bus = v;
  if (arg == "--config") o.config_path = v;
  if (arg == "--timeout-ms") o.timeout_ms = integer_option(arg, v, 1, 60'000, "milliseconds 1..60000");
  return true;
}

// The buses a command works on, locked, then opened: the instance lock comes before any bus.
struct Session {
  std::optional<config::TeleopdConfig> config;
  std::optional<InstanceLock> lock;
  std::unique_ptr<ToolBuses> buses;
  std::int64_t sdo_timeout_ns = std::int64_t{drivers::cia402::timeout_default::sdo_ms} * 1'000'000;
  drivers::canopen::CobIds cob_ids{};
};

Session open_session(const CommonOptions& o) {
  Session s;
  std::vector<config::BusConfig> selected;
  if (!o.config_path.empty()) {
    s.config = config::load_teleopd_config(o.config_path);
    for (const auto& b : s.config->buses) {
      if (o.bus.empty() || b.name == o.bus || b.interface == o.bus) selected.push_back(b);
    }
    if (selected.empty()) {
      std::string names;
      for (const auto& b : s.config->buses) names += (names.empty() ? "" : ", ") + b.name + " (" + b.interface + ")";
      throw usage_error("--bus " + o.bus + ": " + o.config_path + " has no such bus; its buses: " + names);
    }
    s.sdo_timeout_ns = std::int64_t{s.config->canopen.sdo_timeout_ms} * 1'000'000;
    s.cob_ids = s.config->canopen.cob_ids;
  } else {
    if (o.bus.empty()) throw usage_error("--bus IFACE or --config FILE is required");
    if (o.bus == "sim" || !config::valid_interface(o.bus)) {
      throw usage_error("--bus: found '" + o.bus + "', expected a SocketCAN interface (can0, vcan0); the in-process "
                        "emulator of a configuration is --config FILE");
    }
    config::BusConfig b;
    b.name = o.bus;
    b.interface = o.bus;
    selected.push_back(b);
  }
  if (o.timeout_ms) s.sdo_timeout_ns = *o.timeout_ms * 1'000'000;
  s.lock.emplace(lock_instance(selected, o.config_path));
  s.buses = s.config ? ToolBuses::open_config(*s.config, o.bus) : ToolBuses::open_interface(o.bus);
  return s;
}

// ---- scan ---------------------------------------------------------------------------------------

std::string read_failure(const ScannedObject& object, std::int64_t timeout_ns) {
  return drivers::canopen::describe(object.result, timeout_ns);
}

// Whether an axis fits the node: the boot's own device check (boot plan, check_boot_result,
// failure_text) applied to what the scan read, so that scan and start-up judge alike.
std::string axis_fit(const drivers::cia402::DriveConfig& drive, const NodeReport& r) {
  using drivers::cia402::BootKind;
  const drivers::cia402::BootPlan plan = drivers::cia402::make_boot_plan(drive);
  drivers::cia402::DeviceIdentity identity;
  for (std::size_t i = 0; i < plan.transfers.size(); ++i) {
    const auto& t = plan.transfers[i];
    const ScannedObject* read = nullptr;
    if (t.kind == BootKind::device_type) read = &r.device_type;
    if (t.kind == BootKind::supported_modes) read = &r.supported_modes;
    if (t.kind == BootKind::identity) read = &r.identity[t.subindex - 1U];
    if (read == nullptr) continue;
    SdoResult result = read->result;
    if (result.status == SdoStatus::idle) {  // not read (0x1018:2-4 after a missing sub 1)
      result.status = SdoStatus::aborted;
      result.abort_code = drivers::canopen::sdo_abort::no_object;
    }
    const drivers::cia402::BootResult check = drivers::cia402::check_boot_result(drive, t, result, identity);
    if (check.failure != drivers::cia402::FailureReason::none) {
      drivers::cia402::Failure f;
      f.step = drivers::cia402::DriveStep::configure;
      f.reason = check.failure;
      f.sdo = result;
      f.identity_field = check.identity_field;
      const auto field = static_cast<std::size_t>(check.identity_field);
      f.identity_expected = drive.identity.fields[field].value_or(0);
      f.identity_found = identity.fields[field];
      return "does NOT fit: " + drivers::cia402::failure_text(drive, f);
    }
    i += check.skip;
  }
  std::string checked;
  for (std::size_t f = 0; f < drive.identity.fields.size(); ++f) {
    if (drive.identity.fields[f]) {
      checked += std::string(checked.empty() ? "" : ", ") +
                 std::string(drivers::cia402::identity_field_name(static_cast<drivers::cia402::IdentityField>(f)));
    }
  }
  const int bit = drivers::cia402::supported_mode_bit(drive.mode_of_operation);
  return "fits (CiA 402, " + drivers::cia402::supported_modes_text(1U << static_cast<unsigned>(bit)) +
         (r.supported_modes.ok() ? " supported" : " not checked: no 0x6502") + ", " +
         (checked.empty() ? "no identity configured" : "identity as configured: " + checked) + ")";
}

// Which configured device has this node id on this bus, and whether it fits.
std::string config_line(const config::TeleopdConfig& config, const config::BusConfig& bus, const NodeReport& r) {
  std::string text;
  for (int side = 0; side < 2; ++side) {
    const auto& axes = side == 0 ? config.devices.master : config.devices.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) {
      if (axes[j].bus != bus.name || axes[j].node != r.node) continue;
      const auto drive = config.drive_config(side == 0, static_cast<int>(j));
      text += (text.empty() ? "" : "; ") + drive.name + ": " + axis_fit(drive, r);
    }
  }
  if (const auto& fs = config.devices.force_sensor; fs && fs->bus == bus.name && fs->sensor.node == r.node) {
    text += std::string(text.empty() ? "" : "; ") + "force sensor (not a drive: no device check)";
  }
  if (text.empty()) text = "no device of " + config.source + " on " + bus.name + " has node " + std::to_string(r.node);
  return text;
}

std::string nmt_state_text(drivers::canopen::NmtState state) {
  switch (state) {
    case drivers::canopen::NmtState::boot_up: return "boot-up";
    case drivers::canopen::NmtState::stopped: return "stopped";
    case drivers::canopen::NmtState::operational: return "operational";
    case drivers::canopen::NmtState::pre_operational: return "pre-operational";
  }
  return "unknown";
}

void print_node(std::ostream& out, const NodeReport& r, std::int64_t timeout_ns, const config::TeleopdConfig* config,
                const config::BusConfig& bus) {
  out << "node " << int{r.node} << ": ";
  if (!r.answered_sdo) {
    out << "no SDO answer (a node in NMT stopped serves no SDO)\n";
  } else if (!r.device_type.ok()) {
    out << "not a CiA 402 drive: no device type (" << read_failure(r.device_type, timeout_ns) << ")\n";
  } else {
    const std::uint32_t type = r.device_type.result.value;
    const std::uint32_t profile = type & drivers::canopen::device_profile_mask;
    out << (profile == drivers::canopen::cia402_profile ? "CiA 402 drive" : "not a CiA 402 drive") << ", device type "
        << hex32(type) << " (profile " << profile << ")\n";
  }
  out << "  nmt: ";
  if (r.nmt_state) {
    out << nmt_state_text(*r.nmt_state) << (r.boot_up_heard ? " (boot-up heard)" : " (heartbeat)");
  } else {
    out << "unknown (no heartbeat heard)";
  }
  const ScannedObject& hb = r.heartbeat_time;
  if (hb.ok()) {
    const unsigned ms = hb.result.value & 0xFFFFU;
    out << ", heartbeat " << (ms == 0 ? std::string("off (0x1017 = 0)") : "every " + std::to_string(ms) + " ms (0x1017)");
  } else if (r.answered_sdo) {
    out << ", heartbeat time unknown (" << read_failure(hb, timeout_ns) << ")";
  }
  out << "\n";
  if (!r.answered_sdo) return;
  out << "  identity: ";
  if (!r.identity[0].ok()) {
    out << "none (" << read_failure(r.identity[0], timeout_ns) << ")";
  } else {
    for (std::size_t f = 0; f < r.identity.size(); ++f) {
      if (f > 0) out << ", ";
      out << drivers::cia402::identity_field_name(static_cast<drivers::cia402::IdentityField>(f)) << " ";
      out << (r.identity[f].ok() ? hex32(r.identity[f].result.value) : "none");
    }
  }
  out << "\n  name: "
      << (r.name.ok() ? format_sdo_value(*find_sdo_value_type("str"),
                                         std::span(reinterpret_cast<const std::uint8_t*>(r.name.text.data()),
                                                   r.name.text.size()))
                      : "none (" + read_failure(r.name, timeout_ns) + ")")
      << "\n  modes: ";
  if (r.supported_modes.ok()) {
    out << drivers::cia402::supported_modes_text(r.supported_modes.result.value) << " ("
        << hex32(r.supported_modes.result.value) << ")";
  } else {
    out << "none (" << read_failure(r.supported_modes, timeout_ns) << ")";
  }
  out << "\n";
  if (config != nullptr) out << "  config: " << config_line(*config, bus, r) << "\n";
}

}  // namespace

// ---- value types ----------------------------------------------------------------------------------

std::optional<SdoValueType> find_sdo_value_type(const std::string& name) {
  if (name == "str") return SdoValueType{"str", DataType::visible_string};
  if (name == "hex") return SdoValueType{"hex", DataType::octet_string};
  const auto* t = drivers::canopen::find_sdo_integer_type(name);
  if (t == nullptr) return std::nullopt;
  return SdoValueType{std::string(t->brief), t->type};
}

std::string sdo_value_type_names() {
  std::string names;
  for (const auto& t : drivers::canopen::sdo_integer_types()) names += std::string(t.brief) + ", ";
  return names + "str (text), hex (bytes)";
}

SdoValueType default_read_type(std::size_t length) {
  if (length == 1) return *find_sdo_value_type("u8");
  if (length == 2) return *find_sdo_value_type("u16");
  if (length == 4) return *find_sdo_value_type("u32");
  return *find_sdo_value_type("hex");
}

std::vector<std::uint8_t> encode_sdo_value(const SdoValueType& type, const std::string& text) {
  std::vector<std::uint8_t> bytes;
  if (type.integer()) {
    const std::int64_t lo = *drivers::canopen::data_type_min(type.type);
    const std::int64_t hi = *drivers::canopen::data_type_max(type.type);
    const std::int64_t v = integer_option("VALUE", text, lo, hi,
                                          "an integer of type " + type.name + " (" + std::to_string(lo) + ".." +
                                              std::to_string(hi) + "; decimal or 0x...)");
    const auto raw = static_cast<std::uint64_t>(v);
    for (std::size_t i = 0; i < drivers::canopen::data_type_size(type.type); ++i) {
      bytes.push_back(static_cast<std::uint8_t>(raw >> (8U * i)));
    }
  } else if (type.name == "str") {
    bytes.assign(text.begin(), text.end());
  } else {
    std::string_view s = text;
    if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) s.remove_prefix(2);
    const auto bad = [&] {
      return usage_error("VALUE: found '" + text + "', expected bytes in hex, two digits each, in wire order (FB000000)");
    };
    if (s.empty() || s.size() % 2 != 0) throw bad();
    for (std::size_t i = 0; i < s.size(); i += 2) {
      std::uint8_t b = 0;
      const auto [end, ec] = std::from_chars(s.data() + i, s.data() + i + 2, b, 16);
      if (ec != std::errc() || end != s.data() + i + 2) throw bad();
      bytes.push_back(b);
    }
  }
  const std::size_t max = drivers::canopen::SdoClient::kMaxData;
  if (bytes.empty() || bytes.size() > max) {
    throw usage_error("VALUE: " + std::to_string(bytes.size()) + " bytes, expected 1.." + std::to_string(max));
  }
  return bytes;
}

std::string format_sdo_value(const SdoValueType& type, std::span<const std::uint8_t> data) {
  if (type.integer()) {
    const std::size_t size = drivers::canopen::data_type_size(type.type);
    if (data.size() != size) {
      throw Error(ErrorKind::protocol, "the node sent " + std::to_string(data.size()) + " bytes, type " + type.name +
                                           " has " + std::to_string(size) + " (try --type hex)");
    }
    std::uint64_t raw = 0;
    for (std::size_t i = 0; i < size; ++i) raw |= std::uint64_t{data[i]} << (8U * i);
    if (drivers::canopen::data_type_is_signed(type.type)) {
      const std::uint64_t sign = std::uint64_t{1} << (8U * size - 1U);
      return std::to_string(static_cast<std::int64_t>((raw ^ sign) - sign));
    }
    return std::to_string(raw);
  }
  std::string text;
  char buf[8];
  if (type.name == "str") {
    text = "\"";
    for (const std::uint8_t c : data) {
      if (c == 0) break;  // VISIBLE_STRING may be NUL-padded
      if (c == '"' || c == '\\') {
        text += '\\';
        text += static_cast<char>(c);
      } else if (c < 0x20 || c >= 0x7F) {
        std::snprintf(buf, sizeof buf, "\\x%02X", unsigned{c});
        text += buf;
      } else {
        text += static_cast<char>(c);
      }
    }
    return text + "\"";
  }
  for (const std::uint8_t c : data) {
    std::snprintf(buf, sizeof buf, "%02X", unsigned{c});
    text += buf;
  }
  return text;
}

// ---- commands -------------------------------------------------------------------------------------

int scan_command(std::span<const std::string> args, std::ostream& out, std::ostream& err) {
  CommonOptions o;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (common_option(args, i, o)) continue;
    throw usage_error("scan: unknown option '" + args[i] + "'");
  }
  Session s = open_session(o);
  int failures = 0;
  for (std::size_t b = 0; b < s.buses->size(); ++b) {
    ToolBus& bus = s.buses->bus(b);
    drivers::canopen::NodeScanOptions options;
    options.cob_ids = s.cob_ids;
    options.sdo_timeout_ns = s.sdo_timeout_ns;
    const std::int64_t start = bus.now_ns();
    std::vector<NodeReport> reports;
    try {
      reports = scan_bus(bus, options);
    } catch (const Error& e) {
      err << "teleopd scan: " << e.what() << "\n";
      ++failures;
      continue;
    }
    char took[32];
    std::snprintf(took, sizeof took, "%.2f s", static_cast<double>(bus.now_ns() - start) * 1e-9);
    out << bus.describe() << ": node ids 1-127 probed (SDO upload of 0x1000, timeout "
        << s.sdo_timeout_ns / 1'000'000 << " ms) in " << took << ", " << reports.size()
        << (reports.size() == 1 ? " node" : " nodes") << " answered\n";
    for (const NodeReport& r : reports) {
      print_node(out, r, s.sdo_timeout_ns, s.config ? &*s.config : nullptr, s.buses->bus_config(b));
    }
  }
  return failures == 0 ? 0 : 1;
}

int sdo_command(std::span<const std::string> args, std::ostream& out, std::ostream& err) {
  if (args.empty() || (args[0] != "read" && args[0] != "write")) {
    throw usage_error("sdo: read or write first (teleopd sdo read|write --node N --index 0xXXXX ...)");
  }
  const bool write = args[0] == "write";
  CommonOptions o;
  std::optional<std::int64_t> node;
  std::optional<std::int64_t> index;
  std::int64_t sub = 0;
  std::optional<SdoValueType> type;
  std::optional<std::string> value;
  for (std::size_t i = 1; i < args.size(); ++i) {
    if (common_option(args, i, o)) continue;
    const std::string& arg = args[i];
    if (arg == "--node" || arg == "--index" || arg == "--sub" || arg == "--type") {
      if (i + 1 >= args.size()) throw usage_error(arg + " needs a value");
      const std::string& v = args[++i];
      if (arg == "--node") node = integer_option(arg, v, 1, 127, "a node id 1..127");
      if (arg == "--index") index = integer_option(arg, v, 0, 0xFFFF, "an object index 0x0000..0xFFFF");
      if (arg == "--sub") sub = integer_option(arg, v, 0, 0xFF, "a sub-index 0..255");
      if (arg == "--type") {
        type = find_sdo_value_type(v);
        if (!type) throw usage_error("--type: found '" + v + "', expected one of " + sdo_value_type_names());
      }
    } else if (write && !value && (arg.empty() || arg[0] != '-' || parse_integer(arg))) {
      value = arg;
    } else {
      throw usage_error("sdo: unknown option '" + arg + "'");
    }
  }
  if (!node) throw usage_error("sdo: --node N is required");
  if (!index) throw usage_error("sdo: --index 0xXXXX is required");
  if (write && !type) throw usage_error("sdo write: --type T is required (" + sdo_value_type_names() + ")");
  if (write && !value) throw usage_error("sdo write: VALUE is required");
  std::vector<std::uint8_t> bytes;
  if (write) bytes = encode_sdo_value(*type, *value);  // a bad value never reaches the bus
  Session s = open_session(o);
  if (s.buses->size() != 1) {
    throw usage_error("sdo: " + o.config_path + " has " + std::to_string(s.buses->size()) +
                      " buses: choose one with --bus NAME");
  }
  ToolBus& bus = s.buses->bus(0);
  drivers::canopen::SdoClient client(static_cast<drivers::canopen::NodeId>(*node), s.cob_ids, s.sdo_timeout_ns);
  const auto idx = static_cast<std::uint16_t>(*index);
  const auto sb = static_cast<std::uint8_t>(sub);
  const SdoOutcome outcome = write ? sdo_download(bus, client, idx, sb, bytes) : sdo_upload(bus, client, idx, sb);
  const SdoResult& r = outcome.result;
  out << (write ? "write" : "read") << " node=" << *node << " index=" << hex16(idx) << " sub=" << sub;
  if (r.ok()) {
    const SdoValueType shown = type ? *type : default_read_type(outcome.data.size());
    std::string text;
    try {
      text = format_sdo_value(shown, outcome.data);
    } catch (const Error& e) {
      out << " result=mismatch\n";
      err << "teleopd sdo: " << hex16(idx) << ":" << sub << ": " << e.what() << "\n";
      return 1;
    }
    out << " result=ok type=" << shown.name << " value=" << text;
    if (shown.integer()) {
      std::uint32_t raw = 0;
      for (std::size_t i = 0; i < outcome.data.size() && i < 4; ++i) raw |= std::uint32_t{outcome.data[i]} << (8U * i);
      out << " hex=" << hex32(raw);
    }
    out << " bytes=" << outcome.data.size() << " transfer=" << (r.segmented ? "segmented" : "expedited") << "\n";
    return 0;
  }
  if (r.status == SdoStatus::aborted) {
    out << " result=abort abort=" << hex32(r.abort_code) << " reason=\"" << r.abort_text() << "\"\n";
  } else {
    out << " result=timeout timeout_ms=" << s.sdo_timeout_ns / 1'000'000 << " reason=\"no response from node "
        << *node << " on " << bus.describe() << "\"\n";
  }
  return 1;
}

}  // namespace teleop::daemon
