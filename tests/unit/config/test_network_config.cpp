// `role:` and the `network:` section (network_config.hpp, issue 14). The refusals are in the bad
// corpus (bad/role_unknown.yaml, bad/network_*.yaml).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "teleop/config/network_config.hpp"
#include "teleop/config/teleopd_config.hpp"

namespace teleop::config {
namespace {

std::string paper_text() {
  std::ifstream in(std::filesystem::path(TELEOP_CONFIG_EXAMPLES_DIR) / "paper-sim.yaml");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// paper-sim.yaml as one side's config: with role master or slave, devices: has that side's only.
std::string side_text(Role role) {
  std::string text = paper_text();
  const std::size_t master = text.find("  master:\n    axes:"), slave = text.find("  slave:\n    axes:");
  const std::size_t end = text.find("\ncanopen:");
  if (role == Role::master) return text.erase(slave, end + 1 - slave);  // the slave and its force sensor
  return text.erase(master, slave - master);
}

const std::string kMasterNetwork =
    "role: master\n"
    "network:\n"
    "  domain_id: 42\n"
    "  partition: lab_a\n"
    "  topic_prefix: lab_a/arm\n"
    "  timeout_ms: 50\n"
    "  state: {reliability: best_effort, depth: 1}\n"
    "  energy: {reliability: reliable, depth: 128}\n";

TEST(Network, LocalIsTheDefaultAndNeedsNoSection) {
  const TeleopdConfig c = parse_teleopd_config(paper_text(), "paper-sim.yaml");
  EXPECT_EQ(c.role, Role::local);
  EXPECT_FALSE(link_role(c.role).has_value());
  EXPECT_EQ(c.network, drivers::NetworkSettings{});
  EXPECT_EQ(describe(c).find("network:"), std::string::npos);  // --check-config says nothing of it
}

TEST(Network, MasterReadsEveryKey) {
  const TeleopdConfig c = parse_teleopd_config(side_text(Role::master) + kMasterNetwork, "m.yaml");
  EXPECT_EQ(c.role, Role::master);
  EXPECT_EQ(link_role(c.role), drivers::LinkRole::master);
  const drivers::NetworkSettings& n = c.network;
  EXPECT_EQ(n.domain_id, 42U);
  EXPECT_EQ(n.partition, "lab_a");
  EXPECT_EQ(n.topic_prefix, "lab_a/arm");
  EXPECT_EQ(n.timeout_ms, 50U);
  EXPECT_EQ(n.state, (drivers::TopicQos{drivers::Reliability::best_effort, 1}));
  EXPECT_EQ(n.energy, (drivers::TopicQos{drivers::Reliability::reliable, 128}));
  const std::string d = describe(c);
  EXPECT_NE(d.find("network: role master, DDS domain 42, partition 'lab_a'; sends rt/lab_a/arm/master/state "
                   "(best_effort, keep last 1) and rt/lab_a/arm/master/energy (reliable, keep last 128), reads the "
                   "slave's; peer timeout 50 ms; config hash 0x"),
            std::string::npos)
      << d;
}

TEST(Network, TheDefaultsAreBestEffortStateAndReliableEnergy) {
  const TeleopdConfig c = parse_teleopd_config(side_text(Role::slave) + "role: slave\nnetwork: {timeout_ms: 20}\n", "s.yaml");
  EXPECT_EQ(c.role, Role::slave);
  EXPECT_EQ(c.network.domain_id, 0U);
  EXPECT_EQ(c.network.partition, "");  // the default partition: what ROS 2 sees
  EXPECT_EQ(c.network.topic_prefix, "teleopd");
  EXPECT_EQ(c.network.state, (drivers::TopicQos{drivers::Reliability::best_effort, 1}));
  EXPECT_EQ(c.network.energy, (drivers::TopicQos{drivers::Reliability::reliable, 64}));
}

// Master and slave with the same shared settings agree; any difference in them disagrees.
TEST(Network, TheConfigHashIsTheSameForBothSidesAndChangesWithWhatTheyShare) {
  const auto hash = [](const std::string& extra) {
    const Role role = extra.find("role: slave") != std::string::npos ? Role::slave : Role::master;
    return network_config_hash(parse_teleopd_config(side_text(role) + extra, "h.yaml"));
  };
  std::string slave = kMasterNetwork;
  slave.replace(slave.find("master"), 6, "slave");
  EXPECT_EQ(hash(kMasterNetwork), hash(slave));
  std::string other_timeout = kMasterNetwork;
  other_timeout.replace(other_timeout.find("timeout_ms: 50"), 14, "timeout_ms: 60");
  EXPECT_NE(hash(kMasterNetwork), hash(other_timeout));
  std::string other_rate = side_text(Role::master);
  other_rate.replace(other_rate.find("rate_hz: 1000"), 13, "rate_hz: 500");
  EXPECT_NE(network_config_hash(parse_teleopd_config(other_rate + kMasterNetwork, "r.yaml")), hash(kMasterNetwork));
}

TEST(Network, AReloadThatChangesTheNetworkIsRefused) {
  const TeleopdConfig running = parse_teleopd_config(side_text(Role::master) + kMasterNetwork, "m.yaml");
  std::string text = kMasterNetwork;
  text.replace(text.find("domain_id: 42"), 13, "domain_id: 43");
  const TeleopdConfig reloaded = parse_teleopd_config(side_text(Role::master) + text, "m.yaml");
  try {
    (void)tunables_from(running, reloaded);
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).substr(0, 50), "m.yaml: reload refused: network changed and needs ");
  }
}

// With role master or slave, devices: holds that side's devices only; the other side's are
// refused (bad/role_*_devices.yaml).
TEST(Network, EachRoleHasOnlyItsOwnSidesDevices) {
  const TeleopdConfig m = parse_teleopd_config(side_text(Role::master) + kMasterNetwork, "m.yaml");
  ASSERT_EQ(m.devices.master.size(), 1U);
  EXPECT_EQ(m.devices.master[0].node, 1);
  EXPECT_TRUE(m.devices.slave.empty());
  EXPECT_FALSE(m.devices.force_sensor.has_value());
  EXPECT_NE(m.controller.actuators.master[0].torque_step, 0.0);  // from the master's drive
  EXPECT_NE(describe(m).find("devices: the master's only (role master; the slave's are driven by the other "
                             "teleopd)"),
            std::string::npos);
  const TeleopdConfig s =
      parse_teleopd_config(side_text(Role::slave) + "role: slave\nnetwork: {timeout_ms: 20}\n", "s.yaml");
  EXPECT_TRUE(s.devices.master.empty());
  ASSERT_EQ(s.devices.slave.size(), 1U);
  EXPECT_EQ(s.devices.slave[0].node, 2);
  ASSERT_TRUE(s.devices.force_sensor.has_value());
  EXPECT_TRUE(s.controller.slave_balance[0].force_measured);
  EXPECT_NE(s.controller.actuators.slave[0].torque_step, 0.0);
}

}  // namespace
}  // namespace teleop::config
