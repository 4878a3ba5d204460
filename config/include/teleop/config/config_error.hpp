#pragma once
// The error of every configuration check: its message names the file, line, column and key path,
// what was found and what was expected.
#include <stdexcept>

namespace teleop::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace teleop::config
