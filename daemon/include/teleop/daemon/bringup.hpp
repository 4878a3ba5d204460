#pragma once
// The drives' bring-up tools, `teleopd scan` and `teleopd sdo` (teleopd(8), "SCAN AND SDO"):
// what answers on a bus, and one SDO transfer to one node, on a SocketCAN interface or on the
// in-process emulator of a configuration whose buses are `sim`. Each takes the instance lock of
// its bus first (instance_lock.hpp), so it is refused while a run drives that bus.
// Built into teleopd (it needs the emulator: teleop::emulator_config), not into teleop::daemon.
// Not real-time.
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/node_scan.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"

namespace teleop::daemon {

// One bus as the tools see it: send, wait for a frame until a deadline, and the bus's clock
// (CLOCK_MONOTONIC on SocketCAN; virtual time on the in-process emulator, which runs while the
// tool waits).
class ToolBus {
 public:
  virtual ~ToolBus() = default;
  [[nodiscard]] virtual drivers::SendStatus send(const drivers::CanFrame& frame) = 0;
  [[nodiscard]] virtual drivers::ReceiveStatus receive(drivers::ReceivedFrame& out, std::int64_t deadline_ns) = 0;
  [[nodiscard]] virtual std::int64_t now_ns() = 0;
  [[nodiscard]] virtual std::string describe() const = 0;  // "vcan0 (SocketCAN)", ...
};

// The buses the tools work on: each configured bus (or one interface given alone), opened.
class ToolBuses {
 public:
  // A SocketCAN interface alone (no configuration).
  static std::unique_ptr<ToolBuses> open_interface(const std::string& interface);
  // The buses of `config`: SocketCAN for real interfaces, the configuration's emulated devices
  // in-process (over MemoryBuses, in virtual time) for `sim` ones. `only`: a bus name or
  // interface of the config; empty = all.
  static std::unique_ptr<ToolBuses> open_config(const config::TeleopdConfig& config, const std::string& only);
  virtual ~ToolBuses() = default;
  [[nodiscard]] std::size_t size() const noexcept { return buses_.size(); }
  [[nodiscard]] ToolBus& bus(std::size_t i) { return *buses_[i]; }
  [[nodiscard]] const config::BusConfig& bus_config(std::size_t i) const { return configs_[i]; }

 protected:
  std::vector<std::unique_ptr<ToolBus>> buses_;
  std::vector<config::BusConfig> configs_;  // the bus of each (an interface alone: its own)
};

// Runs a scan to its end on `bus`.
[[nodiscard]] std::vector<drivers::canopen::NodeReport> scan_bus(ToolBus& bus,
                                                                 const drivers::canopen::NodeScanOptions& options);

// One SDO transfer run to its end: the result, and the bytes read or written.
struct SdoOutcome {
  drivers::canopen::SdoResult result;
  std::vector<std::uint8_t> data;
};
[[nodiscard]] SdoOutcome sdo_upload(ToolBus& bus, drivers::canopen::SdoClient& client, std::uint16_t index,
                                    std::uint8_t subindex);
[[nodiscard]] SdoOutcome sdo_download(ToolBus& bus, drivers::canopen::SdoClient& client, std::uint16_t index,
                                      std::uint8_t subindex, std::span<const std::uint8_t> data);

// The value types of `teleopd sdo --type`: the integer types of the `sdo:` table
// (canopen/sdo_types.hpp), and str (VISIBLE_STRING) and hex (bytes in wire order).
struct SdoValueType {
  std::string name;  // "u16", "str", "hex"
  drivers::canopen::DataType type = drivers::canopen::DataType::octet_string;  // integers: theirs
  [[nodiscard]] bool integer() const noexcept { return drivers::canopen::data_type_is_integer(type); }
};
// nullopt: not a type name.
[[nodiscard]] std::optional<SdoValueType> find_sdo_value_type(const std::string& name);
[[nodiscard]] std::string sdo_value_type_names();  // for messages
// VALUE of the type as bytes; throws Error(usage) saying what was expected.
[[nodiscard]] std::vector<std::uint8_t> encode_sdo_value(const SdoValueType& type, const std::string& text);
// Bytes read as the type: "251" (integers; decimal, sign-extended), "\"text\"" (str, quoted with
// C escapes), "FB000000" (hex). Throws Error(protocol) when the length does not fit the type.
[[nodiscard]] std::string format_sdo_value(const SdoValueType& type, std::span<const std::uint8_t> data);
// The type a read without --type is shown as: u8/u16/u32 by the length the node sent (1, 2, 4),
// hex otherwise.
[[nodiscard]] SdoValueType default_read_type(std::size_t length);

// `teleopd scan ...` and `teleopd sdo ...` (argv after the command word); output on `out`,
// errors on `err`. Exit status: 0 done, 1 failed (abort, timeout, refused, no bus), 2 usage.
int scan_command(std::span<const std::string> args, std::ostream& out, std::ostream& err);
int sdo_command(std::span<const std::string> args, std::ostream& out, std::ostream& err);

}  // namespace teleop::daemon
