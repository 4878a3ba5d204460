#include "teleop/sim/device_emulator.hpp"

#include <algorithm>
#include <cmath>

#include "teleop/drivers/canopen/node_ids.hpp"
#include "teleop/error.hpp"
#include "teleop/sim/energy_audit.hpp"
#include "teleop/sim/experiments.hpp"

namespace teleop::sim {
namespace {

[[noreturn]] void invalid(const EmulatorSetup& setup, const std::string& what) {
  const std::string where = setup.source.empty() ? std::string("emulator") : "emulator (" + setup.source + ")";
  throw Error(ErrorKind::parameter, where + ": " + what);
}

std::size_t bus_index(const EmulatorSetup& setup, const std::string& name, const std::string& user) {
  for (std::size_t i = 0; i < setup.buses.size(); ++i) {
    if (setup.buses[i] == name) return i;
  }
  invalid(setup, user + ": no bus named '" + name + "'");
}

std::uint32_t rated_torque_object(const EmulatorSetup& setup, const drivers::cia402::AxisUnits& units,
                                  const std::string& name) {
  const double rounded = std::round(units.rated_torque_mnm);
  if (!(rounded >= 1.0 && rounded <= 4'294'967'295.0)) {
    invalid(setup, name + ": rated_torque_mnm must be 1..4294967295 (object 0x6076 is u32 mN·m)");
  }
  return static_cast<std::uint32_t>(rounded);
}

}  // namespace

DeviceEmulator::DeviceEmulator(const EmulatorSetup& setup, std::span<drivers::CanBus* const> buses,
                               const EmulatorOptions& options)
    : buses_(buses.begin(), buses.end()),
      options_(options),
      cob_ids_(setup.cob_ids),
      plant_(setup.plant) {
  if (setup.buses.empty()) invalid(setup, "no buses configured");
  if (setup.buses.size() > kMaxBuses) {
    invalid(setup, std::to_string(setup.buses.size()) + " buses, at most " + std::to_string(kMaxBuses));
  }
  if (buses_.size() != setup.buses.size()) {
    invalid(setup, std::to_string(setup.buses.size()) + " buses configured but " +
                       std::to_string(buses_.size()) + " given");
  }
  for (std::size_t i = 0; i < buses_.size(); ++i) {
    if (buses_[i] == nullptr) invalid(setup, "bus '" + setup.buses[i] + "' is null");
    bus_labels_.push_back("bus '" + setup.buses[i] + "' (" + std::string(buses_[i]->name()) + ")");
    auto* endpoint = dynamic_cast<drivers::MemoryBus::Endpoint*>(buses_[i]);
    timed_.push_back(endpoint != nullptr && endpoint->timed() ? endpoint : nullptr);
  }
  response_random_ = drivers::SplitMix64(derive_seed(options.seed, 0x5E5F0));
  // One side may have no axes: another process drives it (teleopd's role master or slave). The
  // plant still integrates both sides; the absent side's drives do not exist, its torque is zero.
  const std::size_t joints = std::max(setup.master.size(), setup.slave.size());
  const auto per_joint = [joints](std::size_t axes) { return axes == 0 || axes == joints; };
  if (joints == 0 || !per_joint(setup.master.size()) || !per_joint(setup.slave.size())) {
    invalid(setup, std::to_string(setup.master.size()) + " master and " + std::to_string(setup.slave.size()) +
                       " slave axes; each side needs one per joint (>= 1), or none when another process drives it");
  }
  if (setup.plant.joints != static_cast<int>(joints)) {
    invalid(setup, "the plant has " + std::to_string(setup.plant.joints) + " joints but the devices have " +
                       std::to_string(joints) + " axes per side");
  }
  joints_ = static_cast<int>(joints);
  both_sides_ = !setup.master.empty() && !setup.slave.empty();
  period_s_ = setup.period_s;
  if (!(period_s_ > 0.0) || !std::isfinite(period_s_)) invalid(setup, "the control period must be > 0");
  period_ns_ = std::llround(period_s_ * 1e9);

  std::vector<drivers::canopen::NodeClaim> claims;  // axes in order, then the force sensor
  axes_.reserve(2 * joints);
  for (int side = 0; side < 2; ++side) {
    const bool master = side == 0;
    const std::vector<EmulatedAxis>& axes = master ? setup.master : setup.slave;
    for (std::size_t joint = 0; joint < axes.size(); ++joint) {
      const EmulatedAxis& axis = axes[joint];
      const std::string name = std::string(master ? "master" : "slave") + " axis " + std::to_string(joint);
      DriveNodeOptions node_options;
      node_options.node = axis.node;
      node_options.cob_ids = cob_ids_;
      node_options.rated_torque_mnm = rated_torque_object(setup, axis.units, name);
      node_options.sync_timeout_ns = setup.sync_timeout_ns;
      node_options.identity = axis.identity;
      node_options.quirks = axis.quirks;
      node_options.tpdo3 = axis.tpdo3;
      const std::size_t bus = bus_index(setup, axis.bus, name);
      const std::uint64_t stream = 2 * joint + (master ? 0 : 1);
      axes_.push_back(Axis{master, static_cast<int>(joint), bus, name, DriveNode(*buses_[bus], node_options),
                           drivers::cia402::UnitConverter(axis.units),
                           Encoder(setup.plant.encoder, derive_seed(options.seed, stream)), axis.response});
      claims.push_back({bus, axis.node});
    }
  }
  if (setup.force_sensor) {
    force_sensor_bus_ = bus_index(setup, setup.force_sensor->bus, "force sensor");
    drivers::ForceSensorConfig sensor_config = setup.force_sensor->sensor;
    sensor_config.cob_ids = cob_ids_;
    force_sensor_.emplace(*buses_[force_sensor_bus_], sensor_config);
    force_sensor_response_ = setup.force_sensor->response;
    force_reading_offset_ = setup.force_sensor->reading_offset;
    claims.push_back({force_sensor_bus_, sensor_config.node});
  }

  for (const EmulatedInput& in : setup.inputs) {
    const std::size_t side_axes = (in.master ? setup.master : setup.slave).size();
    if (in.joint < 0 || static_cast<std::size_t>(in.joint) >= side_axes || in.bit > 31 || !(in.at_s >= 0.0) ||
        !std::isfinite(in.at_s)) {
      invalid(setup, std::string("an input event for ") + (in.master ? "master" : "slave") + " axis " +
                         std::to_string(in.joint) + " bit " + std::to_string(in.bit) +
                         ": expected an emulated axis, a bit 0..31 and a time >= 0 s");
    }
    const std::size_t axis = (in.master ? 0 : setup.master.size()) + static_cast<std::size_t>(in.joint);
    inputs_.push_back({in.at_s, axis, std::uint32_t{1} << in.bit, in.value});
  }
  std::stable_sort(inputs_.begin(), inputs_.end(), [](const InputEvent& a, const InputEvent& b) { return a.at_s < b.at_s; });

  // A setup built by hand has not been through the config check: the same rule, checked here.
  if (const auto clash = drivers::canopen::find_node_clash(claims)) {
    const auto name = [&](std::size_t claim) {
      return claim < axes_.size() ? axes_[claim].name : std::string("the force sensor");
    };
    invalid(setup, name(clash->first) + " and " + name(clash->second) + " share node " +
                       std::to_string(claims[clash->first].node) + " on " + bus_labels_[claims[clash->first].bus]);
  }
}

std::string DeviceEmulator::describe() const {
  std::string text;
  for (std::size_t bus = 0; bus < buses_.size(); ++bus) {
    text += bus_labels_[bus] + ":";
    bool any = false;
    for (const Axis& axis : axes_) {
      if (axis.bus != bus) continue;
      text += std::string(any ? "," : "") + " " + axis.name + " = node " + std::to_string(axis.node.node());
      any = true;
    }
    if (force_sensor_ && force_sensor_bus_ == bus) {
      text += std::string(any ? "," : "") + " force sensor = node " + std::to_string(force_sensor_->config().node) +
              " (" + std::to_string(force_sensor_->config().axes) +
              (force_sensor_->config().axes == 1 ? " axis)" : " axes)");
      any = true;
    }
    if (!any) text += " no nodes";
    text += "\n";
  }
  return text;
}

void DeviceEmulator::poll(std::int64_t now_ns) noexcept {
  if (!powered_) {
    powered_ = true;
    for (Axis& axis : axes_) axis.node.power_on(now_ns);
    if (force_sensor_) force_sensor_->power_on();
  }
  for (std::size_t bus = 0; bus < buses_.size(); ++bus) {
    std::size_t taken = 0;
    while (taken < options_.max_frames_per_poll) {
      const std::size_t count = buses_[bus]->receive_batch(batch_);
      for (std::size_t i = 0; i < count; ++i) dispatch(bus, batch_[i], now_ns);
      taken += count;
      if (count < batch_.size()) break;
    }
  }
  catch_up(now_ns);  // no SYNC for a while: the motors did not wait
  for (Axis& axis : axes_) axis.node.poll(now_ns);
}

void DeviceEmulator::dispatch(std::size_t bus, const drivers::ReceivedFrame& rx, std::int64_t now_ns) noexcept {
  const drivers::CanFrame& frame = rx.frame;
  ++counters_.frames_received;
  if (frame.error) {
    ++counters_.error_frames;
    return;
  }
  if (drivers::canopen::is_sync(frame, cob_ids_)) {
    on_sync(bus, rx.timestamp_ns, now_ns);
    return;
  }
  // The nodes' timers (RPDO deadline, heartbeat consumer) count from when a frame was sent, not
  // from when this process got round to reading it.
  const std::int64_t at = rx.timestamp_ns > 0 && rx.timestamp_ns <= now_ns ? rx.timestamp_ns : now_ns;
  // The most telling answer wins: one node taking the frame makes it handled.
  bool handled = false;
  bool rejected = false;
  const auto note = [&](FrameFeed feed) {
    handled = handled || feed == FrameFeed::handled;
    rejected = rejected || feed == FrameFeed::malformed || feed == FrameFeed::unexpected;
  };
  for (Axis& axis : axes_) {
    if (axis.bus == bus) note(axis.node.on_frame(frame, at));
  }
  if (force_sensor_ && force_sensor_bus_ == bus) note(force_sensor_->on_frame(frame));
  if (handled) {
    ++counters_.handled;
  } else if (rejected) {
    ++counters_.rejected;
  } else {
    ++counters_.unclaimed;
  }
}

double DeviceEmulator::joint_torque(const Axis& axis, std::int16_t per_mille) noexcept {
  return axis.units.torque(per_mille, axis.node.rated_torque_mnm());  // 0x6076 as it is now
}

double OperationTruth::rms_tracking_error_m() const noexcept {
  return time_s > 0.0 ? std::sqrt(tracking_sq_s / time_s) : 0.0;
}

bool DeviceEmulator::all_in_operation() const noexcept {
  return std::all_of(axes_.begin(), axes_.end(), [](const Axis& axis) {
    return axis.node.drive_state() == drivers::cia402::DriveState::operation_enabled;
  });
}

void DeviceEmulator::advance_period(std::int64_t start_ns) noexcept {
  const bool in_operation = both_sides_ && all_in_operation();
  const double friction_before = plant_.energy().slave_friction();
  const JointVector slave_before = plant_.slave_position();
  const JointVector slave_velocity_before = plant_.slave_velocity();
  const JointVector master_before = plant_.master_position();
  const double time_before = plant_.time();
  const std::int64_t end_ns = start_ns + period_ns_;
  JointVector master = JointVector::Zero(joints_);
  JointVector slave = JointVector::Zero(joints_);
  std::int64_t t = start_ns;
  while (t < end_ns) {
    std::int64_t next = end_ns;
    for (const Axis& axis : axes_) next = std::min(next, axis.node.next_torque_change_ns(t));
    for (const Axis& axis : axes_) {
      (axis.master ? master : slave)[axis.joint] = joint_torque(axis, axis.node.torque_at(t));
    }
    // A whole period as before (period_s_ exactly); a split one by its parts.
    const double dt = t == start_ns && next == end_ns ? period_s_ : static_cast<double>(next - t) * 1e-9;
    plant_.advance(master, slave, dt);
    t = next;
  }
  ++counters_.periods;
  max_delivered_net_J_ = std::max(max_delivered_net_J_, energy_delivered_net(plant_));
  if (in_operation) {
    const double dt = plant_.time() - time_before;
    const JointVector error = plant_.master_position() - plant_.slave_position();
    truth_.time_s += dt;
    truth_.tracking_sq_s += error.squaredNorm() * dt;
    truth_.max_tracking_error_m = std::max(truth_.max_tracking_error_m, error.cwiseAbs().maxCoeff());
    truth_.slave_friction_J += plant_.energy().slave_friction() - friction_before;
    truth_.slave_travel_m += (plant_.slave_position() - slave_before).cwiseAbs().sum();
    truth_.master_travel_m += (plant_.master_position() - master_before).cwiseAbs().sum();
    truth_.max_slave_speed = std::max(truth_.max_slave_speed, plant_.slave_velocity().cwiseAbs().maxCoeff());
    if (dt > 0.0) {
      truth_.max_slave_acceleration = std::max(
          truth_.max_slave_acceleration, (plant_.slave_velocity() - slave_velocity_before).cwiseAbs().maxCoeff() / dt);
    }
  }
}

void DeviceEmulator::catch_up(std::int64_t now_ns) noexcept {
  if (!any_sync_) return;
  // The SYNC that would end the current period is a whole period late: that period has passed
  // with the torques held (the next SYNC, when it comes, ends the one it is in). As the daemon
  // counts its overruns: a SYNC late by less than a period still steps the plant once.
  std::uint64_t budget = options_.max_catch_up_periods;
  while (now_ns - period_start_ns_ >= 2 * period_ns_) {
    if (budget-- == 0) {
      period_start_ns_ = now_ns - period_ns_;  // skip the rest of the gap
      ++counters_.catch_up_skips;
      break;
    }
    advance_period(period_start_ns_);
    period_start_ns_ += period_ns_;
    ++counters_.catch_up_periods;
    period_buses_ = 0;
  }
}

JointVector DeviceEmulator::master_torque() const noexcept {
  JointVector torque = JointVector::Zero(joints_);
  for (const Axis& axis : axes_) {
    if (axis.master) torque[axis.joint] = joint_torque(axis, axis.node.applied_torque_per_mille());
  }
  return torque;
}

JointVector DeviceEmulator::slave_torque() const noexcept {
  JointVector torque = JointVector::Zero(joints_);
  for (const Axis& axis : axes_) {
    if (!axis.master) torque[axis.joint] = joint_torque(axis, axis.node.applied_torque_per_mille());
  }
  return torque;
}

void DeviceEmulator::sample(Axis& axis) noexcept {
  const double position = axis.master ? plant_.master_position()[axis.joint] : plant_.slave_position()[axis.joint];
  const double velocity = axis.master ? plant_.master_velocity()[axis.joint] : plant_.slave_velocity()[axis.joint];
  axis.node.set_motion(axis.units.counts(axis.encoder.measure(position)), axis.units.velocity_actual(velocity));
}

void DeviceEmulator::apply_inputs() noexcept {
  // Half a period's slack: the plant's time is a sum of periods, 1.0 s may be 0.999999... s.
  const double now_s = plant_.time() + 0.5 * period_s_;
  for (; next_input_ < inputs_.size() && inputs_[next_input_].at_s <= now_s; ++next_input_) {
    const InputEvent& e = inputs_[next_input_];
    DriveNode& node = axes_[e.axis].node;
    node.set_digital_inputs(e.value ? node.digital_inputs() | e.mask : node.digital_inputs() & ~e.mask);
  }
}

void DeviceEmulator::on_sync(std::size_t bus, std::int64_t sent_ns, std::int64_t now_ns) noexcept {
  ++counters_.syncs;
  // A period is told by when the SYNC was put on the bus, not by when this process got round to
  // reading it: a late poll on a slow machine reads one cycle's SYNCs of two buses far apart (and
  // by bus, not by time), and must still step the plant once per cycle.
  (void)now_ns;
  catch_up(sent_ns);  // a SYNC after a stall: the periods it missed first
  // A bus sends one SYNC per cycle: a second one on it is the next cycle even when it follows
  // closely (a SYNC sent late by over half a period, then the next on time). Merged, those two
  // cycles would step the plant once, and the plant's time would fall behind the daemon's.
  const std::uint64_t bus_bit = std::uint64_t{1} << bus;
  const bool new_period =
      !any_sync_ || (period_buses_ & bus_bit) != 0 || sent_ns - period_start_ns_ >= period_ns_ / 2;
  if (new_period) {
    period_buses_ = 0;
    if (any_sync_) advance_period(period_start_ns_);
    else {
      plant_.advance(master_torque(), slave_torque(), period_s_);
      ++counters_.periods;
    }
    period_start_ns_ = sent_ns;
    any_sync_ = true;
  }
  period_buses_ |= bus_bit;
  apply_inputs();
  for (Axis& axis : axes_) {
    if (axis.bus == bus) axis.node.on_sync(sent_ns);  // its SYNC monitor counts from the send time
  }
  drivers::MemoryBus::Endpoint* const timed = timed_[bus];
  for (Axis& axis : axes_) {
    if (axis.bus != bus) continue;
    sample(axis);
    if (timed) timed->set_transmit_time_ns(answer_at(sent_ns, axis.response));
    axis.node.send_tpdos();
  }
  if (force_sensor_ && force_sensor_bus_ == bus) {
    const JointVector force = plant_.interaction_force();
    for (std::size_t axis = 0; axis < force_sensor_->config().axes; ++axis) {
      const double value = static_cast<int>(axis) < joints_ ? force[static_cast<int>(axis)] : 0.0;
      force_sensor_->set_force(axis, value + force_reading_offset_[axis]);
    }
    if (timed) timed->set_transmit_time_ns(answer_at(sent_ns, force_sensor_response_));
    force_sensor_->send_tpdos();
  }
  if (timed) timed->clear_transmit_time();
}

std::int64_t DeviceEmulator::answer_at(std::int64_t sync_ns, const SimResponseTime& response) noexcept {
  // One draw per answer whether or not it jitters, so the stream depends only on the SYNCs.
  const double u = 2.0 * drivers::SplitMix64::to_unit(response_random_.next()) - 1.0;
  const double us = std::max(0.0, response.mean_us + response.jitter_us * u);
  return sync_ns + std::llround(us * 1e3);
}

const EmulatorCounters& DeviceEmulator::counters() const noexcept {
  counters_.syncs_without_rpdo = 0;
  for (const Axis& axis : axes_) counters_.syncs_without_rpdo += axis.node.counters().syncs_without_rpdo;
  return counters_;
}

}  // namespace teleop::sim
