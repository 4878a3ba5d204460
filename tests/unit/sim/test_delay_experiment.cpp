// Master and slave on two PCs, offline (issue 14): the channel model, and the passivity promise
// over delayed, jittery, lossy and duplicating channels, judged by the plants' ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <cmath>
#include <vector>

#include "teleop/control/parameter_error.hpp"
#include "teleop/sim/channel_model.hpp"
#include "teleop/sim/delay_experiment.hpp"
#include "teleop/sim/experiments.hpp"

namespace teleop::sim {
namespace {

using control::ControllerParameters;

struct Sent {
  int index;
  double time_s;
};

// Sends one packet a millisecond for `n` ms; returns (index, arrival time) in delivery order.
std::vector<std::pair<Sent, double>> transmit(const ChannelSettings& s, std::uint64_t seed, int n = 20000) {
  Channel<Sent> channel(s, seed);
  std::vector<std::pair<Sent, double>> got;
  for (int k = 0; k < n + 2000; ++k) {
    const double t = k * 1e-3;
    channel.deliver(t, [&](const Sent& p) { got.emplace_back(p, t); });
    if (k < n) channel.send({k, t}, t);
  }
  return got;
}

TEST(Channel, DelayJitterAndLossAreWhatWasAskedAndJitterReorders) {
  const ChannelSettings s{.delay_s = 0.025, .jitter = 0.2, .loss = 0.05};
  const auto got = transmit(s, 1);
  const double delivered = static_cast<double>(got.size()) / 20000.0;
  EXPECT_NEAR(delivered, 0.95, 0.01);
  int reordered = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const double delay = got[i].second - got[i].first.time_s;
    // Delivered at the first millisecond at or after arrival.
    EXPECT_GE(delay, 0.025 * 0.8 - 1e-9);
    EXPECT_LE(delay, 0.025 * 1.2 + 1e-3 + 1e-9);
    if (i > 0 && got[i].first.index < got[i - 1].first.index) ++reordered;
  }
  EXPECT_GT(reordered, 1000);  // ±5 ms of jitter at 1 ms spacing
  // The same seed, the same deliveries; without jitter, no reordering.
  EXPECT_EQ(transmit(s, 1).size(), got.size());
  const auto steady = transmit({.delay_s = 0.025, .jitter = 0.0, .loss = 0.05}, 1);
  EXPECT_TRUE(std::is_sorted(steady.begin(), steady.end(),
                             [](const auto& a, const auto& b) { return a.first.index < b.first.index; }));
}

TEST(Channel, DuplicatesComeTwiceAndSettingsAreChecked) {
  const auto got = transmit({.delay_s = 0.005, .jitter = 0.5, .loss = 0.0, .duplicate = 0.5}, 2, 10000);
  EXPECT_NEAR(static_cast<double>(got.size()) / 10000.0, 1.5, 0.03);
  EXPECT_THROW((Channel<Sent>({.delay_s = 0.01, .jitter = 1.5}, 1)), control::ParameterError);
  EXPECT_THROW((Channel<Sent>({.delay_s = -0.01}, 1)), control::ParameterError);
  EXPECT_THROW((Channel<Sent>({.loss = 2.0}, 1)), control::ParameterError);
}

// Every case of `teleop-sim delay` (fewer seeds): both tanks >= 0 and no energy created.
TEST(DelayExperiment, EveryCaseKeepsBothTanksNonNegativeAndCreatesNoEnergy) {
  DelaySetup setup;
  setup.seeds = 3;
  const auto cases = run_delay(ControllerParameters::paper_table1(), PlantModel::paper_table1(), setup, 1);
  ASSERT_EQ(cases.size(), 32u);
  for (const auto& c : cases) {
    const std::string name = "delay " + std::to_string(c.link.round_trip_ms) + " ms, jitter " +
                             std::to_string(c.link.jitter) + ", loss " + std::to_string(c.link.loss);
    EXPECT_GE(c.tank_min_master_J, 0.0) << name;
    EXPECT_GE(c.tank_min_slave_J, 0.0) << name;
    EXPECT_LE(c.energy_created_J, 1e-3) << name;
    EXPECT_LT(c.rms_position_error_m, 0.05) << name;  // the slave follows (a stalled one: 0.18 m)
  }
  // Tracking gets worse with the delay (no jitter, no loss), as the delayed reference lags.
  auto at = [&](double rtt) {
    return std::find_if(cases.begin(), cases.end(), [&](const DelayCase& c) {
      return c.link.round_trip_ms == rtt && c.link.jitter == 0.0 && c.link.loss == 0.0;
    });
  };
  EXPECT_LT(at(0.0)->rms_position_error_m, at(200.0)->rms_position_error_m);
  EXPECT_NEAR(at(200.0)->mean_remote_age_s, 0.1 + 1e-3, 1e-3);  // half the round trip, plus a period
}

// The two tanks at zero added delay (one period each way) track as one shared tank does: §V's
// RMS position and force errors within 10 % of the local BilateralController's, same scenario,
// same seeds (the encoders' noise is the same). A policy blind to the other tank starves the
// slave's and tracks 18 % worse.
TEST(DelayExperiment, AtZeroDelayTwoTanksTrackWithinTenPercentOfOneSharedTank) {
  const auto params = ControllerParameters::paper_table1();
  const auto plant = PlantModel::paper_table1();
  const DelayOptions options;
  constexpr int kSeeds = 5;
  double local_position = 0.0, local_force = 0.0, split_position = 0.0, split_force = 0.0;
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    const ClosedLoopSummary local = run_closed_loop(params, plant, options.duration_s, seed);
    const DelayRun split = run_delay_once(params, plant, DelayLink{}, options, seed);
    EXPECT_EQ(split.non_finite_steps, 0);
    local_position += local.rms_tracking_error_m / kSeeds;
    local_force += local.rms_force_error_N / kSeeds;
    split_position += split.rms_position_error_m / kSeeds;
    split_force += split.rms_force_error_N / kSeeds;
  }
  EXPECT_NEAR(split_position, local_position, 0.1 * local_position);
  EXPECT_NEAR(split_force, local_force, 0.1 * local_force);
}

