#include "teleop/daemon/virtual_time_run.hpp"

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "teleop/daemon/feedback_collector.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/daemon/runner.hpp"
#include "teleop/daemon/sim_bus.hpp"
#include "teleop/daemon/teleoperation_params.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/error.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"
#include "teleop/sim/energy_audit.hpp"

namespace teleop::daemon {
namespace {

class SteppedClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() const noexcept override { return now; }
  std::int64_t now = 1'000'000'000;
};

class EmulatorPeer final : public SimPeer {
 public:
  explicit EmulatorPeer(sim::DeviceEmulator& emulator) : emulator_(emulator) {}
  void poll(std::int64_t now_ns) noexcept override { emulator_.poll(now_ns); }

 private:
  sim::DeviceEmulator& emulator_;
};

}  // namespace

int run_virtual_time(const config::TeleopdConfig& config, const RunOptions& options, std::FILE* out) {
  if (config.role != config::Role::local) {
    throw Error(ErrorKind::usage, "--virtual-time runs a local pair (role: local), not one side of two PCs");
  }
  // Every configured bus, whatever its interface, in memory: the daemon's side and the devices'.
  std::vector<std::unique_ptr<drivers::MemoryBus>> buses;
  std::vector<BusPort> ports;
  std::vector<drivers::CanBus*> device_side;
  SteppedClock clock;  // the buses' shared time: feedback waits move it
  for (const auto& b : config.buses) {
    SimBus sim_bus = make_sim_bus(config, b, options.sim_seed, &clock.now);
    ports.push_back(sim_bus.port(b.name));
    device_side.push_back(sim_bus.devices);
    buses.push_back(std::move(sim_bus.bus));
  }
  sim::EmulatorOptions emulator_options;
  emulator_options.seed = options.sim_seed;
  sim::DeviceEmulator emulator(sim::emulator_setup(config), device_side, emulator_options);
  EmulatorPeer peer(emulator);
  sim::EnergyAudit audit(emulator.plant());
  Teleoperation teleop(teleoperation_params(config), ports, &peer, clock);

  // As the runner: from begin() for the duration, then a clean stop, stepped until stopped.
  const std::int64_t period = std::llround(config.controller.period_s * 1e9);
  const double duration_s = options.duration_s.value_or(config.sim_duration_s);
  std::int64_t scheduled = clock.now;
  const std::int64_t end_ns = clock.now + std::llround(duration_s * 1e9);
  // The stop sequence is bounded by its own timeouts; this only keeps a defect from looping.
  const std::int64_t give_up_ns = end_ns + 60'000'000'000;
  teleop.begin(clock.now);
  bool end_requested = false;
  std::uint64_t running_seen = 0;
  while (teleop.state() != RunState::stopped && clock.now < give_up_ns) {
    clock.now = scheduled;  // the cycle's waits moved it within the period, never past it
    teleop.cycle(clock.now);
    const std::uint64_t running = teleop.totals().running_cycles;
    audit.observe(emulator.plant(), teleop.energy(), running != running_seen);
    running_seen = running;
    const bool failed_start = teleop.state() == RunState::safe_stop && !teleop.reached_running();
    if (!end_requested && (clock.now >= end_ns || failed_start)) {
      end_requested = true;
      teleop.request_shutdown();
    }
    scheduled += period;
  }

  const auto& e = teleop.energy();
  const sim::OperationTruth& truth = emulator.operation_truth();
  std::fprintf(out,
               "teleopd: virtual time %.3f s, %llu cycles, state %s (%s); in operation %.3f s of plant time: "
               "tracking error rms %.6f m (max %.6f m), slave friction dissipated %.6f J, slave travel %.4f m (master %.4f m), slave acceleration max %.2f m/s2, slave speed max %.4f m/s; "
               "reclaimed %.6f J, damper %.6f J, tank min %.6f J, energy created %.6f J, reclaim excess %.6f J\n",
               static_cast<double>(teleop.totals().cycles) * config.controller.period_s,
               static_cast<unsigned long long>(teleop.totals().cycles), to_string(teleop.state()),
               teleop.stop_message().c_str(), truth.time_s, truth.rms_tracking_error_m(), truth.max_tracking_error_m,
               truth.slave_friction_J, truth.slave_travel_m, truth.master_travel_m, truth.max_slave_acceleration, truth.max_slave_speed, e.reclaimed, e.damper_extracted, e.tank_min,
               audit.max_energy_created_J(), audit.max_reclaim_excess_J());
  std::fprintf(out, "teleopd: bus timeline %s; late RPDOs by the plant's truth %llu\n", bus_timeline_json(teleop).c_str(),
               static_cast<unsigned long long>(emulator.counters().syncs_without_rpdo));
  return teleop.stop_cause() == StopCause::shutdown ? 0 : 1;
}

}  // namespace teleop::daemon
