#pragma once
// Strict reading of a YAML document into typed values. Every error names the file, line, column
// and key path, says what was found and what was expected; keys a section does not know are
// errors, so that a typo never silently becomes a default.
// Private to config/: the public headers are free of YAML.
#include <yaml-cpp/yaml.h>

#include <functional>
#include <initializer_list>
#include <string>
#include <vector>

#include "teleop/config/config_error.hpp"

namespace teleop::config {

// A node together with where it came from.
class Section {
 public:
  Section(std::string file, YAML::Node node, std::string path);

  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  [[nodiscard]] const YAML::Node& node() const noexcept { return node_; }
  [[nodiscard]] bool has(const std::string& key) const;

  // Refuses any key not in `known`, and a key given twice (yaml-cpp would keep one silently).
  void allow_only(std::initializer_list<const char*> known) const;

  [[nodiscard]] Section child(const std::string& key) const;  // must exist, must be a map
  [[nodiscard]] double number(const std::string& key) const;  // finite
  // Decimal, or hexadecimal with 0x (COB-IDs). Leading zeros are refused: YAML 1.1 reads 010 as
  // octal, 1.2 as decimal, and a config must not depend on which.
  [[nodiscard]] long integer(const std::string& key) const;
  [[nodiscard]] long integer_in(const std::string& key, long min, long max) const;
  [[nodiscard]] bool boolean(const std::string& key) const;
  [[nodiscard]] std::string text(const std::string& key) const;
  // A scalar applies to every joint; a list must have exactly `count` entries.
  [[nodiscard]] std::vector<double> numbers(const std::string& key, int count) const;

  // With a default when the key is absent.
  // A number under its rule (rules.hpp; the rule of this key path must exist): refused with
  // "found X, expected [a, b] UNIT". `off`, where the rule allows it, reads as 0 (unchecked).
  [[nodiscard]] double ruled(const std::string& key) const;
  [[nodiscard]] double ruled_or(const std::string& key, double fallback) const;
  // One number for all or a list of `count`, each under the key's rule; errors point at the entry.
  [[nodiscard]] std::vector<double> ruled_numbers(const std::string& key, int count) const;
  // A list (possibly empty) of integers, each in [min, max].
  [[nodiscard]] std::vector<long> integers_in(const std::string& key, long min, long max) const;
  [[nodiscard]] double number_or(const std::string& key, double fallback) const;
  [[nodiscard]] long integer_or(const std::string& key, long fallback) const;
  [[nodiscard]] long integer_in_or(const std::string& key, long min, long max, long fallback) const;
  [[nodiscard]] bool boolean_or(const std::string& key, bool fallback) const;
  [[nodiscard]] std::string text_or(const std::string& key, const std::string& fallback) const;

  // An error located at this section (or at one of its keys).
  [[noreturn]] void fail(const std::string& message) const;
  [[noreturn]] void fail_at(const std::string& key, const std::string& found, const std::string& expected) const;

  // fail_at(key, <the value as written>, expected) unless `ok`. For a key that is absent (a default
  // or derived value failed a cross-check) the found part says so.
  void require(const std::string& key, bool ok, const std::string& expected) const;
  // The value at `key` as an error message shows it: 'text', a list, a map, nothing.
  [[nodiscard]] std::string found(const std::string& key) const;
  // "FILE:LINE:COL: path" of this section, or of one of its keys.
  [[nodiscard]] std::string location(const std::string& key = "") const;
  [[nodiscard]] const std::string& file() const noexcept { return file_; }

  // Runs `check` (a validate() or constructor that throws a teleop::Error of kind parameter) and
  // relocates its error here; any other error passes through unchanged.
  void check(const std::string& key, const std::function<void()>& validate) const;

  // Elements of a sequence as sections (each must be a map).
  [[nodiscard]] std::vector<Section> sequence(const std::string& key) const;

 private:
  [[nodiscard]] YAML::Node value(const std::string& key) const;  // must exist and be a scalar
  [[nodiscard]] std::string where(const YAML::Node& n, const std::string& key_path) const;
  [[nodiscard]] std::string key_path(const std::string& key) const;

  std::string file_;
  YAML::Node node_;
  std::string path_;
};

// Parses the file; syntax errors become ConfigError with file:line:column.
[[nodiscard]] Section load_document(const std::string& file);
[[nodiscard]] Section parse_document(const std::string& text, const std::string& name);

}  // namespace teleop::config
