// The slave side of DdsLink.TwoProcessesExchangeOverLoopbackUdp, as its own process (two
// processes do not share Cyclone's in-process delivery: their records cross the loopback
// interface). Echoes every state with positions doubled (and the master's send time) and every
// energy record with the quantum halved, same sequence numbers; exits when the master has been silent for 1 s after
// contact (0), or after 20 s without any (1).
//   dds_link_peer DOMAIN PARTITION CONFIG_HASH
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <thread>

#include "dds_link_test_env.hpp"
#include "teleop/drivers/dds_link.hpp"

int main(int argc, char** argv) {
  using namespace teleop::drivers;
  using Clock = std::chrono::steady_clock;
  if (argc != 4) {
    std::fprintf(stderr, "usage: dds_link_peer DOMAIN PARTITION CONFIG_HASH\n");
    return 2;
  }
  teleop::test::use_loopback_dds();
  try {
    DdsLinkSettings s;
    s.role = LinkRole::slave;
    s.network.domain_id = static_cast<std::uint32_t>(std::strtoul(argv[1], nullptr, 10));
    s.network.partition = argv[2];
    s.network.timeout_ms = 100;
    s.config_hash = std::strtoull(argv[3], nullptr, 16);
    DdsLink link(s);
    const auto start = Clock::now();
    auto last = start;
    bool contact = false;
    while (true) {
      StateMessage m;
      while (link.poll_state(m)) {
        for (int j = 0; j < m.joints; ++j) m.position[static_cast<std::size_t>(j)] *= 2.0;
        // The master's send time goes back unchanged: it measures the round trip on its own clock.
        (void)link.try_push_state(m);
        contact = true;
        last = Clock::now();
      }
      EnergyMessage e;
      while (link.poll_energy(e)) {
        e.quantum_J *= 0.5;
        e.send_time_ns = 0;
        (void)link.try_push_energy(e);
        contact = true;
        last = Clock::now();
      }
      const auto now = Clock::now();
      if (contact && now - last > std::chrono::seconds(1)) return 0;
      if (!contact && now - start > std::chrono::seconds(20)) return 1;
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_link_peer: %s\n", e.what());
    return 3;
  }
}