// After the start-up (the local controller's limiter binds for its first 0.15 s, the tanks
// being filled from their initial energy), neither side's limiter binds on §V at any delay: the
// downhill exchange keeps the slave's tank stocked. A policy blind to the other tank left the
// slave's limiter binding for up to 3 s.
TEST(DelayExperiment, AfterTheStartNeitherLimiterBindsOnSection5) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    for (double rtt : {0.0, 50.0, 200.0}) {
      long limited = 0;
      double lowest = std::numeric_limits<double>::infinity();
      (void)run_delay_once(ControllerParameters::paper_table1(), PlantModel::paper_table1(),
                           {.round_trip_ms = rtt, .jitter = 0.2, .loss = 0.05}, DelayOptions{}, seed,
                           [&](const DelaySample& x) {
                             if (x.time_s < 0.5) return;
                             limited += (x.torque_scale_master < 1.0) + (x.torque_scale_slave < 1.0);
                             lowest = std::min({lowest, x.tank_master, x.tank_slave});
                           });
      EXPECT_EQ(limited, 0) << rtt << " ms, seed " << seed;
      EXPECT_GT(lowest, 0.02) << rtt << " ms, seed " << seed;
    }
  }
}

// The levels in the energy records are hints. Forged ones (every record saying its sender is
// empty, so that both sides send all the policy allows; or saying it is full, so that nobody
// sends) cost transparency, never passivity: on the stiff wall over the slowest, lossiest link,
// both tanks stay >= 0 and the plants show no created energy.
TEST(DelayExperiment, ForgedLevelsNeverCreateEnergy) {
  auto params = ControllerParameters::paper_table1();
  auto plant = PlantModel::paper_table1();
  plant.wall.stiffness = 200.0;
  plant.wall.damping = 0.0;
  plant.user.omega = 3.0;
  const DelayLink link{.round_trip_ms = 200.0, .jitter = 0.2, .loss = 0.05};
  DelayOptions options;
  options.duration_s = 10.0;
  options.duplicate = 0.2;
  const DelayRun honest = run_delay_once(params, plant, link, options, 1);
  for (double forged : {0.0, 1e3}) {
    options.forged_level_J = forged;
    const DelayRun r = run_delay_once(params, plant, link, options, 1);
    EXPECT_GE(r.tank_min_master_J, 0.0) << forged;
    EXPECT_GE(r.tank_min_slave_J, 0.0) << forged;
    EXPECT_LE(r.energy_created_J, 1e-3) << forged;
    const double sent = r.sent_master_J + r.sent_slave_J;
    if (forged == 0.0) {
      EXPECT_GT(sent, 2.0 * (honest.sent_master_J + honest.sent_slave_J));
    } else {
      EXPECT_EQ(sent, 0.0);
    }
  }
}

