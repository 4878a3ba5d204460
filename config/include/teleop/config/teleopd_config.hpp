#pragma once
// The whole teleopd configuration file, parsed once into typed, validated structs. The daemon,
// teleopctl's `set`, and the emulator (teleop-vcan-sim) all read it through load_teleopd_config().
//
// File outline (every section but `buses` and `devices` is optional; defaults are the paper's):
//   rate_hz, joints, velocity, transparency, passivity        (control_config.hpp)
//   realtime:  {enforce, priority, cpu, lock_memory, cpu_dma_latency_us}
//   buses:     [{name, interface, bitrate, max_load, restart_ms}]   interface "sim" = in-process
//   devices:   {master: {axes: [...]}, slave: {axes: [...]}, force_sensor: {...}}
//              an axis may add identity: {vendor, product, revision, serial}, sdo: [{index, sub,
//              type, value}] and eds: FILE (drive_setup.cpp)
//   canopen:   heartbeats, timeouts, feedback deadline, COB-ID bases (cob_ids: {nmt, sync, emcy,
//              tpdo1..tpdo4, rpdo1..rpdo4, sdo_request, sdo_response, heartbeat}; decimal or 0x..)
//   reference: {mode: relative|absolute}
//   safety:    {max_missed_cycles, position/velocity/torque limits, drive_deadline_ms, max_acceleration}
//   telemetry: {csv, candump, stats_period_s, status_socket, flight_recorder_cycles}
//   sim:       plant, user, environment, encoder, for the emulator; drives: [{node, bus, identity,
//              quirks}] the emulated drives' 0x1018 and real-drive quirks (sim_drives.cpp)
//   calibration: teleopd calibrate's settings (calibration_config.hpp)
//   role, network: local, or one side of a master–slave pair over DDS (network_config.hpp)
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "teleop/config/calibration_config.hpp"
#include "teleop/config/can_schedule.hpp"
#include "teleop/config/control_config.hpp"
#include "teleop/config/network_config.hpp"
#include "teleop/control/force_tare.hpp"
#include "teleop/drivers/bus_load.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/drive_config.hpp"
#include "teleop/drivers/canopen/eds.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/cia402/units.hpp"
#include "teleop/drivers/force_sensor.hpp"
#include "teleop/config/drive_quirks.hpp"

namespace teleop::config {

struct RealtimeConfig {
  bool enforce = false;     // true: refuse to run without SCHED_FIFO, mlockall and the affinity
  int priority = 80;        // SCHED_FIFO 1..99
  int cpu = -1;             // CPU to pin the cycle thread to; -1 = no pinning
  bool lock_memory = true;  // mlockall(MCL_CURRENT | MCL_FUTURE)
  // Held in /dev/cpu_dma_latency for the run (µs; as cyclictest does): no deep C-states, so the
  // cycle wakes without their exit latency. -1 = off (the file is left alone).
  int cpu_dma_latency_us = 0;
  bool operator==(const RealtimeConfig&) const = default;
};

// A bus's `interface`: "sim", or a Linux network interface name (1..15 bytes, not "." or "..",
// no '/', ':' or white space). The config reader and `teleopd scan --bus` use it.
[[nodiscard]] bool valid_interface(const std::string& name);

struct BusConfig {
  std::string name;            // referred to by axes and the force sensor
  std::string interface;       // "sim" (in-process emulator over the MemoryBus), or can0, vcan0, ...
  std::uint32_t bitrate = 1'000'000;
  double max_load = 0.7;       // fraction of the bitrate the cyclic traffic may use
  std::uint32_t restart_ms = 100;  // link restart after bus-off (libsocketcan), 0 = manual
  // Write to wire and wire to read, each way (can_schedule.hpp); absent: schedule_default.
  std::optional<double> adapter_latency_us;
  [[nodiscard]] bool is_sim() const noexcept { return interface == "sim"; }
  bool operator==(const BusConfig&) const = default;
};

// One `sdo:` entry of an axis: an object the drive is set to at boot (after the PDO mapping),
// read back to verify. Integer types of at most 4 bytes (expedited SDO).
struct SdoEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  drivers::canopen::DataType type = drivers::canopen::DataType::unsigned8;
  std::int64_t value = 0;
  std::string where;  // "FILE:LINE:COL: devices.master.axes[0].sdo[1]", for messages
  bool operator==(const SdoEntry&) const = default;
};

