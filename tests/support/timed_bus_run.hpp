#pragma once
// teleopd's cycle and the emulated devices on the timed MemoryBus (docs/design.md "The timed
// bus"), in virtual time, as `teleopd --virtual-time` runs them: for tests that need the wire's
// truth. run_timed_bus() runs a configuration for a number of cycles and returns, per bus and
// per CAN id, the longest time from a SYNC's send() to that frame's end on the wire (the measured
// counterpart of a response-time analysis), the timeline teleopd measured, and the plant's truth.
// Random jitter comes from the config's sim.bus / sim.drives response times and the seed.
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/allocation_counter.hpp"
#include "teleop/daemon/sim_bus.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/daemon/teleoperation_params.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"
#include "teleop/sim/energy_audit.hpp"
#include "virtual_clock.hpp"

namespace teleop::testing {

struct TimedBusRun {
  // Per bus (config order): CAN id -> longest SYNC send() -> end of frame, µs, over the run.
  std::vector<std::map<std::uint32_t, double>> max_sync_to_end_us;
  std::vector<daemon::BusTimeline> timelines;  // what teleopd measured, per bus
  std::uint64_t late_rpdos_plant = 0;  // SYNCs at which an enabled drive had no new RPDO (emulator)
  double energy_created_J = 0.0;       // the plant's audit (energy_audit.hpp): <= 0 is passive
  double max_delivered_net_J = 0.0;    // the emulator's own: max of energy_delivered_net (<= 0)
  double booked_injected_J = 0.0;      // the tank's books: master + slave actuator work
  double plant_actuator_J = 0.0;       // the plant's: master + slave actuator work
  std::uint64_t running_cycles = 0;
  // Heap allocations on this thread in the cycles that began in operation (the cycle, the timed
  // bus and the emulator): none allowed (docs/design.md "Real-time rules").
  std::uint64_t allocations_while_running = 0;
  std::uint64_t missed_feedback = 0;
  daemon::StopCause stop_cause = daemon::StopCause::none;
  std::string stop_message;
};

// What max_sync_to_end_us covers: the whole run, or its cyclic operation only (from the first
// cycle in operation: the start-up's SDO transfers and NMT commands, which a response-time
// analysis of the cyclic frames leaves out, are then not in it).
enum class Measured { whole_run, from_running };

inline TimedBusRun run_timed_bus(const config::TeleopdConfig& config, std::uint64_t cycles, std::uint64_t seed = 1,
                                 Measured measured = Measured::whole_run) {
  VirtualClock clock;  // the buses' shared time: the cycle's feedback waits move it
  std::vector<daemon::SimBus> buses;
  std::vector<daemon::BusPort> ports;
  std::vector<drivers::CanBus*> devices;
  for (const auto& b : config.buses) {
    buses.push_back(daemon::make_sim_bus(config, b, seed, &clock.now));
    ports.push_back(buses.back().port(b.name));
    devices.push_back(buses.back().devices);
  }
  sim::EmulatorOptions options;
  options.seed = seed;
  sim::DeviceEmulator emulator(sim::emulator_setup(config), devices, options);
  struct Peer final : daemon::SimPeer {
    explicit Peer(sim::DeviceEmulator& e) : emulator(e) {}
    void poll(std::int64_t now_ns) noexcept override { emulator.poll(now_ns); }
    sim::DeviceEmulator& emulator;
  } peer(emulator);
  sim::EnergyAudit audit(emulator.plant());
  daemon::Teleoperation teleop(daemon::teleoperation_params(config), ports, &peer, clock);
  const std::int64_t period = std::llround(config.controller.period_s * 1e9);
  std::int64_t scheduled = clock.now;
  teleop.begin(clock.now);
  std::uint64_t running_seen = 0;
  std::uint64_t allocations = 0;
  for (std::uint64_t k = 0; k < cycles && teleop.state() != daemon::RunState::safe_stop; ++k) {
    clock.now = scheduled;
    const bool running_before = teleop.state() == daemon::RunState::running;
    const daemon::AllocationScope scope;
    teleop.cycle(clock.now);
    if (running_before) allocations += scope.count();
    const std::uint64_t running = teleop.totals().running_cycles;
    if (measured == Measured::from_running && running_seen == 0 && running > 0) {
      for (daemon::SimBus& b : buses) b.bus->clear_sync_to_end_max();  // measured from the next cycle on
    }
    audit.observe(emulator.plant(), teleop.energy(), running != running_seen);
    running_seen = running;
    scheduled += period;
  }
  TimedBusRun r;
  for (const daemon::SimBus& b : buses) {
    auto& ids = r.max_sync_to_end_us.emplace_back();
    for (std::uint32_t id = 0; id < 2048; ++id) {
      if (const std::int64_t ns = b.bus->sync_to_end_max_ns(id); ns >= 0) ids[id] = static_cast<double>(ns) / 1e3;
    }
  }
  r.timelines = teleop.bus_timelines();
  r.late_rpdos_plant = emulator.counters().syncs_without_rpdo;
  r.energy_created_J = audit.max_energy_created_J();
  r.max_delivered_net_J = emulator.max_energy_delivered_net_J();
  r.booked_injected_J = teleop.energy().injected_master + teleop.energy().injected_slave;
  r.plant_actuator_J = emulator.plant().energy().master_actuator + emulator.plant().energy().slave_actuator;
  r.running_cycles = teleop.totals().running_cycles;
  r.allocations_while_running = allocations;
  r.missed_feedback = teleop.totals().missed_feedback;
  r.stop_cause = teleop.stop_cause();
  r.stop_message = teleop.stop_message();
  return r;
}

}  // namespace teleop::testing
