#pragma once
// The error of every configuration check: its message names the file, line, column and key path,
// what was found and what was expected. A teleop::Error of kind configuration.
#include <string>

#include "teleop/error.hpp"

namespace teleop::config {

class ConfigError : public Error {
 public:
  explicit ConfigError(const std::string& what) : Error(ErrorKind::configuration, what) {}
  explicit ConfigError(const char* what) : Error(ErrorKind::configuration, what) {}
};

}  // namespace teleop::config