// §V's soft, damped wall is passive even without tanks at these delays, so it cannot show that
// the dedupe matters. A stiff, undamped wall at 3 rad/s can: with 200 ms delayed force feedback
// an unlimited controller gives the user energy. Every energy packet duplicated half the time:
// with the dedupe no energy is created; with the duplicates credited (fresh sequence numbers,
// as a receiver without dedupe would take them) the plants show created energy.
TEST(DelayExperiment, ADuplicatingChannelCreatesEnergyUnlessTheReceiverDedupes) {
  auto params = ControllerParameters::paper_table1();
  auto plant = PlantModel::paper_table1();
  plant.wall.stiffness = 200.0;
  plant.wall.damping = 0.0;
  plant.user.omega = 3.0;
  DelayOptions options;
  options.duration_s = 10.0;
  options.duplicate = 0.5;
  const DelayLink link{.round_trip_ms = 200.0, .jitter = 0.2, .loss = 0.05};
  for (std::uint64_t seed : {1u, 2u}) {
    const DelayRun deduped = run_delay_once(params, plant, link, options, seed);
    EXPECT_GE(deduped.tank_min_master_J, 0.0);
    EXPECT_GE(deduped.tank_min_slave_J, 0.0);
    EXPECT_LE(deduped.energy_created_J, 1e-3) << "seed " << seed;
    EXPECT_GT(deduped.duplicates_dropped, 1000);
    DelayOptions credited = options;
    credited.bypass_energy_dedupe = true;
    EXPECT_GT(run_delay_once(params, plant, link, credited, seed).energy_created_J, 1e-2) << "seed " << seed;
  }
}

// The same stiff wall over every link of the experiment: the tanks keep it passive.
TEST(DelayExperiment, AStiffUndampedWallStaysPassiveOverEveryLink) {
  auto plant = PlantModel::paper_table1();
  plant.wall.stiffness = 200.0;
  plant.wall.damping = 0.0;
  plant.user.omega = 3.0;
  DelaySetup setup;
  setup.seeds = 1;
  setup.options.duration_s = 10.0;
  for (const auto& c : run_delay(ControllerParameters::paper_table1(), plant, setup, 3)) {
    const std::string name = "delay " + std::to_string(c.link.round_trip_ms) + " ms, jitter " +
                             std::to_string(c.link.jitter) + ", loss " + std::to_string(c.link.loss);
    EXPECT_GE(c.tank_min_master_J, 0.0) << name;
    EXPECT_GE(c.tank_min_slave_J, 0.0) << name;
    EXPECT_LE(c.energy_created_J, 1e-3) << name;
  }
}

}  // namespace
}  // namespace teleop::sim
