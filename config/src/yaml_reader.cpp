#include "teleop/config/yaml_reader.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

namespace teleop::config {
namespace {

std::string describe(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "nothing";
  if (n.IsMap()) return "a map";
  if (n.IsSequence()) return "a list";
  return "'" + n.Scalar() + "'";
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
  for (const auto& item : node_) {
    const std::string key = item.first.as<std::string>();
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
  long v;
  if (!YAML::convert<long>::decode(n, v)) fail_at(key, describe(n), "an integer");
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

double Section::number_or(const std::string& key, double fallback) const {
  return has(key) ? number(key) : fallback;
}
long Section::integer_or(const std::string& key, long fallback) const {
  return has(key) ? integer(key) : fallback;
}
bool Section::boolean_or(const std::string& key, bool fallback) const {
  return has(key) ? boolean(key) : fallback;
}
std::string Section::text_or(const std::string& key, const std::string& fallback) const {
  return has(key) ? text(key) : fallback;
}

void Section::check(const std::string& key, const std::function<void()>& validate) const {
  try {
    validate();
  } catch (const std::invalid_argument& e) {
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
  if (!root.IsMap()) throw ConfigError(name + ": found " + describe(root) + " at the top, expected a map of sections");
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
