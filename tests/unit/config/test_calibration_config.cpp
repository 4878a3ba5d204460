// The `calibration:` section (calibration_config.hpp): the examples' sections, and bad sections
// refused with file:line:column, key path, what was found and what was expected.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "teleop/config/calibration_config.hpp"
#include "teleop/config/teleopd_config.hpp"

namespace teleop::config {
namespace {

const std::filesystem::path kExamples = TELEOP_CONFIG_EXAMPLES_DIR;

std::string paper() {
  std::ifstream in(kExamples / "paper-sim.yaml");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The example with one line of its calibration section replaced (or removed, with "").
std::string with(const std::string& line_start, const std::string& replacement) {
  std::string text = paper();
  const auto at = text.find("\n" + line_start);
  EXPECT_NE(at, std::string::npos) << line_start;
  const auto end = text.find('\n', at + 1);
  return text.substr(0, at + 1) + replacement + (replacement.empty() ? "" : "\n") + text.substr(end + 1);
}

std::string refusal(const std::string& text) {
  try {
    (void)parse_teleopd_config(text, "c.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(CalibrationConfig, TheExamplesCarryASection) {
  const auto c = parse_teleopd_config(paper(), "paper-sim.yaml");
  ASSERT_TRUE(c.calibration.has_value());
  const auto& s = c.calibration->settings;
  EXPECT_EQ(s.travel_min, -0.15);
  EXPECT_EQ(s.travel_max, 0.15);
  EXPECT_EQ(s.max_velocity, 0.4);
  EXPECT_EQ(s.max_torque, 3.0);
  EXPECT_EQ(s.standstill_s, 10.0);
  EXPECT_FALSE(s.hold);
  const auto quick = calibration_settings(c, true);
  EXPECT_EQ(quick.standstill_s, 3.0);
  EXPECT_EQ(quick.segment_s, 1.8);
  EXPECT_EQ(quick.levels, 4);
  for (const char* name : {"lab-2dof.yaml", "teleopd.yaml"}) {
    EXPECT_TRUE(load_teleopd_config((kExamples / name).string()).calibration.has_value()) << name;
  }
  // One count of the slave's encoder, from counts_per_unit and the gear ratio.
  EXPECT_DOUBLE_EQ(quantization_step(c.devices.slave[0]), 1e-7);
  const auto lab = load_teleopd_config((kExamples / "lab-2dof.yaml").string());
  EXPECT_NEAR(quantization_step(lab.devices.slave[0]), 1.0 / (2607.594 * 50), 1e-12);
}

// calibration.gravity: the load fit's sine term (calibration_fit.hpp); off unless asked for.
TEST(CalibrationConfig, GravityAsksForTheLoadsSineAndIsABoolean) {
  EXPECT_FALSE(parse_teleopd_config(paper(), "paper-sim.yaml").calibration->settings.gravity);
  const auto lab = load_teleopd_config((kExamples / "lab-2dof.yaml").string());
  EXPECT_FALSE(lab.calibration->settings.gravity);
  const auto on = parse_teleopd_config(with("  hold:", "  hold: true\n  gravity: true"), "c.yaml");
  EXPECT_TRUE(on.calibration->settings.gravity);
  EXPECT_TRUE(on.calibration->settings.hold);
  EXPECT_EQ(refusal(with("  hold:", "  gravity: 0.5")),
            "c.yaml:98:12: calibration.gravity: found '0.5', expected true or false");
}

TEST(CalibrationConfig, WithoutTheSectionCalibrateIsRefusedNamingTheFile) {
  std::string text = paper();
  const auto from = text.find("calibration:\n");
  const auto to = text.find("\nbuses:");
  text.erase(from, to - from);
  const auto c = parse_teleopd_config(text, "c.yaml");  // normal operation needs none
  EXPECT_FALSE(c.calibration.has_value());
  try {
    (void)calibration_settings(c, false);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "c.yaml: calibration: found nothing, expected a calibration section with travel, "
                           "max_velocity and max_torque (teleopd calibrate needs it)");
  }
}

TEST(CalibrationConfig, BadSectionsAreRefusedWithWhereAndWhat) {
  EXPECT_EQ(refusal(with("  travel:", "")),
            "c.yaml:94:3: calibration.travel: found nothing, expected [min, max] in m or rad, the window the axis "
            "stays in (required)");
  EXPECT_EQ(refusal(with("  travel:", "  travel: 0.15")),
            "c.yaml:93:11: calibration.travel: found '0.15', expected [min, max] in m or rad, the window the axis "
            "stays in (required)");
  EXPECT_EQ(refusal(with("  travel:", "  travel: [0.15, -0.15]")),
            "c.yaml:93:11: calibration.travel: found a list, expected [min, max] with max > min");
  EXPECT_EQ(refusal(with("  travel:", "  travel: [-0.15, 1e9]")),
            "c.yaml:93:19: calibration.travel[1]: found '1e9', expected [-1000, 1000] m or rad");
  EXPECT_EQ(refusal(with("  max_torque:", "")),
            "c.yaml:93:3: calibration.max_torque: found nothing, expected a limit (required: reaching it stops the "
            "calibration)");
  EXPECT_EQ(refusal(with("  max_velocity: 0.4", "  max_velocity: -1")),
            "c.yaml:95:17: calibration.max_velocity: found '-1', expected [1e-6, 1000] m/s or rad/s");
  EXPECT_EQ(refusal(with("  # velocities:", "  velocities: [0.01, 0.005]")),
            "c.yaml:99:15: calibration.velocities: found a list, expected a list of increasing velocities");
  EXPECT_EQ(refusal(with("  # velocities:", "  velocities: [0.01, 0.5]")),
            "c.yaml:99:15: calibration.velocities: found a list, expected velocities below max_velocity (0.4)");
  EXPECT_EQ(refusal(with("  standstill_s:", "  stand_still_s: 10")).substr(0, 70),
            "c.yaml:97:3: calibration.stand_still_s: unknown key 'stand_still_s', e");
  EXPECT_EQ(refusal(with("  quick:", "  quick: {levels: 40}")),
            "c.yaml:107:19: calibration.quick.levels: found '40', expected an integer in [2, 16]");
  // Cross-checks: the fastest level must cruise inside the window.
  EXPECT_EQ(refusal(with("  travel:", "  travel: [-0.05, 0.05]")),
            "c.yaml:93:3: calibration: calibration.max_velocity = 0.4: expected a top velocity (0.32) that cruises "
            "settle_s + 0.25 s inside the travel window (0.1): lower it, widen the travel or raise acceleration");
  EXPECT_EQ(refusal(with("  settle_s:", "  settle_s: 6")),
            "c.yaml:93:3: calibration: calibration.segment_s: expected longer than settle_s (and quick.segment_s too)");
}

}  // namespace
}  // namespace teleop::config
