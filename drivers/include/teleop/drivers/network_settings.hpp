#pragma once
// What a master or slave teleopd needs to know of the network between them (issue 14): the DDS
// domain, partition and topic names, the QoS of its two topics, and how long the peer may stay
// silent. Plain data without Cyclone DDS, so that config/ can fill it; the link itself is
// teleop::dds_link (drivers/network/, dds_link.hpp).
#include <cstdint>
#include <string>

namespace teleop::drivers {

// The network protocol's version: what the two topics carry and mean. A peer with another one is
// refused. Raise it whenever the IDL or the meaning of a field changes.
inline constexpr std::uint32_t kNetworkProtocolVersion = 1;
// Joints one state record carries (control::kMaxJoints; the drivers do not depend on control/).
inline constexpr int kMaxLinkJoints = 8;
// The highest DDS domain id (ROS 2's limit: the RTPS port mapping leaves room for no more).
inline constexpr std::uint32_t kMaxDomainId = 232;

// Which device this teleopd drives; its peer is the other one.
enum class LinkRole : std::uint8_t { master, slave };
[[nodiscard]] const char* to_string(LinkRole role) noexcept;
[[nodiscard]] constexpr LinkRole peer_of(LinkRole role) noexcept {
  return role == LinkRole::master ? LinkRole::slave : LinkRole::master;
}

enum class Reliability : std::uint8_t { best_effort, reliable };
[[nodiscard]] const char* to_string(Reliability reliability) noexcept;

// A topic's QoS. History is always keep-last: keep-all would let a slow reader block the writer.
struct TopicQos {
  Reliability reliability = Reliability::best_effort;
  std::uint32_t depth = 1;  // keep-last depth, writer and reader, [1, kMaxDepth]
  static constexpr std::uint32_t kMaxDepth = 1000;
  bool operator==(const TopicQos&) const = default;
};

struct NetworkSettings {
  std::uint32_t domain_id = 0;      // [0, kMaxDomainId]; 0 is ROS 2's default
  std::string partition;            // empty: the default partition (the only one ROS 2 sees)
  std::string topic_prefix = "teleopd";  // topics rt/<prefix>/<role>/state and .../energy
  std::uint32_t timeout_ms = 0;     // the peer silent this long: safe stop (the cycle's check)
  // State: at the cycle rate, only the newest matters (a late one is worse than none).
  TopicQos state{Reliability::best_effort, 1};
  // Energy: reliable with a keep-last history of 64 periods: a lost record is retransmitted while
  // the writer still holds it (energy lost for good is safe but costs the receiver's tank), and
  // keep-last never blocks the writer. Duplicates are the receiver's to drop, by sequence number.
  TopicQos energy{Reliability::reliable, 64};
  bool operator==(const NetworkSettings&) const = default;
};

// Why a topic prefix is not a valid ROS 2 name (tokens of [A-Za-z0-9_] separated by '/', none
// empty or starting with a digit, no leading or trailing '/'); empty when it is.
[[nodiscard]] std::string topic_prefix_problem(const std::string& prefix);
// Why a partition name is not usable (DDS treats '*', '?', '[', ']' and '\' as patterns; control
// characters); empty when it is.
[[nodiscard]] std::string partition_problem(const std::string& partition);
// Throws teleop::Error (parameter) naming the field and what it expects.
void validate(const NetworkSettings& settings);

// The DDS topic names: ROS 2's "rt/" prefix for topics, then the prefix and the sending role.
[[nodiscard]] std::string state_topic(const NetworkSettings& settings, LinkRole sender);
[[nodiscard]] std::string energy_topic(const NetworkSettings& settings, LinkRole sender);

}  // namespace teleop::drivers
