// DeviceEmulator against the real master-side clients (DriveClient, ForceSensorClient) over the
// MemoryBus: start-up to operation enabled and back for 1-DOF and 2-DOF configs, the clients'
// failure messages for injected faults, the daemon going away and coming back, exact stepping by
// SYNC, zero allocations per cycle, and 1e5 seeded malformed frames.
// (Above 500 lines: one fixture for the emulator and its clients, and the cases on it.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "allocation_counter.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/node_ids.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/force_sensor.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/error.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"

namespace teleop::sim {
namespace {

using drivers::CanFrame;
using drivers::MemoryBus;
using drivers::canopen::NmtState;
using drivers::cia402::DriveClient;
using drivers::cia402::DriveState;
using drivers::cia402::DriveStep;
using drivers::cia402::FailureReason;

constexpr std::int64_t kMs = 1'000'000;

config::AxisConfig axis(const std::string& bus, drivers::canopen::NodeId node) {
  config::AxisConfig a;
  a.bus = bus;
  a.node = node;
  a.units.counts_per_unit = 1e7;  // counts per m: far finer than the encoder model's step
  a.units.rated_torque_mnm = 1000;  // 1 ‰ = 1 mN
  return a;
}

// A teleopd config as the parser would produce it: master nodes 1.., slave nodes 11.., force
// sensor 20; with `split_buses`, master axes on bus "master" and the rest on bus "slave".
config::TeleopdConfig make_config(int joints, bool split_buses = false) {
  config::TeleopdConfig c;
  c.source = "test.yaml";
  c.controller.joints = joints;
  c.controller.period_s = 1e-3;
  config::BusConfig bus;
  bus.interface = "sim";
  bus.name = split_buses ? "master" : "can";
  c.buses.push_back(bus);
  if (split_buses) {
    bus.name = "slave";
    c.buses.push_back(bus);
  }
  const std::string master_bus = c.buses.front().name;
  const std::string slave_bus = c.buses.back().name;
  for (int j = 0; j < joints; ++j) {
    c.devices.master.push_back(axis(master_bus, static_cast<drivers::canopen::NodeId>(1 + j)));
    c.devices.slave.push_back(axis(slave_bus, static_cast<drivers::canopen::NodeId>(11 + j)));
  }
  config::ForceSensorDeviceConfig sensor;
  sensor.bus = slave_bus;
  sensor.sensor.node = 20;
  sensor.sensor.axes = static_cast<std::uint8_t>(joints);
  sensor.sensor.raw_type = drivers::ForceRawType::i32;
  sensor.sensor.scale.fill(1e-4);  // N per count
  c.devices.force_sensor = sensor;
  c.plant.joints = joints;
  return c;
}

// What TeleopdConfig::drive_config() is meant to give (its implementation is in the config
// library, not linked here): the client settings from the canopen section.
drivers::cia402::DriveConfig drive_config(const config::TeleopdConfig& c, bool master, int joint) {
  const config::AxisConfig& a = (master ? c.devices.master : c.devices.slave)[static_cast<std::size_t>(joint)];
  drivers::cia402::DriveConfig d;
  d.node = a.node;
  d.name = std::string(master ? "master" : "slave") + " axis " + std::to_string(joint);
  d.cob_ids = c.canopen.cob_ids;
  d.heartbeat_producer_ms = c.canopen.drive_heartbeat_ms;
  d.heartbeat_timeout_ns = std::int64_t{c.canopen.drive_heartbeat_timeout_ms} * kMs;
  d.consumer_heartbeat_node = c.canopen.master_node;
  d.consumer_heartbeat_ms = c.canopen.drive_consumer_timeout_ms;
  d.write_pdo_mapping = c.canopen.write_pdo_mapping;
  d.boot_up_timeout_ns = std::int64_t{c.canopen.boot_timeout_ms} * kMs;
  d.sdo_timeout_ns = std::int64_t{c.canopen.sdo_timeout_ms} * kMs;
  d.state_timeout_ns = std::int64_t{c.canopen.state_timeout_ms} * kMs;
  d.rpdo_deadline_ms = static_cast<std::uint16_t>(c.safety.drive_deadline_ms);
  return d;
}

std::size_t bus_of(const config::TeleopdConfig& c, const std::string& name) {
  for (std::size_t i = 0; i < c.buses.size(); ++i) {
    if (c.buses[i].name == name) return i;
  }
  return 0;
}

drivers::MemoryEndpointOptions named(const std::string& name) {
  drivers::MemoryEndpointOptions options;
  options.name = name;
  options.queue_capacity = 1024;
  return options;
}

// The daemon's side of the start-up loop (drive.hpp): each step is one period: send SYNC (and
// the master heartbeat when due), let the emulator run, feed the clients, send what they return.
class Daemon {
 public:
  explicit Daemon(config::TeleopdConfig c, std::uint64_t seed = 1) : config_(std::move(c)) {
    std::vector<drivers::CanBus*> emulator_ends;
    for (const config::BusConfig& bus : config_.buses) {
      buses_.push_back(std::make_unique<MemoryBus>());
      daemon_ends_.push_back(&buses_.back()->add_endpoint(named("teleopd-" + bus.name)));
      emulator_ends.push_back(&buses_.back()->add_endpoint(named("emulator-" + bus.name)));
    }
    EmulatorOptions options;
    options.seed = seed;
    emulator_ = std::make_unique<DeviceEmulator>(emulator_setup(config_), emulator_ends, options);
    make_clients();
    drivers::ForceSensorConfig sensor;  // none in the config: a client that nothing answers
    if (config_.devices.force_sensor) sensor = config_.devices.force_sensor->sensor;
    sensor_ = std::make_unique<drivers::ForceSensorClient>(sensor);
  }

