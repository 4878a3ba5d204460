// Accuracy of `teleopd calibrate`'s controller and analysis against the emulator's plant, in
// lockstep (issue 11, "Accuracy, against the emulator"). Each test prints its measured figures.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "calibration_loop.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/calibration_report.hpp"

namespace teleop::sim::testing {
namespace {

using control::CalibrationPhase;
using control::CalibrationResult;

DeviceModel table1() { return DeviceModel{.mass = 0.1, .coulomb = 0.1, .viscous = 2.0}; }

bool has_note(const CalibrationResult& r, const std::string& part) {
  for (const auto& n : r.notes) {
    if (n.find(part) != std::string::npos) return true;
  }
  return false;
}

void print(const char* name, const CalibrationRun& run) {
  const auto& f = run.result.fit;
  const auto& n = run.result.noise;
  std::printf("[%s] device time %.1f s, phase %s; I+ %.5f (lb %.5f, se %.5f), I- %.5f (lb %.5f, se %.5f), "
              "b_v %.4f (lb %.4f, se %.4f); sigma %.4g (ub %.4g); written coulomb %.5f coulomb_negative %.5f "
              "viscous %.4f noise_sigma %.4g; birge %.2f dof %.0f; ripple %.3g%s\n",
              name, run.device_time_s, std::string(to_string(run.status.phase)).c_str(), f.coulomb_positive.estimate,
              f.coulomb_positive.bound, f.coulomb_positive.standard_error, f.coulomb_negative.estimate,
              f.coulomb_negative.bound, f.coulomb_negative.standard_error, f.viscous.estimate, f.viscous.bound,
              f.viscous.standard_error, n.sigma.estimate, n.sigma.bound, run.result.written.coulomb,
              run.result.written.coulomb_negative, run.result.written.viscous, run.result.written.noise_sigma,
              f.birge_ratio, f.dof, run.result.ripple.amplitude, run.result.ripple.significant ? " (significant)" : "");
  for (const auto& s : run.result.segments) {
    std::printf("    segment %2d v %+8.4f measured %+8.4f torque %+8.5f se %.5f n %5ld resid %+8.5f%s%s%s\n", s.index + 1,
                s.velocity, s.measured_velocity, s.mean_torque, s.standard_error, s.samples, s.residual,
                s.stribeck ? " stribeck" : "", s.contact ? " contact" : "", s.in_fit ? "" : " (not in fit)");
  }
  for (const auto& note : run.result.notes) std::printf("    note: %s\n", note.c_str());
}

// The largest |plant's load - fitted model| on the calibration's window: what error_bound must cover.
double load_error(const DeviceModel& plant, const control::LoadFit& load) {
  double worst = 0.0;
  for (int i = 0; i <= 200; ++i) {
    const double q = load.window_min + (load.window_max - load.window_min) * i / 200.0;
    worst = std::max(worst, std::abs(plant.conservative_force(q) - load.model.torque(q)));
  }
  return worst;
}

void print_load(const char* name, const control::LoadFit& l, double error) {
  std::printf("[%s] load: offset %.5f (se %.5f), amplitude %.5f (se %.5f), phase %.5f (se %.5f)%s; error_bound %.5f "
              "(band %.5f + residual %.5f) over [%.3f, %.3f], largest |truth - model| %.5f; %d bins\n",
              name, l.offset.estimate, l.offset.standard_error, l.amplitude.estimate, l.amplitude.standard_error,
              l.phase.estimate, l.phase.standard_error, l.gravity ? "" : " (no gravity term)", l.model.error_bound,
              l.band, l.spread, l.window_min, l.window_max, error, l.observations);
}

TEST(CalibrationAccuracy, TableOnePlantWithinFivePercent) {
  const auto run = run_calibration(calibration_plant(table1()), calibration_settings(), 1);
  print("Table I", run);
  ASSERT_EQ(run.status.phase, CalibrationPhase::done);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  const auto& f = run.result.fit;
  EXPECT_NEAR(f.coulomb_positive.estimate, 0.1, 0.005);
  EXPECT_NEAR(f.coulomb_negative.estimate, 0.1, 0.005);
  EXPECT_NEAR(f.viscous.estimate, 2.0, 0.1);
  EXPECT_NEAR(run.result.noise.sigma.estimate, 5e-4, 5e-5);
  EXPECT_FALSE(run.result.ripple.significant);
  // What is written is below the truth (friction) and above it (noise).
  EXPECT_LE(run.result.written.coulomb, 0.1);
  EXPECT_LE(run.result.written.viscous, 2.0);
  EXPECT_GE(run.result.written.noise_sigma, 5e-4);
  EXPECT_LE(run.device_time_s, 90.0);
  // No load in the plant: none offered (the offset within 2 standard errors of 0).
  EXPECT_FALSE(run.result.load.written) << run.result.load.offset.estimate << " +- " << run.result.load.offset.standard_error;
}

TEST(CalibrationAccuracy, TableOneBoundsHoldInAtLeast19Of20Seeds) {
  int positive = 0, negative = 0, viscous = 0, sigma = 0;
  double worst_coulomb = 0.0, worst_viscous = 0.0, worst_sigma = 0.0, longest = 0.0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const auto run = run_calibration(calibration_plant(table1()), calibration_settings(), seed);
    ASSERT_TRUE(run.result.ok) << seed << ": " << run.result.failure;
    const auto& f = run.result.fit;
    positive += f.coulomb_positive.bound <= 0.1;
    negative += f.coulomb_negative.bound <= 0.1;
    viscous += f.viscous.bound <= 2.0;
    sigma += run.result.noise.sigma.bound >= 5e-4;
    worst_coulomb = std::max({worst_coulomb, std::abs(f.coulomb_positive.estimate / 0.1 - 1.0),
                              std::abs(f.coulomb_negative.estimate / 0.1 - 1.0)});
    worst_viscous = std::max(worst_viscous, std::abs(f.viscous.estimate / 2.0 - 1.0));
    worst_sigma = std::max(worst_sigma, std::abs(run.result.noise.sigma.estimate / 5e-4 - 1.0));
    longest = std::max(longest, run.device_time_s);
  }
  std::printf("[Table I, seeds 1-20] lower bound <= truth: I+ %d, I- %d, b_v %d; sigma upper bound >= truth %d; "
              "worst estimate error: Coulomb %.2f %%, viscous %.2f %%, sigma %.2f %%; longest run %.1f s\n",
              positive, negative, viscous, sigma, 100 * worst_coulomb, 100 * worst_viscous, 100 * worst_sigma, longest);
  EXPECT_GE(positive, 19);
  EXPECT_GE(negative, 19);
  EXPECT_GE(viscous, 19);
  EXPECT_GE(sigma, 19);
  EXPECT_LE(worst_coulomb, 0.05);
  EXPECT_LE(worst_viscous, 0.05);
  EXPECT_LE(worst_sigma, 0.10);
  EXPECT_LE(longest, 90.0);
}

TEST(CalibrationAccuracy, AsymmetricPlantPerDirection) {
  const auto run = run_calibration(
      calibration_plant({.mass = 0.1, .coulomb = 0.12, .viscous = 1.5, .coulomb_negative = 0.08}),
      calibration_settings(), 2);
  print("asymmetric +0.12/-0.08 N, 1.5 N s/m", run);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  const auto& f = run.result.fit;
  EXPECT_NEAR(f.coulomb_positive.estimate, 0.12, 0.05 * 0.12);
  EXPECT_NEAR(f.coulomb_negative.estimate, 0.08, 0.05 * 0.08);
  EXPECT_NEAR(f.viscous.estimate, 1.5, 0.05 * 1.5);
  EXPECT_LE(run.result.written.coulomb, 0.08);
  EXPECT_LE(run.result.written.coulomb_negative, 0.08);
  EXPECT_TRUE(f.asymmetric);
}

TEST(CalibrationAccuracy, OffsetPlantWritesTheSmallerSideAndNamesTheAmbiguity) {
  const auto run = run_calibration(calibration_plant({.mass = 0.1, .coulomb = 0.1, .viscous = 2.0, .offset = 0.05}),
                                   calibration_settings(), 3);
  print("offset 0.05 N, Coulomb 0.1 N", run);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  EXPECT_LE(run.result.written.coulomb, 0.1);
  // The offset pushes along +: I+ = 0.1 - 0.05, I- = 0.1 + 0.05.
  EXPECT_NEAR(run.result.fit.coulomb_positive.estimate, 0.05, 0.005);
  EXPECT_NEAR(run.result.fit.coulomb_negative.estimate, 0.15, 0.005);
  EXPECT_TRUE(has_note(run.result, "constant offset force"));
  EXPECT_TRUE(has_note(run.result, "safe under either reading"));
  // The load: the mean of the two directions, within its bound; I- less the load on the negative side.
  const auto& l = run.result.load;
  print_load("offset 0.05 N", l, load_error(calibration_plant({.offset = 0.05}).slave, l));
  ASSERT_TRUE(l.written);
  EXPECT_FALSE(l.gravity);
  EXPECT_NEAR(l.model.offset, 0.05, 0.005);
  EXPECT_LE(std::abs(l.model.offset - 0.05), l.model.error_bound);
  EXPECT_NEAR(l.symmetric_coulomb, 0.1, 0.005);
  EXPECT_LE(run.result.written.coulomb_negative, 0.1);
}

// A revolute joint under gravity 0.5 N·m sin(q + 0.3) and a constant 0.1 N·m, Table I friction
// (read in rad and N·m), calibrated over 1 rad with the hold.
DeviceModel gravity_plant() {
  return DeviceModel{.mass = 0.1, .coulomb = 0.1, .viscous = 2.0, .offset = 0.1, .gravity_amplitude = 0.5,
                     .gravity_phase = 0.3};
}
control::CalibrationSettings gravity_settings(bool gravity) {
  auto s = calibration_settings();
  s.travel_min = -0.5;
  s.travel_max = 0.5;
  s.max_velocity = 0.8;
  s.hold = true;
  s.gravity = gravity;
  return s;
}

TEST(CalibrationLoad, GravityAndOffsetAreRecoveredAndTheBoundHoldsTheTruth) {
  const DeviceModel d = gravity_plant();
  const auto run = run_calibration(calibration_plant(d), gravity_settings(true), 11);
  print("gravity 0.5 N m sin(q + 0.3) + 0.1 N m", run);
  ASSERT_EQ(run.status.phase, CalibrationPhase::done) << to_string(run.status.stop);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  const auto& l = run.result.load;
  const double error = load_error(d, l);
  print_load("gravity", l, error);
  ASSERT_TRUE(l.gravity);
  ASSERT_TRUE(l.written);
  // Tolerances: above the worst of seeds 1-10 (0.023, 0.010, 0.043: TheBoundHoldsTheTruthInEverySeed).
  EXPECT_NEAR(l.model.offset, 0.1, 0.03);
  EXPECT_NEAR(l.model.amplitude, 0.5, 0.02);
  EXPECT_NEAR(l.model.phase, 0.3, 0.05);
  EXPECT_LE(error, l.model.error_bound);   // the bound holds the plant's truth everywhere on the window
  EXPECT_LE(l.model.error_bound, 0.05);    // and is tight enough to be of use (10 % of the amplitude)
  // The friction is still written from below.
  EXPECT_LE(run.result.written.coulomb, 0.1);
  EXPECT_LE(run.result.written.coulomb_negative, 0.1);
  EXPECT_LE(run.result.written.viscous, 2.0);
}

// Over seeds 1-10, with and without the gravity term: the bound holds the plant's truth on the
// whole window every time; the worst estimate errors are printed (the tolerances above).
TEST(CalibrationLoad, TheBoundHoldsTheTruthInEverySeed) {
  const DeviceModel d = gravity_plant();
  for (const bool gravity : {true, false}) {
    double offset = 0.0, amplitude = 0.0, phase = 0.0, worst_ratio = 0.0, widest = 0.0;
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
      const auto run = run_calibration(calibration_plant(d), gravity_settings(gravity), seed);
      ASSERT_TRUE(run.result.ok) << seed << ": " << run.result.failure;
      const auto& l = run.result.load;
      ASSERT_TRUE(l.written) << seed;
      const double error = load_error(d, l);
      EXPECT_LE(error, l.model.error_bound) << "seed " << seed << (gravity ? ", gravity" : ", offset only");
      worst_ratio = std::max(worst_ratio, error / l.model.error_bound);
      widest = std::max(widest, l.model.error_bound);
      offset = std::max(offset, std::abs(l.model.offset - 0.1));
      amplitude = std::max(amplitude, std::abs(l.model.amplitude - 0.5));
      phase = std::max(phase, std::abs(l.model.phase - 0.3));
    }
    std::printf("[load, seeds 1-10, %s] worst |truth - model| / error_bound %.2f, widest error_bound %.4f; worst "
                "error of offset %.4f, amplitude %.4f, phase %.4f rad\n",
                gravity ? "gravity" : "offset only", worst_ratio, widest, offset, amplitude, phase);
  }
}