struct AxisConfig {
  std::string bus;             // a BusConfig::name
  drivers::canopen::NodeId node = 0;
  drivers::cia402::AxisUnits units;  // counts per unit, gear ratio, rated torque, torque limit
  bool use_drive_velocity = false;   // velocity actual (TPDO2) instead of differentiation
  ResponseTime response;             // SYNC to its TPDOs (can_schedule.hpp)
  control::DriveVelocityNoise velocity_noise;  // its error as declared (slave axes; none: the worst estimate's)
  double position_offset = 0.0;      // SI, added to the measured position (absolute reference)
  // limits: {min, max, wall_margin, wall_stiffness, wall_damping, overtravel}, or `off` (then
  // declared and not enabled). Required on every slave axis (the reader's last check).
  control::JointWall limits;
  bool limits_declared = false;
  control::LoadModel load;            // the constant load its feed-forward holds (none: nothing added)
  // Boot-time setup of a real drive (config/src/drive_setup.cpp): the identity it must have
  // (0x1018, each field optional), vendor objects to set, and its EDS for --check-config.
  drivers::cia402::ExpectedIdentity identity;
  std::vector<SdoEntry> sdo;
  std::string eds;        // path (relative ones from the config file's directory); empty = none
  std::string eds_where;  // "FILE:LINE:COL: devices.master.axes[0].eds"
  // Slave axes: the drive its friction was calibrated on (passivity.friction.calibrated_on,
  // written by teleopd calibrate); compared at boot with 0x1018 (safety.require_calibrated_drive).
  drivers::cia402::ExpectedIdentity calibrated_on;
  bool operator==(const AxisConfig&) const = default;
};

struct ForceSensorDeviceConfig {
  std::string bus;
  drivers::ForceSensorConfig sensor;  // node, axes, raw type, scale, offset
  ResponseTime response;              // SYNC to its TPDOs (can_schedule.hpp)
  control::TareSettings tare;         // max_tare, tare_window_ms, tare_max_velocity, tare_at_start
  bool operator==(const ForceSensorDeviceConfig&) const = default;
};

struct DevicesConfig {
  std::vector<AxisConfig> master;  // one per joint
  std::vector<AxisConfig> slave;   // one per joint
  std::optional<ForceSensorDeviceConfig> force_sensor;  // none: interaction force taken as zero
};

struct CanopenConfig {
  drivers::canopen::CobIds cob_ids;
  drivers::canopen::NodeId master_node = 127;     // teleopd's own node id (its heartbeat)
  std::uint16_t master_heartbeat_ms = 50;         // teleopd's heartbeat period
  std::uint16_t drive_heartbeat_ms = 100;         // drives' producer time (0x1017)
  std::uint16_t drive_heartbeat_timeout_ms = 300; // teleopd declares a drive lost after this
  std::uint16_t drive_consumer_timeout_ms = 200;  // drives stop when teleopd's heartbeat stays away (0x1016)
  std::uint16_t sync_timeout_ms = 20;             // the emulator stops when SYNC stays away this long
  // Defaults owned by the drivers (drivers::cia402::timeout_default).
  std::uint32_t boot_timeout_ms = drivers::cia402::timeout_default::boot_ms;
  std::uint32_t sdo_timeout_ms = drivers::cia402::timeout_default::sdo_ms;
  std::uint32_t state_timeout_ms = drivers::cia402::timeout_default::state_ms;
  // TPDOs are collected until this far into the period. Absent from the file: derived from the
  // bus schedule (can_schedule.hpp: the latest feedback + a margin), feedback_deadline_derived.
  std::uint32_t feedback_deadline_us = 500;
  bool feedback_deadline_derived = false;
  bool write_pdo_mapping = false;
  bool operator==(const CanopenConfig&) const = default;
};

enum class ReferenceMode : std::uint8_t {
  relative,  // positions are taken relative to those measured at start (both sides start at 0)
  absolute,  // positions are the drives' (plus position_offset)
};