  // A fresh set of clients, as a restarted daemon has.
  void make_clients() {
    clients_.clear();
    for (int side = 0; side < 2; ++side) {
      const bool master = side == 0;
      const auto& axes = master ? config_.devices.master : config_.devices.slave;  // may be empty: one side
      for (int j = 0; j < static_cast<int>(axes.size()); ++j) {
        clients_.push_back(Client{std::make_unique<DriveClient>(drive_config(config_, master, j)),
                                  bus_of(config_, axes[static_cast<std::size_t>(j)].bus), 0});
      }
    }
  }

  void begin_startup() {
    for (Client& c : clients_) ASSERT_TRUE(c.drive->begin_startup(now_));
  }
  void begin_shutdown() {
    for (Client& c : clients_) ASSERT_TRUE(c.drive->begin_shutdown(now_));
  }

  void step() {
    now_ += kMs;
    // The daemon's SYNC (and everything after it in this cycle) late by sync_late_ns.
    for (auto& bus : buses_) bus->set_time_ns(now_ + sync_late_ns);
    if (sends_sync) {
      for (auto* end : daemon_ends_) (void)end->send(drivers::canopen::encode_sync(config_.canopen.cob_ids));
    }
    if (sends_heartbeat && now_ >= next_heartbeat_ns_) {
      for (auto* end : daemon_ends_) {
        (void)end->send(drivers::canopen::encode_heartbeat({config_.canopen.master_node, NmtState::operational},
                                                           config_.canopen.cob_ids));
      }
      next_heartbeat_ns_ = now_ + std::int64_t{config_.canopen.master_heartbeat_ms} * kMs;
    }
    {
      const testing::AllocationScope scope;
      emulator_->poll(now_ + sync_late_ns);
      emulator_allocations += scope.count();
    }
    sensor_->begin_cycle();
    for (Client& c : clients_) c.drive->cyclic().begin_cycle();
    for (std::size_t b = 0; b < daemon_ends_.size(); ++b) {
      drivers::ReceivedFrame received;
      while (daemon_ends_[b]->receive(received, 0) == drivers::ReceiveStatus::frame) {
        log.push_back(received.frame);
        if (auto emcy = drivers::canopen::decode_emcy(received.frame, config_.canopen.cob_ids)) emcys.push_back(*emcy);
        for (Client& c : clients_) {
          if (c.bus == b) c.drive->on_frame(received.frame, now_);
        }
        (void)sensor_->on_frame(received.frame, now_);
      }
    }
    if (!talks) return;
    for (Client& c : clients_) {
      for (const CanFrame& frame : c.drive->poll(now_)) (void)daemon_ends_[c.bus]->send(frame);
      if (c.drive->step() == DriveStep::operation_enabled) {
        (void)daemon_ends_[c.bus]->send(
            c.drive->cyclic().command_frame(drivers::cia402::controlword::enable_operation, c.torque_per_mille));
      }
    }
  }

  template <typename Done>
  bool run_until(Done done, int max_steps = 5000) {
    for (int k = 0; k < max_steps; ++k) {
      if (done()) return true;
      step();
    }
    return done();
  }
  bool all_in(DriveStep target, int max_steps = 5000) {
    return run_until([&] {
      for (const Client& c : clients_) {
        if (c.drive->step() != target) return false;
      }
      return true;
    }, max_steps);
  }
  bool any_failed(int max_steps) {
    return run_until([&] {
      for (const Client& c : clients_) {
        if (c.drive->failed()) return true;
      }
      return false;
    }, max_steps);
  }
  std::string failures() const {
    std::string text;
    for (const Client& c : clients_) {
      if (c.drive->failed()) text += c.drive->failure_message() + "\n";
    }
    return text;
  }

  DriveClient& master(int j) { return *clients_[static_cast<std::size_t>(j)].drive; }
  // The slave axes are the last ones (there may be no master axes).
  DriveClient& slave(int j) { return *clients_[slave_index(j)].drive; }
  void set_slave_torque(int j, std::int16_t per_mille) { clients_[slave_index(j)].torque_per_mille = per_mille; }
  DeviceEmulator& emulator() { return *emulator_; }
  drivers::ForceSensorClient& sensor() { return *sensor_; }
  MemoryBus& bus(std::size_t b) { return *buses_[b]; }
  drivers::CanBus& daemon_end(std::size_t b) { return *daemon_ends_[b]; }
  std::int64_t now() const { return now_; }
  const config::TeleopdConfig& config() const { return config_; }

  bool sends_sync = true;
  std::int64_t sync_late_ns = 0;
  bool sends_heartbeat = true;
  bool talks = true;  // false: the daemon only listens (it crashed, the bus is still there)
  std::size_t emulator_allocations = 0;
  std::vector<CanFrame> log;
  std::vector<drivers::canopen::Emcy> emcys;