// The positive control: calibration.gravity false on the same plant fits the offset only; the
// sine it leaves out is what the bound must then cover (its residual over the window).
TEST(CalibrationLoad, WithoutGravityOnlyTheOffsetIsFittedAndTheBoundCoversTheSine) {
  const DeviceModel d = gravity_plant();
  const auto run = run_calibration(calibration_plant(d), gravity_settings(false), 11);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  const auto& l = run.result.load;
  const double error = load_error(d, l);
  print_load("gravity plant, calibration.gravity false", l, error);
  EXPECT_FALSE(l.gravity);
  EXPECT_EQ(l.model.amplitude, 0.0);
  EXPECT_TRUE(l.written);
  EXPECT_GT(error, 0.1);  // the unfitted sine: far from the model
  EXPECT_LE(error, l.model.error_bound);
  EXPECT_TRUE(has_note(run.result, "constant offset force"));
  EXPECT_TRUE(has_note(run.result, "the mean of the two directions"));
  EXPECT_FALSE(has_note(run.result, "load: gravity amplitude"));
}

// Over 0.3 rad the sine is nearly a line: the gravity fit is refused, naming the span and the minimum.
TEST(CalibrationLoad, ANarrowTravelRefusesTheGravityFitAndSaysWhy) {
  const DeviceModel d = gravity_plant();
  auto settings = gravity_settings(true);
  settings.travel_min = -0.15;
  settings.travel_max = 0.15;
  settings.max_velocity = 0.4;
  const auto run = run_calibration(calibration_plant(d), settings, 12);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  const auto& l = run.result.load;
  const double error = load_error(d, l);
  print_load("gravity plant, 0.3 rad of travel", l, error);
  EXPECT_FALSE(l.gravity);
  EXPECT_EQ(l.model.amplitude, 0.0);
  EXPECT_TRUE(has_note(run.result, "its fit needs at least 0.5 rad: only the offset is fitted")) << run.result.notes[0];
  EXPECT_LE(error, l.model.error_bound);
}

