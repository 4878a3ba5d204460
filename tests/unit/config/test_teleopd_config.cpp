// The example configurations, the derived figures of --check-config, reload and `teleopctl set`.
// (Above 500 lines: one test file per public header of config/.)
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <string>

#include "teleop/config/rules.hpp"
#include "teleop/config/network_config.hpp"
#include "teleop/config/teleopd_config.hpp"

namespace teleop::config {
namespace {

const std::filesystem::path kExamples = TELEOP_CONFIG_EXAMPLES_DIR;
const std::filesystem::path kTests = std::filesystem::path(TELEOP_CONFIG_BAD_DIR).parent_path();

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string paper_text() { return read_text(kExamples / "paper-sim.yaml"); }

// paper-sim.yaml's emulated devices answering at once, through an adapter without latency: for a
// test of something other than wire time that puts more frames on the bus than the embedded
// default's 150 +- 50 us answers fit in 1 kHz (a drive's TPDO2, a faster rate).
std::string answering_at_once(const std::string& text) {
  const std::string timing = "bus: {adapter_tx_us: 20, adapter_rx_us: 30, response_us: {mean: 150, jitter: 50}}";
  const auto at = text.find(timing);
  EXPECT_NE(at, std::string::npos) << timing;
  std::string out = text;
  if (at != std::string::npos) {
    out.replace(at, timing.size(), "bus: {adapter_tx_us: 0, adapter_rx_us: 0, response_us: {mean: 0, jitter: 0}}");
  }
  return out;
}

// `text` with the first occurrence of `from` replaced (the test fails if there is none).
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::string error_of(const std::string& text, const std::string& name = "t.yaml") {
  try {
    (void)parse_teleopd_config(text, name);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

// ---- examples ---------------------------------------------------------------------------------------

TEST(Examples, PaperSimIsTheTableOneSetupOnTheEmulator) {
  const TeleopdConfig c = load_teleopd_config((kExamples / "paper-sim.yaml").string());
  EXPECT_EQ(c.controller.joints, 1);
  EXPECT_DOUBLE_EQ(c.controller.period_s, 1e-3);
  EXPECT_FALSE(c.realtime.enforce);
  ASSERT_EQ(c.buses.size(), 1U);
  EXPECT_TRUE(c.buses[0].is_sim());
  EXPECT_EQ(c.buses[0].name, "sim0");
  ASSERT_EQ(c.devices.master.size(), 1U);
  ASSERT_EQ(c.devices.slave.size(), 1U);
  EXPECT_EQ(c.devices.master[0].node, 1);
  EXPECT_EQ(c.devices.slave[0].node, 2);
  EXPECT_DOUBLE_EQ(c.devices.slave[0].units.counts_per_unit, 1e7);
  EXPECT_DOUBLE_EQ(c.devices.slave[0].units.rated_torque_mnm, 10000);
  EXPECT_DOUBLE_EQ(c.devices.slave[0].units.torque_limit_per_mille, 3000);
  ASSERT_TRUE(c.devices.force_sensor.has_value());
  EXPECT_EQ(c.devices.force_sensor->sensor.node, 10);
  EXPECT_EQ(c.devices.force_sensor->sensor.raw_type, drivers::ForceRawType::i32);
  EXPECT_TRUE(c.telemetry.csv.empty());
  EXPECT_TRUE(c.telemetry.candump.empty());
  EXPECT_EQ(c.reference, ReferenceMode::relative);
  EXPECT_DOUBLE_EQ(c.plant.encoder.quantization_step, 9.58e-5);
}

TEST(Examples, LabTwoDofHasTwoDrivesPerSideAndAForceSensor) {
  const TeleopdConfig c = load_teleopd_config((kExamples / "lab-2dof.yaml").string());
  EXPECT_EQ(c.controller.joints, 2);
  ASSERT_EQ(c.buses.size(), 2U);
  EXPECT_EQ(c.buses[0].interface, "can0");
  EXPECT_EQ(c.buses[1].interface, "can1");
  EXPECT_TRUE(c.realtime.enforce);
  EXPECT_EQ(c.realtime.priority, 80);
  EXPECT_EQ(c.realtime.cpu, 1);
  ASSERT_EQ(c.devices.master.size(), 2U);
  EXPECT_EQ(c.devices.master[1].bus, "can0");
  EXPECT_EQ(c.devices.master[1].node, 2);
  EXPECT_EQ(c.devices.slave[0].bus, "can1");
  EXPECT_EQ(c.devices.slave[1].node, 4);
  ASSERT_TRUE(c.devices.force_sensor.has_value());
  EXPECT_EQ(c.devices.force_sensor->bus, "can1");
  EXPECT_EQ(c.devices.force_sensor->sensor.axes, 2);
  EXPECT_DOUBLE_EQ(c.devices.force_sensor->sensor.scale[1], 1e-4);
  EXPECT_EQ(c.telemetry.csv, "/var/log/teleopd/trace.csv");
  EXPECT_DOUBLE_EQ(c.controller.gains.slave_stiffness[1], 40.0);

  const drivers::BusLoadReport can1 = bus_load(c, c.buses[1]);
  // No axis uses its drive's velocity, and the mapping is written: no TPDO2 (84 % with it).
  EXPECT_EQ(can1.bits_per_cycle, 55U + 2U * (115U + 95U) + 135U);  // 610
  EXPECT_TRUE(can1.ok);
}

TEST(Examples, InstalledDefaultIsCompiledIn) {
  EXPECT_EQ(default_config_text(), read_text(kExamples / "teleopd.yaml"));
  const TeleopdConfig c = default_teleopd_config();
  EXPECT_EQ(c.source, "<built-in default>");
  ASSERT_EQ(c.buses.size(), 1U);
  EXPECT_TRUE(c.buses[0].is_sim());  // safe: touches no hardware
  EXPECT_FALSE(c.realtime.enforce);
  EXPECT_EQ(c.telemetry.status_socket, "/run/teleopd/teleopd.sock");
  EXPECT_NO_THROW((void)load_teleopd_config((kExamples / "teleopd.yaml").string()));
}

TEST(Examples, TeleopSimStillReadsPaperSim) {
  const SimConfig sim = load_sim_config((kExamples / "paper-sim.yaml").string());
  const SimConfig paper = SimConfig::paper();
  EXPECT_EQ(sim.controller.joints, 1);
  EXPECT_DOUBLE_EQ(sim.duration_s, 20.0);
  EXPECT_EQ(sim.controller.estimator.kind, paper.controller.estimator.kind);
  EXPECT_EQ(sim.controller.estimator.window, paper.controller.estimator.window);
  EXPECT_DOUBLE_EQ(sim.controller.slave_friction[0].noise_sigma, paper.controller.slave_friction[0].noise_sigma);
  EXPECT_DOUBLE_EQ(sim.controller.tank.desired_energy, paper.controller.tank.desired_energy);
  EXPECT_DOUBLE_EQ(sim.plant.slave.viscous, paper.plant.slave.viscous);
  // teleop-sim ignores teleopd's sections, but still refuses a typo in its own.
  EXPECT_THROW((void)parse_sim_config("rate_hs: 1000\n", "t.yaml"), ConfigError);
}

TEST(Examples, DescribePaperSimGivesTheDerivedFigures) {
  const TeleopdConfig c = parse_teleopd_config(paper_text(), "paper-sim.yaml");
  EXPECT_EQ(describe(c), read_text(kTests / "paper-sim.describe.txt"));
}

TEST(CheckConfigCommand, PrintsTheFiguresOrTheError) {
  std::ostringstream out, err;
  const std::string lab = (kExamples / "lab-2dof.yaml").string();
  EXPECT_EQ(check_config_command(lab, out, err), 0);
  EXPECT_EQ(out.str().rfind(lab + ": valid\n", 0), 0U) << out.str();
  EXPECT_NE(out.str().find("    feedback deadline: 710 (derived: the latest feedback of all buses + 50 us margin"),
            std::string::npos)
      << out.str();
  EXPECT_NE(out.str().find("load: can1: 610 bits per cycle at 1000 Hz = 610 kbit/s = 61 % of 1 Mbit/s, within "
                           "the 90 % limit (29.0 points spare)"),
            std::string::npos)
      << out.str();
  EXPECT_TRUE(err.str().empty());

  std::ostringstream out2, err2;
  const std::string bad = (std::filesystem::path(TELEOP_CONFIG_BAD_DIR) / "rate_zero.yaml").string();
  EXPECT_EQ(check_config_command(bad, out2, err2), 1);
  EXPECT_EQ(err2.str(), bad + ":1:10: rate_hz: found '0', expected [1, 10000] Hz\n");
  EXPECT_TRUE(out2.str().empty());

  std::ostringstream out3, err3;
  EXPECT_EQ(check_config_command("/nonexistent/teleopd.yaml", out3, err3), 1);
  EXPECT_EQ(err3.str(), "/nonexistent/teleopd.yaml: cannot open the configuration file\n");
}

// ---- details the corpus does not show ---------------------------------------------------------------

TEST(Parse, HexCobIdsReachTheDrivesAndTheSensor) {
  const TeleopdConfig c = parse_teleopd_config(
      replaced(paper_text(), "\n  write_pdo_mapping: ",
               "\n  cob_ids: {tpdo1: 0x190, rpdo1: 0X210, heartbeat: 1792}\n  write_pdo_mapping: "),
      "t.yaml");
  EXPECT_EQ(c.canopen.cob_ids.tpdo_base[0], 0x190);
  EXPECT_EQ(c.canopen.cob_ids.rpdo_base[0], 0x210);
  EXPECT_EQ(c.canopen.cob_ids.heartbeat_base, 0x700);
  EXPECT_EQ(c.devices.force_sensor->sensor.cob_ids.tpdo_base[0], 0x190);
  EXPECT_EQ(c.drive_config(true, 0).cob_ids.tpdo_base[0], 0x190);
}

TEST(Parse, DriveConfigComesFromTheCanopenSection) {
  const TeleopdConfig c = load_teleopd_config((kExamples / "lab-2dof.yaml").string());
  const auto d = c.drive_config(false, 1);
  EXPECT_EQ(d.node, 4);
  EXPECT_EQ(d.name, "slave axis 1");
  EXPECT_EQ(d.heartbeat_producer_ms, 100);
  EXPECT_EQ(d.heartbeat_timeout_ns, 300'000'000);
  EXPECT_EQ(d.consumer_heartbeat_node, 127);
  EXPECT_EQ(d.consumer_heartbeat_ms, 200);
  EXPECT_TRUE(d.write_pdo_mapping);
  EXPECT_EQ(d.sdo_timeout_ns, 100'000'000);
  EXPECT_THROW((void)c.drive_config(true, 2), ConfigError);
  EXPECT_EQ(c.bus("can1").interface, "can1");
  EXPECT_THROW((void)c.bus("can9"), ConfigError);
}

TEST(Parse, TheFeedbackDeadlineDefaultFitsAFastRate) {
  // The absent deadline follows from the schedule, not from the period: the same at 1250 Hz.
  std::string text = replaced(paper_text(), "rate_hz: 1000", "rate_hz: 4000");
  text = replaced(text, "max_load: 0.9", "bitrate: 1000000, max_load: 1.0");
  text = replaced(text, "bitrate: 1000000, ", "");
  text = replaced(text, "velocity:\n  cutoff_hz: 20", "velocity:\n  cutoff_hz: 20");
  // 570 bits at 4 kHz do not fit 1 Mbit/s; one emulated drive per side still needs its own bus.
  EXPECT_NE(error_of(text).find("over the 100 % limit"), std::string::npos) << error_of(text);
  text = replaced(text, "rate_hz: 4000", "rate_hz: 1250");
  // The emulator's 150 +- 50 us answers do not fit 800 us (its RPDOs 160 us past the next SYNC):
  // at this rate the devices must answer at once (the rule is under test, not the emulator's time).
  text = replaced(text, "response_us: {mean: 150, jitter: 50}", "response_us: {mean: 0, jitter: 0}");
  const TeleopdConfig c = parse_teleopd_config(text, "t.yaml");
  // The SYNC on the wire within the emulated adapter's 30 us, 55 bits; the two TPDO1 and the
  // force TPDO at once after it, 115 + 115 + 95 bits: 410 us; + the adapter's 30 us, + 50 us.
  EXPECT_TRUE(c.canopen.feedback_deadline_derived);
  EXPECT_EQ(c.canopen.feedback_deadline_us, 490U);
}

TEST(Parse, TheSlowVelocityPathIsOnByDefaultAndOffByTheWord) {
  const std::string slow_line = "  slow_cutoff_hz: 2        # its quiet path for slow motion (2 stages; off = cutoff_hz alone)\n";
  ASSERT_NE(paper_text().find(slow_line), std::string::npos);
  EXPECT_EQ(parse_teleopd_config(paper_text(), "p.yaml").controller.velocity_slow_cutoff_hz, 2.0);
  EXPECT_EQ(parse_teleopd_config(replaced(paper_text(), slow_line, ""), "p.yaml").controller.velocity_slow_cutoff_hz,
            2.0);
  const TeleopdConfig off = parse_teleopd_config(replaced(paper_text(), slow_line, "  slow_cutoff_hz: off\n"), "p.yaml");
  EXPECT_EQ(off.controller.velocity_slow_cutoff_hz, 0.0);
  EXPECT_NE(describe(off).find("velocity cutoff 20 Hz, reference"), std::string::npos);
}

// A slave drive's velocity error as declared reaches the controller (lag in s) and the summary;
// undeclared, the summary says what is assumed instead; a reload cannot change it.
TEST(Parse, ADrivesDeclaredVelocityErrorReachesTheController) {
  const std::string slave_end = "use_drive_velocity: false, position_offset: 0}";
  // The slave's TPDO2 joins the bus: with the emulator's 150 +- 50 us it would not fit 1 kHz (its
  // RPDOs past the next SYNC); this test is about the declaration, so the devices answer at once.
  const std::string paper = answering_at_once(paper_text());
  const TeleopdConfig declared = parse_teleopd_config(
      replaced(paper, slave_end,
               "use_drive_velocity: true, velocity_noise_sigma: 2.0e-4, velocity_lag_ms: 1.5, position_offset: 0}"),
      "p.yaml");
  const control::DriveVelocityNoise& d = declared.controller.slave_drive_velocity[0];
  EXPECT_TRUE(d.declared);
  EXPECT_DOUBLE_EQ(d.noise_sigma, 2.0e-4);
  EXPECT_DOUBLE_EQ(d.lag_s, 1.5e-3);
  EXPECT_NE(describe(declared).find("its noise sigma <= 0.0002, lag <= 1.5 ms (declared)"), std::string::npos)
      << describe(declared);
  const TeleopdConfig undeclared = parse_teleopd_config(
      replaced(paper, slave_end, "use_drive_velocity: true, position_offset: 0}"), "p.yaml");
  EXPECT_FALSE(undeclared.controller.slave_drive_velocity[0].declared);
  EXPECT_NE(describe(undeclared).find("its error taken as the worst estimate's"), std::string::npos);
  EXPECT_EQ(control::fixed_parameter_changes(undeclared.controller, declared.controller),
            std::vector<std::string>{"devices (velocity_noise_sigma, velocity_lag_ms)"});
}

TEST(Parse, ScaleAsAListPerAxisAndI16Frames) {
  std::string text = replaced(paper_text(), "joints: 1", "joints: 2");
  text = replaced(text, "  - {name: sim0, interface: sim, bitrate: 1000000, max_load: 0.9, restart_ms: 100}",
                  "  - {name: sim0, interface: sim, max_load: 0.9}\n  - {name: sim1, interface: sim, max_load: 0.9}");
  text = replaced(text, "        position_offset: 0\n",
                  "        position_offset: 0\n      - {bus: sim0, node: 3, counts_per_unit: 1.0e7, rated_torque_mnm: 10000}\n");
  text = replaced(text, "- {bus: sim0, node: 2,", "- {bus: sim1, node: 2,");
  text = replaced(text, "use_drive_velocity: false, position_offset: 0}",
                  "use_drive_velocity: false, position_offset: 0}\n"
                  "      - {bus: sim1, node: 4, counts_per_unit: 1.0e7, rated_torque_mnm: 10000, limits: off}");
  text = replaced(text, "    bus: sim0\n    node: 10\n    axes: 1\n    raw_type: i32",
                  "    bus: sim1\n    node: 10\n    axes: 2\n    raw_type: i16");
  text = replaced(text, "    scale: 0.001 ", "    scale: [0.001, -0.002]");
  text = replaced(text, "    offset: 0\n", "    offset: [0.5, 0]\n");
  const TeleopdConfig c = parse_teleopd_config(text, "t.yaml");
  const auto& s = c.devices.force_sensor->sensor;
  EXPECT_DOUBLE_EQ(s.scale[1], -0.002);
  EXPECT_DOUBLE_EQ(s.offset[0], 0.5);
  const drivers::BusLoadInput in = bus_load_input(c, c.bus("sim1"));
  // SYNC, the two drives' TPDO1 and RPDO1 (no TPDO2: the mapping is written and neither reads its
  // drive's velocity), the force TPDO.
  ASSERT_EQ(in.frames.size(), 4U);
  EXPECT_STREQ(in.frames[3].label, "force TPDO");
  EXPECT_EQ(in.frames[3].data_bytes, 4U);  // two i16 axes in one TPDO
}

// A force sensor alone on its own bus, three i16 axes in one 6-byte TPDO: the summary names it as
// the force sensor's frame (it was taken for a drive's TPDO1 by its size) and counts no drive
// heartbeat on that bus.
TEST(Describe, AForceSensorAloneOnItsBusIsNamedAndBringsNoDriveHeartbeat) {
  const std::string axis = "{bus: sim0, node: %, counts_per_unit: 1.0e7, rated_torque_mnm: 10000, limits: off}";
  auto axis_node = [&](int node) { return replaced(axis, "%", std::to_string(node)); };
  const std::string text =
      "rate_hz: 250\njoints: 3\n"
      "safety: {max_missed_cycles: 3, max_position_error: 0.5, max_velocity: 5, min_tank_energy: 0, "
      "drive_deadline_ms: 20}\n"
      "buses:\n  - {name: sim0, interface: sim, max_load: 0.9}\n  - {name: sim1, interface: sim, max_load: 0.9}\n"
      "devices:\n"
      "  master: {axes: [" + axis_node(1) + ", " + axis_node(2) + ", " + axis_node(3) + "]}\n"
      "  slave: {axes: [" + axis_node(4) + ", " + axis_node(5) + ", " + axis_node(6) + "]}\n"
      "  force_sensor: {bus: sim1, node: 10, axes: 3, raw_type: i16, first_tpdo: 1, scale: 0.001, offset: 0}\n";
  const TeleopdConfig c = parse_teleopd_config(text, "t.yaml");
  const drivers::BusLoadInput in = bus_load_input(c, c.bus("sim1"));
  ASSERT_EQ(in.frames.size(), 2U);
  EXPECT_STREQ(in.frames[1].label, "force TPDO");
  EXPECT_EQ(in.frames[1].data_bytes, 6U);
  const std::string d = describe(c);
  const auto sim1 = d.find("bus sim1:");
  ASSERT_NE(sim1, std::string::npos) << d;
  const std::string block = d.substr(sim1, d.find("\n  nodes:", sim1) - sim1);
  EXPECT_NE(block.find("2 frames: SYNC (0 B, 55 bits), force TPDO (6 B, 115 bits)"), std::string::npos) << block;
  // Only teleopd's own heartbeat (50 ms): 65 bits (1 data byte, stuffed) x 20 /s = 1.3 kbit/s.
  EXPECT_NE(block.find("heartbeats (not in the load above): 1.3 kbit/s"), std::string::npos) << block;
}

// ---- reload (SIGHUP) ---------------------------------------------------------------------------------

TEST(Tunables, FrictionGainsTankAndDamperMayChange) {
  const TeleopdConfig running = parse_teleopd_config(paper_text(), "paper-sim.yaml");
  std::string text = replaced(paper_text(), "coulomb: 0.1           # b_cs, N", "coulomb: 0.2");
  text = replaced(text, "noise_sigma: 5.0e-4          #", "noise_sigma: 6.0e-4 #");
  text = replaced(text, "slave_stiffness: 100", "slave_stiffness: 150");
  text = replaced(text, "desired_energy: 0.1", "desired_energy: 0.2");
  text = replaced(text, "alpha: 100", "alpha: 50");
  const TeleopdConfig reloaded = parse_teleopd_config(text, "paper-sim.yaml");
  const control::ControllerParameters p = tunables_from(running, reloaded);
  EXPECT_DOUBLE_EQ(p.slave_friction[0].coulomb, 0.2);
  EXPECT_DOUBLE_EQ(p.slave_friction[0].noise_sigma, 6e-4);
  EXPECT_DOUBLE_EQ(p.gains.slave_stiffness[0], 150);
  EXPECT_DOUBLE_EQ(p.tank.desired_energy, 0.2);
  EXPECT_DOUBLE_EQ(p.tank.damper_gain, 50);
  EXPECT_NO_THROW((void)tunables_from(running, running));
}

TEST(Tunables, AnythingElseIsRefusedByName) {
  const TeleopdConfig running = parse_teleopd_config(paper_text(), "paper-sim.yaml");
  std::string text = replaced(paper_text(), "rate_hz: 1000", "rate_hz: 500");
  text = replaced(text, "    node: 10\n", "    node: 11\n");
  text = replaced(text, "window: 50", "window: 20");
  text = replaced(text, "max_missed_cycles: 3", "max_missed_cycles: 4");
  text = replaced(text, "drive_deadline_ms: 20", "drive_deadline_ms: 6");  // 2 periods at 500 Hz at least
  const TeleopdConfig reloaded = parse_teleopd_config(text, "paper-sim.yaml");
  try {
    (void)tunables_from(running, reloaded);
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()),
              "paper-sim.yaml: reload refused: rate_hz, passivity.estimator.window, devices.force_sensor, safety "
              "changed and need a restart (only passivity.friction, transparency gains, passivity.tank and "
              "passivity.damper can change while running)");
  }
  const TeleopdConfig moved =
      parse_teleopd_config(replaced(paper_text(), "- {bus: sim0, node: 2,", "- {bus: sim0, node: 3,"), "p.yaml");
  try {
    (void)tunables_from(running, moved);
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()),
              "p.yaml: reload refused: devices.slave.axes[0] changed and needs a restart (only passivity.friction, "
              "transparency gains, passivity.tank and passivity.damper can change while running)");
  }
}

