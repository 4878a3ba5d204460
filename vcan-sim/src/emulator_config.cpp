#include "teleop/sim/emulator_config.hpp"

namespace teleop::sim {

namespace {

// The axis with its `sim.drives` entry (identity, quirks), if it has one.
EmulatedAxis emulated(const config::TeleopdConfig& config, const config::AxisConfig& axis) {
  EmulatedAxis emulated{axis.bus, axis.node, axis.units};
  emulated.response = config::sim_response_of(config, axis);
  for (const SimDriveSettings& drive : config.sim_drives) {
    if (drive.node == axis.node && (drive.bus.empty() || drive.bus == axis.bus)) {
      emulated.identity = drive.identity;
      emulated.quirks = drive.quirks;
    }
  }
  return emulated;
}

}  // namespace

EmulatorSetup emulator_setup(const config::TeleopdConfig& config) {
  EmulatorSetup setup;
  setup.source = config.source;
  for (const config::BusConfig& bus : config.buses) setup.buses.push_back(bus.name);
  for (const bool master : {true, false}) {
    const auto& axes = master ? config.devices.master : config.devices.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) {
      EmulatedAxis axis = emulated(config, axes[j]);
      // A drive that carries a station input was set up to send it (without write_pdo_mapping
      // nobody else would turn its TPDO3 on).
      axis.tpdo3 = config.station_inputs.on(master, static_cast<int>(j));
      (master ? setup.master : setup.slave).push_back(axis);
    }
  }
  for (const config::SimInputEvent& e : config.sim_inputs) {
    setup.inputs.push_back({.at_s = e.at_s, .master = e.master, .joint = e.joint, .bit = e.bit, .value = e.value});
  }
  if (const auto& sensor = config.devices.force_sensor) {
    setup.force_sensor = EmulatedForceSensor{sensor->bus, sensor->sensor,
                                              config::sim_force_sensor_response_of(config)};
    const auto& offset = config.sim_force_sensor_offset;
    for (std::size_t axis = 0; axis < offset.size() && axis < setup.force_sensor->reading_offset.size(); ++axis) {
      setup.force_sensor->reading_offset[axis] = offset[axis];
    }
  }
  setup.plant = config.plant;
  setup.period_s = config.controller.period_s;
  setup.cob_ids = config.canopen.cob_ids;
  setup.sync_timeout_ns = std::int64_t{config.canopen.sync_timeout_ms} * 1'000'000;
  return setup;
}

}  // namespace teleop::sim