TEST(CalibrationAccuracy, StribeckPlantWritesAtMostTheLowestSlidingFriction) {
  const DeviceModel d{.mass = 0.1, .coulomb = 0.1, .viscous = 2.0, .stribeck_breakaway = 0.15, .stribeck_velocity = 0.01};
  const auto run = run_calibration(calibration_plant(d), calibration_settings(), 4);
  print("Stribeck 0.15 -> 0.1 N at 0.01 m/s", run);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  // The sliding friction F_c(v) falls with |v| towards coulomb: its lowest in the range is at the top.
  double lowest = 1e9;
  for (const auto& s : run.result.segments) lowest = std::min(lowest, sim::coulomb_magnitude(d, s.velocity, s.velocity, 0.0));
  std::printf("[Stribeck] lowest sliding friction in the range %.5f N, written %.5f N\n", lowest, run.result.written.coulomb);
  EXPECT_LE(run.result.written.coulomb, lowest);
  EXPECT_GT(run.result.fit.stribeck_below, 0.0);
  EXPECT_GT(run.result.fit.breakaway_positive, 0.11);
}

TEST(CalibrationAccuracy, RipplePlantIsSeenAndWrittenBelowItsLowest) {
  const DeviceModel d{.mass = 0.1, .coulomb = 0.1, .viscous = 2.0, .ripple_amplitude = 0.02, .ripple_period = 0.02};
  const auto run = run_calibration(calibration_plant(d), calibration_settings(), 5);
  print("ripple 0.02 N, 20 mm", run);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  EXPECT_TRUE(run.result.ripple.significant);
  EXPECT_LE(run.result.written.coulomb, 0.08 + 0.005);
}

