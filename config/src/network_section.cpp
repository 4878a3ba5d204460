// `role:` and the `network:` section (network_config.hpp), read by parse_teleopd_config.
#include <cstdio>
#include <string>

#include "config_text.hpp"
#include "network_section.hpp"
#include "teleop/config/teleopd_config.hpp"

namespace teleop::config {

const char* to_string(Role role) noexcept {
  switch (role) {
    case Role::local: return "local";
    case Role::master: return "master";
    case Role::slave: return "slave";
  }
  return "local";
}

std::optional<drivers::LinkRole> link_role(Role role) noexcept {
  if (role == Role::master) return drivers::LinkRole::master;
  if (role == Role::slave) return drivers::LinkRole::slave;
  return std::nullopt;
}

Role read_role(const Section& root) {
  const std::string role = root.text_or("role", "local");
  if (role == "master") return Role::master;
  if (role == "slave") return Role::slave;
  root.require("role", role == "local", "local, master or slave");
  return Role::local;
}

namespace {

drivers::TopicQos read_qos(const Section& network, const char* key, drivers::TopicQos q) {
  if (!network.has(key)) return q;
  const Section s = network.child(key);
  s.allow_only({"reliability", "depth"});
  const std::string reliability = s.text_or("reliability", drivers::to_string(q.reliability));
  s.require("reliability", reliability == "best_effort" || reliability == "reliable", "best_effort or reliable");
  q.reliability = reliability == "reliable" ? drivers::Reliability::reliable : drivers::Reliability::best_effort;
  q.depth = static_cast<std::uint32_t>(s.integer_in_or("depth", 1, drivers::TopicQos::kMaxDepth, q.depth));
  return q;
}

}  // namespace

drivers::NetworkSettings read_network(const Section& root, Role role, double period_s) {
  drivers::NetworkSettings n;
  if (!root.has("network")) {
    if (role != Role::local) {
      root.fail_at("network", "nothing",
                   std::string("a map {timeout_ms, domain_id, partition, topic_prefix, state, energy} (required with "
                               "role ") + to_string(role) + ")");
    }
    return n;
  }
  const Section s = root.child("network");
  s.allow_only({"domain_id", "partition", "topic_prefix", "timeout_ms", "state", "energy"});
  n.domain_id = static_cast<std::uint32_t>(s.integer_in_or("domain_id", 0, drivers::kMaxDomainId, n.domain_id));
  n.partition = s.text_or("partition", n.partition);
  s.require("partition", drivers::partition_problem(n.partition).empty(),
            "a partition name without '*', '?', '[', ']', '\\' or control characters (DDS reads those as a pattern)");
  n.topic_prefix = s.text_or("topic_prefix", n.topic_prefix);
  s.require("topic_prefix", drivers::topic_prefix_problem(n.topic_prefix).empty(),
            "a ROS 2 name: words of letters, digits and '_' separated by '/', none starting with a digit, no "
            "'/' at either end");
  // A safety limit: no silent default.
  if (!s.has("timeout_ms")) {
    s.fail_at("timeout_ms", "nothing", "a timeout in ms (required: the peer silent this long is a safe stop)");
  }
  n.timeout_ms = static_cast<std::uint32_t>(s.integer_in("timeout_ms", 1, 60'000));
  // The peer sends a state every period: a timeout of under 2 periods trips on one lost record.
  s.require("timeout_ms", n.timeout_ms * 1e-3 + 1e-9 >= 2.0 * period_s,
            "at least 2 control periods (" + num(2.0 * period_s * 1e3) + " ms at rate_hz " + num(1.0 / period_s) +
                "): one lost state must not stop the pair");
  n.state = read_qos(s, "state", n.state);
  n.energy = read_qos(s, "energy", n.energy);
  // The drivers' own check of the same settings; everything it refuses was refused above.
  s.check("", [&] { drivers::validate(n); });
  return n;
}

std::uint64_t network_config_hash(const TeleopdConfig& config) {
  const drivers::NetworkSettings& n = config.network;
  char period[32];
  std::snprintf(period, sizeof period, "%.17g", config.controller.period_s);
  const auto qos = [](const drivers::TopicQos& q) { return std::string(drivers::to_string(q.reliability)) + "/" + std::to_string(q.depth); };
  const std::string text = "protocol=" + std::to_string(drivers::kNetworkProtocolVersion) + ";period_s=" + period +
                           ";joints=" + std::to_string(config.controller.joints) +
                           ";domain_id=" + std::to_string(n.domain_id) + ";partition=" + n.partition +
                           ";topic_prefix=" + n.topic_prefix + ";timeout_ms=" + std::to_string(n.timeout_ms) +
                           ";state=" + qos(n.state) + ";energy=" + qos(n.energy);
  std::uint64_t hash = 0xcbf29ce484222325ULL;  // FNV-1a, 64 bits
  for (const char c : text) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 0x100000001b3ULL;
  }
  return hash;
}

}  // namespace teleop::config
