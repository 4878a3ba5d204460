// teleopd's process around the cycle: start-up (config, real time, buses, the embedded emulator),
// the threads (signals, control socket, telemetry, supervisor), reload, and the run summary.
// Above 500 lines because it is the one place those are wired together (docs/design.md "Architecture").
#include "teleop/daemon/runner.hpp"

#include <pthread.h>
#include <signal.h>
#include <sys/resource.h>
#include <systemd/sd-daemon.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "teleop/config/calibration_config.hpp"
#include "teleop/config/rules.hpp"
#include "teleop/daemon/allocation_counter.hpp"
#include "teleop/error.hpp"
#include "teleop/json.hpp"
#include "teleop/daemon/control_server.hpp"
#include "teleop/daemon/flight_recorder_file.hpp"
#include "teleop/daemon/instance_lock.hpp"
#include "teleop/daemon/log.hpp"
#include "teleop/daemon/realtime.hpp"
#include "teleop/daemon/sim_bus.hpp"
#include "teleop/daemon/stall_account.hpp"
#include "teleop/daemon/telemetry_stream.hpp"
#include "teleop/daemon/telemetry_worker.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/daemon/teleoperation_params.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/link_control.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/drivers/socketcan_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"
#include "teleop/sim/energy_audit.hpp"

namespace teleop::daemon {
namespace {

class MonotonicClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() const noexcept override {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
  }
  // The records' send times to the peer: the clock chrony or PTP keeps in step across the PCs.
  [[nodiscard]] std::int64_t realtime_ns() const noexcept override {
    timespec ts{};
    clock_gettime(CLOCK_REALTIME, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
  }
};

sim::EmulatorOptions emulator_options(std::uint64_t seed) {
  sim::EmulatorOptions o;
  o.seed = seed;
  return o;
}

// The emulated devices of the "sim" buses, run in the cycle's thread right after SYNC. It also
// keeps the simulation's ground truth for the run summary: the plant's friction, and how far the
// controller's reclaim ever got ahead of it.
class EmbeddedSim final : public SimPeer {
 public:
  EmbeddedSim(const config::TeleopdConfig& config, std::span<drivers::CanBus* const> buses,
              std::vector<drivers::MemoryBus*> memory_buses, std::uint64_t seed)
      : emulator_(sim::emulator_setup(config), buses, emulator_options(seed)), memory_buses_(std::move(memory_buses)) {}
  void poll(std::int64_t now_ns) noexcept override {
    // The MemoryBus has no clock: frames are stamped with the time the emulator answers.
    for (auto* bus : memory_buses_) bus->set_time_ns(now_ns);
    emulator_.poll(now_ns);
  }
  // Physically dissipated friction energy in the slave so far.
  [[nodiscard]] double friction_dissipated() const noexcept { return emulator_.plant().energy().slave_friction(); }
  // After each cycle (real-time safe): the plant's truth against the books (sim::EnergyAudit, the
  // one audit of every rig): energy created, and, for a cycle whose controller step reached the
  // drives, what it reclaimed against what the plant dissipated.
  void observe(const Teleoperation& teleop) noexcept {
    const std::uint64_t running = teleop.totals().running_cycles;
    audit_.observe(emulator_.plant(), teleop.energy(), running != running_cycles_seen_);
    running_cycles_seen_ = running;
  }
  // Max over the running cycles of reclaimed - physically dissipated.
  [[nodiscard]] double max_reclaim_excess() const noexcept { return audit_.max_reclaim_excess_J(); }
  // Max over the run of the energy created (teleop-sim's energy_created_J): what this process's
  // devices delivered to the user and the environment beyond what was stored at the start; with
  // role master or slave, net of what the tank received from the peer (docs/design.md "Roles").
  [[nodiscard]] double energy_created() const noexcept { return audit_.max_energy_created_J(); }
  [[nodiscard]] std::string describe() const { return emulator_.describe(); }

 private:
  sim::DeviceEmulator emulator_;
  std::vector<drivers::MemoryBus*> memory_buses_;
  std::uint64_t running_cycles_seen_ = 0;
  sim::EnergyAudit audit_{emulator_.plant()};
};

// Everything that stands between the configuration and a Teleoperation: the buses.
struct BusSet {
  std::vector<std::unique_ptr<drivers::MemoryBus>> memory;
  std::vector<std::unique_ptr<drivers::SocketCanBus>> sockets;
  std::vector<BusPort> ports;        // the daemon's side, one per configured bus
  std::vector<drivers::CanBus*> emulator_side;  // for the in-process emulator (sim buses only)
  bool any_sim = false;
  // The virtual time of the in-process buses (sim_bus.hpp); stamped with the cycle's time.
  std::unique_ptr<std::int64_t> sim_time = std::make_unique<std::int64_t>(0);
};

// What the controller of a real CAN interface reports, before the bus is opened: a link in
// bus-off is restarted, a bitrate that differs from the configured one is refused (the drives
// would not hear us). Virtual interfaces (vcan) report nothing; that is said and accepted.
// The link itself (bitrate, restart-ms, up) belongs to systemd-networkd (80-can0.network).
void check_link(const config::BusConfig& bus) {
  std::optional<drivers::LinkControl> link;
  try {
    link.emplace(bus.interface);
  } catch (const std::exception& e) {
    log_warning("%s: link not checked: %s", bus.interface.c_str(), e.what());
    return;
  }
  try {
    const auto state = link->state();
    const std::uint32_t bitrate = link->bitrate();
    log_info("%s: controller state %s, bitrate %u bit/s, restart-ms %u", bus.interface.c_str(),
             std::string(drivers::to_string(state)).c_str(), bitrate, link->restart_ms());
    if (bitrate != bus.bitrate) {
      throw Error(ErrorKind::can, bus.interface + ": the link runs at " + std::to_string(bitrate) +
                               " bit/s, the configuration says " + std::to_string(bus.bitrate) +
                               " (set it in 80-can0.network or in buses[].bitrate)");
    }
    if (state == drivers::LinkState::bus_off) {
      log_warning("%s: in bus-off at start: restarting the controller", bus.interface.c_str());
      link->restart();
    }
  } catch (const drivers::CanError& e) {
    log_info("%s: no controller state (virtual interface?): %s", bus.interface.c_str(), e.what());
  }
}

BusSet open_buses(const config::TeleopdConfig& config) {
  BusSet set;
  for (const auto& b : config.buses) {
    if (b.is_sim()) {
      SimBus sim_bus = make_sim_bus(config, b, /*seed=*/1, set.sim_time.get());
      set.ports.push_back(sim_bus.port(b.name));
      set.emulator_side.push_back(sim_bus.devices);
      set.memory.push_back(std::move(sim_bus.bus));
      set.any_sim = true;
    } else {
      check_link(b);
      drivers::SocketCanOptions socket;
      socket.interface = b.interface;
      socket.receive_own_frames = true;  // the transmit echo: when each RPDO left (the timeline)
      auto& bus = set.sockets.emplace_back(std::make_unique<drivers::SocketCanBus>(socket));
      BusPort port{bus.get(), b.name, false};
      port.echoes_own_frames = true;
      set.ports.push_back(port);
      set.emulator_side.push_back(nullptr);
    }
  }
  return set;  // the config reader refuses a mix of 'sim' and real interfaces
}

// The flight recorder's file (flight_recorder_file.hpp): written off the cycle once the recorder
// froze on a stop, by the supervisor thread (or the main thread after the cycle ended), then the
// recorder is handed back to the cycle. The path written last is what status and summary name.
class LastStop {
 public:
  LastStop(FlightRecorder* recorder, std::string path) : recorder_(recorder), path_(std::move(path)) {}
  // One thread at a time (the supervisor, then the main thread once the supervisor has ended).
  void keep(const Teleoperation& teleop) {
    if (!recorder_ || !recorder_->frozen()) return;
    if (!path_.empty()) {
      std::string error;
      const auto rows = recorder_->rows();
      if (write_last_stop(path_, *recorder_, teleop.stop_message(), error)) {
        log_notice("flight recorder: %s (%zu cycles, the last the stop's: cycle %llu)", path_.c_str(), rows.size(),
                   static_cast<unsigned long long>(rows[rows.size() - 1].cycle));
        std::lock_guard lock(mutex_);
        written_ = path_;
      } else {
        log_error("flight recorder %s: %s", path_.c_str(), error.c_str());
        failed_ = true;
      }
    }
    recorder_->release();
  }
  [[nodiscard]] std::string written() const {
    std::lock_guard lock(mutex_);
    return written_;
  }
  [[nodiscard]] bool failed() const noexcept { return failed_.load(); }