TEST(CalibrationAccuracy, QuickTakesAtMost20sWithWiderBounds) {
  const auto full = run_calibration(calibration_plant(table1()), calibration_settings(), 6);
  const auto quick = run_calibration(calibration_plant(table1()), calibration_settings().quick(), 6);
  print("Table I --quick", quick);
  ASSERT_EQ(quick.status.phase, CalibrationPhase::done);
  ASSERT_TRUE(quick.result.ok) << quick.result.failure;
  std::printf("[--quick] device time %.1f s (default %.1f s); Coulomb standard error %.5f (default %.5f)\n",
              quick.device_time_s, full.device_time_s, quick.result.fit.coulomb_positive.standard_error,
              full.result.fit.coulomb_positive.standard_error);
  EXPECT_LE(quick.device_time_s, 20.0);
  EXPECT_GT(quick.result.fit.coulomb_positive.standard_error, full.result.fit.coulomb_positive.standard_error);
  EXPECT_NEAR(quick.result.fit.coulomb_positive.estimate, 0.1, 0.01);
  EXPECT_NEAR(quick.result.fit.viscous.estimate, 2.0, 0.2);
  EXPECT_LE(quick.result.written.coulomb, 0.1);
}

// A loaded host: two samples of three held, at 250 Hz. The torques of held periods acted and
// count (left out, the loop's harder push on a stale position read viscous friction 11 % low:
// 1.775 +- 0.016 against 2.0), their positions do not; every segment keeps enough samples.
TEST(CalibrationAccuracy, HeldSamplesCountTheirTorqueNotTheirPosition) {
  const auto loaded = run_calibration(calibration_plant(table1()), calibration_settings().quick(), 7, 4e-3, 2);
  print("Table I --quick, 250 Hz, 2 of 3 samples held", loaded);
  ASSERT_EQ(loaded.status.phase, CalibrationPhase::done);
  ASSERT_TRUE(loaded.result.ok) << loaded.result.failure;
  for (const auto& s : loaded.result.segments) {
    EXPECT_FALSE(s.too_short) << "segment " << s.index << " (" << s.velocity << " per s): " << s.samples << " samples";
  }
  const auto& fit = loaded.result.fit;
  EXPECT_NEAR(fit.coulomb_positive.estimate, 0.1, 4 * fit.coulomb_positive.standard_error);
  EXPECT_NEAR(fit.coulomb_negative.estimate, 0.1, 4 * fit.coulomb_negative.standard_error);
  EXPECT_NEAR(fit.viscous.estimate, 2.0, 4 * fit.viscous.standard_error);
  EXPECT_LE(loaded.result.written.coulomb, std::min(fit.coulomb_positive.estimate, fit.coulomb_negative.estimate));
  EXPECT_LE(loaded.result.written.viscous, fit.viscous.estimate);
}

