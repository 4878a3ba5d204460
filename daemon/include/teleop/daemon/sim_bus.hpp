#pragma once
// The in-process bus of a configured `interface: sim` bus (and of every bus in --virtual-time): a
// timed MemoryBus at buses[].bitrate with sim.bus's adapter latencies (docs/design.md "The timed
// bus"). One builder, so that teleopd's embedded emulator, --virtual-time and the tests run the
// same wire. Start-up only (allocates).
#include <cstdint>
#include <memory>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/daemon/feedback_collector.hpp"
#include "teleop/drivers/memory_bus.hpp"

namespace teleop::daemon {

struct SimBus {
  std::unique_ptr<drivers::MemoryBus> bus;
  drivers::MemoryBus::Endpoint* daemon = nullptr;   // teleopd's side: the host adapter, own frames echoed
  drivers::MemoryBus::Endpoint* devices = nullptr;  // the emulated devices' side
  [[nodiscard]] BusPort port(const std::string& name) const;
};

// `shared_time_ns`: the virtual time all buses of the run share (outlives them); null = the bus's own.
[[nodiscard]] SimBus make_sim_bus(const config::TeleopdConfig& config, const config::BusConfig& bus,
                                  std::uint64_t seed, std::int64_t* shared_time_ns = nullptr);

}  // namespace teleop::daemon
