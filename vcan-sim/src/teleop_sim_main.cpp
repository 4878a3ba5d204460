// teleop-sim: the paper's experiments offline, faster than real time, deterministic per --seed.
//   teleop-sim fig4  --out DIR
//   teleop-sim sec5  [--estimator NAME] --out DIR
//   teleop-sim sweep --out DIR [--seeds N]
// Common: --config FILE --seed N --duration S --estimator NAME --window W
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
#include "teleop/sim/experiments.hpp"
#include "teleop/config/control_config.hpp"

namespace {

using teleop::control::EstimatorKind;
using teleop::control::ParameterError;
namespace sim = teleop::sim;

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

constexpr const char* kUsage =
    "usage: teleop-sim (fig4|sec5|sweep) --out DIR [--config FILE] [--seed N] [--duration S]\n"
    "                  [--estimator none|paper|exact|windowed] [--window W] [--seeds N]\n";

struct Options {
  std::string command;
  std::filesystem::path out;
  std::optional<std::filesystem::path> config;
  std::uint64_t seed = 1;
  std::optional<double> duration;
  std::optional<std::string> estimator;
  std::optional<int> window;
  int seeds = 20;
};

template <typename T>
T parse_number(const std::string& option, const std::string& text) {
  T value{};
  const auto* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || ptr != end) throw UsageError(option + " " + text + ": expected a number");
  return value;
}

Options parse_args(int argc, char** argv) {
  if (argc < 2) throw UsageError("missing command");
  Options o;
  o.command = argv[1];
  if (o.command != "fig4" && o.command != "sec5" && o.command != "sweep") {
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
    else if (arg == "--seeds") o.seeds = parse_number<int>(arg, value());
    else throw UsageError("unknown option '" + arg + "'");
  }
  if (o.out.empty()) throw UsageError("--out DIR is required");
  if (o.duration && !(*o.duration > 0.0)) throw UsageError("--duration must be > 0");
  if (o.seeds < 1) throw UsageError("--seeds must be >= 1");
  return o;
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, ptr);
}

std::ofstream open_output(const std::filesystem::path& path) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error(path.string() + ": cannot open for writing");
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
      << "  \"duration_s\": " << json_number(s.duration_s) << ",\n"
      << "  \"friction_dissipated_J\": " << json_number(s.friction_dissipated_J) << ",\n"
      << "  \"reclaimed_J\": " << json_number(s.reclaimed_J) << ",\n"
      << "  \"reclaim_ratio\": " << json_number(s.reclaim_ratio()) << ",\n"
      << "  \"damper_energy_J\": " << json_number(s.damper_energy_J) << ",\n"
      << "  \"rms_force_error_N\": " << json_number(s.rms_force_error_N) << ",\n"
      << "  \"rms_tracking_error_m\": " << json_number(s.rms_tracking_error_m) << ",\n"
      << "  \"tank_min_J\": " << json_number(s.tank_min_J) << ",\n"
      << "  \"tank_final_J\": " << json_number(s.tank_final_J) << ",\n"
      << "  \"max_reclaim_excess_J\": " << json_number(s.max_reclaim_excess_J) << ",\n"
      << "  \"injected_master_J\": " << json_number(s.injected_master_J) << ",\n"
      << "  \"injected_slave_J\": " << json_number(s.injected_slave_J) << ",\n"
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
  std::vector<std::string> names{"none", "paper", "exact", "windowed"};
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
    return "{\"physical_J\": " + json_number(c.physical_J) + ", \"uncompensated_J\": " +
           json_number(c.uncompensated_J) + ", \"compensated_J\": " + json_number(c.compensated_J) +
           ", \"max_excess_J\": " + json_number(c.max_excess_J) + "}";
  };
  out << "{\n  \"experiment\": \"fig4\",\n  \"seed\": " << o.seed << ",\n  \"window\": " << setup.windowed.window
      << ",\n  \"noise_margin\": " << json_number(setup.windowed.noise_margin) << ",\n";
  for (std::size_t e = 0; e < results.size(); ++e) {
    const auto& r = results[e];
    out << "  \"" << to_string(r.kind) << "\": {\"coulomb\": " << component(r.coulomb)
        << ", \"viscous\": " << component(r.viscous) << "}" << (e + 1 < results.size() ? ",\n" : "\n");
    std::printf("fig4 %-8s coulomb: physical %.4f uncompensated %.4f compensated %.4f | viscous: physical %.4f "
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
  const auto cases = sim::run_sweep(cfg.controller, cfg.plant, setup, o.seed);
  auto trace = open_output(o.out / "trace.csv");  // a row per case (a per-period trace of 1200 runs is too big)
  trace << "amplitude_m,omega_rad_s,estimator,seeds,friction_dissipated_J,reclaim_ratio,reclaim_ratio_min,"
           "max_excess_J\n";
  auto out = open_output(o.out / "summary.json");
  out << "{\n  \"experiment\": \"sweep\",\n  \"first_seed\": " << o.seed << ",\n  \"seeds\": " << setup.seeds
      << ",\n  \"duration_s\": " << json_number(setup.duration_s) << ",\n  \"cases\": [\n";
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    const std::string name(to_string(c.estimator));
    trace << c.amplitude_m << ',' << c.omega_rad_s << ',' << name << ',' << c.seeds << ','
          << c.friction_dissipated_J << ',' << c.reclaim_ratio << ',' << c.reclaim_ratio_min << ','
          << c.max_excess_J << '\n';
    out << "    {\"amplitude_m\": " << json_number(c.amplitude_m) << ", \"omega_rad_s\": "
        << json_number(c.omega_rad_s) << ", \"estimator\": \"" << name << "\", \"seeds\": " << c.seeds
        << ", \"friction_dissipated_J\": " << json_number(c.friction_dissipated_J)
        << ", \"reclaim_ratio\": " << json_number(c.reclaim_ratio)
        << ", \"reclaim_ratio_min\": " << json_number(c.reclaim_ratio_min)
        << ", \"max_excess_J\": " << json_number(c.max_excess_J) << "}" << (i + 1 < cases.size() ? ",\n" : "\n");
    std::printf("sweep A=%-6g w=%-4g %-8s dissipated %9.5f J  reclaim %6.1f %% (min %6.1f %%)  max excess %+.3e J\n",
                c.amplitude_m, c.omega_rad_s, name.c_str(), c.friction_dissipated_J, 100.0 * c.reclaim_ratio,
                100.0 * c.reclaim_ratio_min, c.max_excess_J);
  }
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
    cfg.controller.validate();
    std::filesystem::create_directories(o.out);
    if (o.command == "fig4") write_fig4(o, cfg);
    else if (o.command == "sec5") write_sec5(o, cfg);
    else write_sweep(o, cfg);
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