struct SafetyConfig {
  std::uint32_t max_missed_cycles = 3;  // feedback held at most this many cycles, then safe stop
  // In the file all four are required; `off` (read as 0 here) leaves a limit unchecked.
  double max_position_error = 0.5;      // |q_m - q_s| per joint, SI; 0 = unchecked (`off`)
  double max_velocity = 5.0;            // per joint, SI/s; 0 = unchecked (`off`)
  double min_tank_energy = 0.0;         // tank below this (J) is a violation
  // Required: each drive's RPDO deadline monitoring (CiA 301 0x1400:05, event timer of RPDO1):
  // a drive that gets no RPDO for this long cuts its torque (EMCY 0x8250), so a stall of teleopd
  // is bounded in the drive. At least 2 control periods (one skipped period must not trip it).
  std::uint32_t drive_deadline_ms = 3;
  double max_acceleration = 0.0;        // per joint, SI/s²; optional, 0 = unknown (`off` or absent)
  // SYNCs or RPDOs of another CANopen master tolerated while running (each logged), then safe
  // stop. Optional; 0 stops at the first.
  std::uint32_t max_foreign_frames = 3;
  // A slave drive whose 0x1018 differs from its friction's calibrated_on: refused at boot (true)
  // or a warning (false, the default).
  bool require_calibrated_drive = false;
  bool operator==(const SafetyConfig&) const = default;
  // EMCY policy: any EMCY with an error, from a drive while running, is a safe stop, except those
  // whose error class (the code's high byte, CiA 301: 0x42 temperature of the device, ...) is
  // listed here: those are counted and logged as warnings.
  std::vector<std::uint8_t> emcy_warning_classes;
  [[nodiscard]] bool emcy_is_warning(std::uint16_t error_code) const noexcept {
    for (const std::uint8_t c : emcy_warning_classes) {
      if (c == (error_code >> 8U)) return true;
    }
    return false;
  }
};

struct TelemetryConfig {
  std::string csv;                 // trace file (teleop-sim's columns); empty = none
  std::string candump;             // candump-format log of the CAN traffic; empty = none
  double stats_period_s = 1.0;     // periodic statistics to the journal; 0 = none (`off`)
  std::string status_socket = "/run/teleopd/teleopd.sock";  // teleopctl; empty = none
  // Cycles the flight recorder keeps for last-stop.csv (beside the summary); 0 = none (`off`).
  std::uint32_t flight_recorder_cycles = 2000;
  bool operator==(const TelemetryConfig&) const = default;
};

// One of the station's inputs (station.inputs.*): a bit of a drive's digital inputs (CiA 402 0x60FD),
// which that drive sends in its TPDO3. Only a drive's 0x60FD is supported (no CiA 401 I/O node).
struct StationInput {
  bool master = true;  // the drive of `master N` or `slave N`, on this teleopd's buses
  int joint = 0;
  unsigned bit = 0;    // 0..31
  bool operator==(const StationInput&) const = default;
};

struct StationInputs {
  std::optional<StationInput> deadman;  // station.engage: input (pressed: engage, released: disengage)
  std::optional<StationInput> clutch;   // the clutch pedal (Teleoperation::station_requests)
  // The drive of that axis carries an input: it sends TPDO3 (the schedule counts it).
  [[nodiscard]] bool on(bool master, int joint) const noexcept {
    for (const auto* in : {&deadman, &clutch}) {
      if (*in && (*in)->master == master && (*in)->joint == joint) return true;
    }
    return false;
  }
  bool operator==(const StationInputs&) const = default;
};

// `sim.inputs` entry: at plant time at_s the emulated drive of the axis sets (or clears) a bit of
// its 0x60FD.
struct SimInputEvent {
  double at_s = 0.0;
  bool master = true;
  int joint = 0;
  unsigned bit = 0;
  bool value = false;
  bool operator==(const SimInputEvent&) const = default;
};

struct TeleopdConfig {
  std::string source;  // file name, for messages
  control::ControllerParameters controller;
  RealtimeConfig realtime;
  std::vector<BusConfig> buses;
  DevicesConfig devices;
  CanopenConfig canopen;
  ReferenceMode reference = ReferenceMode::relative;
  // station.engage: at_start (the default, and every config without a station section) aligns and
  // engages at every start; command waits for teleopctl engage.
  bool engage_at_start = true;
  // station.engage: input: the dead-man input decides (station_inputs.deadman is set exactly then).
  bool engage_by_input = false;
  StationInputs station_inputs;
  SafetyConfig safety;
  TelemetryConfig telemetry;
  PlantModel plant;       // the `sim` section, used for buses with interface "sim"
  double sim_duration_s = 20;  // sim.duration_s
  std::vector<SimDriveSettings> sim_drives;  // sim.drives: emulated drives' identity, quirks, response
  SimBusTiming sim_bus;                      // sim.bus: the host adapter's latencies
  std::vector<SimInputEvent> sim_inputs;     // sim.inputs: the emulated drives' 0x60FD over time
  std::optional<SimResponseTime> sim_force_sensor_response;  // sim.force_sensor.response_us; none: sim.bus's
  std::vector<double> sim_force_sensor_offset;  // sim.force_sensor.offset per axis: read on top of the plant's force
  std::optional<CalibrationConfig> calibration;  // `teleopd calibrate` (calibration_config.hpp)
  Role role = Role::local;           // network_config.hpp
  drivers::NetworkSettings network;  // read with role master or slave (or given with local)

