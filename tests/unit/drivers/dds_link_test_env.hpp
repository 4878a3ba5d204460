#pragma once
// Cyclone DDS for the DDS link tests: loopback only, so they run in a sandbox or a network
// namespace without a multicast-capable interface. Unicast discovery to 127.0.0.1 (ParticipantIndex
// auto gives every participant a known port), multicast off. Set before a domain is created;
// test_dds_link and its peer process (dds_link_peer) both use it. A test-unique domain id and
// partition keep parallel runs apart.
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <string>

namespace teleop::test {

inline constexpr const char* kLoopbackCycloneConfig =
    "<CycloneDDS><Domain Id=\"any\">"
    "<General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>"
    "<Peers><Peer Address=\"127.0.0.1\"/></Peers></Discovery>"
    "</Domain></CycloneDDS>";

inline void use_loopback_dds() { ::setenv("CYCLONEDDS_URI", kLoopbackCycloneConfig, 1); }

// From this process's id: two test processes at once do not share a domain.
inline std::uint32_t test_domain_id() { return 100U + static_cast<std::uint32_t>(::getpid()) % 100U; }
inline std::string test_partition() { return "teleopd-test-" + std::to_string(::getpid()); }

}  // namespace teleop::test
