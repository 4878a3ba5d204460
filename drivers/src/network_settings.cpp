// Validation and names of the master–slave network settings (network_settings.hpp).
#include "teleop/drivers/network_settings.hpp"

#include <cctype>

#include "teleop/error.hpp"

namespace teleop::drivers {

const char* to_string(LinkRole role) noexcept { return role == LinkRole::master ? "master" : "slave"; }

const char* to_string(Reliability reliability) noexcept {
  return reliability == Reliability::reliable ? "reliable" : "best_effort";
}

std::string topic_prefix_problem(const std::string& prefix) {
  if (prefix.empty()) return "an empty prefix";
  if (prefix.front() == '/' || prefix.back() == '/') return "a '/' at the start or end";
  bool token_start = true;
  for (const char c : prefix) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '/') {
      if (token_start) return "an empty name between two '/'";
      token_start = true;
      continue;
    }
    if (!std::isalnum(u) && c != '_') return std::string("the character '") + c + "'";
    if (token_start && std::isdigit(u)) return "a name that starts with a digit";
    token_start = false;
  }
  return {};
}

std::string partition_problem(const std::string& partition) {
  for (const char c : partition) {
    if (c == '*' || c == '?' || c == '[' || c == ']' || c == '\\') {
      return std::string("the pattern character '") + c + "'";
    }
    if (static_cast<unsigned char>(c) < ' ' || c == 0x7F) return "a control character";
  }
  return {};
}

void validate(const NetworkSettings& s) {
  const auto fail = [](const std::string& what) { throw Error(ErrorKind::parameter, "network: " + what); };
  if (s.domain_id > kMaxDomainId) fail("domain_id " + std::to_string(s.domain_id) + ", expected [0, 232]");
  if (const auto p = topic_prefix_problem(s.topic_prefix); !p.empty()) fail("topic_prefix has " + p);
  if (const auto p = partition_problem(s.partition); !p.empty()) fail("partition has " + p);
  if (s.timeout_ms == 0) fail("timeout_ms 0, expected a timeout of at least 1 ms");
  for (const TopicQos* q : {&s.state, &s.energy}) {
    if (q->depth == 0 || q->depth > TopicQos::kMaxDepth) {
      fail(std::string(q == &s.state ? "state" : "energy") + ".depth " + std::to_string(q->depth) +
           ", expected [1, 1000]");
    }
  }
}

std::string state_topic(const NetworkSettings& s, LinkRole sender) {
  return "rt/" + s.topic_prefix + "/" + to_string(sender) + "/state";
}

std::string energy_topic(const NetworkSettings& s, LinkRole sender) {
  return "rt/" + s.topic_prefix + "/" + to_string(sender) + "/energy";
}

}  // namespace teleop::drivers
