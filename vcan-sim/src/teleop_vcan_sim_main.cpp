// teleop-vcan-sim: the device emulator as its own process on SocketCAN interfaces.
//
//   teleop-vcan-sim --config FILE [--interface IFACE]... [--duration S] [--seed N]
//   teleop-vcan-sim --config FILE --write-eds DIR
//
// --write-eds writes one EDS (CiA 306) per emulated drive, DIR/node-<id>.eds, from the object
// dictionary the drives answer SDO from, and exits without touching CAN.
// One SocketCanBus per configured bus: its `interface` from the config, or the --interface
// options in config order (a bus with interface "sim" needs one). The loop waits for frames on
// all sockets until the next tick (CLOCK_MONOTONIC; every millisecond, or every period when that
// is shorter), then polls the emulator: the daemon's SYNC steps the plant, so the run is as
// real-time as the daemon. When the daemon stalls, the ticks go on without frames: the emulator
// sees the SYNCs missing and advances the plant in real time with the torques the drives hold,
// until their RPDO deadline (0x1400:05), SYNC monitor or heartbeat consumer stops the motors
// (fault, EMCY; each logged here). When the daemon comes back its NMT reset communication boots
// them again. SIGINT/SIGTERM end the run cleanly, with the plant's energy books.
#include <array>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/socketcan_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/eds_export.hpp"
#include "teleop/sim/emulator_config.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

constexpr std::int64_t kTickNs = 1'000'000;  // timers (heartbeats, monitors) run at least this often

struct Options {
  std::string config;
  std::vector<std::string> interfaces;
  double duration_s = 0.0;  // 0 = until a signal
  std::uint64_t seed = 1;
  std::string write_eds;  // directory; non-empty: write the EDS files and exit
};

void usage(std::FILE* out) {
  std::fprintf(out,
               "usage: teleop-vcan-sim --config FILE [--interface IFACE]... [--duration S] [--seed N]\n"
               "       teleop-vcan-sim --config FILE --write-eds DIR\n"
               "  Emulates the master and slave CiA 402 drives and the force sensor of FILE on\n"
               "  SocketCAN. --interface overrides the configured interfaces in config order.\n"
               "  --write-eds writes DIR/node-<id>.eds (CiA 306) for each emulated drive and exits.\n");
}

bool parse(int argc, char** argv, Options& options) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "teleop-vcan-sim: %s needs a value\n", arg.c_str());
        return nullptr;
      }
      return argv[++i];
    };
    if (arg == "--help" || arg == "-h") {
      usage(stdout);
      std::exit(0);
    }
    const char* v = nullptr;
    if (arg == "--config" || arg == "--interface" || arg == "--duration" || arg == "--seed" ||
        arg == "--write-eds") {
      v = value();
      if (v == nullptr) return false;
    } else {
      std::fprintf(stderr, "teleop-vcan-sim: unknown option '%s'\n", arg.c_str());
      return false;
    }
    char* end = nullptr;
    if (arg == "--config") {
      options.config = v;
    } else if (arg == "--write-eds") {
      options.write_eds = v;
    } else if (arg == "--interface") {
      options.interfaces.emplace_back(v);
    } else if (arg == "--duration") {
      options.duration_s = std::strtod(v, &end);
      if (end == v || *end != '\0' || !(options.duration_s >= 0)) {
        std::fprintf(stderr, "teleop-vcan-sim: --duration expects seconds >= 0, got '%s'\n", v);
        return false;
      }
    } else {
      options.seed = std::strtoull(v, &end, 10);
      if (end == v || *end != '\0') {
        std::fprintf(stderr, "teleop-vcan-sim: --seed expects an unsigned integer, got '%s'\n", v);
        return false;
      }
    }
  }
  if (options.config.empty()) {
    std::fprintf(stderr, "teleop-vcan-sim: --config FILE is required\n");
    return false;
  }
  return true;
}