 private:
  struct Client {
    std::unique_ptr<DriveClient> drive;
    std::size_t bus;
    std::int16_t torque_per_mille;
  };
  config::TeleopdConfig config_;
  std::vector<std::unique_ptr<MemoryBus>> buses_;
  std::vector<drivers::CanBus*> daemon_ends_;
  std::unique_ptr<DeviceEmulator> emulator_;
  std::vector<Client> clients_;
  std::unique_ptr<drivers::ForceSensorClient> sensor_;
  std::int64_t now_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
  std::size_t slave_index(int j) const {
    return clients_.size() - static_cast<std::size_t>(config_.plant.joints) + static_cast<std::size_t>(j);
  }
};

// |measured - true| for the encoder model (quantization + AWGN) and the count resolution.
double encoder_bound(const config::TeleopdConfig& c) {
  return c.plant.encoder.quantization_step + 6.0 * c.plant.encoder.noise_sigma + 1e-7;
}

void expect_started_and_shut_down(Daemon& daemon) {
  const int joints = daemon.config().plant.joints;
  daemon.step();  // power-on boot-ups (the clients ignore them while idle)
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  DeviceEmulator& emulator = daemon.emulator();
  for (int j = 0; j < joints; ++j) {
    for (DriveNode* node : {&emulator.master_drive(j), &emulator.slave_drive(j)}) {
      EXPECT_EQ(node->nmt_state(), NmtState::operational);
      EXPECT_EQ(node->drive_state(), DriveState::operation_enabled);
      EXPECT_EQ(node->mode_of_operation(), 10);
      EXPECT_EQ(node->heartbeat_producer_ms(), 100);
      EXPECT_EQ(node->consumer_heartbeat(), (127U << 16) | 200U);
    }
    daemon.set_slave_torque(j, static_cast<std::int16_t>(100 * (j + 1)));
  }
  for (int k = 0; k < 200; ++k) daemon.step();
  const drivers::cia402::UnitConverter units(daemon.config().devices.master[0].units);
  for (int j = 0; j < joints; ++j) {
    // The slave applies the commanded force and reports it as torque actual.
    EXPECT_EQ(emulator.slave_drive(j).applied_torque_per_mille(), 100 * (j + 1));
    EXPECT_DOUBLE_EQ(emulator.slave_torque()[j], 0.1 * (j + 1));
    EXPECT_EQ(daemon.slave(j).cyclic().feedback().torque_per_mille, 100 * (j + 1));
    // Positions are the encoder model's readings of the true plant positions.
    EXPECT_TRUE(daemon.master(j).cyclic().feedback().fresh());
    EXPECT_NEAR(units.position(daemon.master(j).cyclic().feedback().position_counts),
                emulator.plant().master_position()[j], encoder_bound(daemon.config()));
    EXPECT_NEAR(units.position(daemon.slave(j).cyclic().feedback().position_counts),
                emulator.plant().slave_position()[j], encoder_bound(daemon.config()));
    EXPECT_NEAR(units.velocity(daemon.master(j).cyclic().feedback().velocity),
                emulator.plant().master_velocity()[j], 1e-6);
    EXPECT_NEAR(daemon.sensor().sample().force[static_cast<std::size_t>(j)],
                emulator.plant().interaction_force()[j], 1e-4);
  }
  EXPECT_TRUE(daemon.sensor().sample().fresh);
  EXPECT_EQ(daemon.emulator().counters().rejected, 0U);

  daemon.begin_shutdown();
  ASSERT_TRUE(daemon.all_in(DriveStep::stopped)) << daemon.failures();
  for (int k = 0; k < 2; ++k) daemon.step();  // the NMT stop leaves with the next poll
  for (int j = 0; j < joints; ++j) {
    for (DriveNode* node : {&emulator.master_drive(j), &emulator.slave_drive(j)}) {
      EXPECT_EQ(node->nmt_state(), NmtState::stopped);
      EXPECT_EQ(node->applied_torque_per_mille(), 0);
    }
  }
  EXPECT_EQ(daemon.emulator_allocations, 0U);
}

// ---- start-up and shutdown with the real clients ------------------------------------------------

TEST(DeviceEmulator, OneDofStartsUpToOperationEnabledAndShutsDown) {
  Daemon daemon(make_config(1));
  expect_started_and_shut_down(daemon);
}

TEST(DeviceEmulator, TwoDofOnTwoBusesStartsUpAndShutsDown) {
  Daemon daemon(make_config(2, true));
  expect_started_and_shut_down(daemon);
  // Both buses' SYNCs of a period step the plant once.
  EXPECT_EQ(daemon.emulator().counters().syncs, 2 * daemon.emulator().counters().periods);
  EXPECT_NEAR(daemon.emulator().plant().time(), static_cast<double>(daemon.now() / kMs) * 1e-3, 1e-9);
}

TEST(DeviceEmulator, TwoDofWithPdoMappingWrites) {
  config::TeleopdConfig c = make_config(2);
  c.canopen.write_pdo_mapping = true;
  Daemon daemon(c);
  expect_started_and_shut_down(daemon);
}

TEST(DeviceEmulator, DescribesWhatItEmulates) {
  Daemon daemon(make_config(2, true));
  EXPECT_EQ(daemon.emulator().describe(),
            "bus 'master' (emulator-master): master axis 0 = node 1, master axis 1 = node 2\n"
            "bus 'slave' (emulator-slave): slave axis 0 = node 11, slave axis 1 = node 12, "
            "force sensor = node 20 (2 axes)\n");
}

// A setup as emulator_setup() makes it of make_config(1): one bus "can", nodes 1, 11 and 20.
EmulatorSetup make_setup() {
  EmulatorSetup setup;
  setup.source = "hand-made";
  setup.buses = {"can"};
  const config::AxisConfig a = axis("can", 1);
  setup.master.push_back({"can", 1, a.units});
  setup.slave.push_back({"can", 11, a.units});
  EmulatedForceSensor sensor;
  sensor.bus = "can";
  sensor.sensor.node = 20;
  setup.force_sensor = sensor;
  return setup;
}

std::string refusal(const EmulatorSetup& setup, std::span<drivers::CanBus* const> buses) {
  try {
    DeviceEmulator emulator(setup, buses);
  } catch (const Error& error) {
    EXPECT_EQ(error.kind(), ErrorKind::parameter);
    return error.what();
  }
  return "no exception";
}

TEST(DeviceEmulator, TakesTheSetupOfItsConfig) {
  config::TeleopdConfig c = make_config(2, true);
  c.controller.period_s = 2e-3;
  c.canopen.sync_timeout_ms = 35;
  c.canopen.cob_ids.tpdo_base[0] = 0x1A0;
  const EmulatorSetup setup = emulator_setup(c);
  EXPECT_EQ(setup.source, "test.yaml");
  EXPECT_EQ(setup.buses, (std::vector<std::string>{"master", "slave"}));
  ASSERT_EQ(setup.master.size(), 2U);
  ASSERT_EQ(setup.slave.size(), 2U);
  EXPECT_EQ(setup.master[1].bus, "master");
  EXPECT_EQ(setup.master[1].node, 2);
  EXPECT_EQ(setup.slave[0].bus, "slave");
  EXPECT_EQ(setup.slave[0].node, 11);
  EXPECT_EQ(setup.slave[0].units, c.devices.slave[0].units);
  ASSERT_TRUE(setup.force_sensor);
  EXPECT_EQ(setup.force_sensor->bus, "slave");
  EXPECT_EQ(setup.force_sensor->sensor, c.devices.force_sensor->sensor);
  EXPECT_EQ(setup.plant, c.plant);
  EXPECT_EQ(setup.period_s, 2e-3);
  EXPECT_EQ(setup.cob_ids, c.canopen.cob_ids);
  EXPECT_EQ(setup.sync_timeout_ns, 35'000'000);
}

TEST(DeviceEmulator, RefusesInconsistentConfigs) {
  MemoryBus bus;
  drivers::CanBus* end = &bus.add_endpoint(named("emu"));
  const std::span<drivers::CanBus* const> one(&end, 1);
  config::TeleopdConfig c = make_config(1);
  c.devices.slave[0].node = 1;  // same as master axis 0
  EXPECT_EQ(refusal(emulator_setup(c), one),
            "emulator (test.yaml): master axis 0 and slave axis 0 share node 1 on bus 'can' (emu)");
  c = make_config(1);
  c.devices.slave[0].bus = "nowhere";
  EXPECT_EQ(refusal(emulator_setup(c), one), "emulator (test.yaml): slave axis 0: no bus named 'nowhere'");
  c = make_config(2);
  c.plant.joints = 1;
  EXPECT_EQ(refusal(emulator_setup(c), one),
            "emulator (test.yaml): the plant has 1 joints but the devices have 2 axes per side");
  c = make_config(1, true);  // two buses, one endpoint
  EXPECT_EQ(refusal(emulator_setup(c), one), "emulator (test.yaml): 2 buses configured but 1 given");
}

// A setup built by hand has not been through the config reader: the emulator checks it itself.
TEST(DeviceEmulator, RefusesInconsistentSetups) {
  MemoryBus bus;
  drivers::CanBus* end = &bus.add_endpoint(named("emu"));
  const std::span<drivers::CanBus* const> one(&end, 1);
  EXPECT_EQ(refusal(make_setup(), one), "no exception");
  EmulatorSetup setup = make_setup();
  setup.force_sensor->sensor.node = 11;
  EXPECT_EQ(refusal(setup, one),
            "emulator (hand-made): slave axis 0 and the force sensor share node 11 on bus 'can' (emu)");
  setup = make_setup();
  setup.source.clear();
  setup.force_sensor->bus = "other";
  EXPECT_EQ(refusal(setup, one), "emulator: force sensor: no bus named 'other'");
  setup = make_setup();
  setup.slave.push_back(setup.slave.front());
  setup.slave.back().node = 3;
  EXPECT_EQ(refusal(setup, one),
            "emulator (hand-made): 1 master and 2 slave axes; each side needs one per joint (>= 1), or none when "
            "another process drives it");
  setup = make_setup();
  setup.master.clear();
  setup.slave.clear();
  EXPECT_EQ(refusal(setup, one),
            "emulator (hand-made): 0 master and 0 slave axes; each side needs one per joint (>= 1), or none when "
            "another process drives it");
  setup = make_setup();
  setup.period_s = 0.0;
  EXPECT_EQ(refusal(setup, one), "emulator (hand-made): the control period must be > 0");
  setup = make_setup();
  setup.master[0].units.rated_torque_mnm = 0.4;
  EXPECT_EQ(refusal(setup, one),
            "emulator (hand-made): master axis 0: rated_torque_mnm must be 1..4294967295 (object 0x6076 is u32 "
            "mN·m)");
  setup = make_setup();
  setup.buses.clear();
  EXPECT_EQ(refusal(setup, {}), "emulator (hand-made): no buses configured");
  // The same node on two buses is two devices.
  MemoryBus second;
  drivers::CanBus* ends[] = {end, &second.add_endpoint(named("emu2"))};
  setup = make_setup();
  setup.buses.push_back("other");
  setup.slave[0].bus = "other";
  setup.slave[0].node = 1;
  EXPECT_EQ(refusal(setup, ends), "no exception");
}

// The node-id rule that config's reader and the emulator share (drivers/canopen/node_ids.hpp).
TEST(NodeIds, TheFirstRepeatedClaimOnOneBusWithTheClaimItRepeats) {
  using drivers::canopen::find_node_clash;
  using drivers::canopen::NodeClaim;
  using drivers::canopen::NodeClash;
  static constexpr NodeClaim unique[] = {{0, 1}, {0, 2}, {1, 1}, {1, 2}};
  EXPECT_FALSE(find_node_clash(unique));
  EXPECT_FALSE(find_node_clash({}));
  const NodeClaim clashes[] = {{0, 1}, {0, 2}, {1, 2}, {0, 2}, {0, 1}};
  EXPECT_EQ(find_node_clash(clashes), (NodeClash{1, 3}));
  static_assert(find_node_clash(std::span<const NodeClaim>(unique)) == std::nullopt);
}

// ---- the clients' failure messages --------------------------------------------------------------

TEST(DeviceEmulatorFailures, NodeThatDoesNotBoot) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.emulator().master_drive(0).faults().boot_up = false;
  daemon.begin_startup();
  ASSERT_TRUE(daemon.any_failed(3000));
  EXPECT_EQ(daemon.master(0).failure().reason, FailureReason::no_boot_up);
  EXPECT_EQ(daemon.master(0).failure_message(),
            "node 1 (master axis 0): no boot-up within 2000 ms after NMT reset communication");
  EXPECT_EQ(daemon.emulator().master_drive(0).nmt_state(), NmtState::boot_up);
}

TEST(DeviceEmulatorFailures, SdoAbort) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.emulator().slave_drive(0).faults().abort_sdo_index = 0x1017;
  daemon.emulator().slave_drive(0).faults().abort_sdo_code = drivers::canopen::sdo_abort::value_range;
  daemon.begin_startup();
  ASSERT_TRUE(daemon.any_failed(1000));
  EXPECT_EQ(daemon.slave(0).failure().reason, FailureReason::sdo_abort);
  EXPECT_EQ(daemon.slave(0).failure_message(),
            "node 11 (slave axis 0): SDO write 0x1017:00 = 100 refused: abort 0x06090030 value range of "
            "parameter exceeded");
}

