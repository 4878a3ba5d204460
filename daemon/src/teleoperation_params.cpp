#include "teleop/daemon/teleoperation_params.hpp"

#include <string>

#include "teleop/error.hpp"

namespace teleop::daemon {

namespace {

std::size_t bus_index(const config::TeleopdConfig& config, const std::string& name) {
  for (std::size_t i = 0; i < config.buses.size(); ++i) {
    if (config.buses[i].name == name) return i;
  }
  throw Error(ErrorKind::usage, "no bus named '" + name + "'");
}

// A joint's hard limit: its limits widened by the overtravel (the walls are the controller's).
HardLimit hard_limit(const control::JointWall& w) {
  return {.enabled = w.enabled, .min = w.min - w.overtravel, .max = w.max + w.overtravel};
}

SafetyLimits safety_limits(const config::SafetyConfig& safety, const control::ControllerParameters& controller) {
  SafetyLimits limits{.max_missed_cycles = safety.max_missed_cycles,
                      .max_position_error = safety.max_position_error,
                      .max_velocity = safety.max_velocity,
                      .min_tank_energy = safety.min_tank_energy,
                      .max_foreign_frames = safety.max_foreign_frames};
  for (std::size_t j = 0; j < control::kMaxJoints; ++j) {
    limits.master_hard[j] = hard_limit(controller.master_walls[j]);
    limits.slave_hard[j] = hard_limit(controller.slave_walls[j]);
  }
  return limits;
}

}  // namespace

TeleoperationParams teleoperation_params(const config::TeleopdConfig& config) {
  TeleoperationParams p;
  p.buses = config.buses.size();
  p.controller = config.controller;
  if (config.role != config::Role::local) {
    p.side = config.role == config::Role::master ? control::Side::master : control::Side::slave;
  }
  p.peer_timeout_ns = std::int64_t{config.network.timeout_ms} * 1'000'000;
  for (int side = 0; side < 2; ++side) {
    const bool master = side == 0;
    const auto& axes = master ? config.devices.master : config.devices.slave;  // none: the other teleopd's side
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const auto& a = axes[j];
      (master ? p.master : p.slave)
          .push_back({config.drive_config(master, static_cast<int>(j)), a.units, bus_index(config, a.bus),
                      a.use_drive_velocity, a.position_offset});
    }
  }
  if (config.devices.force_sensor) {
    p.force_sensor = TeleoperationParams::ForceSensor{config.devices.force_sensor->sensor,
                                                      bus_index(config, config.devices.force_sensor->bus),
                                                      config.devices.force_sensor->tare};
  }
  p.relative_reference = config.reference == config::ReferenceMode::relative;
  p.engage_at_start = config.engage_at_start;
  if (const auto& d = config.station_inputs.deadman; d && config.engage_by_input) {
    p.deadman = TeleoperationParams::Input{.master = d->master, .joint = d->joint, .bit = d->bit};
  }
  if (const auto& c = config.station_inputs.clutch) {
    p.clutch = TeleoperationParams::Input{.master = c->master, .joint = c->joint, .bit = c->bit};
  }
  const config::CanopenConfig& c = config.canopen;
  p.canopen = TeleoperationParams::Canopen{.cob_ids = c.cob_ids,
                                           .master_node = c.master_node,
                                           .master_heartbeat_ms = c.master_heartbeat_ms,
                                           .feedback_deadline_us = c.feedback_deadline_us};
  p.safety = TeleoperationParams::Safety{.limits = safety_limits(config.safety, config.controller),
                                         .emcy_warning_classes = config.safety.emcy_warning_classes};
  return p;
}

}  // namespace teleop::daemon