// ---- teleopctl set ---------------------------------------------------------------------------------------

control::ControllerParameters two_joints() {
  control::ControllerParameters p = control::ControllerParameters::paper_table1();
  p.joints = 2;
  p.gains = control::TransparencyGains::uniform(2, 100.0, 10.0);
  p.slave_friction[1] = p.slave_friction[0];
  return p;
}

std::string set_error(const std::string& key, const std::string& value) {
  try {
    (void)apply_setting(two_joints(), key, value);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ApplySetting, SetsAllJointsOrOne) {
  const auto all = apply_setting(two_joints(), "passivity.friction.noise_sigma", "7e-4");
  EXPECT_DOUBLE_EQ(all.slave_friction[0].noise_sigma, 7e-4);
  EXPECT_DOUBLE_EQ(all.slave_friction[1].noise_sigma, 7e-4);
  const auto one = apply_setting(two_joints(), "passivity.friction[1].coulomb", "0.25");
  EXPECT_DOUBLE_EQ(one.slave_friction[0].coulomb, 0.1);
  EXPECT_DOUBLE_EQ(one.slave_friction[1].coulomb, 0.25);
  const auto gain = apply_setting(two_joints(), "transparency.slave_stiffness[0]", "120");
  EXPECT_DOUBLE_EQ(gain.gains.slave_stiffness[0], 120);
  EXPECT_DOUBLE_EQ(gain.gains.slave_stiffness[1], 100);
  EXPECT_DOUBLE_EQ(apply_setting(two_joints(), "transparency.force_scale", "0.5").gains.force_scale[1], 0.5);
  EXPECT_DOUBLE_EQ(apply_setting(two_joints(), "passivity.tank.desired_energy", "0.3").tank.desired_energy, 0.3);
  EXPECT_DOUBLE_EQ(apply_setting(two_joints(), "passivity.tank.prediction_margin", "3").tank.prediction_margin, 3);
  EXPECT_FALSE(apply_setting(two_joints(), "passivity.tank.limit_torques", "false").tank.limit_torques);
  EXPECT_DOUBLE_EQ(apply_setting(two_joints(), "passivity.damper.alpha", "80").tank.damper_gain, 80);
}

TEST(ApplySetting, RefusesBadValuesNamingTheKey) {
  EXPECT_EQ(set_error("passivity.friction.noise_sigma", "-1e-4"),
            "set passivity.friction.noise_sigma: found '-1e-4', expected [0, 0.1] m or rad");
  EXPECT_EQ(set_error("passivity.friction[0].viscous", "nan"),
            "set passivity.friction[0].viscous: found 'nan', expected a finite number");
  EXPECT_EQ(set_error("transparency.slave_damping", "10 N"),
            "set transparency.slave_damping: found '10 N', expected a finite number");
  EXPECT_EQ(set_error("passivity.tank.prediction_margin", "0.5"),
            "set passivity.tank.prediction_margin: found '0.5', expected [1, 100] (factor)");
  EXPECT_EQ(set_error("passivity.tank.desired_energy", "-1"),
            "set passivity.tank.desired_energy: found '-1', expected [0, 10] J");
  EXPECT_EQ(set_error("passivity.friction.coulomb", "1e9"),
            "set passivity.friction.coulomb: found '1e9', expected [0, 10000] N or N·m");
  EXPECT_EQ(set_error("passivity.tank.limit_torques", "yes"),
            "set passivity.tank.limit_torques: found 'yes', expected true or false");
  EXPECT_EQ(set_error("passivity.friction[2].coulomb", "0.1"),
            "set passivity.friction[2].coulomb: found joint 2, expected a joint in [0, 1]");
}

TEST(ApplySetting, RefusesUnknownKeysListingTheAcceptedOnes) {
  const std::string accepted =
      "expected one of: transparency.slave_stiffness, transparency.slave_damping, transparency.force_scale, "
      "passivity.tank.desired_energy, passivity.tank.prediction_margin, passivity.damper.alpha, "
      "passivity.damper.max_damping, passivity.friction.coulomb, passivity.friction.viscous, "
      "passivity.friction.quantization_step, passivity.friction.noise_sigma, passivity.tank.limit_torques (friction and transparency keys also take [i] for joint i alone, e.g. "
      "passivity.friction[0].noise_sigma)";
  EXPECT_EQ(set_error("rate_hz", "500"), "set: unknown key 'rate_hz', " + accepted);
  EXPECT_EQ(set_error("passivity.friction.colomb", "0.1"), "set: unknown key 'passivity.friction.colomb', " + accepted);
  EXPECT_EQ(set_error("passivity.tank[0].desired_energy", "0.1"),
            "set: unknown key 'passivity.tank[0].desired_energy', " + accepted);
  EXPECT_EQ(set_error("passivity.friction[x].coulomb", "0.1"),
            "set: unknown key 'passivity.friction[x].coulomb', " + accepted);
  EXPECT_EQ(set_error("transparency[0].slave_stiffness", "1"),
            "set: unknown key 'transparency[0].slave_stiffness', " + accepted);
}

TEST(TeleopdConfig, EmcyWarningClassesAreParsedAndBadOnesNamed) {
  const std::string text = replaced(paper_text(), "  min_tank_energy: 0.0", "  min_tank_energy: 0.0\n  emcy_warnings: [0x42, 80]");
  const auto c = parse_teleopd_config(text, "t.yaml");
  EXPECT_EQ(c.safety.emcy_warning_classes, (std::vector<std::uint8_t>{0x42, 0x50}));
  EXPECT_TRUE(c.safety.emcy_is_warning(0x4210));
  EXPECT_FALSE(c.safety.emcy_is_warning(0x2310));
  const std::string bad = replaced(paper_text(), "  min_tank_energy: 0.0", "  min_tank_energy: 0.0\n  emcy_warnings: [0x42, 0x142]");
  EXPECT_EQ(error_of(bad).rfind("t.yaml:", 0), 0u) << error_of(bad);
  EXPECT_NE(error_of(bad).find(": safety.emcy_warnings[1]: found '0x142', expected an integer in [1, 255]"), std::string::npos)
      << error_of(bad);
}

// The controller realizes each torque as the drive will (step, limit); the daemon then sends it
// through the drivers' codec. Both must agree exactly, or the books and the RPDO would differ.
TEST(TeleopdConfig, ActuatorModelsAgreeWithTheDriveCodecExactly) {
  for (const char* file : {"paper-sim.yaml", "lab-2dof.yaml", "teleopd.yaml"}) {
    const auto c = load_teleopd_config((kExamples / file).string());
    std::mt19937_64 rng(3);
    for (int j = 0; j < c.controller.joints; ++j) {
      for (bool master : {true, false}) {
        const auto& axis = (master ? c.devices.master : c.devices.slave)[static_cast<std::size_t>(j)];
        const drivers::cia402::UnitConverter codec(axis.units);
        const auto& actuator = (master ? c.controller.actuators.master : c.controller.actuators.slave)[static_cast<std::size_t>(j)];
        std::uniform_real_distribution<double> torque(-2 * codec.torque_limit(), 2 * codec.torque_limit());
        for (int k = 0; k < 10000; ++k) {
          const double request = torque(rng);
          const double realized = actuator.realize(request);
          const auto sent = codec.torque_command(realized);
          ASSERT_EQ(sent.status, drivers::cia402::TorqueConversion::exact) << file << " " << request;
          ASSERT_EQ(sent.per_mille, codec.torque_command(request).per_mille) << file << " " << request;
          ASSERT_EQ(codec.torque(sent.per_mille), realized) << file << " " << request;
        }
      }
    }
  }
}

// The two-PC examples: one side's devices each, lab-2dof's for that side, and one config hash,
// so that each PC's teleopd takes the other as its peer.
TEST(TeleopdConfig, TheTwoPcExamplesAreLab2dofSplitWithOneConfigHash) {
  const TeleopdConfig lab = load_teleopd_config((kExamples / "lab-2dof.yaml").string());
  const TeleopdConfig master = load_teleopd_config((kExamples / "lab-2pc-master.yaml").string());
  const TeleopdConfig slave = load_teleopd_config((kExamples / "lab-2pc-slave.yaml").string());
  EXPECT_EQ(master.role, Role::master);
  EXPECT_EQ(slave.role, Role::slave);
  EXPECT_EQ(master.devices.master.size(), lab.devices.master.size());
  EXPECT_TRUE(master.devices.slave.empty());
  EXPECT_FALSE(master.devices.force_sensor.has_value());
  EXPECT_TRUE(slave.devices.master.empty());
  EXPECT_EQ(slave.devices.slave.size(), lab.devices.slave.size());
  EXPECT_TRUE(slave.devices.force_sensor.has_value());
  EXPECT_EQ(network_config_hash(master), network_config_hash(slave));
  EXPECT_EQ(master.controller.period_s, lab.controller.period_s);
  EXPECT_EQ(master.controller.gains.slave_stiffness, lab.controller.gains.slave_stiffness);
  EXPECT_EQ(slave.controller.gains.slave_stiffness, lab.controller.gains.slave_stiffness);
  EXPECT_EQ(master.safety, lab.safety);
  EXPECT_EQ(slave.safety, lab.safety);
}

// What a cut that loads must keep of the whole file: its safety limits; also every axis and the
// force sensor (`devices`); also every axis, and the force sensor if the cut has one (`present`:
// a file that lists the optional sensor last can lose it whole, but never half of it).
enum class Keeps { safety, devices, present };

// A file cut short: the first cut of `text` that loads without what `keeps` says, as a message;
// empty when every cut is refused or keeps it. `accepted` counts the cuts that load.
std::string first_bad_cut(const std::string& text, const std::string& file, Keeps keeps, std::size_t& accepted) {
  const TeleopdConfig whole = parse_teleopd_config(text, file);
  accepted = 0;
  for (std::size_t cut = 0; cut < text.size(); ++cut) {
    std::optional<TeleopdConfig> c;
    try {
      c = parse_teleopd_config(text.substr(0, cut), file);
    } catch (const ConfigError&) {
      continue;
    }
    ++accepted;
    const auto& d = c->devices;
    const bool sensor = keeps == Keeps::devices || (keeps == Keeps::present && d.force_sensor);
    const char* differs = c->safety != whole.safety ? "safety"
                          : keeps == Keeps::safety  ? nullptr
                          : d.master != whole.devices.master || d.slave != whole.devices.slave ? "an axis"
                          : sensor && d.force_sensor != whole.devices.force_sensor            ? "the force sensor"
                                                                                              : nullptr;
    if (differs) {
      return file + " cut after " + std::to_string(cut) + " bytes loads with " + differs + " not as in the whole file: '" +
             text.substr(cut >= 60 ? cut - 60 : 0, cut >= 60 ? 60 : cut) + "|'";
    }
  }
  return {};
}

// Every example cut at every byte is refused or loads with the safety limits of the whole file
// (safety has no silent defaults, and comes before the required buses and devices), and one on
// real buses also with every device, axis and constant of the whole file: their constants are
// required (rules.hpp, RequiredKey), and the examples list the optional force sensor before the
// required axes, so that no cut drops it.
// The emulated examples (interface: sim) require no device constants: a cut inside their force
// sensor may leave the emulator's default scale (AnUnrequiredConstantIsWhatTheCutCheckFinds).
TEST(TeleopdConfig, EveryCutOfEveryExampleIsRefusedOrKeepsTheSafetyLimitsAndDevices) {
  for (const char* file : {"paper-sim.yaml", "lab-2dof.yaml", "teleopd.yaml", "lab-2pc-master.yaml", "lab-2pc-slave.yaml"}) {
    const std::string text = read_text(kExamples / file);
    const bool real = !parse_teleopd_config(text, file).buses.front().is_sim();
    std::size_t accepted = 0;
    EXPECT_EQ(first_bad_cut(text, file, real ? Keeps::devices : Keeps::safety, accepted), "");
    RecordProperty(std::string(file) + "_accepted_cuts", std::to_string(accepted));
    EXPECT_LT(accepted, text.size());
    if (real) {
      EXPECT_GT(accepted, 0U) << file;  // the check above saw configs that load
    }
  }
}

// The check can fail: on the emulated default, where no device constant is required, it finds the
// cut inside the force sensor that leaves its scale at the default (1 N per count, not 0.001).
TEST(TeleopdConfig, AnUnrequiredConstantIsWhatTheCutCheckFinds) {
  std::size_t accepted = 0;
  const std::string found = first_bad_cut(read_text(kExamples / "teleopd.yaml"), "teleopd.yaml", Keeps::present, accepted);
  EXPECT_NE(found.find("loads with the force sensor not as in the whole file"), std::string::npos) << found;
}

// lab-2dof.yaml as it was laid out before: the force sensor after the axes, last in devices.
std::string lab_with_the_sensor_last() {
  std::string lab = read_text(kExamples / "lab-2dof.yaml");
  const auto sensor_at = lab.find("  force_sensor:");
  const auto sensor_end = lab.find("  master:", sensor_at);
  EXPECT_NE(sensor_at, std::string::npos);
  EXPECT_NE(sensor_end, std::string::npos);
  const std::string sensor = lab.substr(sensor_at, sensor_end - sensor_at);
  lab.erase(sensor_at, sensor.size());
  lab.insert(lab.find("\ncanopen:") + 1, sensor);
  return lab;
}

// The every-byte check on that layout: a cut may drop the optional sensor whole (the reason the
// examples list it first), but every cut that loads keeps every axis, and the sensor whole if it
// has one. Before the real-bus requirement, a cut after the sensor's first_tpdo loaded with its
// scale at the default 1 N·m per count, and this failed.
TEST(TeleopdConfig, EveryCutOfARealConfigKeepsTheDevicesItLoadsWhole) {
  std::size_t accepted = 0;
  EXPECT_EQ(first_bad_cut(lab_with_the_sensor_last(), "lab-2dof.yaml", Keeps::present, accepted), "");
  EXPECT_GT(accepted, 0U);
}

// A cut inside that sensor after first_tpdo is refused, naming what to take the scale from. So is
// lab-2dof.yaml without a slave axis's gear_ratio (it became 1 where the drive has 50) and without
// the sensor's scale, raw_type or first_tpdo.
TEST(TeleopdConfig, ACutOrAGapInARealDevicesConstantsIsRefused) {
  const std::string lab = read_text(kExamples / "lab-2dof.yaml");
  const std::string old_layout = lab_with_the_sensor_last();
  const auto first_tpdo = old_layout.find("\n", old_layout.find("    first_tpdo: 1")) + 1;
  const std::string cut = old_layout.substr(0, first_tpdo);
  EXPECT_EQ(error_of(cut, "lab-2dof.yaml"),
            "lab-2dof.yaml:142:5: devices.force_sensor.scale: found nothing, required with real buses (not sim): N or N·m "
            "per raw count, per axis, from the sensor's calibration sheet; expected +-[1e-12, 1e6] N or N·m per raw count");
  const std::string no_gear = replaced(lab, "{bus: can1, node: 3, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594,\n         gear_ratio: 50, ",
                                       "{bus: can1, node: 3, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594,\n         ");
  EXPECT_NE(error_of(no_gear, "lab-2dof.yaml")
                .find("devices.slave.axes[0].gear_ratio: found nothing, required with real buses (not sim): motor turns per "
                      "joint turn, from the gearbox's data sheet"),
            std::string::npos)
      << error_of(no_gear, "lab-2dof.yaml");
  for (const std::string key : {"raw_type", "first_tpdo", "scale"}) {
    const auto at = lab.find("    " + key + ":");
    ASSERT_NE(at, std::string::npos) << key;
    const std::string without = lab.substr(0, at) + lab.substr(lab.find('\n', at) + 1);
    EXPECT_NE(error_of(without, "lab-2dof.yaml").find("devices.force_sensor." + key + ": found nothing, required with real buses (not sim)"),
              std::string::npos)
        << error_of(without, "lab-2dof.yaml");
  }
}

// Safety limits are required; 0 is no longer "unchecked" (write off), and an impossible value is
// refused with its range and unit.
TEST(TeleopdConfig, SafetyLimitsAreRequiredAndOffIsSpelledOut) {
  const std::string paper = paper_text();
  EXPECT_NE(error_of(replaced(paper, "  max_velocity: 5.0        # m/s\n", "")).find("safety: missing key 'max_velocity'"),
            std::string::npos)
      << error_of(replaced(paper, "  max_velocity: 5.0        # m/s\n", ""));
  const std::string zero = replaced(paper, "max_position_error: 0.5", "max_position_error: 0");
  EXPECT_NE(error_of(zero).find("safety.max_position_error: found '0', expected off, or [1e-6, 100] m or rad"),
            std::string::npos)
      << error_of(zero);
  const auto off = parse_teleopd_config(replaced(paper, "max_position_error: 0.5", "max_position_error: off"), "t.yaml");
  EXPECT_EQ(off.safety.max_position_error, 0.0);  // unchecked
  const std::string gear = replaced(paper, "gear_ratio: 1", "gear_ratio: 1e308");
  EXPECT_NE(error_of(gear).find("devices.master.axes[0].gear_ratio: found '1e308', expected +-[0.001, 10000] motor units per joint unit"),
            std::string::npos)
      << error_of(gear);
}

// devices.<side>.axes[].limits: the walls reach the controller; `off` is declared and unchecked;
// a slave axis without them is refused (after any other error), naming the axis where they go;
// values under the rule table's ranges and walls that overlap are refused by key.
TEST(TeleopdConfig, JointLimitsReachTheControllerAndAreRequiredOnSlaveAxes) {
  const std::string paper = paper_text();
  const TeleopdConfig c = parse_teleopd_config(paper, "paper-sim.yaml");
  const control::JointWall& w = c.controller.slave_walls[0];
  EXPECT_TRUE(w.enabled);
  EXPECT_EQ(w.min, -0.4);
  EXPECT_EQ(w.max, 0.4);
  EXPECT_EQ(w.margin, 0.02);
  EXPECT_EQ(w.stiffness, 2000.0);
  EXPECT_EQ(w.damping, 20.0);
  EXPECT_EQ(w.overtravel, 0.04);
  EXPECT_FALSE(c.controller.master_walls[0].enabled);  // not given on the master: none

  const std::string limits =
      "limits: {min: -0.4, max: 0.4, wall_margin: 0.02, wall_stiffness: 2000, wall_damping: 20, overtravel: 0.04}";
  const auto off = parse_teleopd_config(replaced(paper, limits, "limits: off"), "t.yaml");
  EXPECT_FALSE(off.controller.slave_walls[0].enabled);
  EXPECT_TRUE(off.devices.slave[0].limits_declared);

  const std::string without = replaced(paper, limits + ",\n         ", "");
  EXPECT_NE(error_of(without).find("t.yaml:129:9: devices.slave.axes[0].limits: found nothing, expected limits: {min, "
                                   "max, wall_margin, wall_stiffness, wall_damping, overtravel} in joint units, or "
                                   "limits: off"),
            std::string::npos)
      << error_of(without);
  // Any other error comes first.
  EXPECT_NE(error_of(replaced(without, "max_velocity: 5.0", "max_velocity: -1")).find("safety.max_velocity"),
            std::string::npos);
  const std::string soft = replaced(paper, "wall_stiffness: 2000", "wall_stiffness: -1");
  EXPECT_NE(error_of(soft).find("devices.slave.axes[0].limits.wall_stiffness: found '-1', expected [0, 1e7] N/m or N·m/rad"),
            std::string::npos)
      << error_of(soft);
  const std::string overlap = replaced(paper, "wall_margin: 0.02", "wall_margin: 0.5");
  EXPECT_NE(error_of(overlap).find("limits.wall_margin: found '0.5', expected at most half of max - min"), std::string::npos)
      << error_of(overlap);
  const std::string word = replaced(paper, limits, "limits: none");
  EXPECT_NE(error_of(word).find("expected off, or a map {min, max"), std::string::npos) << error_of(word);
}

// The stall keys: the drive deadline goes to every drive client (0x1400:05) and, with the velocity
// and acceleration bounds, to the controller's stall reserve; max_acceleration is optional.
TEST(TeleopdConfig, StallKeysReachTheDrivesAndTheController) {
  // A real-time PC's figures (paper-sim.yaml has 20 ms and 10 m/s² for a development machine).
  const std::string paper = replaced(replaced(paper_text(), "drive_deadline_ms: 20", "drive_deadline_ms: 3"),
                                     "max_acceleration: 10 ", "max_acceleration: 50 ");
  const auto c = parse_teleopd_config(paper, "p.yaml");
  EXPECT_EQ(c.safety.drive_deadline_ms, 3u);
  EXPECT_EQ(c.safety.max_acceleration, 50.0);
  EXPECT_EQ(c.controller.stall,
            (control::StallBounds{.drive_deadline_s = 0.003, .max_velocity = 5.0, .max_acceleration = 50.0}));
  for (bool master : {true, false}) EXPECT_EQ(c.drive_config(master, 0).rpdo_deadline_ms, 3);
  const std::string off_text = replaced(replaced(paper, "max_acceleration: 50 ", "max_acceleration: off"),
                                        "max_velocity: 5.0", "max_velocity: off");
  const auto off = parse_teleopd_config(off_text, "p.yaml");
  EXPECT_EQ(off.controller.stall,
            (control::StallBounds{.drive_deadline_s = 0.003, .max_velocity = 0.0, .max_acceleration = 0.0}));
  const std::string line = paper.substr(paper.find("  max_acceleration:"));
  const auto absent = parse_teleopd_config(replaced(paper, line.substr(0, line.find('\n') + 1), ""), "p.yaml");
  EXPECT_EQ(absent.safety.max_acceleration, 0.0);  // unknown
  const std::string slow_text =
      replaced(replaced(paper, "rate_hz: 1000", "rate_hz: 250"), "drive_deadline_ms: 3", "drive_deadline_ms: 8");
  const auto slow = parse_teleopd_config(slow_text, "p.yaml");
  EXPECT_EQ(slow.drive_config(false, 0).rpdo_deadline_ms, 8);
  EXPECT_NE(error_of(replaced(paper, "rate_hz: 1000", "rate_hz: 250"))
                .find("safety.drive_deadline_ms: found '3', expected at least 2 control periods (8 ms at rate_hz 250)"),
            std::string::npos)
      << error_of(replaced(paper, "rate_hz: 1000", "rate_hz: 250"));
  EXPECT_NE(error_of(replaced(paper, "drive_deadline_ms: 3", "drive_deadline_ms: 1001"))
                .find("safety.drive_deadline_ms: found '1001', expected [1, 1000] ms"),
            std::string::npos);
  EXPECT_NE(list_keys().find("safety.drive_deadline_ms\tms\t[1, 1000]\trestart"), std::string::npos);
  EXPECT_NE(list_keys().find("safety.max_acceleration\tm/s² or rad/s²\toff | [0.001, 1e6]\trestart"),
            std::string::npos);
  EXPECT_NE(describe(c).find("drive RPDO deadline 3 ms"), std::string::npos);
}

// teleopctl set: the same rule table, the refusal without a location.
TEST(TeleopdConfig, SetRefusesOutOfRangeValuesWithTheRangeAndUnit) {
  const auto c = load_teleopd_config((kExamples / "paper-sim.yaml").string());
  try {
    (void)apply_setting(c.controller, "passivity.friction.coulomb", "1e9");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "set passivity.friction.coulomb: found '1e9', expected [0, 10000] N or N·m");
  }
  const auto p = apply_setting(c.controller, "passivity.friction[0].coulomb", "0.2");
  EXPECT_EQ(p.slave_friction[0].coulomb, 0.2);
  const auto changes = tunable_changes(c.controller, p);
  ASSERT_EQ(changes.size(), 1u);
  EXPECT_EQ(changes[0].text(), "passivity.friction.coulomb: 0.1 → 0.2");
  EXPECT_TRUE(changes[0].raises_friction());
}

