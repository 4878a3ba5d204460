// teleopd's drive client (settings from the real config code, check_device on) against the emulator
// over the MemoryBus, one real-drive quirk (sim/drive_quirks.hpp) at a time: the tolerated ones
// reach operation enabled and stay there, the others are refused with the message that names the
// cause (issue 12).
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"

namespace teleop::sim {
namespace {

using drivers::cia402::DriveClient;
using drivers::cia402::DriveStep;
using drivers::cia402::FailureReason;
constexpr std::int64_t kMs = 1'000'000;

// One joint, master node 1 and slave node 11 on one emulated bus; `master_extra` goes into the
// master axis (identity:, sdo:).
config::TeleopdConfig one_joint(const std::string& master_extra = "") {
  return config::parse_teleopd_config(
      "joints: 1\n"
      "buses: [{name: can, interface: sim, max_load: 0.9}]\n"
      "devices:\n"
      "  master:\n"
      "    axes:\n"
      "      - bus: can\n"
      "        node: 1\n"
      "        counts_per_unit: 1.0e7\n"
      "        rated_torque_mnm: 1000\n" +
          master_extra +
          "  slave: {axes: [{bus: can, node: 11, counts_per_unit: 1.0e7, rated_torque_mnm: 1000, limits: off}]}\n"
          "safety: {max_missed_cycles: 3, max_position_error: 0.5, max_velocity: 5.0, min_tank_energy: 0.0, "
          "drive_deadline_ms: 3}\n",
      "quirks.yaml");
}

// The daemon's start-up loop (drive.hpp) for the two clients: SYNC, master heartbeat, emulator,
// frames to the clients, the clients' frames back; RPDO1 with zero torque once enabled.
class Rig {
 public:
  Rig(const config::TeleopdConfig& cfg, const DriveQuirks& master_quirks, const DriveIdentity& master_identity = {})
      : cfg_(cfg) {
    daemon_end_ = &bus_.add_endpoint(endpoint("teleopd"));
    drivers::CanBus* emulator_end = &bus_.add_endpoint(endpoint("emulator"));
    EmulatorSetup setup = emulator_setup(cfg_);
    setup.master[0].quirks = master_quirks;
    setup.master[0].identity = master_identity;
    emulator_ = std::make_unique<DeviceEmulator>(setup, std::span<drivers::CanBus* const>(&emulator_end, 1));
    clients_.push_back(std::make_unique<DriveClient>(cfg_.drive_config(true, 0)));
    clients_.push_back(std::make_unique<DriveClient>(cfg_.drive_config(false, 0)));
  }

  DriveClient& master() { return *clients_[0]; }
  DriveClient& slave() { return *clients_[1]; }
  std::int64_t now() const { return now_; }

  void start() {
    for (auto& c : clients_) ASSERT_TRUE(c->begin_startup(now_));
  }
  void step() {
    now_ += kMs;
    bus_.set_time_ns(now_);
    const auto& ids = cfg_.canopen.cob_ids;
    (void)daemon_end_->send(drivers::canopen::encode_sync(ids));
    if (now_ >= next_heartbeat_ns_) {
      (void)daemon_end_->send(drivers::canopen::encode_heartbeat(
          {cfg_.canopen.master_node, drivers::canopen::NmtState::operational}, ids));
      next_heartbeat_ns_ = now_ + std::int64_t{cfg_.canopen.master_heartbeat_ms} * kMs;
    }
    emulator_->poll(now_);
    for (auto& c : clients_) c->cyclic().begin_cycle();
    drivers::ReceivedFrame received;
    while (daemon_end_->receive(received, 0) == drivers::ReceiveStatus::frame) {
      for (auto& c : clients_) c->on_frame(received.frame, now_);
      if (master().step() == DriveStep::operation_enabled) master_statuswords |= master().cyclic().feedback().statusword;
    }
    for (auto& c : clients_) {
      for (const auto& frame : c->poll(now_)) (void)daemon_end_->send(frame);
      if (c->step() == DriveStep::operation_enabled) {
        (void)daemon_end_->send(c->cyclic().command_frame(drivers::cia402::controlword::enable_operation, 0));
      }
    }
  }
  // Until the master rests (enabled or failed), at most `ms` periods.
  void run_master(int ms) {
    for (int i = 0; i < ms && (master().busy() || master().step() == DriveStep::idle); ++i) step();
  }
  void run(int ms) {
    for (int i = 0; i < ms; ++i) step();
  }

  std::uint16_t master_statuswords = 0;  // OR of every statusword seen while enabled

