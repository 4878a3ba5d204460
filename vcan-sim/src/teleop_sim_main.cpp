// teleop-sim: the paper's experiments offline, faster than real time, deterministic per --seed.
//   teleop-sim fig4  --out DIR
//   teleop-sim sec5  [--estimator NAME] --out DIR
//   teleop-sim sweep --out DIR [--seeds N] [--amplitudes LIST] [--omegas LIST] [--estimators LIST]
//                    [--model-only] [--open-loop]
//   teleop-sim mismatch --out DIR [--seeds N]
//   teleop-sim delay --out DIR [--seeds N]   (master and slave on two PCs, issue 14)
// Common: --config FILE --seed N --duration S --estimator NAME --window W --windows LIST
// Each writes DIR/summary.json and DIR/trace.csv.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "teleop/control/parameter_error.hpp"
#include "teleop/sim/delay_experiment.hpp"
#include "teleop/sim/experiments.hpp"
#include "teleop/sim/output_directory.hpp"
#include "teleop/config/control_config.hpp"
#include "teleop/json.hpp"
#include "teleop/error.hpp"

namespace {

using teleop::control::EstimatorKind;
using teleop::control::ParameterError;
namespace sim = teleop::sim;

struct UsageError : teleop::Error {
  explicit UsageError(const std::string& what) : Error(teleop::ErrorKind::usage, what) {}
};

constexpr const char* kUsage =
    "usage: teleop-sim (fig4|sec5|sweep|mismatch|delay) --out DIR [--config FILE] [--seed N] [--duration S]\n"
    "                  [--estimator none|paper|exact|windowed|multiwindow] [--window W] [--windows W,W,...]\n"
    "                  [--seeds N]\n"
    "       sweep only:  [--amplitudes A,A,...] [--omegas W,W,...] [--estimators NAME,NAME,...] [--model-only]\n"
    "                    [--open-loop]\n";

struct Options {
  std::string command;
  std::filesystem::path out;
  std::optional<std::filesystem::path> config;
  std::uint64_t seed = 1;
  std::optional<double> duration;
  std::optional<std::string> estimator;
  std::optional<int> window;
  std::optional<std::vector<double>> windows;  // multiwindow's window lengths, samples
  int seeds = 20;
  // sweep: comma-separated lists replacing the defaults; the friction model alone (no energy balance).
  std::optional<std::vector<double>> amplitudes, omegas;
  std::optional<std::vector<std::string>> estimators;
  bool model_only = false;
  bool open_loop = false;
};

template <typename T>
T parse_number(const std::string& option, const std::string& text) {
  T value{};
  const auto* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || ptr != end) throw UsageError(option + " " + text + ": expected a number");
  return value;
}

std::vector<std::string> split_list(const std::string& option, const std::string& text) {
  std::vector<std::string> items;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    items.push_back(text.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (items.back().empty()) throw UsageError(option + " " + text + ": expected a comma-separated list");
    if (comma == std::string::npos) return items;
    start = comma + 1;
  }
}

std::vector<double> number_list(const std::string& option, const std::string& text) {
  std::vector<double> values;
  for (const auto& item : split_list(option, text)) values.push_back(parse_number<double>(option, item));
  return values;
}