TEST(CalibrationAccuracy, SegmentsInContactWithTheWallAreExcluded) {
  PlantModel m = calibration_plant(table1());
  m.wall.enabled = true;
  m.wall.position = -0.1;  // inside the travel window
  const auto run = run_calibration(m, calibration_settings(), 7);
  print("wall at -0.1 m", run);
  ASSERT_TRUE(run.result.ok) << run.result.failure;
  int contact = 0;
  for (const auto& s : run.result.segments) contact += s.contact;
  EXPECT_GT(contact, 0);
  EXPECT_TRUE(has_note(run.result, "the force sensor read contact"));
  EXPECT_NEAR(run.result.fit.coulomb_negative.estimate, 0.1, 0.01);
}

TEST(CalibrationAccuracy, ReachingMaxTorqueStopsWithZeroTorque) {
  auto settings = calibration_settings();
  settings.max_torque = 0.5;  // the fast levels need ~0.74 N
  PlantModel m = calibration_plant(table1());
  control::CalibrationController controller(settings, 1e-3);
  Plant plant(m);
  Encoder encoder(m.encoder, 9);
  control::JointVector zero = control::JointVector::Zero(1), applied = zero;
  control::CalibrationStatus status;
  for (int k = 0; k < 200000 && !status.finished(); ++k) {
    status = controller.step(encoder.measure(plant.slave_position()[0]));
    plant.advance(zero, applied, 1e-3);
    applied[0] = status.torque;
  }
  std::printf("[max_torque 0.5 N] %s at %.3f s: %s\n", std::string(to_string(status.stop)).c_str(),
              controller.elapsed_s(), std::string(to_string(status.phase)).c_str());
  EXPECT_EQ(status.phase, CalibrationPhase::stopped);
  EXPECT_EQ(status.stop, control::CalibrationStop::torque);
  EXPECT_EQ(status.torque, 0.0);
  EXPECT_EQ(controller.step(0.0).torque, 0.0);  // and stays zero
}