  [[nodiscard]] const BusConfig& bus(const std::string& name) const;  // throws ConfigError
  // Drive client settings for an axis (name "master axis 0" etc.), from the canopen section.
  [[nodiscard]] drivers::cia402::DriveConfig drive_config(bool master, int joint) const;
};

// Parses and validates; throws ConfigError naming file:line:column, the key path, what was found
// and what was expected. Consistency is checked too: axes per side == joints, bus names exist,
// node ids unique per bus, bus load within max_load, rate > 0, estimator parameters valid.
[[nodiscard]] TeleopdConfig load_teleopd_config(const std::string& file);
[[nodiscard]] TeleopdConfig parse_teleopd_config(const std::string& text, const std::string& name);

// The built-in configuration (the text of config/examples/teleopd.yaml, compiled in): the paper's
// setup on the in-process emulator. What teleopd runs when it is given no file.
[[nodiscard]] const std::string& default_config_text();
[[nodiscard]] TeleopdConfig default_teleopd_config();

// The cyclic traffic of one bus (SYNC, each drive's TPDO1/TPDO2/RPDO1, the force sensor's TPDOs)
// checked against its bitrate and max_load. Heartbeats are not included (see describe()).
// How an emulated device answers a SYNC: its `sim.drives` entry's `response_us`, else
// `sim.bus.response_us` (the force sensor: `sim.force_sensor.response_us`). One rule, for the
// emulator and for the schedule analysis of a sim bus.
[[nodiscard]] SimResponseTime sim_response_of(const TeleopdConfig& config, const AxisConfig& axis);
[[nodiscard]] SimResponseTime sim_force_sensor_response_of(const TeleopdConfig& config);

[[nodiscard]] drivers::BusLoadInput bus_load_input(const TeleopdConfig& config, const BusConfig& bus);
[[nodiscard]] drivers::BusLoadReport bus_load(const TeleopdConfig& config, const BusConfig& bus);

// The derived figures `teleopd --check-config` prints: load per bus, count -> SI scales,
// the estimator's settings, the torque limits.
[[nodiscard]] std::string describe(const TeleopdConfig& config);

// Each axis with an `eds:` file: the PDO mapping teleopd uses and its `sdo:` entries checked
// against the EDS (object exists, access, type, range, PDO-mappable). Returns one line per
// checked file; throws ConfigError listing every mismatch, each "FILE:LINE:COL: key: ..." with
// the EDS's FILE:LINE. Not part of parsing: the EDS may not exist yet (the emulator writes it).
[[nodiscard]] std::string check_eds_files(const TeleopdConfig& config);

// `teleopd --check-config FILE`: prints describe() to `out` and returns 0, or prints the error to
// `err` and returns 1. Checks the `eds:` files too (check_eds_files).
[[nodiscard]] int check_config_command(const std::string& file, std::ostream& out, std::ostream& err);

// The tunables a running daemon accepts (SIGHUP reload, teleopctl set): friction, noise, gains,
// tank. Returns the new controller parameters, or throws ConfigError when anything else changed
// or a value is invalid.
[[nodiscard]] control::ControllerParameters tunables_from(const TeleopdConfig& running,
                                                          const TeleopdConfig& reloaded);
// teleopctl set KEY VALUE: KEY is a key path such as passivity.friction.coulomb,
// passivity.friction[0].noise_sigma, transparency.slave_stiffness[1], passivity.tank.desired_energy.
// VALUE is a number, or true/false for passivity.tank.limit_torques. Throws ConfigError naming the
// key (an unknown key: the message lists the accepted ones).
[[nodiscard]] control::ControllerParameters apply_setting(const control::ControllerParameters& current,
                                                          const std::string& key, const std::string& value);
// The keys apply_setting accepts (without the [i] forms).
[[nodiscard]] const std::vector<std::string>& setting_keys();

}  // namespace teleop::config
