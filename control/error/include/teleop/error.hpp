#pragma once
// The one root of teleopd's exceptions: every error the project throws is a teleop::Error, and
// kind() says what failed. The layers keep their own types (control::ParameterError,
// config::ConfigError, drivers::CanError, daemon::ControlClientError), all derived from this one.
//
// Why it lives here: control/ and drivers/ both throw it, and neither may depend on the other
// (docs/design.md, "Architecture"). The header needs the standard library only, so it sits in its
// own include root under control/ (the bottom layer) and is its own INTERFACE target,
// teleop::error, which control and drivers link PUBLIC: linking it exposes no other header.
//
// Derived from std::runtime_error, so `catch (const std::exception&)` still catches everything.
// Thrown only at the start-up boundary (constructors, validate(), opening and parsing); nothing
// that runs in the cycle throws.
#include <stdexcept>
#include <string>

namespace teleop {

enum class ErrorKind {
  parameter,      // a value given to a constructor or validate() is outside what it accepts
  configuration,  // a configuration document is wrong (file:line:column, key path, found, expected)
  can,            // the CAN transport: opening a socket, configuring a link, a CAN interface
  protocol,       // a peer's message cannot be understood (e.g. a malformed control-socket reply)
  usage,          // the caller broke a precondition: parts wired wrongly, a bad command line
  system,         // an operating-system call failed outside CAN (sockets, files, scheduling)
};

[[nodiscard]] constexpr const char* error_kind_name(ErrorKind kind) noexcept {
  switch (kind) {
    case ErrorKind::parameter: return "parameter";
    case ErrorKind::configuration: return "configuration";
    case ErrorKind::can: return "can";
    case ErrorKind::protocol: return "protocol";
    case ErrorKind::usage: return "usage";
    case ErrorKind::system: return "system";
  }
  return "unknown";
}

class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Error(ErrorKind kind, const char* what) : std::runtime_error(what), kind_(kind) {}

  [[nodiscard]] ErrorKind kind() const noexcept { return kind_; }

 private:
  ErrorKind kind_;
};

}  // namespace teleop