TEST(DeviceEmulatorFailures, FaultDuringOperation) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  daemon.set_slave_torque(0, 200);
  for (int k = 0; k < 10; ++k) daemon.step();
  daemon.emulator().slave_drive(0).inject_fault(0x2310, daemon.now());
  EXPECT_EQ(daemon.emulator().slave_drive(0).applied_torque_per_mille(), 0);
  ASSERT_TRUE(daemon.any_failed(10));
  EXPECT_EQ(daemon.slave(0).failure().reason, FailureReason::drive_fault);
  EXPECT_EQ(daemon.slave(0).failure_message(),
            "node 11 (slave axis 0): fault during operation enabled (statusword 0x0218); last EMCY 0x2310 "
            "continuous over-current (error register 0x03, vendor 00 00 00 00 00)");
}

TEST(DeviceEmulatorFailures, FaultOnEnable) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.emulator().master_drive(0).faults().fault_on_enable = true;
  daemon.begin_startup();
  ASSERT_TRUE(daemon.any_failed(3000));
  EXPECT_EQ(daemon.master(0).failure().reason, FailureReason::drive_fault);
  EXPECT_EQ(daemon.master(0).failure().step, DriveStep::enable_operation);
}

TEST(DeviceEmulatorFailures, HeartbeatsStop) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  for (int k = 0; k < 200; ++k) daemon.step();  // a heartbeat in NMT operational
  daemon.emulator().master_drive(0).faults().heartbeat = false;
  ASSERT_TRUE(daemon.any_failed(1000));
  EXPECT_EQ(daemon.master(0).failure().reason, FailureReason::heartbeat_lost);
  EXPECT_EQ(daemon.master(0).failure_message(),
            "node 1 (master axis 0): heartbeat lost during operation enabled: none within 300 ms (last NMT "
            "state operational)");
}