 private:
  FlightRecorder* recorder_;
  std::string path_;
  mutable std::mutex mutex_;  // guards written_ (status, from the control server's thread); never the cycle's
  std::string written_;
  std::atomic<bool> failed_{false};
};

// teleopctl's view of the daemon. Runs on the control server's thread.
class DaemonControl final : public ControlApi {
 public:
  DaemonControl(Teleoperation& teleop, const TelemetryWorker& telemetry, const LastStop& last_stop,
                control::ControllerParameters params, double rate_hz)
      : teleop_(teleop), telemetry_(telemetry), last_stop_(last_stop), params_(std::move(params)), rate_hz_(rate_hz) {}

  StatusSnapshot status() override {
    StatusSnapshot s;
    telemetry_.fill_status(s);
    s.state = teleop_.state();
    s.state_cause = teleop_.stop_message();
    s.station = teleop_.station();
    s.station_cause = teleop_.station_cause();
    s.deadman = teleop_.deadman();
    s.last_stop_file = last_stop_.written();
    s.rate_hz = rate_hz_;
    const control::TareResult tare = teleop_.tare_result();
    if (tare.sequence > 0) {
      s.tare = control::describe_tare(tare, params_.joints);
      s.tare_sequence = tare.sequence;
      s.tare_applied = tare.outcome == control::TareOutcome::applied;
    }
    return s;
  }
  CommandResult tare() override {
    if (teleop_.tare_window_ns() == 0) {
      return {false, "tare: this teleopd has no force sensor (with two PCs, it is the slave's teleopd's)"};
    }
    const RunState state = teleop_.state();
    if (state != RunState::running && state != RunState::degraded) {
      return {false, std::string("tare refused: not operating (state ") + to_string(state) + ")"};
    }
    teleop_.request_tare();
    char text[160];
    std::snprintf(text, sizeof text,
                  "tare requested: the force sensor is averaged over %.0f ms at standstill; the result follows in "
                  "status (tare %u)",
                  1e-6 * static_cast<double>(teleop_.tare_window_ns()), teleop_.tare_result().sequence + 1);
    return {true, text};
  }
  CommandResult stop() override {
    teleop_.request_safe_stop(StopCause::operator_stop);
    return {true, "safe stop requested"};
  }
  CommandResult enable() override {
    if (teleop_.state() != RunState::safe_stop) {
      return {false, std::string("not in safe stop (state ") + to_string(teleop_.state()) + ")"};
    }
    if (teleop_.stop_cause() == StopCause::tank_violation) {
      // Enabling would trip again at once: the tank keeps its level across a stop.
      return {false, "the energy tank is below safety.min_tank_energy; restart the service to start over"};
    }
    teleop_.request_enable();
    return {true, "enable requested: drives back to operation enabled, new position reference"};
  }
  CommandResult engage(bool engage) override {
    // With a dead-man input the input wins: no engage while it is released (docs/design.md).
    if (const char* refusal = engage_refusal(teleop_.deadman()); engage && refusal != nullptr) return {false, refusal};
    teleop_.request_engage(engage);
    return {true, engage ? "engage requested: the slave aligns to the master, then tracks"
                         : "disengage requested: the slave holds where it is, the master is free"};
  }
  CommandResult clutch(bool clutch) override {
    if (std::string why = teleop_.clutch_refusal(clutch); !why.empty()) return {false, why};
    teleop_.request_clutch(clutch);
    return {true, clutch ? "clutch on: the slave holds where it is, the master is free"
                         : "clutch off: the slave goes on from where it holds, at the master's new offset"};
  }
  CommandResult set(const std::string& key, const std::string& value) override {
    std::lock_guard lock(mutex_);
    try {
      auto next = config::apply_setting(params_, key, value);
      if (!teleop_.post_retune(next)) return {false, "a previous change is still pending; try again"};
      log_changes("teleopctl set", params_, next);
      params_ = std::move(next);
      return {true, key + " = " + value};
    } catch (const std::exception& e) {
      return {false, e.what()};
    }
  }
  // The set command's keys (config::setting_keys) with their rules, and the values in effect.
  std::vector<TunableInfo> tunables() override {
    std::lock_guard lock(mutex_);
    auto params = params_;  // the rules' fields take a mutable reference
    std::vector<TunableInfo> out;
    for (const std::string& key : config::setting_keys()) {
      TunableInfo t;
      t.key = key;
      const config::NumberRule* rule = config::find_rule(key);
      if (rule == nullptr || rule->field == nullptr) {  // the one switch
        t.is_switch = true;
        t.unit = "(true or false)";
        t.max = 1.0;
        t.what = "the limiter scales the torques to what the tank can pay";
        t.values.push_back(params.tank.limit_torques ? 1.0 : 0.0);
      } else {
        t.unit = rule->unit;
        t.min = rule->min;
        t.max = rule->max;
        t.magnitude = rule->magnitude;
        t.per_joint = rule->per_joint();
        t.what = rule->what;
        for (int j = 0; j < (t.per_joint ? params.joints : 1); ++j) t.values.push_back(rule->field(params, j));
      }
      out.push_back(std::move(t));
    }
    return out;
  }
  // SIGHUP: the whole tunable set from a reloaded file.
  CommandResult retune(const control::ControllerParameters& next) {
    std::lock_guard lock(mutex_);
    try {
      if (!teleop_.post_retune(next)) return {false, "a previous change is still pending"};
    } catch (const std::exception& e) {
      return {false, e.what()};
    }
    log_changes("SIGHUP", params_, next);
    params_ = next;
    return {true, "reloaded"};
  }