 private:
  static drivers::MemoryEndpointOptions endpoint(const std::string& name) {
    drivers::MemoryEndpointOptions o;
    o.name = name;
    o.queue_capacity = 1024;
    return o;
  }
  config::TeleopdConfig cfg_;
  drivers::MemoryBus bus_;
  drivers::CanBus* daemon_end_ = nullptr;
  std::unique_ptr<DeviceEmulator> emulator_;
  std::vector<std::unique_ptr<DriveClient>> clients_;
  std::int64_t now_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
};

TEST(DriveQuirksClient, TheEmulatorIsADriveWithCstAndAnIdentity) {
  Rig rig(one_joint(), {}, {0xFB, 0x6305'0000, 0x0170'0000, 0x1234});
  rig.start();
  rig.run_master(3000);
  ASSERT_EQ(rig.master().step(), DriveStep::operation_enabled) << rig.master().failure_message();
  EXPECT_EQ(DriveClient::describe_identity(rig.master().config(), rig.master().identity()),
            "node 1 (master axis 0): device type 0x00020192 (CiA 402), supported modes cyclic synchronous torque "
            "(cst), vendor 0x000000FB, product 0x63050000, revision 0x01700000, serial 0x00001234");
}

TEST(DriveQuirksClient, StatusBitsThatAreNoFailuresAreToleratedForSeconds) {
  DriveQuirks q;
  q.warning_toggle = true;
  q.manufacturer_bits = true;
  q.target_reached = true;
  q.internal_limit = true;
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(3000);
  ASSERT_EQ(rig.master().step(), DriveStep::operation_enabled) << rig.master().failure_message();
  rig.run(3000);
  EXPECT_EQ(rig.master().step(), DriveStep::operation_enabled) << rig.master().failure_message();
  // Warning 7, manufacturer 8, 14, 15, target reached 10, internal limit 11 all were seen.
  EXPECT_EQ(rig.master_statuswords & 0xCD80, 0xCD80);
}

TEST(DriveQuirksClient, SlowTransitionsWithinTheStateTimeout) {
  DriveQuirks q;
  q.slow_transitions_ms = 300;  // state_timeout_ms 500 (the default)
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(5000);
  EXPECT_EQ(rig.master().step(), DriveStep::operation_enabled) << rig.master().failure_message();
  EXPECT_GE(rig.now(), 3 * 300 * kMs);
}

TEST(DriveQuirksClient, FaultAtPowerOnThatStaysGivesTheErrorCodeInWords) {
  DriveQuirks q;
  q.fault_at_power_on = 0x7121;
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(3000);
  ASSERT_TRUE(rig.master().failed());
  EXPECT_EQ(rig.master().failure().reason, FailureReason::fault_not_cleared);
  EXPECT_EQ(rig.master().failure().error_code, 0x7121);
  const std::string message = rig.master().failure_message();
  EXPECT_EQ(message.rfind("node 1 (master axis 0): fault reset did not clear the fault within 500 ms (statusword "
                          "0x0218); error code (0x603F) 0x7121 motor blocked",
                          0),
            0U)
      << message;
  EXPECT_EQ(rig.slave().step(), DriveStep::operation_enabled) << "the other drive is not affected";
}

TEST(DriveQuirksClient, FaultAtPowerOnThatOneResetClears) {
  DriveQuirks q;
  q.fault_at_power_on = 0x7121;
  q.fault_clearable = true;
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(3000);
  EXPECT_EQ(rig.master().step(), DriveStep::operation_enabled) << rig.master().failure_message();
}

TEST(DriveQuirksClient, RemoteClearIsNotUnderNetworkControl) {
  DriveQuirks q;
  q.remote_clear = true;
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(3000);
  EXPECT_EQ(rig.master().failure().reason, FailureReason::not_remote);
  EXPECT_NE(rig.master().failure_message().find("not under network control"), std::string::npos)
      << rig.master().failure_message();
}

TEST(DriveQuirksClient, VoltageMissingNamesSto) {
  DriveQuirks q;
  q.voltage_missing = true;
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(3000);
  EXPECT_EQ(rig.master().failure().reason, FailureReason::voltage_missing);
  EXPECT_GE(rig.master().failure().waited_ns, 500 * kMs) << "waited the state timeout";
  EXPECT_NE(rig.master().failure_message().find("STO (safe torque off)"), std::string::npos)
      << rig.master().failure_message();
}

TEST(DriveQuirksClient, LateBootUpWithinTheBootTimeout) {
  DriveQuirks q;
  q.late_boot_ms = 1500;  // boot_timeout_ms 2000 (the default)
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(5000);
  EXPECT_EQ(rig.master().step(), DriveStep::operation_enabled) << rig.master().failure_message();
  EXPECT_GE(rig.now(), 1500 * kMs);
}

TEST(DriveQuirksClient, NoCstIsRefusedAtBootListingTheModes) {
  DriveQuirks q;
  q.no_cst = true;
  Rig rig(one_joint(), q);
  rig.start();
  rig.run_master(3000);
  EXPECT_EQ(rig.master().failure().reason, FailureReason::mode_not_supported);
  EXPECT_EQ(rig.master().failure_message(),
            "node 1 (master axis 0): does not support cyclic synchronous torque (cst) (mode 10): 0x6502 supported "
            "drive modes is 0x00000180: cyclic synchronous position (csp), cyclic synchronous velocity (csv)");
}

TEST(DriveQuirksClient, IdentityMismatchAgainstTheEmulatedDrive) {
  Rig rig(one_joint("        identity: {vendor: 0xFB, product: 0x63050001}\n"), {}, {0xFB, 0x6305'0000, 1, 7});
  rig.start();
  rig.run_master(3000);
  EXPECT_EQ(rig.master().failure_message(),
            "node 1 (master axis 0): identity product (0x1018:02): expected 0x63050001, found 0x63050000");
}

TEST(DriveQuirksClient, SdoEntriesAreWrittenAndReadBackOrRefusedWithTheirLine) {
  // 0x6072 max torque is read-write in the emulator: accepted and read back.
  Rig ok(one_joint("        sdo: [{index: 0x6072, type: u16, value: 800}]\n"), {});
  ok.start();
  ok.run_master(3000);
  EXPECT_EQ(ok.master().step(), DriveStep::operation_enabled) << ok.master().failure_message();
  // 0x6041 (the statusword) is read-only: refused with the entry's line and the abort in words.
  Rig refused(one_joint("        sdo: [{index: 0x6041, type: u16, value: 1}]\n"), {});
  refused.start();
  refused.run_master(3000);
  EXPECT_EQ(refused.master().failure_message(),
            "node 1 (master axis 0): sdo entry 0 at quirks.yaml:10:15 (devices.master.axes[0].sdo[0]): SDO write "
            "0x6041:00 = 1 refused: abort 0x06010002 attempt to write a read only object");
}

}  // namespace
}  // namespace teleop::sim