TEST(DeviceEmulatorFailures, RefusedModeOfOperation) {
  config::TeleopdConfig c = make_config(1);
  Daemon daemon(c);
  daemon.step();
  // A client that asks for cyclic synchronous position (8): the emulator implements CST only.
  drivers::cia402::DriveConfig d = drive_config(c, true, 0);
  d.mode_of_operation = 8;
  DriveClient client(d);
  ASSERT_TRUE(client.begin_startup(daemon.now()));
  daemon.talks = false;
  daemon.log.clear();  // the power-on boot-up came before the client started
  for (int k = 0; k < 100 && !client.failed(); ++k) {
    for (const CanFrame& frame : client.poll(daemon.now())) (void)daemon.daemon_end(0).send(frame);
    daemon.step();
    for (const CanFrame& frame : daemon.log) client.on_frame(frame, daemon.now());
    daemon.log.clear();
  }
  ASSERT_TRUE(client.failed());
  EXPECT_EQ(client.failure_message(),
            "node 1 (master axis 0): SDO write 0x6060:00 = 8 refused: abort 0x06090030 value range of "
            "parameter exceeded");
}

// ---- the daemon goes away and comes back --------------------------------------------------------

TEST(DeviceEmulator, StopsTheMotorsWhenTheDaemonDisappearsAndBootsWhenItReturns) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  daemon.set_slave_torque(0, 300);
  // Long enough for a master heartbeat to arm the drives' consumers (CiA 301: the first one after
  // 0x1016 is written starts the monitoring).
  for (int k = 0; k < 100; ++k) daemon.step();
  ASSERT_EQ(daemon.emulator().slave_drive(0).applied_torque_per_mille(), 300);

  // The daemon dies: no SYNC, no heartbeat, no RPDO. The RPDO deadline trips first (3 ms,
  // 0x1400:05; before the SYNC monitor's 20 ms)...
  daemon.sends_sync = false;
  daemon.sends_heartbeat = false;
  daemon.talks = false;
  daemon.emcys.clear();
  for (int k = 0; k < 5; ++k) daemon.step();
  DriveNode& slave = daemon.emulator().slave_drive(0);
  EXPECT_EQ(slave.drive_state(), DriveState::fault);
  EXPECT_EQ(slave.fault_cause(), FaultCause::rpdo_timeout);
  EXPECT_EQ(slave.applied_torque_per_mille(), 0);
  EXPECT_EQ(daemon.emulator().slave_torque()[0], 0.0);
  // ...then the heartbeat consumer (200 ms after the last master heartbeat), in fault too; the
  // SYNC monitor has nothing left to stop.
  for (int k = 0; k < 250; ++k) daemon.step();
  EXPECT_EQ(slave.fault_cause(), FaultCause::heartbeat_lost);
  std::vector<std::uint16_t> slave_codes;
  for (const auto& emcy : daemon.emcys) {
    if (emcy.node == 11) slave_codes.push_back(emcy.error_code);
  }
  EXPECT_EQ(slave_codes, (std::vector<std::uint16_t>{emcy_code::rpdo_timeout, emcy_code::heartbeat_lost}));
  // No SYNC, yet the plant follows the clock (the motors are off, the user still moves).
  const double before = daemon.emulator().plant().time();
  const std::uint64_t caught_up = daemon.emulator().counters().catch_up_periods;
  for (int k = 0; k < 50; ++k) daemon.step();
  EXPECT_NEAR(daemon.emulator().plant().time() - before, 0.050, 1e-9);
  EXPECT_EQ(daemon.emulator().counters().catch_up_periods - caught_up, 50U);

  // A new daemon: reset communication, boot-up, configuration, fault reset, enable.
  daemon.sends_sync = true;
  daemon.sends_heartbeat = true;
  daemon.talks = true;
  daemon.make_clients();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  EXPECT_EQ(slave.drive_state(), DriveState::operation_enabled);
  EXPECT_EQ(slave.error_register(), 0);
  EXPECT_GE(slave.counters().boot_ups_sent, 2U);
}

