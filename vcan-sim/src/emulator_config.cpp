#include "teleop/sim/emulator_config.hpp"

namespace teleop::sim {

EmulatorSetup emulator_setup(const config::TeleopdConfig& config) {
  EmulatorSetup setup;
  setup.source = config.source;
  for (const config::BusConfig& bus : config.buses) setup.buses.push_back(bus.name);
  for (const config::AxisConfig& axis : config.devices.master) {
    setup.master.push_back({axis.bus, axis.node, axis.units});
  }
  for (const config::AxisConfig& axis : config.devices.slave) {
    setup.slave.push_back({axis.bus, axis.node, axis.units});
  }
  if (const auto& sensor = config.devices.force_sensor) {
    setup.force_sensor = EmulatedForceSensor{sensor->bus, sensor->sensor};
  }
  setup.plant = config.plant;
  setup.period_s = config.controller.period_s;
  setup.cob_ids = config.canopen.cob_ids;
  setup.sync_timeout_ns = std::int64_t{config.canopen.sync_timeout_ms} * 1'000'000;
  return setup;
}

}  // namespace teleop::sim