  // Every accepted change as "key: old → new" (notice); a friction parameter raised at run time is
  // a warning: too high a value credits the tank with energy friction never dissipated.
  static void log_changes(const char* source, const control::ControllerParameters& before,
                          const control::ControllerParameters& after) {
    for (const auto& change : config::tunable_changes(before, after)) {
      if (change.raises_friction()) {
        log_warning("%s: %s (friction raised while running: above the device's real friction the tank is "
                    "credited with energy never dissipated)", source, change.text().c_str());
      } else {
        log_notice("%s: %s", source, change.text().c_str());
      }
    }
  }

 private:
  Teleoperation& teleop_;
  const TelemetryWorker& telemetry_;
  const LastStop& last_stop_;
  std::mutex mutex_;  // guards params_ (teleopctl and SIGHUP); never taken by the cycle
  control::ControllerParameters params_;
  double rate_hz_;
};

struct ThreadUsage {
  double cpu_s = 0.0;
  long minor_faults = 0;
};
ThreadUsage thread_usage() noexcept {
  ThreadUsage u;
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  u.cpu_s = static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
  rusage r{};
  getrusage(RUSAGE_THREAD, &r);
  u.minor_faults = r.ru_minflt;
  return u;
}

using json::number;

// Every output the run will write can be created, checked before any bus is touched: a run whose
// data cannot be kept is refused at start, not found empty at the end. Throws naming the path.
void check_output_path(const std::string& what, const std::string& path) {
  if (path.empty()) return;
  const std::filesystem::path file(path);
  const std::filesystem::path dir = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw Error(ErrorKind::system, what + " " + path + ": cannot create it in " + dir.string() + ": " +
                             std::strerror(errno));
  }
  if (::access(file.c_str(), F_OK) == 0 && ::access(file.c_str(), W_OK) != 0) {
    throw Error(ErrorKind::system, what + " " + path + ": exists and is not writable: " + std::strerror(errno));
  }
}

// A start-up phase as STATUS= for systemctl status, and in the journal too: a status is gone once
// the next replaces it, the journal keeps the way there.
void notify_startup_status(const char* text) {
  sd_notifyf(0, "STATUS=%s", text);
  log_info("start-up: %s", text);
}

// Written to PATH.tmp, checked after the close, then renamed over PATH: a full disk or an I/O
// error gives an error and no truncated file. Returns false (and says why) when it failed.
}  // namespace

std::string bus_timeline_json(const Teleoperation& teleop) {
  std::string out = "{";
  const auto& ports = teleop.bus_ports();
  const auto& lines = teleop.bus_timelines();
  bool first = true;
  for (std::size_t b = 0; b < ports.size() && b < lines.size(); ++b) {
    if (!ports[b].echoes_own_frames) continue;  // no transmit echo: nothing measured
    const BusTimeline& t = lines[b];
    const auto spread = [](const MicrosecondHistogram& h) {
      return "{\"p50\": " + json::number(h.quantile_us(0.5)) + ", \"p99\": " + json::number(h.quantile_us(0.99)) +
             ", \"max\": " + json::number(h.max_us()) + "}";
    };
    out += std::string(first ? "" : ", ") + json::quote(ports[b].name) + ": {\"sync_to_feedback_us\": " +
           spread(t.sync_to_feedback) + ", \"feedback_to_rpdo_us\": " + spread(t.feedback_to_rpdo) +
           ", \"rpdo_margin_us\": {\"min\": " + json::number(t.rpdo_margin.min_us()) + ", \"p1\": " +
           json::number(t.rpdo_margin.quantile_us(0.01)) + "}, \"late_rpdos\": " + std::to_string(t.late_rpdos) + "}";
    first = false;
  }
  return out + "}";
}

// Per axis whose TPDO2 is on the bus: torque actual against the command in effect (summary
// key drive_torque_actual; docs/design.md "Torque actual"). Axes without samples are left out.
std::string drive_torque_json(const Teleoperation& teleop) {
  std::string out = "[";
  for (std::size_t i = 0; i < teleop.axis_count(); ++i) {
    const DriveTorqueCheck& c = teleop.drive_torque_check(i);
    if (c.samples() == 0) continue;
    out += std::string(out.size() > 1 ? ", " : "") + "{\"axis\": " + json::quote(teleop.axis_name(i)) +
           ", \"samples\": " + std::to_string(c.samples()) +
           ", \"mean_excess_per_mille\": " + json::number(c.mean_excess_per_mille()) +
           ", \"along_motion_excess_per_mille\": " + json::number(c.along_motion_excess_per_mille()) +
           ", \"adds_torque\": " + (c.adds_torque() ? "true" : "false") + "}";
  }
  return out + "]";
}