// ---- stalls of the daemon: the plant follows the clock ----------------------------------------

// A stall of the daemon right after its RPDOs: nothing comes for 20 ms. The motors go on with the
// torques they latched until the drives' RPDO deadline (3 ms after the last RPDO1, 0x1400:05)
// cuts them, and the plant integrates exactly that when the next SYNC shows it the time that
// passed: the held torque up to the deadline (split inside a period where the deadline falls
// there), zero after, 21 periods in all. The drives fault with EMCY 0x8250 when they notice.
TEST(DeviceEmulator, AStallAdvancesThePlantByTheClockWithTheTorqueHeldUntilTheDeadline) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  daemon.set_slave_torque(0, 300);
  for (int k = 0; k < 100; ++k) daemon.step();
  ASSERT_EQ(daemon.emulator().slave_drive(0).applied_torque_per_mille(), 300);
  // The last RPDO1 before the stall leaves 0.4 ms into the period (the deadline then ends inside one).
  const std::int64_t sync_ns = daemon.now();
  const std::int64_t rpdo_ns = sync_ns + 400'000;
  daemon.bus(0).set_time_ns(rpdo_ns);
  for (int j = 0; j < 2; ++j) {
    DriveClient& client = j == 0 ? daemon.master(0) : daemon.slave(0);
    (void)daemon.daemon_end(0).send(
        client.cyclic().command_frame(drivers::cia402::controlword::enable_operation, j == 0 ? 0 : 300));
  }
  Plant reference = daemon.emulator().plant();
  const JointVector master = daemon.emulator().master_torque();
  const JointVector held = daemon.emulator().slave_torque();
  const JointVector zero = JointVector::Zero(1);
  ASSERT_GT(held[0], 0.0);
  // The stall: 20 ms without a frame from the daemon.
  daemon.talks = false;
  const std::uint64_t periods = daemon.emulator().counters().periods;
  const std::size_t emcys = daemon.emcys.size();
  for (int k = 0; k < 20; ++k) {
    daemon.sends_sync = false;
    daemon.sends_heartbeat = false;
    daemon.step();
  }
  daemon.sends_sync = true;
  daemon.step();  // the SYNC after the stall (the emulator has caught up meanwhile)
  for (int k = 0; k < 3; ++k) reference.advance(master, held, 1e-3);
  reference.advance(master, held, static_cast<double>(400'000) * 1e-9);
  reference.advance(master, zero, static_cast<double>(600'000) * 1e-9);
  for (int k = 0; k < 17; ++k) reference.advance(master, zero, 1e-3);
  EXPECT_EQ(daemon.emulator().counters().periods - periods, 21U);
  EXPECT_GE(daemon.emulator().counters().catch_up_periods, 20U);
  EXPECT_DOUBLE_EQ(daemon.emulator().plant().time(), reference.time());
  EXPECT_EQ(daemon.emulator().plant().slave_position()[0], reference.slave_position()[0]);
  EXPECT_EQ(daemon.emulator().plant().energy().slave_actuator, reference.energy().slave_actuator);
  EXPECT_EQ(daemon.emulator().plant().energy().slave_friction(), reference.energy().slave_friction());
  DriveNode& slave = daemon.emulator().slave_drive(0);
  EXPECT_EQ(slave.drive_state(), DriveState::fault);
  EXPECT_EQ(slave.fault_cause(), FaultCause::rpdo_timeout);
  EXPECT_EQ(slave.last_emcy_code(), emcy_code::rpdo_timeout);
  EXPECT_NE(slave.error_register() & 0x10U, 0U);  // communication error
  std::vector<std::uint16_t> codes;
  for (std::size_t i = emcys; i < daemon.emcys.size(); ++i) codes.push_back(daemon.emcys[i].error_code);
  EXPECT_EQ(codes, (std::vector<std::uint16_t>{emcy_code::rpdo_timeout, emcy_code::rpdo_timeout}));  // both drives
  EXPECT_TRUE(daemon.slave(0).failed());  // the client saw the fault in TPDO1
}

// A stall shorter than the deadline changes nothing but the time: the torque acted throughout,
// the drives stay enabled.
TEST(DeviceEmulator, AStallShorterThanTheDeadlineKeepsTheDrivesEnabled) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  daemon.set_slave_torque(0, 300);
  for (int k = 0; k < 100; ++k) daemon.step();
  Plant reference = daemon.emulator().plant();
  const JointVector master = daemon.emulator().master_torque();
  const JointVector held = daemon.emulator().slave_torque();
  daemon.talks = false;
  daemon.sends_sync = false;
  daemon.step();  // 2 ms without SYNC and RPDO: within the 3 ms deadline
  daemon.talks = true;
  daemon.sends_sync = true;
  daemon.step();
  for (int k = 0; k < 2; ++k) reference.advance(master, held, 1e-3);
  EXPECT_EQ(daemon.emulator().plant().slave_position()[0], reference.slave_position()[0]);
  EXPECT_EQ(daemon.emulator().slave_drive(0).drive_state(), DriveState::operation_enabled);
  EXPECT_EQ(daemon.emulator().slave_drive(0).fault_cause(), FaultCause::none);
  for (int k = 0; k < 100; ++k) daemon.step();
  EXPECT_FALSE(daemon.slave(0).failed()) << daemon.failures();
}

// teleopd with role slave: the emulator has the slave's drives and sensor only. The plant still
// integrates both sides, the master side without a drive (zero torque, never any frame).
TEST(DeviceEmulator, OneSideOnlyEmulatesThatSidesDevices) {
  config::TeleopdConfig c = make_config(1);
  c.devices.master.clear();
  Daemon daemon(c);
  EXPECT_EQ(daemon.emulator().describe(),
            "bus 'can' (emulator-can): slave axis 0 = node 11, force sensor = node 20 (1 axis)\n");
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  daemon.set_slave_torque(0, 200);
  for (int k = 0; k < 300; ++k) daemon.step();
  const Plant& plant = daemon.emulator().plant();
  EXPECT_DOUBLE_EQ(daemon.emulator().slave_torque()[0], 0.2);
  EXPECT_GT(plant.energy().slave_actuator, 0.0);  // the slave's drive pushed its joint
  EXPECT_EQ(plant.energy().master_actuator, 0.0);  // nothing drives the master side
  EXPECT_EQ(daemon.emulator().master_torque()[0], 0.0);
  const drivers::cia402::UnitConverter units(daemon.config().devices.slave[0].units);
  EXPECT_NEAR(units.position(daemon.slave(0).cyclic().feedback().position_counts), plant.slave_position()[0],
              encoder_bound(daemon.config()));
  EXPECT_NE(plant.slave_position()[0], 0.0);
  for (const CanFrame& f : daemon.log) EXPECT_NE(f.id & 0x7FU, 1U) << "a frame of node 1 (no master drive)";
  EXPECT_EQ(daemon.emulator().counters().rejected, 0U);
  EXPECT_EQ(daemon.emulator_allocations, 0U);
}

// ---- exact stepping, determinism, allocations ---------------------------------------------------

TEST(DeviceEmulator, OneSyncAdvancesThePlantOnePeriodWithTheLatchedTorques) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  Plant reference = daemon.emulator().plant();
  for (int k = 0; k < 500; ++k) {
    daemon.set_slave_torque(0, static_cast<std::int16_t>(std::lround(400 * std::sin(0.01 * k))));
    // What the drives apply now is what the next SYNC integrates over the period that ends.
    reference.advance(daemon.emulator().master_torque(), daemon.emulator().slave_torque(), 1e-3);
    daemon.step();
    ASSERT_EQ(daemon.emulator().plant().slave_position()[0], reference.slave_position()[0]) << k;
    ASSERT_EQ(daemon.emulator().plant().time(), reference.time());
  }
  EXPECT_EQ(daemon.emulator().plant().energy().slave_actuator, reference.energy().slave_actuator);
  EXPECT_NE(reference.energy().slave_actuator, 0.0);
}

// A SYNC late by more than half a period, then the next one on time, 0.4 periods after it: two
// cycles of the daemon, two plant periods. (Merged, the plant's time would fall behind the
// daemon's by a period each time; under a loaded machine's jitter that biased what a calibration
// measured.)
TEST(DeviceEmulator, EachSyncOfABusStepsThePlantOnceHoweverCloseTheyCome) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  for (int k = 0; k < 10; ++k) daemon.step();
  const std::uint64_t periods = daemon.emulator().counters().periods;
  const double time = daemon.emulator().plant().time();
  for (int k = 0; k < 20; ++k) {
    daemon.sync_late_ns = k % 2 == 0 ? 600'000 : 0;
    daemon.step();
  }
  EXPECT_EQ(daemon.emulator().counters().periods - periods, 20U);
  EXPECT_NEAR(daemon.emulator().plant().time() - time, 20e-3, 1e-12);
}

