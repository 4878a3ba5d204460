#include "view/view_server.hpp"

#include <arpa/inet.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include "teleop/daemon/control_client.hpp"
#include "teleop/error.hpp"
#include "teleop/json.hpp"
#include "view/http.hpp"

namespace teleop::view {
namespace {

using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

// Lines kept for a browser that connects: ~15 s of windows at 100 a second, and their histograms.
constexpr std::size_t kBacklogLines = 1600;
// What one browser may have queued; beyond it its lines are dropped (and it is told how many).
constexpr std::size_t kBrowserBuffer = 4u << 20;
constexpr std::size_t kMaxConnections = 64;
constexpr auto kRequestTimeout = std::chrono::seconds(5);
constexpr auto kReconnectPeriod = std::chrono::seconds(1);

// The page's own files and the plotting library's, by URL: nothing else is served from disk.
struct StaticFile {
  const char* url;
  bool dygraphs;  // from dygraphs_dir, else from assets_dir
  const char* name;
};
constexpr StaticFile kStatic[] = {
    {"/", false, "index.html"},          {"/index.html", false, "index.html"},
    {"/view.js", false, "view.js"},      {"/view.css", false, "view.css"},
    {"/dygraphs/dygraph.min.js", true, "dygraph.min.js"},
    {"/dygraphs/dygraph.min.css", true, "dygraph.min.css"},
};

struct Connection {
  int fd = -1;
  std::string in;
  std::string out;
  std::size_t sent = 0;
  bool streaming = false;  // an event stream: stays open, gets every line
  bool replied = false;    // closes once out is sent
  Clock::time_point deadline;
  std::uint64_t dropped = 0, dropped_told = 0;  // lines this browser lost by not reading
};

bool read_file(const std::string& path, std::string& out, std::string& why) {
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    why = path + ": " + std::strerror(errno);
    return false;
  }
  std::ostringstream s;
  s << f.rdbuf();
  out = std::move(s).str();
  return true;
}

class ViewServer {
 public:
  explicit ViewServer(ViewOptions o) : o_(std::move(o)) {}
  int run();

 private:
  void accept_all(Clock::time_point now);
  void on_readable(Connection& c);
  void handle(Connection& c, const Request& r);
  void reply(Connection& c, std::string response) {
    c.out = std::move(response);
    c.sent = 0;
    c.replied = true;
  }
  void flush(Connection& c);
  void close(Connection& c) {
    if (c.fd >= 0) ::close(c.fd);
    c.fd = -1;
  }
  void connect_daemon(Clock::time_point now);
  void read_daemon();
  void relay(const std::string& line);
  void daemon_lost(const std::string& why);
  std::string ask(const std::string& request, int& status);  // a daemon reply, or an error body
  std::string view_json() const;

