#include "teleop/daemon/sim_bus.hpp"

#include <cmath>

namespace teleop::daemon {

BusPort SimBus::port(const std::string& name) const {
  BusPort p{daemon, name, /*frames_arrive_only_when_polled=*/true};
  p.wire_timed = p.echoes_own_frames = bus->timed();
  if (bus->timed()) p.timed_bus = bus.get();
  return p;
}

SimBus make_sim_bus(const config::TeleopdConfig& config, const config::BusConfig& b, std::uint64_t seed,
                    std::int64_t* shared_time_ns) {
  drivers::MemoryBusOptions options;
  options.seed = seed;
  options.shared_time_ns = shared_time_ns;
  options.wire.bitrate = b.bitrate;
  options.wire.adapter_tx_ns = std::llround(config.sim_bus.adapter_tx_us * 1e3);
  options.wire.adapter_rx_ns = std::llround(config.sim_bus.adapter_rx_us * 1e3);
  SimBus s;
  s.bus = std::make_unique<drivers::MemoryBus>(options);
  drivers::MemoryEndpointOptions endpoint;
  endpoint.name = b.name;
  endpoint.host_adapter = true;
  endpoint.receive_own = true;
  s.daemon = &s.bus->add_endpoint(endpoint);
  endpoint.name = b.name + "-devices";
  endpoint.host_adapter = endpoint.receive_own = false;
  endpoint.sees_ahead = true;
  s.devices = &s.bus->add_endpoint(endpoint);
  return s;
}

}  // namespace teleop::daemon