TEST(DeviceEmulator, RunsAreDeterministicForASeedAndDifferAcrossSeeds) {
  const auto run = [](std::uint64_t seed) {
    Daemon daemon(make_config(2), seed);
    daemon.step();
    daemon.begin_startup();
    EXPECT_TRUE(daemon.all_in(DriveStep::operation_enabled));
    for (int k = 0; k < 300; ++k) daemon.step();
    std::vector<std::uint8_t> traffic;
    for (const CanFrame& frame : daemon.log) {
      traffic.push_back(static_cast<std::uint8_t>(frame.id));
      traffic.insert(traffic.end(), frame.data.begin(), frame.data.begin() + frame.size);
    }
    return traffic;
  };
  const auto first = run(7);
  EXPECT_EQ(first, run(7));
  EXPECT_NE(first, run(8));
}

TEST(DeviceEmulator, AllocatesNothingPerCycle) {
  Daemon daemon(make_config(2, true));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  daemon.emulator_allocations = 0;
  for (int k = 0; k < 2000; ++k) {
    daemon.set_slave_torque(k % 2, static_cast<std::int16_t>(k % 500));
    daemon.step();
  }
  EXPECT_EQ(daemon.emulator_allocations, 0U);
  EXPECT_EQ(daemon.emulator().counters().periods, static_cast<std::uint64_t>(daemon.now() / kMs));
}