Options parse_args(int argc, char** argv) {
  if (argc < 2) throw UsageError("missing command");
  Options o;
  o.command = argv[1];
  if (o.command != "fig4" && o.command != "sec5" && o.command != "sweep" && o.command != "mismatch" &&
      o.command != "delay") {
    throw UsageError("unknown command '" + o.command + "'");
  }
  for (int i = 2; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(arg + ": missing value");
      return argv[++i];
    };
    if (arg == "--out") o.out = value();
    else if (arg == "--config") o.config = value();
    else if (arg == "--seed") o.seed = parse_number<std::uint64_t>(arg, value());
    else if (arg == "--duration") o.duration = parse_number<double>(arg, value());
    else if (arg == "--estimator") o.estimator = value();
    else if (arg == "--window") o.window = parse_number<int>(arg, value());
    else if (arg == "--windows") o.windows = number_list(arg, value());
    else if (arg == "--seeds") o.seeds = parse_number<int>(arg, value());
    else if (arg == "--amplitudes") o.amplitudes = number_list(arg, value());
    else if (arg == "--omegas") o.omegas = number_list(arg, value());
    else if (arg == "--estimators") o.estimators = split_list(arg, value());
    else if (arg == "--model-only") o.model_only = true;
    else if (arg == "--open-loop") o.open_loop = true;
    else throw UsageError("unknown option '" + arg + "'");
  }
  if (o.out.empty()) throw UsageError("--out DIR is required");
  if (o.duration && !(*o.duration > 0.0)) throw UsageError("--duration must be > 0");
  if (o.seeds < 1) throw UsageError("--seeds must be >= 1");
  if ((o.amplitudes || o.omegas || o.estimators || o.model_only || o.open_loop) && o.command != "sweep") {
    throw UsageError("--amplitudes, --omegas, --estimators, --model-only and --open-loop are for sweep");
  }
  for (double a : o.amplitudes.value_or(std::vector<double>{})) {
    if (!(a >= 0.0) || !std::isfinite(a)) throw UsageError("--amplitudes: each must be a finite number >= 0");
  }
  for (double w : o.omegas.value_or(std::vector<double>{})) {
    if (!(w > 0.0) || !std::isfinite(w)) throw UsageError("--omegas: each must be a finite number > 0");
  }
  return o;
}

using teleop::json::number;

std::ofstream open_output(const std::filesystem::path& path) {
  std::ofstream f(path);
  if (!f) throw teleop::Error(teleop::ErrorKind::system, path.string() + ": cannot open for writing");
  f.precision(10);
  return f;
}

void write_sec5(const Options& o, teleop::config::SimConfig cfg) {
  auto trace = open_output(o.out / "trace.csv");
  trace << "time_s,master_position_m,slave_position_m,master_measured_m,slave_measured_m,"
           "environment_force_N,master_force_N,slave_force_N,tank_J,damping,torque_scale,"
           "friction_dissipated_J,reclaimed_J,damper_energy_J,injected_master_J,injected_slave_J\n";
  const auto s = sim::run_closed_loop(cfg.controller, cfg.plant, cfg.duration_s, o.seed,
                                      [&](const sim::ClosedLoopSample& r) {
    trace << r.time_s << ',' << r.master_position << ',' << r.slave_position << ',' << r.master_measured << ','
          << r.slave_measured << ',' << r.environment_force << ',' << r.master_torque << ',' << r.slave_torque
          << ',' << r.tank << ',' << r.damping << ',' << r.torque_scale << ',' << r.friction_dissipated << ','
          << r.reclaimed << ',' << r.damper_extracted << ',' << r.injected_master << ',' << r.injected_slave
          << '\n';
  });
  auto out = open_output(o.out / "summary.json");
  out << "{\n  \"experiment\": \"sec5\",\n"
      << "  \"estimator\": \"" << to_string(cfg.controller.estimator.kind) << "\",\n"
      << "  \"window\": " << cfg.controller.estimator.window << ",\n"
      << "  \"seed\": " << o.seed << ",\n"
      << "  \"duration_s\": " << number(s.duration_s) << ",\n"
      << "  \"friction_dissipated_J\": " << number(s.friction_dissipated_J) << ",\n"
      << "  \"reclaimed_J\": " << number(s.reclaimed_J) << ",\n"
      << "  \"reclaim_ratio\": " << number(s.reclaim_ratio()) << ",\n"
      << "  \"damper_energy_J\": " << number(s.damper_energy_J) << ",\n"
      << "  \"rms_force_error_N\": " << number(s.rms_force_error_N) << ",\n"
      << "  \"rms_tracking_error_m\": " << number(s.rms_tracking_error_m) << ",\n"
      << "  \"tank_min_J\": " << number(s.tank_min_J) << ",\n"
      << "  \"tank_final_J\": " << number(s.tank_final_J) << ",\n"
      << "  \"max_reclaim_excess_J\": " << number(s.max_reclaim_excess_J) << ",\n"
      << "  \"injected_master_J\": " << number(s.injected_master_J) << ",\n"
      << "  \"injected_slave_J\": " << number(s.injected_slave_J) << ",\n"
      << "  \"non_finite_steps\": " << s.non_finite_steps << "\n}\n";
  std::printf("sec5 (%s): dissipated %.4f J, reclaimed %.4f J (%.1f %%), damper %.4f J, RMS force error %.4f N, "
              "tank min %.4g J, max excess %.3g J\n",
              std::string(to_string(cfg.controller.estimator.kind)).c_str(), s.friction_dissipated_J,
              s.reclaimed_J, 100.0 * s.reclaim_ratio(), s.damper_energy_J, s.rms_force_error_N, s.tank_min_J,
              s.max_reclaim_excess_J);
}