// --list-keys prints every rule, and every tunable rule is a `set` key.
TEST(TeleopdConfig, ListKeysShowsEveryRule) {
  const std::string listing = list_keys();
  for (const NumberRule& r : number_rules()) {
    EXPECT_NE(listing.find(std::string(r.key) + "\t" + std::string(r.unit)), std::string::npos) << r.key;
    if (r.tunable) {
      EXPECT_NE(std::find(setting_keys().begin(), setting_keys().end(), std::string(r.key)), setting_keys().end()) << r.key;
    }
  }
}


// ---- force-sensor tare and motion scaling (issue 23) ------------------------------------------------

const std::string kSensorScaleLine = "    scale: 0.001             # N per count (1 mN resolution)";

TEST(Tare, OffByDefaultAndItsKeysReachTheCycle) {
  const TeleopdConfig plain = parse_teleopd_config(paper_text(), "p.yaml");
  EXPECT_FALSE(plain.devices.force_sensor->tare.enabled());
  const double plain_error = plain.controller.slave_balance[0].force_error;
  const TeleopdConfig c = parse_teleopd_config(
      replaced(paper_text(), kSensorScaleLine,
               kSensorScaleLine + "\n    max_tare: 0.4\n    tare_window_ms: 300\n    tare_max_velocity: 0.005"),
      "p.yaml");
  const auto& t = c.devices.force_sensor->tare;
  EXPECT_TRUE(t.enabled());
  EXPECT_DOUBLE_EQ(t.max_offset, 0.4);
  EXPECT_EQ(t.window_samples, 300);  // at 1 kHz
  EXPECT_DOUBLE_EQ(t.max_velocity, 0.005);
  EXPECT_TRUE(t.at_start);
  EXPECT_TRUE(t.at_engage);
  // The balance's sensor error is the sensor's half count until a tare widens it (the cycle's).
  EXPECT_DOUBLE_EQ(c.controller.slave_balance[0].force_error, plain_error);
}