namespace {

bool write_summary(const std::string& path, const Teleoperation& teleop, const TelemetryStats& stats,
                   const EmbeddedSim* sim, const DdsPeerLink* link, double duration_s, const ThreadUsage& cycle_usage,
                   long cycle_minor_faults, std::uint64_t cycle_allocations, const StallTotals& stalls,
                   bool run_delay_known, const std::string& last_stop_file) {
  const auto& e = teleop.energy();
  const auto& t = teleop.totals();
  // The force error is the master's torque against the slave's force: none at the slave.
  const bool slave_side = link && link->link().settings().role == drivers::LinkRole::slave;
  rusage self{};
  getrusage(RUSAGE_SELF, &self);
  const std::string tmp = path + ".tmp";
  std::ofstream out(tmp, std::ios::trunc);
  if (!out) {
    log_error("summary %s: cannot create %s: %s", path.c_str(), tmp.c_str(), std::strerror(errno));
    return false;
  }
  auto pct = [](const LatencyPercentiles& p) {
    return "{\"p50_us\": " + number(p.p50_us) + ", \"p99_us\": " + number(p.p99_us) + ", \"p99.9_us\": " +
           number(p.p999_us) + ", \"max_us\": " + number(p.max_us) + ", \"samples\": " + std::to_string(p.samples) + "}";
  };
  const double dissipated = sim ? sim->friction_dissipated() : NAN;
  auto stall = [](const Stall& x) {
    auto ms = [](std::int64_t ns) { return number(1e-6 * static_cast<double>(ns)); };
    return "{\"length_ms\": " + ms(x.length_ns) + ", \"teleopd_ms\": " + ms(x.teleopd_ns) + ", \"host_ms\": " +
           ms(x.host_ns) + ", \"cpu_ms\": " + ms(x.cpu_ns) + ", \"run_delay_ms\": " + ms(x.run_delay_ns) +
           ", \"woken_late_ms\": " + ms(x.woken_late_ns) + ", \"feedback_wait_ms\": " + ms(x.waited_ns) +
           ", \"voluntary_switches\": " + std::to_string(x.voluntary_switches) +
           ", \"involuntary_switches\": " + std::to_string(x.involuntary_switches) + "}";
  };
  out << "{\n"
      << "  \"state\": \"" << to_string(teleop.state()) << "\",\n"
      << "  \"station\": \"" << to_string(teleop.station()) << "\",\n"
      << "  \"station_cause\": \"" << to_string(teleop.station_cause()) << "\",\n"
      << "  \"deadman\": \"" << to_string(teleop.deadman()) << "\",\n"
      << "  \"deadman_releases\": " << t.deadman_releases << ",\n"
      << "  \"engaged_cycles\": " << t.engaged_cycles << ",\n"
      << "  \"stop_cause\": " << json::quote(teleop.stop_message()) << ",\n"
      << "  \"last_stop_file\": " << (last_stop_file.empty() ? "null" : json::quote(last_stop_file)) << ",\n"
      << "  \"duration_s\": " << number(duration_s) << ",\n"
      << "  \"cycles\": " << t.cycles << ",\n"
      << "  \"running_cycles\": " << t.running_cycles << ",\n"
      << "  \"friction_dissipated_J\": " << number(dissipated) << ",\n"
      << "  \"reclaimed_J\": " << number(e.reclaimed) << ",\n"
      << "  \"reclaim_ratio\": " << number(sim ? e.reclaimed / dissipated : NAN) << ",\n"
      << "  \"damper_energy_J\": " << number(e.damper_extracted) << ",\n"
      << "  \"rms_force_error_N\": "
      << number(t.running_cycles && !slave_side ? std::sqrt(t.force_error_sq / static_cast<double>(t.running_cycles))
                                                : NAN)
      << ",\n"
      << "  \"rms_position_error_m\": "
      << number(t.running_cycles ? std::sqrt(t.position_error_sq / static_cast<double>(t.running_cycles)) : NAN)
      << ",\n"
      << "  \"tank_min_J\": " << number(e.tank_min) << ",\n"
      << "  \"tank_final_J\": " << number(e.tank) << ",\n"
      << "  \"max_reclaim_excess_J\": " << number(sim ? sim->max_reclaim_excess() : NAN) << ",\n"
      << "  \"energy_created_J\": " << number(sim ? sim->energy_created() : NAN) << ",\n"
      << "  \"injected_master_J\": " << number(e.injected_master) << ",\n"
      << "  \"injected_slave_J\": " << number(e.injected_slave) << ",\n"
      << "  \"wakeup_latency\": " << pct(stats.wakeup_latency) << ",\n"
      << "  \"compute_time\": " << pct(stats.compute_time) << ",\n"
      << "  \"cycle_cpu_time\": " << pct(stats.cycle_cpu_time) << ",\n"
      << "  \"feedback_arrival\": " << pct(stats.feedback_arrival) << ",\n"
      << "  \"missed_feedback\": " << t.missed_feedback << ",\n"
      << "  \"bus_timeline\": " << bus_timeline_json(teleop) << ",\n"
      << "  \"drive_torque_actual\": " << drive_torque_json(teleop) << ",\n"
      << "  \"overruns\": " << t.overruns << ",\n"
      << "  \"longest_overrun_periods\": " << t.longest_overrun << ",\n"
      << "  \"stalls\": {\"host\": " << stalls.host << ", \"teleopd\": " << stalls.teleopd
      << ", \"run_delay_known\": " << (run_delay_known ? "true" : "false") << ", \"unaccounted_cycles\": " << stalls.unread
      << ",\n    \"longest_host\": " << stall(stalls.longest_host)
      << ",\n    \"longest_teleopd\": " << stall(stalls.longest_teleopd) << "},\n"
      << "  \"saturated_torques\": " << t.saturated_torques << ",\n"
      << "  \"emcy_warnings\": " << t.emcy_warnings << ",\n"
      << "  \"frames_received\": " << t.frames_received << ",\n"
      << "  \"frames_ignored\": " << t.frames_ignored << ",\n"
      << "  \"error_frames\": " << t.error_frames << ",\n"
      << "  \"frames_dropped_on_receive\": " << t.receive_drops << ",\n"
      << "  \"telemetry_samples_dropped\": " << stats.samples_dropped << ",\n"
      << "  \"telemetry_frames_dropped\": " << stats.frames_dropped << ",\n"
      << "  \"cycle_thread_cpu_s\": " << number(cycle_usage.cpu_s) << ",\n"
      << "  \"cycle_minor_faults_while_running\": " << cycle_minor_faults << ",\n"
      << "  \"cycle_allocations_while_running\": " << cycle_allocations << ",\n"
      << "  \"peak_rss_kB\": " << self.ru_maxrss << (link ? ",\n" : "\n");
  if (link) {  // role master or slave: the link to the peer, as the link and as the cycle counted it
    const drivers::DdsLinkCounters c = link->link().counters();
    out << "  \"peer\": {\"role\": \"" << drivers::to_string(link->link().settings().role) << "\", "
        << "\"sent_state\": " << c.sent_state << ", \"sent_energy\": " << c.sent_energy
        << ", \"received_state\": " << c.received_state << ", \"received_energy\": " << c.received_energy
        << ", \"dropped_outgoing_state\": " << c.dropped_outgoing_state
        << ", \"dropped_outgoing_energy\": " << c.dropped_outgoing_energy
        << ", \"dropped_incoming_state\": " << c.dropped_incoming_state
        << ", \"dropped_incoming_energy\": " << c.dropped_incoming_energy << ", \"refused\": " << c.refused
        << ", \"write_errors\": " << c.write_errors << ", \"cycle_states_received\": " << t.peer_states_received
        << ", \"cycle_energy_received\": " << t.peer_energy_received << ", \"energy_sent_J\": " << number(e.sent)
        << ", \"energy_received_J\": " << number(e.received)
        << ", \"delay_mean_ms\": "
        << number(t.peer_delay_samples ? 1e3 * t.peer_delay_sum_s / static_cast<double>(t.peer_delay_samples) : NAN)
        << ", \"delay_max_ms\": " << number(1e3 * t.peer_delay_max_s)
        << ", \"longest_silence_ms\": " << number(1e-6 * static_cast<double>(t.peer_longest_silence_ns)) << "}\n";
  }
  out
      << "}\n";
  out.close();
  if (out.fail()) {
    log_error("summary %s: writing %s failed (disk full?); no summary written", path.c_str(), tmp.c_str());
    std::remove(tmp.c_str());
    return false;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    log_error("summary %s: rename from %s failed: %s", path.c_str(), tmp.c_str(), std::strerror(errno));
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

// From the telemetry worker's copy: the cycle's own data is not to be read from other threads.
std::string status_line(const TelemetryStats& stats, double elapsed_s) {
  char buf[256];
  const CycleSample& last = stats.last;
  std::snprintf(buf, sizeof buf,
                "[%-9s] t=%6.1f s  tank %.3f J  reclaimed %.3f J  damper %.3f J  wake-up p99 %.0f us max %.0f us  "
                "missed %llu",
                to_string(last.state), elapsed_s, last.tank, last.reclaimed, last.damper_extracted,
                stats.wakeup_latency.p99_us, stats.wakeup_latency.max_us,
                static_cast<unsigned long long>(stats.missed_feedback));
  return buf;
}

// TELEOPD_TEST_STALL=MS[@S][:spin]: a test hook, never set by a unit file or a config. Once,
// S seconds (default 1) after running began, the cycle thread stalls for MS ms right after its
// RPDOs went out: asleep (blocking, as a lock or I/O would), or spinning (its own CPU time). The
// tests use it for a stall that is teleopd's own (the stall attribution must say so), and for a
// cycle that stops while the process lives (the watchdog must fire). Said loudly when armed.
struct TestStall {
  double after_s = 1.0;
  long ms = 0;
  bool spin = false;
};
std::optional<TestStall> test_stall_from_environment() {
  const char* text = std::getenv("TELEOPD_TEST_STALL");
  if (!text || !*text) return std::nullopt;
  TestStall t;
  char* rest = nullptr;
  t.ms = std::strtol(text, &rest, 10);
  bool ok = rest != text && t.ms > 0;
  if (ok && *rest == '@') {
    const char* after = rest + 1;
    t.after_s = std::strtod(after, &rest);
    ok = rest != after && t.after_s >= 0;
  }
  if (ok && *rest == ':') {
    t.spin = std::strcmp(rest + 1, "spin") == 0;
    ok = t.spin || std::strcmp(rest + 1, "sleep") == 0;
  } else if (ok) {
    ok = *rest == '\0';
  }
  if (!ok) {
    throw Error(ErrorKind::usage, std::string("TELEOPD_TEST_STALL: found '") + text +
                                      "', expected MS[@S][:spin|:sleep] (a test hook: unset it)");
  }
  return t;
}

void stall_cycle_thread(const TestStall& t) noexcept {
  timespec start{};
  clock_gettime(CLOCK_MONOTONIC, &start);
  const std::int64_t end = static_cast<std::int64_t>(start.tv_sec) * 1'000'000'000 + start.tv_nsec + t.ms * 1'000'000;
  if (!t.spin) {
    const timespec until{static_cast<time_t>(end / 1'000'000'000), static_cast<long>(end % 1'000'000'000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &until, nullptr) == EINTR) {
    }
    return;
  }
  for (;;) {
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (static_cast<std::int64_t>(now.tv_sec) * 1'000'000'000 + now.tv_nsec >= end) return;
  }
}

}  // namespace

std::string RunOptions::last_stop_path() const {
  if (summary_path.empty()) return {};
  return (std::filesystem::path(summary_path).parent_path() / "last-stop.csv").string();
}

int run_teleopd(const config::TeleopdConfig& config, const RunOptions& options) {
  // Signals go to the signal thread only: block them before any thread exists.
  sigset_t signals;
  sigemptyset(&signals);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&signals, s);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  // A test hook's setting, refused before anything is touched.
  const std::optional<TestStall> test_stall = test_stall_from_environment();
  // A calibration's settings and output directory are checked before anything is touched.
  std::unique_ptr<CalibrationRun> calibration;
  if (options.calibrate) calibration = std::make_unique<CalibrationRun>(config, *options.calibrate);
  // One teleopd per set of buses, refused before anything is touched (instance_lock.hpp).
  notify_startup_status("taking the instance locks, checking outputs, opening the buses");
  const InstanceLock instance_lock = lock_instance(config.buses, options.config_path);
  for (const auto& file : instance_lock.files()) log_info("instance lock %s", file.c_str());
  check_output_path("summary", options.summary_path);
  check_output_path("telemetry.csv", config.telemetry.csv);
  check_output_path("telemetry.candump", config.telemetry.candump);
  const std::string last_stop_path = config.telemetry.flight_recorder_cycles > 0 ? options.last_stop_path() : "";
  if (!last_stop_path.empty() && std::filesystem::path(last_stop_path) == std::filesystem::path(options.summary_path)) {
    throw Error(ErrorKind::usage, "--summary " + options.summary_path +
                                      ": last-stop.csv beside the summary is the flight recorder's; name the summary otherwise");
  }
  check_output_path("flight recorder", last_stop_path);
  BusSet buses = open_buses(config);
  // Role master or slave: the DDS link to the peer. Before the real-time set-up, so that its
  // threads and Cyclone's stay SCHED_OTHER and unpinned; the cycle only touches its rings.
  // A calibration needs no peer: with role master or slave it calibrates this PC's axes alone.
  std::unique_ptr<DdsPeerLink> link;
  if (const auto link_role = config::link_role(config.role); link_role && !calibration) {
    link = std::make_unique<DdsPeerLink>(drivers::DdsLinkSettings{
        .role = *link_role, .network = config.network, .config_hash = config::network_config_hash(config)});
    log_info("network: role %s, DDS domain %u, peer timeout %u ms", config::to_string(config.role),
             static_cast<unsigned>(config.network.domain_id), static_cast<unsigned>(config.network.timeout_ms));
  }
  // Before any thread exists: a refusal (realtime.enforce) ends the process cleanly here. The
  // helper threads created below inherit SCHED_FIFO and lower themselves to SCHED_OTHER.
  const auto report = setup_realtime(config.realtime);
  for (const auto& w : report.warnings) log_warning("realtime: %s", w.c_str());
  if (report.cpu_dma_latency_fd >= 0) {
    log_info("realtime: /dev/cpu_dma_latency held at %d us for the run (no deeper C-states)",
             config.realtime.cpu_dma_latency_us);
  }
  // What the reclaim rests on (docs/design.md "The energy balance bound").
  const auto& balance = config.controller.slave_balance[0];
  if (!balance.enabled()) {
    log_notice("reclaim: friction model alone (passivity.balance off)");
  } else if (!balance.force_measured) {
    log_notice("reclaim: no force sensor, so the energy balance bounds friction only from above (friction + "
               "environment): the friction model's estimate, capped by it");
  } else {
    log_info("reclaim: the smaller of the friction model's bound and the slave's energy balance");
  }
  std::unique_ptr<EmbeddedSim> sim;
  if (buses.any_sim) {
    std::vector<drivers::MemoryBus*> memory;
    for (auto& m : buses.memory) memory.push_back(m.get());
    sim = std::make_unique<EmbeddedSim>(config, buses.emulator_side, memory, options.sim_seed);
    log_info("emulated devices in-process: %s", sim->describe().c_str());
  }
  MonotonicClock clock;
  auto samples = std::make_unique<SampleRing>();
  auto can_log = std::make_unique<CanLogRing>();
  Teleoperation teleop(teleoperation_params(config), buses.ports, sim.get(), clock, samples.get(),
                       config.telemetry.candump.empty() ? nullptr : can_log.get());
  if (calibration) teleop.set_calibration(calibration->per_axis());
  if (link) teleop.set_peer_link(link.get());
  // The cycle's own account of its time, on this thread (the cycle's): stall_account.hpp.
  KernelThreadTimes cycle_thread_times;
  if (!cycle_thread_times.has_run_delay()) {
    log_warning("stalls: no /proc/thread-self/schedstat on this kernel: no stall is the host's by run delay");
  }
  CycleAccountant accountant(cycle_thread_times, std::llround(config.controller.period_s * 1e9));
  teleop.set_accountant(&accountant);
  // The flight recorder's memory, all of it touched now (locked with the rest by mlockall).
  std::unique_ptr<FlightRecorder> recorder;
  if (config.telemetry.flight_recorder_cycles > 0) {
    recorder = std::make_unique<FlightRecorder>(config.telemetry.flight_recorder_cycles);
    teleop.set_flight_recorder(recorder.get());
    if (last_stop_path.empty()) log_info("flight recorder: no --summary, so no last-stop.csv is written");
  }
  LastStop last_stop(recorder.get(), last_stop_path);
  if (test_stall) {
    log_warning("TELEOPD_TEST_STALL (a test hook): the cycle will stall %ld ms (%s), %.3g s after running began",
                test_stall->ms, test_stall->spin ? "spinning" : "asleep", test_stall->after_s);
    teleop.set_stall_hook([&teleop, &clock, t = *test_stall, since = std::int64_t{-1},
                           done = false](std::uint64_t cycle) mutable {
      if (done || teleop.state() != RunState::running) return;
      const std::int64_t now = clock.now_ns();
      if (since < 0) since = now;
      if (static_cast<double>(now - since) * 1e-9 < t.after_s) return;
      done = true;
      // Which stall line is the hook's (the sample counts the cycle it ends): the tests look for
      // that one, not for the longest, which on a loaded host may be a stall of the host's.
      log_warning("TELEOPD_TEST_STALL: the cycle stalls now (its stall line: cycle %llu)",
                  static_cast<unsigned long long>(cycle + 1));
      stall_cycle_thread(t);
    });
  }

  TelemetryOptions topts;
  topts.trace_path = config.telemetry.csv;
  topts.candump_path = config.telemetry.candump;
  for (const auto& b : config.buses) topts.interfaces.push_back(b.is_sim() ? b.name : b.interface);
  topts.joints = config.controller.joints;
  topts.stats_period_s = config.telemetry.stats_period_s;
  // The subscribe stream: about 100 lines a second whatever the rate (a window of whole cycles).
  const double rate_hz = 1.0 / config.controller.period_s;
  TelemetryStream stream(StreamOptions{.window_cycles = std::max(1, static_cast<int>(std::lround(rate_hz / 100.0))),
                                       .capacity = 512});
  topts.stream = &stream;
  TelemetryWorker telemetry(*samples, *can_log, topts);
  telemetry.start();

  DaemonControl control(teleop, telemetry, last_stop, config.controller, 1.0 / config.controller.period_s);
  std::unique_ptr<ControlServer> server;
  if (!config.telemetry.status_socket.empty()) {
    try {
      ControlServerOptions server_options;
      server_options.socket_path = config.telemetry.status_socket;
      server_options.stream = &stream;
      server = std::make_unique<ControlServer>(control, server_options);
    } catch (const std::exception& e) {
      log_warning("control socket unavailable (teleopctl will not work): %s", e.what());
    }
  }

  std::atomic<bool> done{false};
  std::thread signal_thread([&] {
    pthread_setname_np(pthread_self(), "teleopd-sig");
    (void)make_current_thread_non_realtime();
    const timespec poll{0, 200'000'000};
    while (!done.load()) {
      siginfo_t info{};
      const int s = sigtimedwait(&signals, &info, &poll);
      if (s == SIGTERM || s == SIGINT) {
        log_notice("%s: stopping", s == SIGTERM ? "SIGTERM" : "SIGINT");
        sd_notify(0, "STOPPING=1");
        teleop.request_shutdown();
      } else if (s == SIGHUP) {
        try {
          const auto reloaded = config::load_teleopd_config(options.config_path);
          const auto params = config::tunables_from(config, reloaded);
          const auto r = control.retune(params);
          log_notice("SIGHUP: %s", r.ok ? "tunables reloaded" : r.message.c_str());
        } catch (const std::exception& e) {
          log_error("SIGHUP: reload refused, the running parameters stay: %s", e.what());
        }
      }
    }
  });

  // Supervisor: proof-of-life watchdog from the cycle's own progress, READY, STATUS, status line.
  // READY=1 only once every drive is in operation enabled: a start-up that fails never sends it,
  // and the process ends (below), so `systemctl start` of the Type=notify unit fails.
  notify_startup_status("starting the drives: NMT reset, SDO configuration, enable");
  const std::int64_t start_ns = clock.now_ns();
  std::thread supervisor([&] {
    pthread_setname_np(pthread_self(), "teleopd-sup");  // named: the systemd tier finds it by name
    (void)make_current_thread_non_realtime();
    std::uint64_t last_heartbeat = 0;
    std::uint32_t last_tare = 0;  // the tare_result() sequence already logged
    bool ready = false, stopping = false;
    RunState last_state = RunState::starting;
    int ticks = 0;
    std::uint64_t emcy_warnings_logged = 0, foreign_logged = 0, drops_logged = 0;
    std::vector<bool> torque_warned(teleop.axis_count(), false);
    bool calibration_end_asked = false;
    while (!done.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      if (const std::uint64_t n = teleop.foreign_frames(); n != foreign_logged) {
        log_warning("another CANopen master on a bus: %llu SYNC or RPDO frames not sent by teleopd so far (more than "
                    "safety.max_foreign_frames = %u while running stop)",
                    static_cast<unsigned long long>(n), config.safety.max_foreign_frames);
        foreign_logged = n;
      }
      if (const std::uint64_t n = teleop.receive_drops(); n != drops_logged) {
        // A dropped frame may have been an EMCY or a bus-off error frame; a bus that is really
        // off stops the feedback too, and that safe-stops within safety.max_missed_cycles.
        log_warning("CAN receive queue overflowed: %llu frames dropped before teleopd read them so far",
                    static_cast<unsigned long long>(n));
        drops_logged = n;
      }
      if (calibration && !calibration_end_asked && teleop.calibration_finished()) {
        calibration_end_asked = true;
        log_notice("calibrate: %s", calibration->status_line(teleop).c_str());
        teleop.request_shutdown();
      }
      if (const std::uint64_t n = teleop.emcy_warnings(); n != emcy_warnings_logged) {
        const std::uint32_t last = teleop.last_emcy_warning();
        drivers::canopen::Emcy emcy{};
        emcy.node = static_cast<drivers::canopen::NodeId>(last >> 16U);
        emcy.error_code = static_cast<std::uint16_t>(last & 0xFFFFU);
        log_warning("EMCY warning (safety.emcy_warnings, no stop): %llu so far, last %s",
                    static_cast<unsigned long long>(n), drivers::canopen::describe(emcy).c_str());
        emcy_warnings_logged = n;
      }
      for (std::size_t i = 0; i < torque_warned.size(); ++i) {
        if (const auto flag = teleop.drive_torque_check(i).flagged(); flag.flagged && !torque_warned[i]) {
          log_warning("%s", describe(teleop.axis_name(i), flag).c_str());
          torque_warned[i] = true;
        }
      }
      last_stop.keep(teleop);  // the recorder froze on a stop: its file, off the cycle
      const std::uint64_t hb = teleop.heartbeat();
      if (hb != last_heartbeat) sd_notify(0, "WATCHDOG=1");  // a stuck cycle stops the pings
      last_heartbeat = hb;
      const RunState s = teleop.state();
      if (!ready && teleop.reached_running()) {
        ready = true;
        sd_notify(0, "READY=1\nSTATUS=running: all drives in operation enabled");
        log_notice("all drives in operation enabled: running");
        for (const std::string& line : teleop.describe_identities()) {
          if (line.find("warning") != std::string::npos) {
            log_warning("%s", line.c_str());
          } else {
            log_info("%s", line.c_str());
          }
        }
        for (std::size_t j = 0; j < config.devices.slave.size(); ++j) {  // none with role master
          const auto& axis = config.devices.slave[j];
          const int joint = static_cast<int>(j);
          const std::string mismatch =
              config::calibrated_drive_mismatch(axis, joint, teleop.drive(false, joint).identity());
          if (!mismatch.empty()) log_warning("%s", mismatch.c_str());
        }
      }
      // Each finished tare once, with what it did or why it was refused.
      if (const control::TareResult tare = teleop.tare_result(); tare.sequence != last_tare) {
        last_tare = tare.sequence;
        const std::string text = control::describe_tare(tare, config.controller.joints);
        if (tare.outcome == control::TareOutcome::applied) {
          log_notice("force sensor %s", text.c_str());
        } else {
          log_warning("force sensor %s", text.c_str());
        }
      }
      const bool changed = s != last_state;
      // (A safe stop before READY is a failed start-up: said once, by the cycle's thread, below.)
      if (s == RunState::safe_stop && changed && ready) log_error("safe stop: %s", teleop.stop_message().c_str());
      if (!stopping && (s == RunState::stopping || s == RunState::stopped)) {
        stopping = true;
        sd_notify(0, "STOPPING=1");
      }
      last_state = s;
      ++ticks;
      if (changed || ticks % 10 == 0) {
        const std::string cause = teleop.stop_message();
        std::string status = std::string("STATUS=") + (ready ? "" : "start-up: ") + to_string(s);
        if (!ready && s == RunState::starting) status += ": NMT reset, SDO configuration, enable";
        if (!cause.empty() && s != RunState::running) status += ": " + cause;
        sd_notify(0, status.c_str());
      }
      if (options.status_line && ticks % 5 == 0) {
        const double elapsed = static_cast<double>(clock.now_ns() - start_ns) * 1e-9;
        const std::string line = calibration && ready ? calibration->status_line(teleop)
                                                      : status_line(telemetry.snapshot(), elapsed);
        std::fprintf(stderr, "\r%s\x1b[K", line.c_str());
      }
    }
  });

  // The cycle, on this thread (real-time set-up done above, before any thread existed).
  const std::int64_t period = std::llround(config.controller.period_s * 1e9);
  const std::int64_t end_ns =
      options.duration_s ? start_ns + std::llround(*options.duration_s * 1e9) : INT64_MAX;
  std::int64_t next = clock.now_ns();
  teleop.begin(next);
  bool end_requested = false, was_running = false, counted_end = false;
  std::uint64_t cycle_allocations = 0;
  long cycle_faults = 0;
  long running_faults_start = 0;
  std::uint64_t running_allocations_start = 0;
  RunState last_state = RunState::starting;
  while (teleop.state() != RunState::stopped) {
    const timespec wake{static_cast<time_t>(next / 1'000'000'000), static_cast<long>(next % 1'000'000'000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr) == EINTR) {
    }
    std::uint16_t overrun = 0;
    const std::int64_t now = clock.now_ns();
    const std::int64_t scheduled = next;  // the wake-up latency is measured against this
    if (now >= next + period) {  // late by whole periods: skip them, do not burst
      const std::int64_t skipped = (now - next) / period;
      next += skipped * period;
      overrun = static_cast<std::uint16_t>(std::min<std::int64_t>(skipped, 0xFFFF));
    }
    // The in-process buses stamp frames with the time they are given: the cycle's SYNC (sent
    // before the emulator runs) must carry this cycle's time, or the emulator would see a stall
    // of teleopd only a cycle late, after the SYNC that follows it had latched a torque.
    for (auto& m : buses.memory) m->set_time_ns(now);
    teleop.cycle(scheduled, overrun);
    if (sim) sim->observe(teleop);
    const RunState s = teleop.state();
    if (s == RunState::running && !was_running) {
      was_running = true;
      running_faults_start = thread_usage().minor_faults;
      running_allocations_start = allocations_on_this_thread();
    }
    if (s != last_state && was_running && s != RunState::running && s != RunState::degraded && !counted_end) {
      // What the cycle did while running ends here (the stop sequence may log and allocate).
      counted_end = true;
      cycle_allocations = allocations_on_this_thread() - running_allocations_start;
      cycle_faults = thread_usage().minor_faults - running_faults_start;
    }
    last_state = s;
    // A failed start-up ends the run: there is no operation to come back to, and systemd (no
    // READY=1) sees the start fail and applies Restart=. A safe stop after running waits for enable.
    if (!end_requested && s == RunState::safe_stop && !teleop.reached_running()) {
      end_requested = true;
      teleop.request_shutdown();
    }
    if (!end_requested && now >= end_ns) {
      end_requested = true;
      teleop.request_shutdown();
    }
    next += period;
  }
  const ThreadUsage usage = thread_usage();
  done = true;
  supervisor.join();
  signal_thread.join();
  last_stop.keep(teleop);  // the stop the supervisor had no tick left for (shutdown)
  if (!teleop.reached_running() && teleop.stop_cause() != StopCause::shutdown) {
    const std::string why = teleop.stop_message();
    log_error("start-up failed (no READY=1 sent): %s", why.c_str());
    sd_notifyf(0, "STATUS=start-up failed: %s", why.c_str());
  }
  if (server) server->stop();
  telemetry.stop();
  if (options.status_line) std::fprintf(stderr, "\n");

  const double duration = static_cast<double>(clock.now_ns() - start_ns) * 1e-9;
  const auto stats = telemetry.snapshot();
  bool outputs_ok = !stats.trace_failed && !stats.candump_failed && !last_stop.failed();
  if (!options.summary_path.empty()) {
    outputs_ok = write_summary(options.summary_path, teleop, stats, sim.get(), link.get(), duration, usage,
                               cycle_faults, cycle_allocations, accountant.totals(),
                               cycle_thread_times.has_run_delay(), last_stop.written()) &&
                 outputs_ok;
  }
  const auto& e = teleop.energy();
  std::fprintf(stdout,
               "teleopd: %.1f s, %llu cycles; reclaimed %.4f J%s; damper %.4f J; tank min %.4f J; wake-up latency "
               "p50 %.1f us p99 %.1f us p99.9 %.1f us max %.1f us; overruns %llu; missed feedback %llu; stalls host %llu "
               "(longest %.1f ms), teleopd %llu (longest %.1f ms); %s\n",
               duration, static_cast<unsigned long long>(teleop.totals().cycles), e.reclaimed,
               sim ? (" of " + number(sim->friction_dissipated()) + " J dissipated").c_str() : "", e.damper_extracted,
               e.tank_min, stats.wakeup_latency.p50_us, stats.wakeup_latency.p99_us, stats.wakeup_latency.p999_us,
               stats.wakeup_latency.max_us, static_cast<unsigned long long>(teleop.totals().overruns),
               static_cast<unsigned long long>(teleop.totals().missed_feedback),
               static_cast<unsigned long long>(accountant.totals().host),
               1e-6 * static_cast<double>(accountant.totals().longest_host.length_ns),
               static_cast<unsigned long long>(accountant.totals().teleopd),
               1e-6 * static_cast<double>(accountant.totals().longest_teleopd.length_ns),
               teleop.stop_cause() == StopCause::shutdown ? "stopped cleanly"
                                                          : ("stopped: " + teleop.stop_message()).c_str());
  // 0 when the run ended as asked (shutdown, or an operator's stop) and kept all its outputs; 1
  // after a fault, when the drives never reached operation enabled, or when an output was lost.
  const StopCause cause = teleop.stop_cause();
  bool clean = was_running && (cause == StopCause::shutdown || cause == StopCause::operator_stop);
  if (calibration) {
    try {
      // Off the cycle (its thread has left the loop): the records are final.
      clean = calibration->finish(teleop, options.config_path) && clean && cause == StopCause::shutdown;
    } catch (const std::exception& error) {
      log_error("calibrate: %s", error.what());
      clean = false;
    }
  }
  if (!outputs_ok) {
    log_error("an output (summary, trace, candump log or last-stop.csv) could not be written: exit status 1");
  }
  return clean && outputs_ok ? 0 : 1;
}

}  // namespace teleop::daemon
