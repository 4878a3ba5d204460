// teleopd: the 1 kHz bilateral telemanipulation daemon.
//   teleopd --config FILE [--duration S] [--summary FILE] [--seed N] [--status-line]
//   teleopd --check-config FILE
//   teleopd --virtual-time --config FILE [--duration S] [--seed N]
//   teleopd calibrate --config FILE --out DIR [--axes slave|master|all] [--quick]
//   teleopd scan (--bus IFACE | --config FILE [--bus NAME]) [--timeout-ms N]
//   teleopd sdo read|write (--bus IFACE | --config FILE [--bus NAME]) --node N --index I [--sub S]
//               [--type T] [--timeout-ms N] [VALUE]
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "teleop/config/rules.hpp"
#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/bringup.hpp"
#include "teleop/error.hpp"
#include "teleop/daemon/log.hpp"
#include "teleop/daemon/runner.hpp"
#include "teleop/daemon/virtual_time_run.hpp"

namespace {

constexpr const char* kUsage =
    "usage: teleopd --config FILE [--duration S] [--summary FILE] [--seed N] [--status-line]\n"
    "       teleopd --check-config FILE\n"
    "       teleopd --virtual-time --config FILE [--duration S] [--seed N]\n"
    "                                    # the cycle against the emulated devices, in virtual time\n"
    "       teleopd calibrate --config FILE --out DIR [--axes slave|master|all] [--quick]\n"
    "                                    # measure friction and noise, write DIR/calibration.yaml\n"
    "       teleopd --list-keys          # every number the config accepts: unit, range, tunable\n"
    "       teleopd scan (--bus IFACE | --config FILE [--bus NAME]) [--timeout-ms N]\n"
    "                                    # every node that answers: identity, name, modes, fit\n"
    "       teleopd sdo read|write (--bus IFACE | --config FILE [--bus NAME]) --node N --index 0xXXXX\n"
    "                   [--sub S] [--type u8|u16|u32|i8|i16|i32|bool|str|hex] [--timeout-ms N] [VALUE]\n";

int usage(const std::string& problem) {
  std::fprintf(stderr, "teleopd: %s\n%s", problem.c_str(), kUsage);
  return 2;
}

}  // namespace

// teleopd scan / sdo: the bring-up tools (bringup.hpp).
int bringup(const std::string& command, int argc, char** argv) {
  const std::vector<std::string> args(argv + 2, argv + argc);
  try {
    return command == "scan" ? teleop::daemon::scan_command(args, std::cout, std::cerr)
                             : teleop::daemon::sdo_command(args, std::cout, std::cerr);
  } catch (const teleop::Error& e) {
    if (e.kind() == teleop::ErrorKind::usage) return usage(command + " " + e.what());
    std::fprintf(stderr, "teleopd %s: %s\n", command.c_str(), e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "teleopd %s: %s\n", command.c_str(), e.what());
    return 1;
  }
}

int main(int argc, char** argv) {
  if (argc > 1 && (std::string(argv[1]) == "scan" || std::string(argv[1]) == "sdo")) return bringup(argv[1], argc, argv);
  teleop::daemon::RunOptions options;
  std::string check;
  bool virtual_time = false;
  options.status_line = isatty(STDERR_FILENO) == 1;
  int first = 1;
  if (argc > 1 && std::string(argv[1]) == "calibrate") {
    options.calibrate = teleop::daemon::CalibrateOptions{};
    first = 2;
  }
  for (int i = first; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](std::string& out) {
      if (i + 1 >= argc) return false;
      out = argv[++i];
      return true;
    };
    std::string v;
    if (arg == "--config") {
      if (!value(options.config_path)) return usage("--config needs a file");
    } else if (arg == "--check-config") {
      if (!value(check)) return usage("--check-config needs a file");
    } else if (arg == "--summary") {
      if (!value(options.summary_path)) return usage("--summary needs a file");
    } else if (arg == "--duration") {
      double d = 0;
      if (!value(v) || std::from_chars(v.data(), v.data() + v.size(), d).ec != std::errc() || !(d > 0)) {
        return usage("--duration needs a number of seconds > 0");
      }
      options.duration_s = d;
    } else if (arg == "--seed") {
      if (!value(v) || std::from_chars(v.data(), v.data() + v.size(), options.sim_seed).ec != std::errc()) {
        return usage("--seed needs an integer");
      }
    } else if (options.calibrate && arg == "--out") {
      if (!value(options.calibrate->out_dir)) return usage("--out needs a directory");
    } else if (options.calibrate && arg == "--axes") {
      if (!value(v) || (v != "slave" && v != "master" && v != "all")) return usage("--axes needs slave, master or all");
      options.calibrate->axes = v == "all"      ? teleop::daemon::CalibrateAxes::all
                                : v == "master" ? teleop::daemon::CalibrateAxes::master
                                                : teleop::daemon::CalibrateAxes::slave;
    } else if (options.calibrate && arg == "--quick") {
      options.calibrate->quick = true;
    } else if (arg == "--virtual-time") {
      virtual_time = true;
    } else if (arg == "--status-line") {
      options.status_line = true;
    } else if (arg == "--no-status-line") {
      options.status_line = false;
    } else if (arg == "--list-keys") {
      std::fputs(teleop::config::list_keys().c_str(), stdout);
      return 0;
    } else if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else {
      return usage("unknown option '" + arg + "'");
    }
  }
  try {
    // The error alone on stderr, as a compiler gives it: FILE:LINE:COL: key: found, expected.
    if (!check.empty()) return teleop::config::check_config_command(check, std::cout, std::cerr);
    if (options.config_path.empty()) return usage("--config FILE is required");
    if (options.calibrate && options.calibrate->out_dir.empty()) return usage("calibrate: --out DIR is required");
    if (options.calibrate && !check.empty()) return usage("calibrate and --check-config do not go together");
    if (virtual_time && (options.calibrate || !options.summary_path.empty())) {
      return usage("--virtual-time prints its figures: no calibrate, no --summary");
    }
    teleop::daemon::set_log_identifier("teleopd");
    // A bad configuration stops here: nothing has touched a bus, no motor is enabled.
    const auto config = teleop::config::load_teleopd_config(options.config_path);
    if (virtual_time) return teleop::daemon::run_virtual_time(config, options, stdout);
    return teleop::daemon::run_teleopd(config, options);
  } catch (const std::exception& e) {
    // A refused start (a second instance, a missing interface, a bad file) never sent READY=1:
    // for systemd the start fails, with this as the unit's status line.
    std::fprintf(stderr, "<3>teleopd: %s\n", e.what());
    sd_notifyf(0, "STATUS=failed: %s", e.what());
    return 1;
  }
}