void write_fig4(const Options& o, const teleop::config::SimConfig& cfg) {
  sim::Fig4Setup setup;
  setup.duration_s = o.duration.value_or(setup.duration_s);
  setup.windowed = cfg.controller.estimator;
  std::vector<std::string> names;
  for (auto kind : setup.estimators) names.emplace_back(to_string(kind));
  auto trace = open_output(o.out / "trace.csv");
  trace << "time_s,position_m,measured_m,physical_coulomb_J,physical_viscous_J";
  for (const auto& n : names) {
    trace << ',' << n << "_uncompensated_coulomb_J," << n << "_uncompensated_viscous_J," << n
          << "_compensated_coulomb_J," << n << "_compensated_viscous_J";
  }
  trace << '\n';
  const auto results = sim::run_fig4(setup, o.seed, [&](const sim::Fig4Sample& s) {
    trace << s.time_s << ',' << s.position << ',' << s.measured << ',' << s.physical_coulomb << ','
          << s.physical_viscous;
    for (std::size_t e = 0; e < s.compensated.size(); ++e) {
      trace << ',' << s.uncompensated[e].coulomb << ',' << s.uncompensated[e].viscous << ','
            << s.compensated[e].coulomb << ',' << s.compensated[e].viscous;
    }
    trace << '\n';
  });
  auto out = open_output(o.out / "summary.json");
  auto component = [](const sim::Fig4Component& c) {
    return "{\"physical_J\": " + number(c.physical_J) + ", \"uncompensated_J\": " +
           number(c.uncompensated_J) + ", \"compensated_J\": " + number(c.compensated_J) +
           ", \"max_excess_J\": " + number(c.max_excess_J) + "}";
  };
  std::string windows;
  for (int i = 0; i < setup.windowed.window_count; ++i) {
    windows += (i ? ", " : "") + std::to_string(setup.windowed.windows[static_cast<std::size_t>(i)]);
  }
  out << "{\n  \"experiment\": \"fig4\",\n  \"seed\": " << o.seed << ",\n  \"window\": " << setup.windowed.window
      << ",\n  \"windows\": [" << windows << "],\n  \"noise_margin\": " << number(setup.windowed.noise_margin)
      << ",\n";
  for (std::size_t e = 0; e < results.size(); ++e) {
    const auto& r = results[e];
    out << "  \"" << to_string(r.kind) << "\": {\"coulomb\": " << component(r.coulomb)
        << ", \"viscous\": " << component(r.viscous) << "}" << (e + 1 < results.size() ? ",\n" : "\n");
    std::printf("fig4 %-11s coulomb: physical %.4f uncompensated %.4f compensated %.4f | viscous: physical %.4f "
                "uncompensated %.4f compensated %.4f\n",
                std::string(to_string(r.kind)).c_str(), r.coulomb.physical_J, r.coulomb.uncompensated_J,
                r.coulomb.compensated_J, r.viscous.physical_J, r.viscous.uncompensated_J, r.viscous.compensated_J);
  }
  out << "}\n";
}

