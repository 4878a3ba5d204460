// What the flight recorder costs the cycle: Teleoperation::cycle on §V (paper-sim.yaml, the
// emulated drives on the MemoryBus, virtual time) with the recorder attached (recorder:1, the
// default 2000 rows) and without (recorder:0), alternating in one run; and its own part alone
// (begin_row, a full row, commit). The emulator's time is in both cycle figures.
//   build/dev/tests/benchmark/bench_flight_recorder --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/flight_recorder.hpp"
#include "teleop/daemon/teleoperation.hpp"
#include "teleop/daemon/teleoperation_params.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"
#include "virtual_clock.hpp"

namespace {

using namespace teleop;

class EmulatorPeer final : public daemon::SimPeer {
 public:
  explicit EmulatorPeer(sim::DeviceEmulator& e) : emulator_(e) {}
  void poll(std::int64_t now_ns) noexcept override { emulator_.poll(now_ns); }

 private:
  sim::DeviceEmulator& emulator_;
};

// §V on one MemoryBus, started and running.
struct Section5 {
  explicit Section5(bool with_recorder) : recorder(2000) {
    config = config::load_teleopd_config(std::string(TELEOP_SOURCE_DIR) + "/config/examples/paper-sim.yaml");
    config.telemetry.status_socket.clear();
    for (const auto& b : config.buses) {
      auto& bus = buses.emplace_back(std::make_unique<drivers::MemoryBus>());
      drivers::MemoryEndpointOptions endpoint;
      endpoint.name = b.name;
      ports.push_back(daemon::BusPort{&bus->add_endpoint(endpoint), b.name, true});
      endpoint.name += "-devices";
      devices.push_back(&bus->add_endpoint(endpoint));
    }
    emulator = std::make_unique<sim::DeviceEmulator>(sim::emulator_setup(config), devices);
    peer = std::make_unique<EmulatorPeer>(*emulator);
    teleop = std::make_unique<daemon::Teleoperation>(daemon::teleoperation_params(config), ports, peer.get(), clock);
    if (with_recorder) teleop->set_flight_recorder(&recorder);
    period = std::llround(config.controller.period_s * 1e9);
    teleop->begin(clock.now);
    for (int k = 0; k < 5000 && teleop->state() != daemon::RunState::running; ++k) step();
  }
  void step() {
    for (auto& b : buses) b->set_time_ns(clock.now);
    teleop->cycle(clock.now);
    clock.now += period;
  }
  config::TeleopdConfig config;
  testing::VirtualClock clock;
  daemon::FlightRecorder recorder;
  std::vector<std::unique_ptr<drivers::MemoryBus>> buses;
  std::vector<daemon::BusPort> ports;
  std::vector<drivers::CanBus*> devices;
  std::unique_ptr<sim::DeviceEmulator> emulator;
  std::unique_ptr<EmulatorPeer> peer;
  std::unique_ptr<daemon::Teleoperation> teleop;
  std::int64_t period = 0;
};

void cycle(benchmark::State& state) {
  Section5 rig(state.range(0) != 0);
  if (rig.teleop->state() != daemon::RunState::running) state.SkipWithError("§V did not start");
  for (auto _ : state) rig.step();
  if (rig.teleop->state() != daemon::RunState::running) state.SkipWithError("§V stopped");
}
BENCHMARK(cycle)->ArgName("recorder")->Arg(0)->Arg(1)->Arg(0)->Arg(1);

// The recorder's own part of a cycle: a full row written in place.
void recorder_row(benchmark::State& state) {
  daemon::FlightRecorder recorder(2000);
  std::uint64_t k = 0;
  for (auto _ : state) {
    daemon::FlightRow* row = recorder.begin_row();
    row->cycle = ++k;
    row->joints = 1;
    row->master_position[0] = static_cast<double>(k);
    benchmark::DoNotOptimize(row);
    recorder.commit();
  }
}
BENCHMARK(recorder_row);

}  // namespace

BENCHMARK_MAIN();