TEST(CalibrationAccuracy, LeavingTheTravelWindowStops) {
  // An offset above the static friction pulls the free joint out of the window during phase 1.
  PlantModel m = calibration_plant({.mass = 0.1, .coulomb = 0.1, .viscous = 2.0, .offset = 0.3});
  auto settings = calibration_settings();
  settings.max_velocity = 5.0;
  settings.velocities[0] = 0.05;
  settings.velocities[1] = 0.2;
  settings.velocity_count = 2;
  const auto run = run_calibration(m, settings, 10);
  std::printf("[offset 0.3 N, hold off] %s after %.2f s at %.4f m\n", std::string(to_string(run.status.stop)).c_str(),
              run.device_time_s, run.status.stop_value);
  EXPECT_EQ(run.status.phase, CalibrationPhase::stopped);
  EXPECT_EQ(run.status.stop, control::CalibrationStop::travel);
  EXPECT_EQ(run.status.torque, 0.0);
  // With the hold the same joint stays put and the calibration runs.
  settings.hold = true;
  const auto held = run_calibration(m, settings, 10);
  EXPECT_EQ(held.status.phase, CalibrationPhase::done) << to_string(held.status.stop);
}

}  // namespace
}  // namespace teleop::sim::testing

// The round trip's first half on the in-process plant: calibrate the emulated Table I device,
// write the report, paste the fragment into paper-sim.yaml; the config accepts it and holds the
// written values. TELEOP_CALIBRATION_OUT=DIR keeps the report (the plot test's fixture is one).
namespace teleop::sim::testing {
namespace {

std::string read_file(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(CalibrationRoundTrip, TableOneFragmentPastesIntoPaperSim) {
  const auto run = run_calibration(calibration_plant(table1()), calibration_settings(), 1);
  ASSERT_TRUE(run.result.ok);
  daemon::CalibrationReport report{.date = daemon::utc_timestamp(), .config = "paper-sim.yaml", .quick = false,
                                   .joints = 1, .axes = {}};
  daemon::AxisCalibration axis;
  axis.status = run.status;
  axis.device_time_s = run.device_time_s;
  axis.result = run.result;
  report.axes.push_back(axis);
  const char* keep = std::getenv("TELEOP_CALIBRATION_OUT");
  const std::filesystem::path dir = keep != nullptr ? std::filesystem::path(keep)
                                                    : std::filesystem::temp_directory_path() / "teleop-roundtrip";
  daemon::write_calibration_report(report, dir.string());
  const std::string fragment = read_file(dir / "calibration.yaml");
  std::printf("%s", fragment.c_str());
  // Paste: the fragment's friction block replaces the example's.
  const std::string example = read_file(std::filesystem::path(TELEOP_CONFIG_EXAMPLES_DIR) / "paper-sim.yaml");
  std::istringstream lines(example);
  std::string text, line;
  bool skipping = false;
  const std::string block = fragment.substr(fragment.find("  friction:\n"));
  while (std::getline(lines, line)) {
    if (line.rfind("  friction:", 0) == 0) {
      skipping = true;
      text += block;
      continue;
    }
    if (skipping && line.rfind("    ", 0) == 0) continue;
    skipping = false;
    text += line + "\n";
  }
  const auto cfg = config::parse_teleopd_config(text, "paper-sim.yaml + calibration.yaml");
  const auto& f = cfg.controller.slave_friction[0];
  EXPECT_NEAR(f.coulomb, run.result.written.coulomb, 1e-6);
  ASSERT_TRUE(f.coulomb_negative.has_value());
  EXPECT_NEAR(*f.coulomb_negative, run.result.written.coulomb_negative, 1e-6);
  EXPECT_NEAR(f.viscous, run.result.written.viscous, 1e-5);
  EXPECT_NEAR(f.noise_sigma, run.result.written.noise_sigma, 1e-9);
  EXPECT_LE(f.coulomb, 0.1);
  EXPECT_LE(f.viscous, 2.0);
  EXPECT_GE(f.noise_sigma, 5e-4);
  // The second half: teleop-sim sec5 (the §V closed loop, 20 s) with the pasted friction.
  const auto sec5 = run_closed_loop(cfg.controller, cfg.plant, 20.0, 1);
  const double ratio = sec5.reclaimed_J / sec5.friction_dissipated_J;
  std::printf("[round trip] sec5 with the calibrated friction: dissipated %.4f J, reclaimed %.4f J (%.1f %%), "
              "max excess %.3g J\n", sec5.friction_dissipated_J, sec5.reclaimed_J, 100 * ratio, sec5.max_reclaim_excess_J);
  EXPECT_GE(ratio, 0.88);
  EXPECT_LE(sec5.max_reclaim_excess_J, 0.0);
  if (keep == nullptr) std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace teleop::sim::testing