void write_sweep(const Options& o, const teleop::config::SimConfig& cfg) {
  sim::SweepSetup setup;
  setup.seeds = o.seeds;
  setup.duration_s = cfg.duration_s;
  if (o.estimator) setup.estimators = {teleop::control::estimator_kind_from_string(*o.estimator)};
  if (o.estimators) {
    setup.estimators.clear();
    for (const auto& name : *o.estimators) setup.estimators.push_back(teleop::control::estimator_kind_from_string(name));
  }
  if (o.amplitudes) setup.amplitudes = *o.amplitudes;
  if (o.omegas) setup.omegas = *o.omegas;
  auto controller = cfg.controller;
  if (o.model_only) {
    for (auto& b : controller.slave_balance) b.mass = 0.0;  // the friction model's bound alone
  }
  setup.open_loop = o.open_loop;
  const auto cases = sim::run_sweep(controller, cfg.plant, setup, o.seed);
  auto trace = open_output(o.out / "trace.csv");  // a row per case (a per-period trace of 1200 runs is too big)
  trace << "amplitude_m,omega_rad_s,estimator,seeds,friction_dissipated_J,reclaim_ratio,reclaim_ratio_min,"
           "max_excess_J,reclaim_ratio_median,credit_latency_s,damper_energy_J,tank_min_J\n";
  auto out = open_output(o.out / "summary.json");
  out << "{\n  \"experiment\": \"sweep\",\n  \"first_seed\": " << o.seed << ",\n  \"seeds\": " << setup.seeds
      << ",\n  \"duration_s\": " << number(setup.duration_s)
      << ",\n  \"loop\": \"" << (o.open_loop ? "open" : "closed") << "\",\n  \"energy_balance\": "
      << (o.model_only || o.open_loop ? "false" : "true") << ",\n  \"cases\": [\n";
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    const std::string name(to_string(c.estimator));
    trace << c.amplitude_m << ',' << c.omega_rad_s << ',' << name << ',' << c.seeds << ','
          << c.friction_dissipated_J << ',' << c.reclaim_ratio << ',' << c.reclaim_ratio_min << ','
          << c.max_excess_J << ',' << c.reclaim_ratio_median << ',' << c.credit_latency_s << ','
          << c.damper_energy_J << ',' << c.tank_min_J << '\n';
    out << "    {\"amplitude_m\": " << number(c.amplitude_m) << ", \"omega_rad_s\": "
        << number(c.omega_rad_s) << ", \"estimator\": \"" << name << "\", \"seeds\": " << c.seeds
        << ", \"friction_dissipated_J\": " << number(c.friction_dissipated_J)
        << ", \"reclaim_ratio\": " << number(c.reclaim_ratio)
        << ", \"reclaim_ratio_min\": " << number(c.reclaim_ratio_min)
        << ", \"reclaim_ratio_median\": " << number(c.reclaim_ratio_median)
        << ", \"max_excess_J\": " << number(c.max_excess_J)
        << ", \"credit_latency_s\": " << number(c.credit_latency_s)
        << ", \"damper_energy_J\": " << number(c.damper_energy_J)
        << ", \"tank_min_J\": " << number(c.tank_min_J) << "}" << (i + 1 < cases.size() ? ",\n" : "\n");
    std::printf("sweep A=%-6g w=%-4g %-11s dissipated %9.5f J  reclaim %6.1f %% (median %6.1f %%, min %6.1f %%)  "
                "max excess %+.3e J  latency %.3g s  damper %.4f J  tank min %.4g J\n",
                c.amplitude_m, c.omega_rad_s, name.c_str(), c.friction_dissipated_J, 100.0 * c.reclaim_ratio,
                100.0 * c.reclaim_ratio_median, 100.0 * c.reclaim_ratio_min, c.max_excess_J, c.credit_latency_s,
                c.damper_energy_J, c.tank_min_J);
  }
  out << "  ]\n}\n";
}

