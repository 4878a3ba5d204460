// The keys a config on real buses must give (rules.hpp): walks each key's path through the
// document, into every entry of a list on the way (axes, a friction list), and refuses the first
// one absent with what to measure or where to find it.
#include "required_keys.hpp"

#include <string>
#include <string_view>

#include "config_text.hpp"
#include "teleop/config/rules.hpp"

namespace teleop::config {
namespace {

std::vector<std::string> parts_of(std::string_view key) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (start <= key.size()) {
    const std::size_t dot = key.find('.', start);
    const std::size_t end = dot == std::string_view::npos ? key.size() : dot;
    parts.emplace_back(key.substr(start, end - start));
    start = end + 1;
  }
  return parts;
}

struct Walk {
  const RequiredKey& required;
  std::vector<std::string> parts;
  std::size_t within_depth;  // parts of `within`: an absent section there waives the key
  Role role;

  void at(const Section& s, std::size_t i) const {
    if (parts[i] == "<side>") {
      for (const bool master : {true, false}) {
        if (drives_side(role, master)) at_part(s, i, side_name(master));
      }
      return;
    }
    // The force sensor is the slave's: with role master the reader refuses it.
    if (parts[i] == "force_sensor" && !drives_side(role, /*master=*/false)) return;
    at_part(s, i, parts[i]);
  }

  void at_part(const Section& s, std::size_t i, const std::string& name) const {
    if (!s.has(name)) {
      if (i < within_depth) return;
      refuse(s, i, name);
    }
    if (i + 1 == parts.size()) return;
    const YAML::Node n = s.node()[name];
    const std::string path = s.path().empty() ? name : s.path() + "." + name;
    if (n.IsMap()) {
      at(Section(s.file(), n, path), i + 1);
    } else if (n.IsSequence()) {
      for (std::size_t e = 0; e < n.size(); ++e) {
        if (n[e].IsMap()) at(Section(s.file(), n[e], path + "[" + std::to_string(e) + "]"), i + 1);
      }
    }
    // Anything else: that section's reader says what it expected.
  }

  // The key, or the section on its path that is missing, located at the section that lacks it.
  [[noreturn]] void refuse(const Section& s, std::size_t i, const std::string& name) const {
    std::string rest = name;
    for (std::size_t k = i + 1; k < parts.size(); ++k) rest += "." + parts[k];
    const NumberRule* rule = find_rule(s.path().empty() ? rest : s.path() + "." + rest);
    throw ConfigError(s.location(rest) + ": found nothing, required with real buses (not sim): " +
                      std::string(required.how) + (rule ? "; expected " + rule->expected() : ""));
  }
};

}  // namespace

void require_real_bus_keys(const Section& root, const std::vector<BusConfig>& buses, Role role) {
  if (buses.empty() || buses.front().is_sim()) return;  // sim and real buses are never mixed
  for (const RequiredKey& r : required_with_real_buses()) {
    const Walk walk{r, parts_of(r.key), r.within.empty() ? 0 : parts_of(r.within).size(), role};
    walk.at(root, 0);
  }
}

}  // namespace teleop::config
