#pragma once
// Client side of the control socket protocol (see control_server.hpp): what teleopctl uses.
#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "teleop/daemon/control_api.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {

// Connecting, sending or receiving failed. `stage` says which; `error` is the errno; what() is
// the reason without the socket path (the caller knows it). A teleop::Error of kind system.
class ControlClientError : public Error {
 public:
  enum class Stage { connect, send, receive };
  ControlClientError(Stage stage, int error, const std::string& what)
      : Error(ErrorKind::system, what), stage_(stage), error_(error) {}
  [[nodiscard]] Stage stage() const noexcept { return stage_; }
  [[nodiscard]] int error() const noexcept { return error_; }

 private:
  Stage stage_;
  int error_;
};

// Sends one request line and returns the response line (without '\n'). `timeout` bounds the
// whole exchange. Throws ControlClientError.
[[nodiscard]] std::string send_request(const std::string& socket_path, std::string_view request,
                                       std::chrono::milliseconds timeout = std::chrono::seconds{5});

struct ControlResponse {
  bool ok = false;
  std::string error;                     // when !ok
  std::string message;                   // stop/enable/set
  std::optional<StatusSnapshot> status;  // when the reply carries a state (status)
};

// Parses a response line. Throws teleop::Error (kind protocol) on malformed JSON or a missing "ok".
[[nodiscard]] ControlResponse parse_response(std::string_view json);

// The reply to `tunables`. Throws teleop::Error (kind protocol) when malformed.
[[nodiscard]] std::vector<TunableInfo> parse_tunables(std::string_view json);

// A top-level string field of a reply ("last_stop_file" of status); nullopt when absent, not a
// string, or the reply is no JSON object.
[[nodiscard]] std::optional<std::string> response_string(std::string_view json, std::string_view key);

// The subscribe stream (control_server.hpp): the daemon's header line and a connected socket
// that then carries one JSON line per telemetry window. The caller owns fd (close it).
struct Subscription {
  int fd = -1;
  std::string header;   // {"ok":true,"stream":"telemetry",...}
  std::string pending;  // bytes that came with the header: the start of the first lines
};
// Throws ControlClientError (connect, send, receive) or teleop::Error (kind protocol) with the
// daemon's refusal (busy, no stream).
[[nodiscard]] Subscription subscribe(const std::string& socket_path,
                                     std::chrono::milliseconds timeout = std::chrono::seconds{5});

[[nodiscard]] std::optional<RunState> parse_run_state(std::string_view name) noexcept;

// The human-readable status that teleopctl prints (several lines, ends with '\n').
[[nodiscard]] std::string render_status(const StatusSnapshot& status);

}  // namespace teleop::daemon
