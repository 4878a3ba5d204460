// The outputs of `teleopd calibrate` (calibration_report.hpp): the fragment, pasted into each
// example config, passes `teleopd --check-config` and carries the written values; the JSON has the
// issue's keys; an axis that did not finish writes no friction.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/calibration_report.hpp"

namespace teleop::daemon {
namespace {

const std::filesystem::path kExamples = TELEOP_CONFIG_EXAMPLES_DIR;

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// A finished axis with figures like a Table I calibration's.
AxisCalibration axis(bool master, int index, double coulomb) {
  AxisCalibration a;
  a.master = master;
  a.axis = index;
  a.device_time_s = 79.3;
  a.status.phase = control::CalibrationPhase::done;
  auto& r = a.result;
  r.ok = true;
  r.fit.coulomb_positive = {.estimate = coulomb + 0.002, .bound = coulomb, .standard_error = 0.001};
  r.fit.coulomb_negative = {.estimate = coulomb + 0.004, .bound = coulomb + 0.002, .standard_error = 0.001};
  r.fit.viscous = {.estimate = 2.0, .bound = 1.97, .standard_error = 0.015};
  r.noise.sigma = {.estimate = 5.0e-4, .bound = 5.06e-4, .standard_error = 3e-6};
  r.noise.quantization_step = 1e-7;
  control::SegmentResult segment;
  segment.velocity = 0.005;
  segment.mean_torque = 0.11;
  segment.standard_error = 0.001;
  segment.in_fit = true;
  r.segments.push_back(segment);
  r.written = {.coulomb = coulomb, .coulomb_negative = coulomb + 0.002, .viscous = 1.97, .noise_sigma = 5.06e-4,
               .quantization_step = 1e-7};
  r.notes.push_back("ambiguity: a constant offset force would shift I+ and I- apart alike; none is seen here");
  return a;
}

// Replaces the example's passivity.friction block with the fragment's (the paste the README asks for).
std::string pasted(const std::string& config, const std::string& fragment) {
  const auto from = fragment.find("  friction:\n");
  EXPECT_NE(from, std::string::npos) << fragment;
  std::string block = fragment.substr(from);
  const auto master = block.find("  master_encoder:\n");
  if (master != std::string::npos) block = block.substr(0, master);
  std::istringstream lines(config);
  std::string out, line;
  bool skipping = false;
  while (std::getline(lines, line)) {
    if (line.rfind("  friction:", 0) == 0) {
      skipping = true;
      out += block;
      continue;
    }
    if (skipping && (line.rfind("    ", 0) == 0 || line.empty())) continue;
    skipping = false;
    out += line + "\n";
  }
  return out;
}

// The fragment's load line for an axis ("# for devices.<side>.axes[j]: load: {...}"), pasted into
// that axis's flow map in the config (every example writes its axes as `- {...}`).
std::string with_load(const std::string& config, const std::string& fragment, const std::string& side, int joint) {
  const std::string tag = "# for devices." + side + ".axes[" + std::to_string(joint) + "]: ";
  const auto at = fragment.find(tag);
  EXPECT_NE(at, std::string::npos) << tag << "\n" << fragment;
  if (at == std::string::npos) return config;
  const std::string line = fragment.substr(at + tag.size(), fragment.find('\n', at) - at - tag.size());
  auto item = config.find("\n  " + side + ":\n", config.find("\ndevices:\n"));
  for (int j = 0; j <= joint; ++j) item = config.find("- {", item + 1);
  return config.substr(0, item + 3) + line + ", " + config.substr(item + 3);
}

int check_config(const std::string& text, const std::string& name, std::string& output) {
  const auto file = std::filesystem::temp_directory_path() / ("teleop-calibration-" + name);
  std::ofstream(file) << text;
  std::ostringstream out, err;
  const int rc = config::check_config_command(file.string(), out, err);
  output = out.str() + err.str();
  std::filesystem::remove(file);
  return rc;
}

TEST(CalibrationReport, FragmentPastedIntoEachExampleIsAcceptedAndHoldsTheWrittenValues) {
  for (const char* name : {"paper-sim.yaml", "teleopd.yaml", "lab-2dof.yaml"}) {
    const std::string example = read_text(kExamples / name);
    const int joints = config::parse_teleopd_config(example, name).controller.joints;
    CalibrationReport report{.date = "2026-12-15T21:00:00Z", .config = name, .joints = joints, .axes = {}};
    for (int j = 0; j < joints; ++j) report.axes.push_back(axis(false, j, 0.095 + 0.01 * j));
    report.axes[0].identity = DriveIdentity{.vendor = 0x9A, .product = 0x1234, .serial = 42};
    // A load on every joint, the gravity term on the first.
    for (int j = 0; j < joints; ++j) {
      auto& load = report.axes[static_cast<std::size_t>(j)].result.load;
      load.fitted = load.written = true;
      load.gravity = j == 0;
      load.model = {.offset = 0.1 + 0.01 * j, .amplitude = j == 0 ? 0.5 : 0.0, .phase = j == 0 ? 0.3 : 0.0,
                    .error_bound = 0.02};
    }
    const std::string fragment = calibration_yaml(report);
    std::string text = pasted(example, fragment);
    for (int j = 0; j < joints; ++j) text = with_load(text, fragment, "slave", j);
    std::string output;
    ASSERT_EQ(check_config(text, name, output), 0) << output << "\n---\n" << text;
    const auto cfg = config::parse_teleopd_config(text, name);
    for (int j = 0; j < joints; ++j) {
      const auto& f = cfg.controller.slave_friction[static_cast<std::size_t>(j)];
      EXPECT_DOUBLE_EQ(f.coulomb, 0.095 + 0.01 * j) << name;
      ASSERT_TRUE(f.coulomb_negative.has_value()) << name;
      EXPECT_DOUBLE_EQ(*f.coulomb_negative, 0.097 + 0.01 * j) << name;
      EXPECT_DOUBLE_EQ(f.viscous, 1.97);
      EXPECT_DOUBLE_EQ(f.noise_sigma, 5.06e-4);
      EXPECT_DOUBLE_EQ(f.quantization_step, 1e-7);
      const auto& load = cfg.devices.slave[static_cast<std::size_t>(j)].load;
      EXPECT_EQ(load, report.axes[static_cast<std::size_t>(j)].result.load.model) << name << " joint " << j;
    }
    EXPECT_NE(fragment.find("# for devices.slave.axes[0]: load: {offset: 0.1, gravity: {amplitude: 0.5, phase: 0.3}, "
                            "error_bound: 0.02}"),
              std::string::npos)
        << fragment;
    EXPECT_NE(fragment.find("vendor 0x0000009A product 0x00001234 serial 0x0000002A"), std::string::npos) << fragment;
    // The identity it was calibrated on, for the boot's comparison (every slave joint of a map,
    // the first entry of a list).
    EXPECT_EQ(cfg.devices.slave[0].calibrated_on.fields[0], 0x9Au) << name;
    EXPECT_EQ(cfg.devices.slave[0].calibrated_on.fields[1], 0x1234u) << name;
    EXPECT_EQ(cfg.devices.slave[0].calibrated_on.fields[3], 42u) << name;
    EXPECT_NE(fragment.find("2026-12-15T21:00:00Z"), std::string::npos);
    EXPECT_NE(fragment.find("lower bound 0.095"), std::string::npos) << fragment;
  }
}

// A master axis's load is offered for its own axis, beside its encoder's figures; one not
// significant (written false) is not.
TEST(CalibrationReport, AMasterAxisLoadIsOfferedForThatAxis) {
  CalibrationReport report{.date = "d", .config = "c", .joints = 1, .axes = {}};
  report.axes.push_back(axis(false, 0, 0.095));
  report.axes.push_back(axis(true, 0, 0.0));
  auto& load = report.axes[1].result.load;
  load.fitted = true;
  load.model = {.offset = -0.2, .error_bound = 0.01};
  EXPECT_EQ(calibration_yaml(report).find("# for devices.master.axes[0]: load:"), std::string::npos);
  load.written = true;
  EXPECT_NE(calibration_yaml(report).find("# for devices.master.axes[0]: load: {offset: -0.2, error_bound: 0.01}"),
            std::string::npos)
      << calibration_yaml(report);
  EXPECT_EQ(calibration_yaml(report).find("devices.slave.axes[0]: load:"), std::string::npos);
}

TEST(CalibrationReport, JsonHasTheAxesAndWhatWasWritten) {
  CalibrationReport report{.date = "2026-12-15T21:00:00Z", .config = "paper-sim.yaml", .joints = 1, .axes = {}};
  report.axes.push_back(axis(false, 0, 0.095));
  const std::string json = calibration_json(report);
  for (const char* key : {"\"side\": \"slave\"", "\"axis\": 0", "\"coulomb\": {\"estimate\": 0.097, \"lower_bound\": 0.095",
                          "\"coulomb_negative\": {\"estimate\": 0.099, \"lower_bound\": 0.097", "\"viscous\": {\"estimate\": 2",
                          "\"breakaway\":", "\"noise_sigma\": {\"estimate\": 0.0005, \"upper_bound\": 0.000506",
                          "\"quantization_step\": 1e-07", "\"segments\": [", "\"written\": {\"friction\": [{\"coulomb\": 0.095",
                          "\"load\": {\"fitted\": false, \"written\": false", "\"load\": [null]}"}) {
    EXPECT_NE(json.find(key), std::string::npos) << key << "\n" << json;
  }
}

// A drive that reported its velocity: its standstill noise bound is written as the devices key
// to add (a comment: it is no passivity.friction key), and in the JSON; without, null.
TEST(CalibrationReport, TheDrivesVelocityNoiseIsOfferedForItsAxis) {
  CalibrationReport report{.date = "d", .config = "c", .joints = 1, .axes = {}};
  report.axes.push_back(axis(false, 0, 0.095));
  EXPECT_NE(calibration_json(report).find("\"drive_velocity_sigma\": null"), std::string::npos);
  EXPECT_EQ(calibration_yaml(report).find("velocity_noise_sigma"), std::string::npos);
  auto& noise = report.axes[0].result.noise;
  noise.drive_velocity_samples = 2500;
  noise.drive_velocity_sigma = {.estimate = 1e-4, .bound = 1.2e-4, .standard_error = 2e-6};
  EXPECT_NE(calibration_yaml(report).find(
                "# for devices.slave.axes[0]: velocity_noise_sigma: 0.00012, velocity_lag_ms: (the drive's velocity filter)"),
            std::string::npos)
      << calibration_yaml(report);
  EXPECT_NE(calibration_json(report).find("\"drive_velocity_sigma\": {\"estimate\": 0.0001, \"upper_bound\": 0.00012"),
            std::string::npos)
      << calibration_json(report);
  // Below one 0x606C unit at rest nothing is seen of the error: none offered.
  noise.drive_velocity_quantization_dominated = true;
  EXPECT_EQ(calibration_yaml(report).find("velocity_noise_sigma"), std::string::npos) << calibration_yaml(report);
  EXPECT_NE(calibration_json(report).find("\"drive_velocity_quantization_dominated\": true"), std::string::npos);
}

// A run whose cycle overran more than 5 % of its periods writes nothing, and says why with the
// share; the vcan tier's loaded-VM case (695 of 5287 periods) is refused, a stress-ng run's
// (27 of 5133) is not.
TEST(CalibrationReport, ADisturbedCycleIsRefusedWithItsShare) {
  EXPECT_EQ(calibration_disturbance(5106, 27), "");
  EXPECT_EQ(calibration_disturbance(0, 0), "");
  EXPECT_EQ(calibration_disturbance(950, 50), "");  // 5 %: at the limit
  EXPECT_EQ(calibration_disturbance(4592, 695),
            "the cycle was too disturbed for a fit: 13.1 % of its periods overran (at most 5 %), which biases "
            "viscous friction upwards; calibrate on an unloaded machine");
}

TEST(CalibrationReport, AnAxisThatStoppedWritesNoFrictionAndSaysWhy) {
  CalibrationReport report{.date = "d", .config = "c", .joints = 1, .axes = {}};
  report.axes.push_back(axis(false, 0, 0.095));
  report.axes[0].status.phase = control::CalibrationPhase::stopped;
  report.axes[0].status.stop = control::CalibrationStop::travel;
  report.axes[0].status.stop_value = 0.151;
  const std::string yaml = calibration_yaml(report);
  EXPECT_EQ(yaml.find("\n  friction:\n"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("# passivity.friction not written: slave axis 0 stopped: left the travel window (0.151)"),
            std::string::npos)
      << yaml;
  EXPECT_NE(calibration_json(report).find("\"written\": {\"friction\": [], \"load\": []}"), std::string::npos);
}

TEST(CalibrationReport, WritesBothFilesIntoANewDirectory) {
  const auto dir = std::filesystem::temp_directory_path() / "teleop-calibration-out" / "sub";
  std::filesystem::remove_all(dir.parent_path());
  CalibrationReport report{.date = "d", .config = "c", .joints = 1, .axes = {}};
  report.axes.push_back(axis(false, 0, 0.095));
  write_calibration_report(report, dir.string());
  EXPECT_EQ(read_text(dir / "calibration.yaml"), calibration_yaml(report));
  EXPECT_EQ(read_text(dir / "calibration.json"), calibration_json(report));
  EXPECT_FALSE(std::filesystem::exists(dir / "calibration.yaml.tmp"));
  std::filesystem::remove_all(dir.parent_path());
  const std::string python = std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  EXPECT_EQ(plot_command("/o", "/p/plot_figures.py"),
            python + " '/p/plot_figures.py' --calibration '/o/calibration.json' --out '/o'");
}

TEST(CalibrationReport, StatusLineGivesPhaseSegmentAndTimeLeft) {
  control::CalibrationStatus s;
  s.phase = control::CalibrationPhase::friction;
  s.segment = 3;
  s.segments = 12;
  s.time_left_s = 52.4;
  EXPECT_EQ(calibration_status_line(false, 0, s), "slave axis 0: friction, segment 3/12, 52 s left");
  s.phase = control::CalibrationPhase::stopped;
  s.stop = control::CalibrationStop::torque;
  s.stop_value = 3.0;
  EXPECT_EQ(calibration_status_line(true, 1, s), "master axis 1: stopped, reached calibration.max_torque (3)");
  // Aborted by the run (a safe stop): where it was, not a reason of its own ("none (0)").
  s.stop = control::CalibrationStop::none;
  EXPECT_EQ(calibration_status_line(false, 0, s), "slave axis 0: stopped by the run in friction segment 3/12");
  s.segment = 0;
  EXPECT_EQ(calibration_status_line(false, 0, s), "slave axis 0: stopped by the run in the standstill phase");
}

}  // namespace
}  // namespace teleop::daemon
