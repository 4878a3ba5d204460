#include "yaml_reader.hpp"

#include "teleop/config/rules.hpp"
#include "teleop/error.hpp"

#include <charconv>
#include <limits>
#include <cmath>
#include <stdexcept>
#include <fstream>
#include <set>
#include <string_view>
#include <sstream>

namespace teleop::config {
namespace {

std::string describe(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "nothing";
  if (n.IsMap()) return "a map";
  if (n.IsSequence()) return "a list";
  return "'" + n.Scalar() + "'";
}

// Decimal or 0x-hexadecimal, optional sign; no leading zeros, no fraction, no overflow.
bool parse_integer(const std::string& text, long& out) {
  std::string_view t = text;
  bool negative = false;
  if (!t.empty() && (t.front() == '-' || t.front() == '+')) {
    negative = t.front() == '-';
    t.remove_prefix(1);
  }
  int base = 10;
  if (t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X')) {
    base = 16;
    t.remove_prefix(2);
  } else if (t.size() > 1 && t[0] == '0') {
    return false;
  }
  if (t.empty() || t.front() == '-' || t.front() == '+') return false;
  unsigned long magnitude = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), magnitude, base);
  if (ec != std::errc() || end != t.data() + t.size()) return false;
  constexpr auto kMax = static_cast<unsigned long>(std::numeric_limits<long>::max());
  if (magnitude > kMax + (negative ? 1UL : 0UL)) return false;
  out = negative ? static_cast<long>(0UL - magnitude) : static_cast<long>(magnitude);
  return true;
}

}  // namespace

Section::Section(std::string file, YAML::Node node, std::string path)
    : file_(std::move(file)), node_(std::move(node)), path_(std::move(path)) {}

std::string Section::key_path(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

std::string Section::where(const YAML::Node& n, const std::string& kp) const {
  const YAML::Mark mark = n.Mark();
  std::ostringstream s;
  s << file_;
  if (mark.line >= 0) s << ':' << mark.line + 1 << ':' << mark.column + 1;
  s << ": " << (kp.empty() ? "(document)" : kp);
  return s.str();
}

void Section::fail(const std::string& message) const {
  throw ConfigError(where(node_, path_) + ": " + message);
}

void Section::fail_at(const std::string& key, const std::string& found, const std::string& expected) const {
  const YAML::Node n = node_[key];
  throw ConfigError(where(n.IsDefined() ? n : node_, key_path(key)) + ": found " + found + ", expected " +
                    expected);
}

bool Section::has(const std::string& key) const { return node_.IsMap() && node_[key].IsDefined(); }

void Section::allow_only(std::initializer_list<const char*> known) const {
  std::set<std::string> seen;
  for (const auto& item : node_) {
    if (!item.first.IsScalar()) {
      throw ConfigError(where(item.first, path_) + ": found " + describe(item.first) + " as a key, expected a name");
    }
    const std::string key = item.first.Scalar();
    if (!seen.insert(key).second) {
      throw ConfigError(where(item.first, key_path(key)) + ": found the key '" + key +
                        "' a second time, expected each key once");
    }
    bool ok = false;
    for (const char* k : known) ok = ok || key == k;
    if (!ok) {
      std::string list;
      for (const char* k : known) list += (list.empty() ? "" : ", ") + std::string(k);
      throw ConfigError(where(item.first, key_path(key)) + ": unknown key '" + key + "', expected one of: " + list);
    }
  }
}

Section Section::child(const std::string& key) const {
  const YAML::Node n = node_[key];
  if (!n.IsDefined()) fail("missing section '" + key + "'");
  if (!n.IsMap()) fail_at(key, describe(n), "a map");
  return Section(file_, n, key_path(key));
}

std::vector<Section> Section::sequence(const std::string& key) const {
  const YAML::Node n = node_[key];
  if (!n.IsSequence()) fail_at(key, describe(n), "a list");
  std::vector<Section> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string p = key_path(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) throw ConfigError(where(n[i], p) + ": found " + describe(n[i]) + ", expected a map");
    out.emplace_back(file_, n[i], p);
  }
  return out;
}

YAML::Node Section::value(const std::string& key) const {
  const YAML::Node n = node_[key];
  if (!n.IsDefined()) fail("missing key '" + key + "'");
  if (!n.IsScalar()) fail_at(key, describe(n), "a single value");
  return n;
}

double Section::number(const std::string& key) const {
  const YAML::Node n = value(key);
  double v;
  if (!YAML::convert<double>::decode(n, v) || !std::isfinite(v)) fail_at(key, describe(n), "a finite number");
  return v;
}

long Section::integer(const std::string& key) const {
  const YAML::Node n = value(key);
  long v = 0;
  if (!parse_integer(n.Scalar(), v)) fail_at(key, describe(n), "an integer (decimal, or hexadecimal 0x...)");
  return v;
}