  ViewOptions o_;
  int listen_fd_ = -1;
  std::vector<Connection> conns_;
  // The daemon's stream.
  int daemon_fd_ = -1;
  std::string daemon_in_;
  std::string daemon_error_ = "not connected yet";
  Clock::time_point next_connect_{};
  std::deque<std::string> backlog_;
  std::uint64_t lines_ = 0, dropped_total_ = 0;
};

std::string ViewServer::view_json() const {
  std::string out = "{\"ok\":true,\"allow_set\":";
  out += o_.allow_set ? "true" : "false";
  out += ",\"socket\":" + json::quote(o_.socket);
  out += ",\"daemon_connected\":";
  out += daemon_fd_ >= 0 ? "true" : "false";
  out += ",\"daemon_error\":" + json::quote(daemon_fd_ >= 0 ? "" : daemon_error_);
  out += ",\"lines\":" + json::number(lines_);
  out += ",\"view_dropped\":" + json::number(dropped_total_);
  out += "}";
  return out;
}

std::string ViewServer::ask(const std::string& request, int& status) {
  try {
    std::string reply = daemon::send_request(o_.socket, request, o_.daemon_timeout);
    status = 200;
    return reply + "\n";
  } catch (const std::exception& e) {
    status = 502;
    return "{\"ok\":false,\"error\":" + json::quote("teleopd at " + o_.socket + ": " + e.what()) + "}\n";
  }
}

void ViewServer::connect_daemon(Clock::time_point now) {
  if (daemon_fd_ >= 0 || now < next_connect_) return;
  next_connect_ = now + kReconnectPeriod;
  try {
    daemon::Subscription s = daemon::subscribe(o_.socket, o_.daemon_timeout);
    daemon_fd_ = s.fd;
    daemon_in_ = std::move(s.pending);
    std::fprintf(stderr, "teleopctl view: subscribed to teleopd at %s\n", o_.socket.c_str());
    relay("{\"type\":\"daemon\",\"connected\":true}");
    read_daemon();
  } catch (const std::exception& e) {
    if (daemon_error_ != e.what()) {
      std::fprintf(stderr, "teleopctl view: teleopd at %s: %s (retrying every second)\n", o_.socket.c_str(), e.what());
    }
    daemon_error_ = e.what();
  }
}

void ViewServer::daemon_lost(const std::string& why) {
  if (daemon_fd_ >= 0) ::close(daemon_fd_);
  daemon_fd_ = -1;
  daemon_in_.clear();
  daemon_error_ = why;
  std::fprintf(stderr, "teleopctl view: stream from teleopd ended: %s\n", why.c_str());
  relay("{\"type\":\"daemon\",\"connected\":false,\"error\":" + json::quote(why) + "}");
}

void ViewServer::read_daemon() {
  // Whole lines in order; the stream's own bytes only (it is JSON, one object a line).
  for (;;) {
    std::size_t nl;
    while ((nl = daemon_in_.find('\n')) != std::string::npos) {
      relay(daemon_in_.substr(0, nl));
      daemon_in_.erase(0, nl + 1);
    }
    if (daemon_fd_ < 0) return;
    char buf[16384];
    const ssize_t n = ::recv(daemon_fd_, buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) {
      daemon_in_.append(buf, static_cast<std::size_t>(n));
      if (daemon_in_.size() > (1u << 20)) return daemon_lost("a line longer than 1 MiB");
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) return;
    return daemon_lost(n == 0 ? "teleopd closed the connection" : std::strerror(errno));
  }
}

void ViewServer::relay(const std::string& line) {
  ++lines_;
  std::string event = "data: " + line + "\n\n";
  backlog_.push_back(event);
  if (backlog_.size() > kBacklogLines) backlog_.pop_front();
  for (Connection& c : conns_) {
    if (!c.streaming || c.fd < 0) continue;
    if (c.out.size() - c.sent + event.size() > kBrowserBuffer) {
      ++c.dropped;
      ++dropped_total_;
      continue;
    }
    if (c.dropped != c.dropped_told) {
      c.out += "event: view_dropped\ndata: " + std::to_string(c.dropped) + "\n\n";
      c.dropped_told = c.dropped;
    }
    c.out += event;
  }
}

void ViewServer::flush(Connection& c) {
  while (c.sent < c.out.size()) {
    const ssize_t n = ::send(c.fd, c.out.data() + c.sent, c.out.size() - c.sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      c.sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) break;
    close(c);
    return;
  }
  if (c.sent == c.out.size()) {
    c.out.clear();
    c.sent = 0;
    if (c.replied && !c.streaming) close(c);
  } else if (c.sent > (1u << 16)) {
    c.out.erase(0, c.sent);
    c.sent = 0;
  }
}

void ViewServer::accept_all(Clock::time_point now) {
  for (;;) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (fd < 0) return;
    if (conns_.size() >= kMaxConnections) {
      const std::string r = error_response(503, "too many connections to this view (at most " +
                                                    std::to_string(kMaxConnections) + ")");
      [[maybe_unused]] const ssize_t n = ::send(fd, r.data(), r.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      ::close(fd);
      continue;
    }
    Connection& c = conns_.emplace_back();
    c.fd = fd;
    c.deadline = now + kRequestTimeout;
  }
}

void ViewServer::on_readable(Connection& c) {
  char buf[8192];
  for (;;) {
    const ssize_t n = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) break;
    if (n <= 0) {
      close(c);
      return;
    }
    if (c.replied) continue;  // one request per connection: the rest is not read
    c.in.append(buf, static_cast<std::size_t>(n));
  }
  if (c.replied) return;
  const Parsed p = parse_request(c.in);
  if (p.kind == Parsed::Kind::incomplete) return;
  if (p.kind == Parsed::Kind::error) {
    reply(c, error_response(p.status, p.error));
  } else {
    handle(c, p.request);
  }
  flush(c);
}

