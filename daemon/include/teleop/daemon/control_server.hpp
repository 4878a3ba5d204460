#pragma once
// teleopd's control socket: a Unix stream socket that teleopctl talks to.
//
// Protocol, one exchange per connection: the client sends one request line, the server answers
// one JSON line and closes.
//   status            {"ok":true,"state":"running","state_cause":"","rate_hz":1000,"cycles":...,
//                      "wakeup_latency":{"p50_us":..,"p99_us":..,"p999_us":..,"max_us":..,
//                      "samples":..},"compute_time":{...},"missed_feedback":..,"overruns":..,
//                      "telemetry_dropped":..,"tank":..,"reclaimed":..,"damper_extracted":..,
//                      "injected_master":..,"injected_slave":..}   (StatusSnapshot's field names)
//   stop | enable     {"ok":true,"message":"..."}
//   set KEY VALUE     VALUE is the rest of the line, trimmed
//   anything refused or malformed: {"ok":false,"error":"..."}
//
// Access: the socket is mode 0660, group "teleopd" when that group exists, and every peer's
// credentials (SO_PEERCRED) are checked: root, the daemon's own user, or a member of the group.
// The file mode already keeps others out; the check also holds if someone loosens the mode.
//
// NOT real-time: one thread accepts and serves connections one at a time. A client that sends
// nothing is dropped after client_timeout, so it delays others by at most that much.
// ControlApi calls are made from this thread.
#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "teleop/daemon/control_api.hpp"

namespace teleop::daemon {

inline constexpr const char* kDefaultControlSocket = "/run/teleopd/teleopd.sock";
inline constexpr const char* kControlGroup = "teleopd";
inline constexpr std::size_t kMaxRequestLine = 4096;

// --- protocol (pure functions; the server and the tests use them) ---

// The response line (without '\n') for one request line (without '\n'). Never throws: an
// exception from the ControlApi becomes {"ok":false,"error":"internal error: ..."}.
[[nodiscard]] std::string handle_request(ControlApi& api, std::string_view line) noexcept;
[[nodiscard]] std::string status_json(const StatusSnapshot& status);
[[nodiscard]] std::string result_json(const CommandResult& result);
[[nodiscard]] std::string error_json(std::string_view message);
// JSON string literal with quotes and escapes.
[[nodiscard]] std::string json_quote(std::string_view text);

// --- access control ---

struct PeerCredentials {
  pid_t pid = 0;
  uid_t uid = 0;
  gid_t gid = 0;
  std::vector<gid_t> groups;  // supplementary groups (SO_PEERGROUPS, else from the group database)
};

struct AccessPolicy {
  bool allow_root = true;
  std::optional<uid_t> allow_uid;  // typically the daemon's own user
  std::optional<gid_t> allow_gid;  // group teleopd, when it exists
};

// Empty when allowed, else why not (for the refusal message).
[[nodiscard]] std::string check_access(const PeerCredentials& peer, const AccessPolicy& policy);

// --- server ---

struct ControlServerOptions {
  std::string socket_path = kDefaultControlSocket;
  std::string group = kControlGroup;  // socket group and allowed group; empty = none
  std::chrono::milliseconds client_timeout{1000};
  bool allow_own_uid = true;  // the daemon's effective uid may connect
  bool allow_root = true;
};

class ControlServer {
 public:
  // Serving from construction on: creates the parent directory if missing (0750), refuses if
  // another server listens on the path, removes a stale socket, binds, sets mode and group, and
  // starts the thread. Throws std::system_error naming the path.
  ControlServer(ControlApi& api, ControlServerOptions options);
  ~ControlServer();  // stop()
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Wakes and joins the thread, closes and removes the socket. Idempotent.
  void stop();

  [[nodiscard]] const std::string& socket_path() const noexcept { return options_.socket_path; }
  [[nodiscard]] const AccessPolicy& policy() const noexcept { return policy_; }

 private:
  void start();
  void run();
  void serve(int client);

  ControlApi& api_;
  ControlServerOptions options_;
  AccessPolicy policy_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // eventfd: stop() makes it readable
  dev_t socket_dev_ = 0;
  ino_t socket_ino_ = 0;
  std::thread thread_;
};

}  // namespace teleop::daemon
