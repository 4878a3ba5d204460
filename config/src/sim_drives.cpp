// `sim.drives`: what each emulated drive says it is (0x1018) and the quirks of real drives it
// imitates (issue 12). Only the emulator reads it; teleopd itself never does.
//
//   sim:
//     drives:
//       - node: 1
//         bus: can0                 # only when node 1 is on several buses
//         identity: {vendor: 0x9A, product: 0x402, revision: 0x10000, serial: 7}
//         quirks: {voltage_missing: true, slow_transitions_ms: 80}
//         response_us: {mean: 150, jitter: 50}   # SYNC to its TPDOs
#include "sim_drives.hpp"

#include <string>

#include "teleop/drivers/canopen/objects.hpp"

namespace teleop::config {

std::vector<SimDriveSettings> read_sim_drives(const Section& root, const TeleopdConfig& cfg) {
  std::vector<SimDriveSettings> drives;
  if (!root.has("sim")) return drives;
  const Section s = root.child("sim");
  if (!s.has("drives")) return drives;
  const std::vector<Section> entries = s.sequence("drives");
  for (const Section& e : entries) {
    e.allow_only({"node", "bus", "identity", "quirks", "response_us"});
    SimDriveSettings d;
    d.where = e.location();
    d.node = static_cast<int>(e.integer_in("node", 1, 127));
    d.bus = e.text_or("bus", "");
    // The drive must be one the config has: a quirk for a node nobody emulates is a typo.
    int matches = 0;
    std::string buses;
    for (const auto* side : {&cfg.devices.master, &cfg.devices.slave}) {
      for (const AxisConfig& axis : *side) {
        if (axis.node != d.node || (!d.bus.empty() && axis.bus != d.bus)) continue;
        ++matches;
        buses += (buses.empty() ? "" : ", ") + axis.bus;
      }
    }
    if (matches == 0) {
      e.fail_at(d.bus.empty() ? "node" : "bus", e.found(d.bus.empty() ? "node" : "bus"),
                "the node id of a master or slave axis" + std::string(d.bus.empty() ? "" : " on that bus"));
    }
    if (matches > 1) e.fail_at("node", e.found("node"), "a bus: as well (node " + std::to_string(d.node) +
                                                            " is on " + buses + ")");
    for (const SimDriveSettings& other : drives) {
      if (other.node == d.node && (other.bus == d.bus || other.bus.empty() || d.bus.empty())) {
        e.fail_at("node", e.found("node"), "one entry per drive (the other is at " + other.where + ")");
      }
    }
    if (e.has("identity")) {
      const Section i = e.child("identity");
      i.allow_only({"vendor", "product", "revision", "serial"});
      constexpr long kU32 = 0xFFFF'FFFFL;
      d.identity.vendor = static_cast<std::uint32_t>(i.integer_in_or("vendor", 0, kU32, d.identity.vendor));
      d.identity.product = static_cast<std::uint32_t>(i.integer_in_or("product", 0, kU32, d.identity.product));
      d.identity.revision = static_cast<std::uint32_t>(i.integer_in_or("revision", 0, kU32, d.identity.revision));
      if (i.has("serial")) d.identity.serial = static_cast<std::uint32_t>(i.integer_in("serial", 0, kU32));
    }
    if (e.has("quirks")) {
      const Section q = e.child("quirks");
      q.allow_only({"warning_toggle", "manufacturer_bits", "target_reached", "internal_limit",
                    "slow_transitions_ms", "fault_at_power_on", "fault_clearable", "remote_clear",
                    "voltage_missing", "late_boot_ms", "no_cst", "friction_compensation_per_mille"});
      DriveQuirks& k = d.quirks;
      k.warning_toggle = q.boolean_or("warning_toggle", false);
      k.manufacturer_bits = q.boolean_or("manufacturer_bits", false);
      k.target_reached = q.boolean_or("target_reached", false);
      k.internal_limit = q.boolean_or("internal_limit", false);
      k.slow_transitions_ms = static_cast<std::uint32_t>(q.integer_in_or("slow_transitions_ms", 0, 60'000, 0));
      if (q.has("fault_at_power_on")) {
        k.fault_at_power_on = static_cast<std::uint16_t>(q.integer_in("fault_at_power_on", drivers::canopen::emcy_first_error_code, 0xFFFF));
      }
      k.fault_clearable = q.boolean_or("fault_clearable", false);
      q.require("fault_clearable", !q.has("fault_clearable") || k.fault_at_power_on != 0,
                "fault_at_power_on as well (fault_clearable says whether that fault clears)");
      k.remote_clear = q.boolean_or("remote_clear", false);
      k.voltage_missing = q.boolean_or("voltage_missing", false);
      k.late_boot_ms = static_cast<std::uint32_t>(q.integer_in_or("late_boot_ms", 0, 60'000, 0));
      k.no_cst = q.boolean_or("no_cst", false);
      k.friction_compensation_per_mille =
          static_cast<std::uint16_t>(q.integer_in_or("friction_compensation_per_mille", 0, 1000, 0));
    }
    if (e.has("response_us")) d.response = read_response_time(e);
    drives.push_back(std::move(d));
  }
  return drives;
}

SimResponseTime read_response_time(const Section& s) {
  SimResponseTime r;
  if (!s.has("response_us")) return r;
  const Section t = s.child("response_us");
  t.allow_only({"mean", "jitter"});
  r.mean_us = t.ruled("mean");
  r.jitter_us = t.ruled_or("jitter", 0.0);
  return r;
}

void read_sim_timing(const Section& root, TeleopdConfig& cfg) {
  if (!root.has("sim")) return;
  const Section s = root.child("sim");
  if (s.has("bus")) {
    const Section b = s.child("bus");
    b.allow_only({"adapter_tx_us", "adapter_rx_us", "response_us"});
    cfg.sim_bus.adapter_tx_us = b.ruled_or("adapter_tx_us", 0.0);
    cfg.sim_bus.adapter_rx_us = b.ruled_or("adapter_rx_us", 0.0);
    cfg.sim_bus.response = read_response_time(b);
  }
  if (s.has("force_sensor")) {
    const Section f = s.child("force_sensor");
    f.allow_only({"response_us", "offset"});
    const char* present = f.has("offset") ? "offset" : "response_us";
    f.require(present, cfg.devices.force_sensor.has_value(), "no sim.force_sensor without devices.force_sensor");
    if (f.has("response_us")) cfg.sim_force_sensor_response = read_response_time(f);
    if (f.has("offset")) cfg.sim_force_sensor_offset = f.ruled_numbers("offset", cfg.devices.force_sensor->sensor.axes);
  }
}

SimResponseTime sim_response_of(const TeleopdConfig& config, const AxisConfig& axis) {
  SimResponseTime response = config.sim_bus.response;
  for (const SimDriveSettings& drive : config.sim_drives) {
    if (drive.node == axis.node && (drive.bus.empty() || drive.bus == axis.bus) && drive.response) {
      response = *drive.response;
    }
  }
  return response;
}

SimResponseTime sim_force_sensor_response_of(const TeleopdConfig& config) {
  return config.sim_force_sensor_response.value_or(config.sim_bus.response);
}

}  // namespace teleop::config