TEST(Tare, BadValuesAreRefusedWithTheirPlace) {
  const std::string negative =
      error_of(replaced(paper_text(), kSensorScaleLine, kSensorScaleLine + "\n    max_tare: -1"));
  EXPECT_NE(negative.find("t.yaml:"), std::string::npos) << negative;
  EXPECT_NE(negative.find("devices.force_sensor.max_tare"), std::string::npos) << negative;
  const std::string at_start_without =
      error_of(replaced(paper_text(), kSensorScaleLine, kSensorScaleLine + "\n    tare_at_start: true"));
  EXPECT_NE(at_start_without.find("tare_at_start"), std::string::npos) << at_start_without;
  EXPECT_NE(at_start_without.find("max_tare above 0"), std::string::npos) << at_start_without;
  const std::string at_engage_without =
      error_of(replaced(paper_text(), kSensorScaleLine, kSensorScaleLine + "\n    tare_at_engage: true"));
  EXPECT_NE(at_engage_without.find("devices.force_sensor.tare_at_engage"), std::string::npos) << at_engage_without;
  EXPECT_NE(at_engage_without.find("a tare at engage needs tares on"), std::string::npos) << at_engage_without;
}

TEST(Tare, TheEmulatedSensorsOffsetIsReadPerAxis) {
  const std::string bus = "  bus: {adapter_tx_us: 20, adapter_rx_us: 30, response_us: {mean: 150, jitter: 50}}";
  const TeleopdConfig c =
      parse_teleopd_config(replaced(paper_text(), bus, bus + "\n  force_sensor: {offset: 0.3}"), "p.yaml");
  ASSERT_EQ(c.sim_force_sensor_offset.size(), 1U);
  EXPECT_DOUBLE_EQ(c.sim_force_sensor_offset[0], 0.3);
  const std::string bad = error_of(replaced(paper_text(), bus, bus + "\n  force_sensor: {offset: [0.3, 0.1]}"));
  EXPECT_NE(bad.find("sim.force_sensor.offset"), std::string::npos) << bad;
}

TEST(PositionScale, PerJointFixedWhileRunningAndPositive) {
  const std::string line = "  force_scale: 1           # master force = force_scale · measured interaction force";
  const TeleopdConfig c = parse_teleopd_config(replaced(paper_text(), line, line + "\n  position_scale: 0.5"), "p.yaml");
  EXPECT_DOUBLE_EQ(c.controller.gains.position_scale[0], 0.5);
  EXPECT_DOUBLE_EQ(parse_teleopd_config(paper_text(), "p.yaml").controller.gains.position_scale[0], 1.0);
  const std::string zero = error_of(replaced(paper_text(), line, line + "\n  position_scale: 0"));
  EXPECT_NE(zero.find("transparency.position_scale"), std::string::npos) << zero;
  // Not a tunable: a reload with another scale needs a restart.
  const auto changes =
      control::fixed_parameter_changes(parse_teleopd_config(paper_text(), "p.yaml").controller, c.controller);
  ASSERT_EQ(changes.size(), 1U);
  EXPECT_EQ(changes[0], "transparency.position_scale");
}

}  // namespace
}  // namespace teleop::config