int run(const Options& options) {
  const teleop::config::TeleopdConfig config = teleop::config::load_teleopd_config(options.config);
  if (!options.write_eds.empty()) {
    const teleop::sim::EmulatorSetup setup = teleop::sim::emulator_setup(config);
    for (const std::string& path : teleop::sim::write_drive_eds_files(setup, options.write_eds)) {
      std::printf("teleop-vcan-sim: wrote %s\n", path.c_str());
    }
    return 0;
  }
  if (options.interfaces.size() > config.buses.size()) {
    std::fprintf(stderr, "teleop-vcan-sim: %zu --interface options but %s configures %zu buses\n",
                 options.interfaces.size(), options.config.c_str(), config.buses.size());
    return 2;
  }
  std::vector<std::unique_ptr<teleop::drivers::SocketCanBus>> sockets;
  std::vector<teleop::drivers::CanBus*> buses;
  for (std::size_t i = 0; i < config.buses.size(); ++i) {
    teleop::drivers::SocketCanOptions socket_options;
    socket_options.interface = i < options.interfaces.size() ? options.interfaces[i] : config.buses[i].interface;
    if (socket_options.interface == "sim") {
      std::fprintf(stderr,
                   "teleop-vcan-sim: bus '%s' has interface \"sim\" (in-process); give --interface IFACE\n",
                   config.buses[i].name.c_str());
      return 2;
    }
    sockets.push_back(std::make_unique<teleop::drivers::SocketCanBus>(socket_options));
    buses.push_back(sockets.back().get());
  }
  teleop::sim::EmulatorOptions emulator_options;
  emulator_options.seed = options.seed;
  const teleop::sim::EmulatorSetup setup = teleop::sim::emulator_setup(config);
  teleop::sim::DeviceEmulator emulator(setup, buses, emulator_options);
  std::printf("teleop-vcan-sim: emulating %s (%d joint%s, seed %llu)\n%s", options.config.c_str(),
              emulator.joints(), emulator.joints() == 1 ? "" : "s",
              static_cast<unsigned long long>(options.seed), emulator.describe().c_str());
  std::fflush(stdout);

  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  // The devices power on at the first poll below. What reached the sockets while this process
  // started is discarded first: a device that is still booting sees nothing, and an NMT reset
  // queued here before the power-on boot-ups went out would be answered by a second boot-up,
  // after the one teleopd already took as the answer (its start-up then fails with "unexpected
  // boot-up during SDO configuration"; systemd tier, CI 2026-12-24).
  {
    std::array<teleop::drivers::ReceivedFrame, 64> discard{};
    std::size_t discarded = 0;
    for (teleop::drivers::CanBus* bus : buses) {
      for (std::size_t n = bus->receive_batch(discard); n > 0; n = bus->receive_batch(discard)) discarded += n;
    }
    if (discarded > 0) std::printf("teleop-vcan-sim: %zu frames sent before power-on discarded\n", discarded);
  }

  std::vector<pollfd> fds;
  for (const auto& socket : sockets) fds.push_back({socket->native_handle(), POLLIN, 0});

  using teleop::drivers::canopen::monotonic_now_ns;
  const std::int64_t start_ns = monotonic_now_ns();
  const std::int64_t end_ns =
      options.duration_s > 0 ? start_ns + static_cast<std::int64_t>(options.duration_s * 1e9) : -1;
  std::int64_t next_tick_ns = start_ns;
  // At least once per period, frames or not: a stall of the daemon shows as SYNCs missing, and
  // the plant must catch up while it lasts, not when the daemon comes back.
  const std::int64_t period_ns = std::llround(setup.period_s * 1e9);
  const std::int64_t tick_ns = std::max<std::int64_t>(1, std::min(kTickNs, period_ns));
  // Each drive's fault, logged once as it happens (the vcan tier reads it).
  std::vector<teleop::sim::FaultCause> causes(2 * static_cast<std::size_t>(emulator.joints()),
                                              teleop::sim::FaultCause::none);
  // How late this process itself woke: a fault that follows a long gap of ours was a stall of the
  // whole machine (a VM under TCG), not of the daemon alone. The vcan tier reads it.
  std::int64_t last_poll_ns = start_ns;
  std::int64_t poll_gap_ns = 0;
  std::int64_t longest_poll_gap_ns = 0;
  const auto log_faults = [&] {
    for (int side = 0; side < 2; ++side) {
      for (int j = 0; j < emulator.joints(); ++j) {
        const teleop::sim::DriveNode& drive = side == 0 ? emulator.master_drive(j) : emulator.slave_drive(j);
        auto& seen = causes[static_cast<std::size_t>(side * emulator.joints() + j)];
        if (drive.fault_cause() == seen) continue;
        seen = drive.fault_cause();
        if (seen == teleop::sim::FaultCause::none) continue;
        const bool silent = drive.nmt_state() == teleop::drivers::canopen::NmtState::stopped;  // CiA 301: no EMCY
        std::printf("teleop-vcan-sim: %s axis %d (node %d): fault: %s, EMCY 0x%04X%s, plant time %.3f s; "
                    "this poll %.1f ms after the previous\n",
                    side == 0 ? "master" : "slave", j, int{drive.node()}, teleop::sim::fault_cause_name(seen),
                    unsigned{drive.last_emcy_code()}, silent ? " (not sent: NMT stopped)" : "",
                    emulator.plant().time(), static_cast<double>(poll_gap_ns) * 1e-6);
        std::fflush(stdout);
      }
    }
  };
  while (g_stop == 0) {
    std::int64_t now_ns = monotonic_now_ns();
    if (end_ns >= 0 && now_ns >= end_ns) break;
    if (now_ns >= next_tick_ns) {
      next_tick_ns += tick_ns;
      if (next_tick_ns <= now_ns) next_tick_ns = now_ns + tick_ns;  // late: no burst of ticks
    }
    const std::int64_t wait_ns = next_tick_ns - now_ns;
    const timespec timeout{static_cast<time_t>(wait_ns / 1'000'000'000), static_cast<long>(wait_ns % 1'000'000'000)};
    if (ppoll(fds.data(), fds.size(), &timeout, nullptr) < 0 && errno != EINTR) {
      std::fprintf(stderr, "teleop-vcan-sim: ppoll: %s\n", std::strerror(errno));
      return 1;
    }
    const std::int64_t polled_ns = monotonic_now_ns();
    poll_gap_ns = polled_ns - last_poll_ns;
    longest_poll_gap_ns = std::max(longest_poll_gap_ns, poll_gap_ns);
    last_poll_ns = polled_ns;
    emulator.poll(polled_ns);
    log_faults();
  }

  const teleop::sim::EmulatorCounters& counters = emulator.counters();
  std::printf("teleop-vcan-sim: stopped after %.3f s: %llu SYNC, %llu periods, %llu frames received "
              "(%llu handled, %llu rejected, %llu unclaimed, %llu error frames); longest gap between its polls "
              "%.1f ms\n",
              static_cast<double>(monotonic_now_ns() - start_ns) * 1e-9,
              static_cast<unsigned long long>(counters.syncs), static_cast<unsigned long long>(counters.periods),
              static_cast<unsigned long long>(counters.frames_received),
              static_cast<unsigned long long>(counters.handled), static_cast<unsigned long long>(counters.rejected),
              static_cast<unsigned long long>(counters.unclaimed),
              static_cast<unsigned long long>(counters.error_frames), static_cast<double>(longest_poll_gap_ns) * 1e-6);
  // The plant's own books (ground truth): what the actuators put in, what friction took out. With
  // the tank's initial energy, the actuators can have done at most the dissipated energy.
  const teleop::sim::PlantEnergy& energy = emulator.plant().energy();
  std::printf("teleop-vcan-sim: plant energy: actuators %.6f J (master %.6f J, slave %.6f J), slave friction "
              "dissipated %.6f J, environment %.6f J, delivered net max %.6f J; %llu periods caught up without SYNC, "
              "plant time %.3f s\n",
              energy.master_actuator + energy.slave_actuator, energy.master_actuator, energy.slave_actuator,
              energy.slave_friction(), energy.environment, emulator.max_energy_delivered_net_J(),
              static_cast<unsigned long long>(counters.catch_up_periods), emulator.plant().time());
  // In operation (every drive enabled): what the vcan tier compares with virtual time.
  const teleop::sim::OperationTruth& truth = emulator.operation_truth();
  std::printf("teleop-vcan-sim: in operation %.3f s of plant time: tracking error rms %.6f m (max %.6f m), slave "
              "friction dissipated %.6f J, slave travel %.4f m (master %.4f m), slave acceleration max %.2f m/s2, slave speed max %.4f m/s\n",
              truth.time_s, truth.rms_tracking_error_m(), truth.max_tracking_error_m, truth.slave_friction_J,
              truth.slave_travel_m, truth.master_travel_m, truth.max_slave_acceleration, truth.max_slave_speed);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  if (!parse(argc, argv, options)) {
    usage(stderr);
    return 2;
  }
  try {
    return run(options);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "teleop-vcan-sim: %s\n", error.what());
    return 1;
  }
}