// Configured ÷ true friction on three plants; the reclaim must never exceed what was dissipated.
void write_mismatch(const Options& o, const teleop::config::SimConfig& cfg) {
  sim::MismatchSetup setup;
  setup.seeds = o.seeds;
  setup.duration_s = cfg.duration_s;
  const auto cases = sim::run_mismatch(cfg.controller, sim::mismatch_plants(cfg.plant), setup, o.seed);
  auto trace = open_output(o.out / "trace.csv");  // a row per case
  trace << "plant,ratio,seeds,reclaim_ratio_min,reclaim_ratio_median,max_excess_J,model_bound_active_fraction\n";
  auto out = open_output(o.out / "summary.json");
  out << "{\n  \"experiment\": \"mismatch\",\n  \"first_seed\": " << o.seed << ",\n  \"seeds\": " << setup.seeds
      << ",\n  \"duration_s\": " << number(setup.duration_s) << ",\n  \"cases\": [\n";
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    trace << c.plant << ',' << c.ratio << ',' << c.seeds << ',' << c.reclaim_ratio_min << ',' << c.reclaim_ratio_median
          << ',' << c.max_excess_J << ',' << c.model_bound_active_fraction << '\n';
    out << "    {\"plant\": \"" << c.plant << "\", \"ratio\": " << number(c.ratio) << ", \"seeds\": " << c.seeds
        << ", \"reclaim_ratio_min\": " << number(c.reclaim_ratio_min)
        << ", \"reclaim_ratio_median\": " << number(c.reclaim_ratio_median)
        << ", \"max_excess_J\": " << number(c.max_excess_J)
        << ", \"model_bound_active_fraction\": " << number(c.model_bound_active_fraction) << "}"
        << (i + 1 < cases.size() ? ",\n" : "\n");
    std::printf("mismatch %-10s ratio %-4g reclaim median %6.1f %% (min %6.1f %%)  max excess %+.3e J  model bound "
                "active %5.1f %%\n",
                c.plant.c_str(), c.ratio, 100.0 * c.reclaim_ratio_median, 100.0 * c.reclaim_ratio_min, c.max_excess_J,
                100.0 * c.model_bound_active_fraction);
  }
  out << "  ]\n}\n";
}