long Section::integer_in(const std::string& key, long min, long max) const {
  const long v = integer(key);
  if (v < min || v > max) {
    fail_at(key, describe(node_[key]), "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
  }
  return v;
}

bool Section::boolean(const std::string& key) const {
  const YAML::Node n = value(key);
  bool v;
  if (!YAML::convert<bool>::decode(n, v)) fail_at(key, describe(n), "true or false");
  return v;
}

std::string Section::text(const std::string& key) const { return value(key).Scalar(); }

std::vector<double> Section::numbers(const std::string& key, int count) const {
  const YAML::Node n = node_[key];
  if (!n.IsDefined()) fail("missing key '" + key + "'");
  if (n.IsScalar()) return std::vector<double>(static_cast<std::size_t>(count), number(key));
  if (!n.IsSequence() || n.size() != static_cast<std::size_t>(count)) {
    fail_at(key, describe(n) + (n.IsSequence() ? " of " + std::to_string(n.size()) : ""),
            "a number or a list of " + std::to_string(count) + " numbers (one per joint)");
  }
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    double v;
    if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], v) || !std::isfinite(v)) {
      throw ConfigError(where(n[i], key_path(key) + "[" + std::to_string(i) + "]") + ": found " +
                        describe(n[i]) + ", expected a finite number");
    }
    out.push_back(v);
  }
  return out;
}

namespace {
const NumberRule& rule_of(const std::string& key_path) {
  const NumberRule* r = find_rule(key_path);
  if (r == nullptr) throw std::logic_error("no rule for configuration key " + key_path + " (rules.cpp)");
  return *r;
}
}  // namespace

double Section::ruled(const std::string& key) const {
  const NumberRule& r = rule_of(key_path(key));
  const YAML::Node n = value(key);
  if (r.may_be_off && n.Scalar() == "off") return 0.0;
  double v = 0.0;
  if (!YAML::convert<double>::decode(n, v) || !r.admits(v)) fail_at(key, describe(n), r.expected());
  return v;
}

double Section::ruled_or(const std::string& key, double fallback) const { return has(key) ? ruled(key) : fallback; }

std::vector<double> Section::ruled_numbers(const std::string& key, int count) const {
  const NumberRule& r = rule_of(key_path(key));
  const YAML::Node n = node_[key];
  if (!n.IsDefined()) fail("missing key '" + key + "'");
  if (n.IsScalar()) return std::vector<double>(static_cast<std::size_t>(count), ruled(key));
  if (!n.IsSequence() || n.size() != static_cast<std::size_t>(count)) {
    fail_at(key, describe(n) + (n.IsSequence() ? " of " + std::to_string(n.size()) : ""),
            "a number or a list of " + std::to_string(count) + " numbers (one per joint), each " + r.expected());
  }
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    double v = 0.0;
    if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], v) || !r.admits(v)) {
      throw ConfigError(where(n[i], key_path(key) + "[" + std::to_string(i) + "]") + ": found " + describe(n[i]) +
                        ", expected " + r.expected());
    }
    out.push_back(v);
  }
  return out;
}

std::vector<long> Section::integers_in(const std::string& key, long min, long max) const {
  const YAML::Node n = node_[key];
  if (!n.IsDefined()) fail("missing key '" + key + "'");
  if (!n.IsSequence()) fail_at(key, describe(n), "a list of integers in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
  std::vector<long> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    long v = 0;
    if (!n[i].IsScalar() || !parse_integer(n[i].Scalar(), v) || v < min || v > max) {
      throw ConfigError(where(n[i], key_path(key) + "[" + std::to_string(i) + "]") + ": found " + describe(n[i]) +
                        ", expected an integer in [" + std::to_string(min) + ", " + std::to_string(max) +
                        "] (decimal, or hexadecimal 0x...)");
    }
    out.push_back(v);
  }
  return out;
}

double Section::number_or(const std::string& key, double fallback) const {
  return has(key) ? number(key) : fallback;
}
long Section::integer_or(const std::string& key, long fallback) const {
  return has(key) ? integer(key) : fallback;
}
long Section::integer_in_or(const std::string& key, long min, long max, long fallback) const {
  return has(key) ? integer_in(key, min, max) : fallback;
}
bool Section::boolean_or(const std::string& key, bool fallback) const {
  return has(key) ? boolean(key) : fallback;
}
std::string Section::text_or(const std::string& key, const std::string& fallback) const {
  return has(key) ? text(key) : fallback;
}

std::string Section::found(const std::string& key) const {
  if (!has(key)) return "no value (the default applies)";
  return describe(node_[key]);
}

std::string Section::location(const std::string& key) const {
  if (key.empty()) return where(node_, path_);
  return where(has(key) ? node_[key] : node_, key_path(key));
}

void Section::require(const std::string& key, bool ok, const std::string& expected) const {
  if (!ok) throw ConfigError(location(key) + ": found " + found(key) + ", expected " + expected);
}

void Section::check(const std::string& key, const std::function<void()>& validate) const {
  try {
    validate();
  } catch (const teleop::Error& e) {  // a parameter refused by control/, drivers/ or the emulator
    if (e.kind() != ErrorKind::parameter) throw;
    const YAML::Node n = has(key) ? node_[key] : node_;
    throw ConfigError(where(n, key.empty() ? path_ : key_path(key)) + ": " + e.what());
  }
}

Section parse_document(const std::string& text, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    std::ostringstream s;
    s << name << ':' << e.mark.line + 1 << ':' << e.mark.column + 1 << ": YAML syntax error: " << e.msg;
    throw ConfigError(s.str());
  }
  if (!root.IsMap()) {
    const YAML::Mark mark = root.Mark();
    std::ostringstream s;
    s << name;
    if (mark.line >= 0) s << ':' << mark.line + 1 << ':' << mark.column + 1;
    s << ": (document): found " << describe(root) << " at the top, expected a map of sections";
    throw ConfigError(s.str());
  }
  return Section(name, root, "");
}

Section load_document(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw ConfigError(file + ": cannot open the configuration file");
  std::stringstream buf;
  buf << in.rdbuf();
  return parse_document(buf.str(), file);
}

}  // namespace teleop::config