void ViewServer::handle(Connection& c, const Request& r) {
  // A page from elsewhere that resolves its own name to this address (DNS rebinding) sends its
  // own Host: only this view's own names are served unless --allow-remote.
  if (!o_.allow_remote) {
    const std::string port = ":" + std::to_string(o_.listen.port);
    char addr[INET_ADDRSTRLEN] = {};
    ::inet_ntop(AF_INET, &o_.listen.address, addr, sizeof addr);
    const std::string_view host = r.header("host");
    if (host != std::string(addr) + port && host != "localhost" + port) {
      return reply(c, error_response(403, "Host '" + std::string(host.substr(0, 100)) + "': this view answers " +
                                              addr + port + " or localhost" + port + " only"));
    }
  }
  if (r.path == "/api/set") {
    if (r.method != "POST") return reply(c, error_response(405, "/api/set takes POST key=KEY&value=VALUE"));
    if (!o_.allow_set) {
      return reply(c, error_response(403, "read-only: teleopctl view was started without --allow-set"));
    }
    // A form from another site cannot send this header (it needs a preflight this view refuses).
    if (r.header("x-teleop-view") != "1")
      return reply(c, error_response(403, "missing header X-Teleop-View: 1 (requests from other pages are refused)"));
    const auto form = parse_form(r.body);
    if (!form) return reply(c, error_response(400, "body: bad %-escape; expected key=KEY&value=VALUE"));
    const auto key = form->find("key"), value = form->find("value");
    if (key == form->end() || value == form->end() || key->second.empty() || value->second.empty())
      return reply(c, error_response(400, "body: expected key=KEY&value=VALUE, both non-empty"));
    if (key->second.find_first_of(" \t\r\n") != std::string::npos ||
        value->second.find_first_of("\r\n") != std::string::npos)
      return reply(c, error_response(400, "body: a key without spaces and a value on one line expected"));
    int status = 0;
    std::string body = ask("set " + key->second + " " + value->second, status);
    if (status == 200) {
      const auto parsed = daemon::parse_response(body);
      if (!parsed.ok) status = 422;  // the daemon refused it (range, key): its words in the body
    }
    return reply(c, response(status, "application/json", body));
  }
  if (r.method != "GET") return reply(c, error_response(405, r.method + " " + r.path + ": only GET here"));
  for (const StaticFile& f : kStatic) {
    if (r.path != f.url) continue;
    const std::string path = (f.dygraphs ? o_.dygraphs_dir : o_.assets_dir) + "/" + f.name;
    std::string body, why;
    if (!read_file(path, body, why)) return reply(c, error_response(500, "cannot read " + why));
    return reply(c, response(200, content_type_of(f.name), body));
  }
  if (r.path == "/api/stream") {
    c.streaming = true;
    c.replied = true;
    c.out = event_stream_head() + "retry: 1000\n\n";
    c.out += "data: " + view_json() + "\n\n";
    for (const std::string& e : backlog_) c.out += e;
    return;
  }
  if (r.path == "/api/view") return reply(c, response(200, "application/json", view_json() + "\n"));
  if (r.path == "/api/status" || r.path == "/api/tunables") {
    int status = 0;
    std::string body = ask(r.path == "/api/status" ? "status" : "tunables", status);
    return reply(c, response(status, "application/json", body));
  }
  if (r.path == "/last-stop.csv") {
    int status = 0;
    const std::string reply_text = ask("status", status);
    if (status != 200) return reply(c, response(status, "application/json", reply_text));
    const auto file = daemon::response_string(reply_text, "last_stop_file");
    if (!file || file->empty()) {
      return reply(c, error_response(404, "no last stop: the daemon's status names no last_stop_file"));
    }
    std::string body, why;
    if (!read_file(*file, body, why)) return reply(c, error_response(404, "last stop file " + why));
    return reply(c, response(200, "text/csv; charset=utf-8", body));
  }
  reply(c, error_response(404, "no page " + r.path.substr(0, 200) +
                                   " (this view serves /, /api/status, /api/tunables, /api/stream, /api/view, "
                                   "/api/set, /last-stop.csv)"));
}