// Master and slave on two PCs: two tanks over delayed, jittery, lossy channels (issue 14). Per
// case the worst over seeds of the tanks' minima and the created energy, the mean of the errors;
// under the table (and as `local`) the local controller's errors on the same seeds.
void write_delay(const Options& o, const teleop::config::SimConfig& cfg) {
  sim::DelaySetup setup;
  setup.seeds = o.seeds;
  setup.options.duration_s = cfg.duration_s;
  const auto cases = sim::run_delay(cfg.controller, cfg.plant, setup, o.seed);
  auto trace = open_output(o.out / "trace.csv");  // a row per case
  trace << "delay_ms,jitter,loss,seeds,tank_min_master_J,tank_min_slave_J,energy_created_J,rms_force_error_N,"
           "rms_position_error_m,mean_remote_age_s\n";
  auto out = open_output(o.out / "summary.json");
  // The local controller (one shared tank, no channel) on the same scenario and seeds, for comparison.
  double local_force = 0.0, local_position = 0.0;
  for (int k = 0; k < setup.seeds; ++k) {
    const auto r = sim::run_closed_loop(cfg.controller, cfg.plant, setup.options.duration_s,
                                        o.seed + static_cast<std::uint64_t>(k));
    local_force += r.rms_force_error_N / setup.seeds;
    local_position += r.rms_tracking_error_m / setup.seeds;
  }
  out << "{\n  \"experiment\": \"delay\",\n  \"first_seed\": " << o.seed << ",\n  \"seeds\": " << setup.seeds
      << ",\n  \"duration_s\": " << number(setup.options.duration_s)
      << ",\n  \"local\": {\"rms_force_error_N\": " << number(local_force)
      << ", \"rms_position_error_m\": " << number(local_position) << "}"
      << ",\n  \"delay\": \"round trip, ms\",\n  \"over_seeds\": {\"tank_min_master_J\": \"min\", \"tank_min_slave_J\": "
         "\"min\", \"energy_created_J\": \"max\", \"rms_force_error_N\": \"mean\", \"rms_position_error_m\": "
         "\"mean\"},\n  \"cases\": [\n";
  std::printf("%9s %7s %6s %14s %13s %16s %12s %14s %10s\n", "delay_ms", "jitter", "loss", "tank_min_mst_J",
              "tank_min_slv_J", "energy_created_J", "rms_force_N", "rms_position_m", "age_ms");
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    trace << c.link.round_trip_ms << ',' << c.link.jitter << ',' << c.link.loss << ',' << c.seeds << ','
          << c.tank_min_master_J << ',' << c.tank_min_slave_J << ',' << c.energy_created_J << ','
          << c.rms_force_error_N << ',' << c.rms_position_error_m << ',' << c.mean_remote_age_s << '\n';
    out << "    {\"delay_ms\": " << number(c.link.round_trip_ms) << ", \"jitter\": " << number(c.link.jitter)
        << ", \"loss\": " << number(c.link.loss) << ", \"seeds\": " << c.seeds
        << ", \"tank_min_master_J\": " << number(c.tank_min_master_J)
        << ", \"tank_min_slave_J\": " << number(c.tank_min_slave_J)
        << ", \"energy_created_J\": " << number(c.energy_created_J)
        << ", \"rms_force_error_N\": " << number(c.rms_force_error_N)
        << ", \"rms_position_error_m\": " << number(c.rms_position_error_m)
        << ", \"mean_remote_age_s\": " << number(c.mean_remote_age_s) << "}"
        << (i + 1 < cases.size() ? ",\n" : "\n");
    std::printf("%9g %7g %6g %14.4g %13.4g %16.4g %12.4f %14.5f %10.1f\n", c.link.round_trip_ms, c.link.jitter,
                c.link.loss, c.tank_min_master_J, c.tank_min_slave_J, c.energy_created_J, c.rms_force_error_N,
                c.rms_position_error_m, 1e3 * c.mean_remote_age_s);
  }
  std::printf("%-70s %12.4f %14.5f   (one shared tank, same seeds)\n", "local", local_force, local_position);
  out << "  ]\n}\n";
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = parse_args(argc, argv);
    teleop::config::SimConfig cfg = o.config ? teleop::config::load_sim_config(*o.config) : teleop::config::SimConfig::paper();
    if (o.duration) cfg.duration_s = *o.duration;
    if (o.estimator) cfg.controller.estimator.kind = teleop::control::estimator_kind_from_string(*o.estimator);
    if (o.window) cfg.controller.estimator.window = *o.window;
    if (o.windows) {
      auto& e = cfg.controller.estimator;
      if (o.windows->size() > e.windows.size()) throw UsageError("--windows: at most " + std::to_string(e.windows.size()));
      e.window_count = static_cast<int>(o.windows->size());
      for (std::size_t i = 0; i < o.windows->size(); ++i) {
        const double w = (*o.windows)[i];
        if (w != std::floor(w) || !(w >= 1.0 && w <= 1e9)) throw UsageError("--windows: whole numbers of samples");
        e.windows[i] = static_cast<int>(w);
      }
    }
    cfg.controller.validate();
    teleop::sim::make_output_directory(o.out.string(), "--out");
    if (o.command == "fig4") write_fig4(o, cfg);
    else if (o.command == "sec5") write_sec5(o, cfg);
    else if (o.command == "sweep") write_sweep(o, cfg);
    else if (o.command == "delay") write_delay(o, cfg);
    else write_mismatch(o, cfg);
    std::printf("wrote %s and %s\n", (o.out / "summary.json").c_str(), (o.out / "trace.csv").c_str());
    return 0;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "teleop-sim: %s\n%s", e.what(), kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "teleop-sim: %s\n", e.what());
    return 1;
  }
}
