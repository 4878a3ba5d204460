#pragma once
// teleopctl view: a live view of a running teleopd in the browser (teleopctl(1), "VIEW").
//
// One thread, one poll(2) loop over the listening socket, the browsers' connections and one
// subscription to the daemon's control socket (the subscribe stream, control_server.hpp), which
// is relayed to every browser as Server-Sent Events. Not part of teleopd: it runs as the user who
// starts it, so the control socket's group rule decides whether it may connect at all. It never
// holds up the daemon: the daemon writes to it without blocking, and when the view is slow it is
// the view's lines that are skipped (and counted).
#include <netinet/in.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

namespace teleop::view {

struct ListenAddress {
  in_addr address{};
  std::uint16_t port = 0;  // 0: any free port (the one taken is printed)
  bool loopback = true;    // 127.0.0.0/8
};
// "HOST:PORT" with an IPv4 HOST (or "localhost"). Throws teleop::Error (usage) saying what is
// expected.
[[nodiscard]] ListenAddress parse_listen(std::string_view text);

struct ViewOptions {
  std::string socket;  // the daemon's control socket
  ListenAddress listen;
  bool allow_set = false;     // POST /api/set passes `set KEY VALUE` on; else 403
  bool allow_remote = false;  // any Host header (a non-loopback address needs it)
  std::string assets_dir;     // index.html, view.js, view.css
  std::string dygraphs_dir;   // Debian's libjs-dygraphs
  std::chrono::milliseconds daemon_timeout{2000};  // one status, tunables or set exchange
};

// Where the page's files are: installed beside bin/ (share/teleopd/view), else this source
// tree's (a build directory's teleopctl). Throws teleop::Error (system) naming where it looked.
[[nodiscard]] std::string find_assets();
inline constexpr const char* kDygraphsDir = "/usr/share/javascript/dygraphs";

// Serves until SIGINT or SIGTERM; returns the exit status (0, or 1 when the socket could not be
// bound). Prints the URL on stdout once listening.
int run_view(const ViewOptions& options);

}  // namespace teleop::view