int ViewServer::run() {
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  const int one = 1;
  ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr = o_.listen.address;
  addr.sin_port = htons(o_.listen.port);
  char host[INET_ADDRSTRLEN] = {};
  ::inet_ntop(AF_INET, &o_.listen.address, host, sizeof host);
  if (listen_fd_ < 0 || ::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 ||
      ::listen(listen_fd_, 16) != 0) {
    std::fprintf(stderr, "teleopctl view: cannot listen on %s:%u: %s\n", host, o_.listen.port, std::strerror(errno));
    return 1;
  }
  socklen_t len = sizeof addr;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  o_.listen.port = ntohs(addr.sin_port);  // the port taken, for the Host check
  std::printf("teleopctl view: http://%s:%u/ (teleopd at %s; %s)\n", host, o_.listen.port, o_.socket.c_str(),
              o_.allow_set ? "--allow-set: changes go to the daemon's set" : "read-only");
  std::fflush(stdout);

  struct sigaction sa{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  std::vector<pollfd> fds;
  while (!g_stop) {
    auto now = Clock::now();
    connect_daemon(now);
    for (Connection& c : conns_) {
      if (c.fd >= 0 && !c.streaming && now >= c.deadline) {
        if (!c.replied) {
          reply(c, error_response(400, "timeout: no complete request within 5 s"));
          flush(c);
        }
        close(c);
      }
    }
    std::erase_if(conns_, [](const Connection& c) { return c.fd < 0; });
    fds.clear();
    fds.push_back({listen_fd_, POLLIN, 0});
    fds.push_back({daemon_fd_, POLLIN, 0});
    for (const Connection& c : conns_) {
      fds.push_back({c.fd, static_cast<short>(POLLIN | (c.sent < c.out.size() ? POLLOUT : 0)), 0});
    }
    const int timeout_ms = daemon_fd_ < 0 ? 200 : 1000;
    if (::poll(fds.data(), fds.size(), timeout_ms) < 0) {
      if (errno == EINTR) continue;
      std::fprintf(stderr, "teleopctl view: poll: %s\n", std::strerror(errno));
      return 1;
    }
    now = Clock::now();
    if (fds[1].revents != 0) read_daemon();
    const std::size_t polled = conns_.size();
    for (std::size_t i = 0; i < polled; ++i) {
      Connection& c = conns_[i];
      const short ev = fds[i + 2].revents;
      if (c.fd >= 0 && (ev & (POLLIN | POLLHUP | POLLERR)) != 0) on_readable(c);
    }
    // Every queue: the stream's new lines went into all of them.
    for (Connection& c : conns_) {
      if (c.fd >= 0 && c.sent < c.out.size()) flush(c);
    }
    if (fds[0].revents != 0) accept_all(now);
  }
  std::fprintf(stderr, "teleopctl view: stopped\n");
  for (Connection& c : conns_) close(c);
  if (daemon_fd_ >= 0) ::close(daemon_fd_);
  ::close(listen_fd_);
  return 0;
}

}  // namespace

ListenAddress parse_listen(std::string_view text) {
  const auto colon = text.rfind(':');
  auto bad = [&](const std::string& what) {
    return Error(ErrorKind::usage, "--listen '" + std::string(text) + "': " + what +
                                       "; expected HOST:PORT with an IPv4 address, e.g. 127.0.0.1:8321");
  };
  if (colon == std::string_view::npos) throw bad("no port");
  std::string host(text.substr(0, colon));
  const std::string_view port = text.substr(colon + 1);
  unsigned value = 0;
  const auto [ptr, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
  if (port.empty() || ec != std::errc() || ptr != port.data() + port.size() || value > 65535)
    throw bad("port '" + std::string(port) + "' is not in [0, 65535]");
  if (host == "localhost") host = "127.0.0.1";
  ListenAddress a;
  if (::inet_pton(AF_INET, host.c_str(), &a.address) != 1) throw bad("'" + host + "' is not an IPv4 address");
  a.port = static_cast<std::uint16_t>(value);
  a.loopback = (ntohl(a.address.s_addr) >> 24) == 127;
  return a;
}

std::string find_assets() {
  std::error_code ec;
  std::vector<std::filesystem::path> tried;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) tried.push_back(exe.parent_path().parent_path() / "share/teleopd/view");
#ifdef TELEOP_SOURCE_DIR
  tried.push_back(std::filesystem::path(TELEOP_SOURCE_DIR) / "daemon/view");
#endif
  std::string where;
  for (const auto& dir : tried) {
    if (std::filesystem::exists(dir / "index.html", ec)) return dir.string();
    where += (where.empty() ? "" : ", ") + dir.string();
  }
  throw Error(ErrorKind::system, "the view's page (index.html) is in none of: " + where +
                                     " (install the package, or run teleopctl from its build directory)");
}

int run_view(const ViewOptions& options) {
  ViewServer server(options);
  return server.run();
}

}  // namespace teleop::view
