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
//   tunables          {"ok":true,"tunables":[...]}: the keys set takes, unit, range, values now
//   subscribe         the one request that keeps its connection: a header line
//                     {"ok":true,"stream":"telemetry","window_cycles":N,"capacity":C}, then a line
//                     per telemetry window for as long as the client stays (telemetry_stream.hpp
//                     and teleopctl(1) for the fields). At most max_subscribers at once. Writes
//                     are non-blocking from a bounded buffer per subscriber: one that does not
//                     read skips lines (counted in each line's "skipped"), and one that took no
//                     byte for subscriber_stall is dropped. The telemetry thread never waits.
//   anything refused or malformed: {"ok":false,"error":"..."}
//
// Access: the socket is mode 0660, group "teleopd" when that group exists, and every peer's
// credentials (SO_PEERCRED) are checked at accept, before anything is read: root, the daemon's
// own user, or a member of the group. A refused peer gets {"ok":false,"error":"permission
// denied: ..."} and the connection is closed; its request is never parsed. The file mode already
// keeps others out; the check also holds if someone loosens the mode.
//
// NOT real-time: one thread serves up to max_clients connections at once (poll(2) over the
// listening socket and every client). Each client has client_timeout from its accept to send its
// line and take its reply, then it is dropped: a client that sends nothing holds a slot, never
// the others' turn. With every slot taken, a new connection evicts the oldest silent one. Out of
// file descriptors (EMFILE/ENFILE), a reserve descriptor is given up to accept one more client,
// and accepting pauses 100 ms at a time until descriptors are back: never a busy loop.
// ControlApi calls are made from this thread.
#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "teleop/daemon/control_api.hpp"
#include "teleop/daemon/control_protocol.hpp"
#include "teleop/daemon/telemetry_stream.hpp"

namespace teleop::daemon {

// The response line (without '\n') for one request line (without '\n'). Never throws: an
// exception from the ControlApi becomes {"ok":false,"error":"internal error: ..."}.
[[nodiscard]] std::string handle_request(ControlApi& api, std::string_view line) noexcept;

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

// Creates the missing directories of `dir` with mode 0750 and gives each one it created group
// `group` (when that group exists; a warning if it cannot). Returns the directories created.
// Throws std::system_error naming the directory. The control socket's directory and the
// instance locks' (/run/teleopd, as the unit's RuntimeDirectory= makes it).
std::vector<std::string> make_runtime_directory(const std::string& dir, const std::string& group);

// --- server ---

struct ControlServerOptions {
  std::string socket_path = kDefaultControlSocket;
  std::string group = kControlGroup;  // socket group and allowed group; empty = none
  std::chrono::milliseconds client_timeout{1000};  // from accept to the reply's last byte
  std::size_t max_clients = 32;                     // connections served at once
  bool allow_own_uid = true;  // the daemon's effective uid may connect
  bool allow_root = true;
  TelemetryStream* stream = nullptr;  // what subscribe serves (not owned); null: subscribe refused
  std::size_t max_subscribers = 4;    // counted among max_clients
  std::size_t subscriber_buffer = 64 * 1024;  // bytes queued per subscriber beyond the socket's
  std::chrono::milliseconds subscriber_stall{10'000};  // no byte taken for this long: dropped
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
  struct Client {
    int fd = -1;
    std::chrono::steady_clock::time_point deadline;  // accept + client_timeout
    std::string line;                                // the request so far
    std::string reply;                               // queued: written, then the connection closes
    std::size_t sent = 0;
    bool replying = false;
    bool subscriber = false;  // reply holds stream lines still to send; the connection stays
    StreamCursor cursor;
  };
  void start();
  void run();
  void accept_clients(std::chrono::steady_clock::time_point now);
  void admit(int fd, std::chrono::steady_clock::time_point now);
  void on_readable(Client& client);
  void flush(Client& client);
  void close_client(Client& client);
  void start_subscription(Client& client, std::chrono::steady_clock::time_point now);
  void feed(Client& client, std::chrono::steady_clock::time_point now);
  void on_subscriber_readable(Client& client);

  ControlApi& api_;
  ControlServerOptions options_;
  AccessPolicy policy_;
  int listen_fd_ = -1;
  int wake_fd_ = -1;  // eventfd: stop() makes it readable
  int reserve_fd_ = -1;  // a spare descriptor, given up to accept a client when out of them
  bool out_of_fds_ = false;
  std::chrono::steady_clock::time_point accept_paused_until_{};
  std::vector<Client> clients_;  // the server thread's only
  std::size_t subscribers_ = 0;
  dev_t socket_dev_ = 0;
  ino_t socket_ino_ = 0;
  std::thread thread_;
};

}  // namespace teleop::daemon