// ---- malformed and random frames ----------------------------------------------------------------

struct NodeSnapshot {
  NmtState nmt;
  DriveState state;
  std::uint16_t controlword;
  std::int8_t mode;
  std::int16_t target_torque;
  std::uint32_t rated_torque;
  std::uint8_t error_register;
  std::uint16_t heartbeat_ms;
  std::uint32_t consumer;
  bool operator==(const NodeSnapshot&) const = default;
};

NodeSnapshot snapshot(const DriveNode& node) {
  return {node.nmt_state(), node.drive_state(), node.controlword(), node.mode_of_operation(),
          node.target_torque_per_mille(), node.rated_torque_mnm(), node.error_register(),
          node.heartbeat_producer_ms(), node.consumer_heartbeat()};
}

// A frame the emulator would rightly act on: the random test redraws those.
bool is_valid_traffic(const CanFrame& frame, const std::vector<drivers::canopen::NodeId>& drives) {
  if (drivers::canopen::is_sync(frame) || drivers::canopen::decode_nmt(frame) ||
      drivers::canopen::decode_heartbeat(frame)) {
    return true;
  }
  if (const auto sdo = drivers::canopen::decode_sdo(frame)) return sdo->to_server;
  const bool plain = !frame.extended && !frame.remote && !frame.error && !frame.fd;
  for (drivers::canopen::NodeId node : drives) {
    if (plain && frame.id == 0x200U + node && frame.size == 4) return true;  // a real RPDO1
  }
  return false;
}

TEST(DeviceEmulator, CountsAndIgnoresMalformedAndRandomFrames) {
  Daemon daemon(make_config(1));
  daemon.step();
  daemon.begin_startup();
  ASSERT_TRUE(daemon.all_in(DriveStep::operation_enabled)) << daemon.failures();
  DeviceEmulator& emulator = daemon.emulator();
  emulator.poll(daemon.now());  // takes the RPDOs of the last step: from here on only random frames
  const std::vector<drivers::canopen::NodeId> drives{1, 11};
  const NodeSnapshot master_before = snapshot(emulator.master_drive(0));
  const NodeSnapshot slave_before = snapshot(emulator.slave_drive(0));
  const EmulatorCounters before = emulator.counters();
  const double plant_time = emulator.plant().time();

  // Ids the nodes listen to, so that the random frames hit them often.
  const std::uint32_t interesting[] = {0x000, 0x080, 0x201, 0x20B, 0x301, 0x601, 0x60B, 0x614,
                                       0x77F, 0x181, 0x701, 0x581, 0x081, 0x194};
  drivers::SplitMix64 random(20240607);
  constexpr int kFrames = 100'000;
  int redrawn = 0;
  drivers::CanBus& sender = daemon.daemon_end(0);
  for (int i = 0; i < kFrames; ++i) {
    CanFrame frame;
    do {
      frame = CanFrame{};
      const std::uint64_t draw = random.next();
      frame.id = (draw & 1U) != 0 ? interesting[(draw >> 1) % std::size(interesting)]
                                  : static_cast<std::uint32_t>((draw >> 8) & 0x7FFU);
      frame.size = static_cast<std::uint8_t>((draw >> 20) % 9);
      frame.extended = ((draw >> 24) & 0x1F) == 0;
      frame.remote = ((draw >> 29) & 0x1F) == 0;
      const std::uint64_t bytes = random.next();
      for (std::size_t b = 0; b < 8; ++b) frame.data[b] = static_cast<std::uint8_t>(bytes >> (8 * b));
      if (is_valid_traffic(frame, drives)) ++redrawn;
    } while (is_valid_traffic(frame, drives));
    ASSERT_EQ(sender.send(frame), drivers::SendStatus::sent);
    if (i % 200 == 199) {
      emulator.poll(daemon.now());  // time stands still: no timer fires
      drivers::ReceivedFrame received;
      while (sender.receive(received, 0) == drivers::ReceiveStatus::frame) {
      }
    }
  }
  emulator.poll(daemon.now());
  const EmulatorCounters& after = emulator.counters();
  EXPECT_EQ(after.frames_received - before.frames_received, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ((after.rejected - before.rejected) + (after.unclaimed - before.unclaimed),
            static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(after.handled, before.handled);
  EXPECT_EQ(after.syncs, before.syncs);
  EXPECT_GT(after.rejected - before.rejected, 10'000U);  // the nodes saw plenty of them
  EXPECT_GT(redrawn, 0);
  EXPECT_EQ(snapshot(emulator.master_drive(0)), master_before);
  EXPECT_EQ(snapshot(emulator.slave_drive(0)), slave_before);
  EXPECT_EQ(emulator.plant().time(), plant_time);

  // Error frames are counted apart; and the drives carry on as before.
  daemon.bus(0).inject_error_frame([] {
    CanFrame error;
    error.error = true;
    error.id = 0x004;  // CAN_ERR_CRTL
    error.size = 8;
    return error;
  }());
  daemon.step();
  EXPECT_EQ(emulator.counters().error_frames, 1U);
  for (int k = 0; k < 50; ++k) daemon.step();
  EXPECT_EQ(daemon.failures(), "");
  EXPECT_EQ(emulator.slave_drive(0).drive_state(), DriveState::operation_enabled);
}

}  // namespace
}  // namespace teleop::sim
