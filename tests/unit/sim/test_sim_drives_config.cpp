// `sim.drives` in a teleopd configuration: read (identity, quirks), refused with file:line when
// wrong, and carried by emulator_setup() into the emulated drives, which then act on it.
#include <gtest/gtest.h>

#include <array>
#include <fstream>
#include <sstream>
#include <string>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/emulator_config.hpp"

namespace teleop::sim {
namespace {

std::string lab_config() {
  std::ifstream in(std::string(TELEOP_CONFIG_EXAMPLES_DIR) + "/lab-2dof.yaml");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

const std::string kDrives =
    "sim:\n"
    "  drives:\n"
    "    - node: 2\n"
    "      identity: {vendor: 0x9A, product: 0x30402, revision: 0x20001, serial: 1234}\n"
    "      quirks: {voltage_missing: true, slow_transitions_ms: 80, fault_at_power_on: 0x7305,\n"
    "               fault_clearable: true, late_boot_ms: 250, no_cst: true, remote_clear: false,\n"
    "               warning_toggle: true, manufacturer_bits: true, target_reached: true, internal_limit: true}\n"
    "    - {node: 3, bus: can1}\n";

std::string refusal(const std::string& drives) {
  try {
    (void)config::parse_teleopd_config(lab_config() + drives, "lab.yaml");
  } catch (const config::ConfigError& error) {
    return error.what();
  }
  return "accepted";
}

TEST(SimDrivesConfig, ReadsIdentityAndQuirks) {
  const config::TeleopdConfig cfg = config::parse_teleopd_config(lab_config() + kDrives, "lab.yaml");
  ASSERT_EQ(cfg.sim_drives.size(), 2U);
  const SimDriveSettings& d = cfg.sim_drives[0];
  EXPECT_EQ(d.node, 2);
  EXPECT_EQ(d.identity, (DriveIdentity{0x9A, 0x30402, 0x20001, 1234}));
  EXPECT_TRUE(d.quirks.voltage_missing);
  EXPECT_EQ(d.quirks.slow_transitions_ms, 80U);
  EXPECT_EQ(d.quirks.fault_at_power_on, 0x7305);
  EXPECT_TRUE(d.quirks.fault_clearable);
  EXPECT_EQ(d.quirks.late_boot_ms, 250U);
  EXPECT_TRUE(d.quirks.no_cst);
  EXPECT_FALSE(d.quirks.remote_clear);
  EXPECT_TRUE(d.quirks.warning_toggle && d.quirks.manufacturer_bits && d.quirks.target_reached &&
              d.quirks.internal_limit);
  EXPECT_NE(d.where.find("lab.yaml:"), std::string::npos);
  EXPECT_EQ(cfg.sim_drives[1].bus, "can1");
  EXPECT_EQ(cfg.sim_drives[1].quirks, DriveQuirks{});
  EXPECT_EQ(cfg.sim_drives[1].identity, DriveIdentity{});
}

TEST(SimDrivesConfig, RefusesWithLocation) {
  const auto has = [](const std::string& message, const std::string& part) {
    return message.find(part) != std::string::npos;
  };
  std::string m = refusal("sim:\n  drives:\n    - {node: 9}\n");
  EXPECT_TRUE(has(m, "sim.drives[0].node")) << m;
  EXPECT_TRUE(has(m, "expected the node id of a master or slave axis")) << m;
  m = refusal("sim:\n  drives:\n    - {node: 2, bus: can1}\n");
  EXPECT_TRUE(has(m, "expected the node id of a master or slave axis on that bus")) << m;
  m = refusal("sim:\n  drives:\n    - {node: 2, quirks: {sto_low: true}}\n");
  EXPECT_TRUE(has(m, "sto_low")) << m;
  m = refusal("sim:\n  drives:\n    - {node: 2, quirks: {fault_at_power_on: 5}}\n");
  EXPECT_TRUE(has(m, "fault_at_power_on")) << m;
  m = refusal("sim:\n  drives:\n    - {node: 2, quirks: {fault_clearable: true}}\n");
  EXPECT_TRUE(has(m, "fault_at_power_on as well")) << m;
  m = refusal("sim:\n  drives:\n    - {node: 2}\n    - {node: 2}\n");
  EXPECT_TRUE(has(m, "one entry per drive")) << m;
  m = refusal("sim:\n  drives:\n    - {node: 2, identity: {vendor: -1}}\n");
  EXPECT_TRUE(has(m, "vendor")) << m;
}

TEST(SimDrivesConfig, ReachesTheEmulatedDrive) {
  const config::TeleopdConfig cfg = config::parse_teleopd_config(lab_config() + kDrives, "lab.yaml");
  const EmulatorSetup setup = emulator_setup(cfg);
  ASSERT_EQ(setup.master.size(), 2U);
  EXPECT_EQ(setup.master[1].node, 2);
  EXPECT_TRUE(setup.master[1].quirks.no_cst);
  EXPECT_EQ(setup.master[1].identity.vendor, 0x9AU);
  EXPECT_EQ(setup.master[0].quirks, DriveQuirks{});
  // The drive itself: late boot-up (nothing at power-on), then in fault with 0x7305.
  std::array<drivers::MemoryBus, 2> memory;
  std::array<drivers::CanBus*, 2> buses{&memory[0].add_endpoint({}), &memory[1].add_endpoint({})};
  DeviceEmulator emulator(setup, buses);
  emulator.poll(0);
  EXPECT_EQ(emulator.master_drive(1).nmt_state(), drivers::canopen::NmtState::boot_up);
  EXPECT_EQ(emulator.master_drive(0).nmt_state(), drivers::canopen::NmtState::pre_operational);
  emulator.poll(251'000'000);
  EXPECT_EQ(emulator.master_drive(1).nmt_state(), drivers::canopen::NmtState::pre_operational);
  EXPECT_EQ(emulator.master_drive(1).error_code(), 0x7305);
  EXPECT_EQ(emulator.master_drive(1).options().identity.serial, 1234U);
}

}  // namespace
}  // namespace teleop::sim
