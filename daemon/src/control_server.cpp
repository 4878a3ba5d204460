// The control socket: the protocol's JSON, access control (SO_PEERCRED at accept) and the one
// thread's poll loop over every client, subscribers included. Above 500 lines because the wire
// format and the server that speaks it stay in one place (control_server.hpp describes both).
#include "teleop/daemon/control_server.hpp"

#include <grp.h>
#include <poll.h>
#include <pwd.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <system_error>
#include <utility>

#include "teleop/daemon/realtime.hpp"
#include "teleop/daemon/log.hpp"
#include "teleop/daemon/telemetry_worker.hpp"

namespace teleop::daemon {
namespace {

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

// --- sockets ---

std::system_error sys_error(int err, const std::string& what) {
  return std::system_error(err, std::generic_category(), what);
}

sockaddr_un make_address(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path) {
    throw sys_error(ENAMETOOLONG, "control socket " + path + ": path empty or longer than " +
                                      std::to_string(sizeof addr.sun_path - 1) + " bytes");
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return addr;
}

std::optional<gid_t> lookup_group(const std::string& name) {
  if (name.empty()) return std::nullopt;
  std::vector<char> buf(4096);
  group grp{};
  group* result = nullptr;
  while (getgrnam_r(name.c_str(), &grp, buf.data(), buf.size(), &result) == ERANGE)
    buf.resize(buf.size() * 2);
  if (result == nullptr) return std::nullopt;
  return result->gr_gid;
}

// Supplementary groups of the peer process as the kernel has them; the group database is the
// fallback for kernels before 4.13.
std::vector<gid_t> peer_groups(int fd, uid_t uid, gid_t gid) {
  std::vector<gid_t> groups;
#ifdef SO_PEERGROUPS
  groups.resize(64);
  for (;;) {
    socklen_t len = static_cast<socklen_t>(groups.size() * sizeof(gid_t));
    if (getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &len) == 0) {
      groups.resize(len / sizeof(gid_t));
      return groups;
    }
    if (errno != ERANGE) break;
    groups.resize(len / sizeof(gid_t) + 1);  // len holds the size needed
  }
#endif
  groups.clear();
  std::vector<char> buf(4096);
  passwd pw{};
  passwd* result = nullptr;
  if (getpwuid_r(uid, &pw, buf.data(), buf.size(), &result) != 0 || result == nullptr)
    return groups;
  int n = 64;
  groups.resize(static_cast<std::size_t>(n));
  if (getgrouplist(result->pw_name, gid, groups.data(), &n) < 0) {
    groups.resize(static_cast<std::size_t>(n));
    getgrouplist(result->pw_name, gid, groups.data(), &n);
  }
  groups.resize(static_cast<std::size_t>(std::max(n, 0)));
  return groups;
}

constexpr std::string_view kCommands =
    "status, stop, enable, engage, disengage, clutch on|off, tare, set KEY VALUE, tunables or subscribe";

// Best effort, for a client being dropped: one non-blocking send, whatever fits.
void send_once(int fd, std::string_view data) {
  [[maybe_unused]] const ssize_t n = ::send(fd, data.data(), data.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
}

}  // namespace

// --- protocol ---

std::string handle_request(ControlApi& api, std::string_view line) noexcept {
  try {
    line = trim(line);
    const auto space = line.find_first_of(" \t");
    const std::string_view command = line.substr(0, space);
    const std::string_view rest =
        space == std::string_view::npos ? std::string_view{} : trim(line.substr(space));
    if (command.empty())
      return error_json("empty request (expected " + std::string(kCommands) + ")");
    if (command == "engage" || command == "disengage") {
      if (!rest.empty()) return error_json(std::string(command) + " takes no arguments");
      return result_json(api.engage(command == "engage"));
    }
    if (command == "clutch") {
      if (rest != "on" && rest != "off") return error_json("usage: clutch on|off");
      return result_json(api.clutch(rest == "on"));
    }
    if (command == "status" || command == "stop" || command == "enable" || command == "tunables" ||
        command == "subscribe") {
      if (!rest.empty()) return error_json(std::string(command) + " takes no arguments");
      if (command == "status") return status_json(api.status());
      if (command == "tunables") return tunables_json(api.tunables());
      if (command == "subscribe") return error_json("subscribe: this control socket has no telemetry stream");
      return result_json(command == "stop" ? api.stop() : api.enable());
    }
    if (command == "tare") {
      if (!rest.empty()) return error_json("tare takes no arguments");
      return result_json(api.tare());
    }
    if (command == "set") {
      const auto sep = rest.find_first_of(" \t");
      if (sep == std::string_view::npos) return error_json("usage: set KEY VALUE");
      const std::string_view value = trim(rest.substr(sep));
      if (value.empty()) return error_json("usage: set KEY VALUE");
      return result_json(api.set(std::string(rest.substr(0, sep)), std::string(value)));
    }
    return error_json("unknown command '" + std::string(command) + "' (expected " + std::string(kCommands) + ")");
  } catch (const std::exception& e) {
    try {
      return error_json(std::string("internal error: ") + e.what());
    } catch (...) {
    }
  } catch (...) {
  }
  return "{\"ok\":false,\"error\":\"internal error\"}";
}

std::string check_access(const PeerCredentials& peer, const AccessPolicy& policy) {
  if (policy.allow_root && peer.uid == 0) return {};
  if (policy.allow_uid && peer.uid == *policy.allow_uid) return {};
  if (policy.allow_gid) {
    const gid_t g = *policy.allow_gid;
    if (peer.gid == g || std::find(peer.groups.begin(), peer.groups.end(), g) != peer.groups.end())
      return {};
  }
  std::string why = "permission denied: uid " + std::to_string(peer.uid) +
                    (policy.allow_root ? " is not root" : " is not allowed");
  if (policy.allow_gid) why += " and not in group " + std::string(kControlGroup);
  return why;
}

// --- server ---

std::vector<std::string> make_runtime_directory(const std::string& dir, const std::string& group) {
  std::vector<std::string> created;
  std::optional<gid_t> gid;
  std::size_t pos = 0;
  while (pos != std::string::npos) {
    pos = dir.find('/', pos + 1);
    const std::string part = dir.substr(0, pos);
    if (part.empty()) continue;
    if (::mkdir(part.c_str(), 0750) != 0) {
      if (errno == EEXIST) continue;
      throw sys_error(errno, part);
    }
    created.push_back(part);
    if (!gid) gid = lookup_group(group);
    if (gid && ::chown(part.c_str(), static_cast<uid_t>(-1), *gid) != 0) {
      log_warning("directory %s: cannot set group %s: %s", part.c_str(), group.c_str(), std::strerror(errno));
    }
  }
  return created;
}

ControlServer::ControlServer(ControlApi& api, ControlServerOptions options)
    : api_(api), options_(std::move(options)) {
  policy_.allow_root = options_.allow_root;
  if (options_.allow_own_uid) policy_.allow_uid = ::geteuid();
  policy_.allow_gid = lookup_group(options_.group);
  if (options_.max_clients == 0) options_.max_clients = 1;
  start();
}

ControlServer::~ControlServer() { stop(); }

void ControlServer::start() {
  const std::string& path = options_.socket_path;
  const sockaddr_un addr = make_address(path);

  const auto slash = path.rfind('/');
  if (slash != std::string::npos && slash > 0) {
    try {
      (void)make_runtime_directory(path.substr(0, slash), policy_.allow_gid ? options_.group : "");
    } catch (const std::system_error& e) {
      throw sys_error(e.code().value(), std::string("control socket directory ") + e.what());
    }
  }

  // An existing socket: in use by a live server (refuse) or left by a dead one (remove).
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode))
      throw sys_error(EEXIST, "control socket " + path + ": exists and is not a socket");
    const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const bool live =
        probe >= 0 && ::connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
    if (probe >= 0) ::close(probe);
    if (live)
      throw sys_error(EADDRINUSE, "control socket " + path +
                                      ": another server is listening (teleopd running?)");
    if (::unlink(path.c_str()) != 0 && errno != ENOENT)
      throw sys_error(errno, "control socket " + path + ": unlink");
  }

  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) throw sys_error(errno, "control socket " + path + ": socket");
  // Between bind and chmod the socket has the umask's mode; connecting needs write permission,
  // which a default umask (022 or stricter) gives to the owner only, so that window is harmless.
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const int err = errno;
    ::close(fd);
    throw sys_error(err, "control socket " + path + ": bind");
  }
  if (policy_.allow_gid && ::chown(path.c_str(), static_cast<uid_t>(-1), *policy_.allow_gid) != 0) {
    // Not fatal: root can still connect. The unit runs with Group=teleopd so this is a no-op there.
    log_warning("control socket %s: cannot set group %s (%s): only root can use it", path.c_str(),
                options_.group.c_str(), std::strerror(errno));
  }
  // The backlog holds connections between two polls: room for every slot.
  const int backlog = static_cast<int>(std::min<std::size_t>(options_.max_clients + 8, SOMAXCONN));
  if (::chmod(path.c_str(), 0660) != 0 || ::listen(fd, backlog) != 0 || ::stat(path.c_str(), &st) != 0) {
    const int err = errno;
    ::close(fd);
    ::unlink(path.c_str());
    throw sys_error(err, "control socket " + path);
  }
  socket_dev_ = st.st_dev;
  socket_ino_ = st.st_ino;

  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  reserve_fd_ = ::eventfd(0, EFD_CLOEXEC);
  if (wake_fd_ < 0 || reserve_fd_ < 0) {
    const int err = errno;
    ::close(fd);
    if (wake_fd_ >= 0) ::close(wake_fd_);
    if (reserve_fd_ >= 0) ::close(reserve_fd_);
    wake_fd_ = reserve_fd_ = -1;
    ::unlink(path.c_str());
    throw sys_error(err, "control socket " + path + ": eventfd");
  }
  listen_fd_ = fd;
  if (!policy_.allow_gid && !options_.group.empty()) {
    log_notice("control socket %s: group %s does not exist; only root%s may use it", path.c_str(),
               options_.group.c_str(), policy_.allow_uid ? " and the daemon's user" : "");
  }
  clients_.reserve(options_.max_clients);
  thread_ = std::thread([this] { run(); });
}

void ControlServer::stop() {
  if (thread_.joinable()) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
    thread_.join();
  }
  for (auto& c : clients_) close_client(c);
  clients_.clear();
  if (listen_fd_ >= 0) {
    ::close(listen_fd_);
    listen_fd_ = -1;
    // Remove the socket only if it is still ours (not one a newer instance created meanwhile).
    struct stat st {};
    if (::lstat(options_.socket_path.c_str(), &st) == 0 && st.st_dev == socket_dev_ &&
        st.st_ino == socket_ino_) {
      ::unlink(options_.socket_path.c_str());
    }
  }
  for (int* fd : {&wake_fd_, &reserve_fd_}) {
    if (*fd >= 0) ::close(*fd);
    *fd = -1;
  }
}

void ControlServer::run() {
  using Clock = std::chrono::steady_clock;
  make_current_thread_non_realtime();
  pthread_setname_np(pthread_self(), "teleopd-ctl");
  std::vector<pollfd> fds;
  fds.reserve(options_.max_clients + 2);
  for (;;) {
    auto now = Clock::now();
    // Past its deadline: a client still sending gets a last word, one that does not read its
    // reply none. Either way it is dropped.
    for (auto& c : clients_) {
      if (c.fd < 0 || now < c.deadline) continue;
      if (c.subscriber) {
        log_warning("control socket: a subscriber took nothing for %lld ms: dropped",
                    static_cast<long long>(options_.subscriber_stall.count()));
        close_client(c);
        continue;
      }
      if (!c.replying) send_once(c.fd, error_json("timeout: no complete request line") + "\n");
      close_client(c);
    }
    std::erase_if(clients_, [](const Client& c) { return c.fd < 0; });

    const bool listening = now >= accept_paused_until_;
    Clock::time_point wake_at = listening ? Clock::time_point::max() : accept_paused_until_;
    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listening ? listen_fd_ : -1, POLLIN, 0});  // poll ignores a negative fd
    fds.push_back({options_.stream != nullptr && subscribers_ > 0 ? options_.stream->event_fd() : -1, POLLIN, 0});
    for (const auto& c : clients_) {
      short events = c.replying ? POLLOUT : POLLIN;
      // A subscriber: its close (or stray input) always, room for its queue when it has one.
      if (c.subscriber) events = static_cast<short>(POLLIN | (c.sent < c.reply.size() ? POLLOUT : 0));
      fds.push_back({c.fd, events, 0});
      wake_at = std::min(wake_at, c.deadline);
    }
    int timeout_ms = -1;
    if (wake_at != Clock::time_point::max()) {
      // Rounded up: a deadline less than 1 ms away must not become a poll(0) loop.
      timeout_ms = static_cast<int>(std::max<std::int64_t>(
          0, std::chrono::ceil<std::chrono::milliseconds>(wake_at - now).count()));
    }
    if (::poll(fds.data(), fds.size(), timeout_ms) < 0) {
      if (errno == EINTR) continue;
      log_error("control socket: poll: %s; control server stopped", std::strerror(errno));
      return;
    }
    if (fds[0].revents != 0) return;
    now = Clock::now();
    const bool stream_ready = fds[2].revents != 0;
    if (stream_ready) options_.stream->drain();
    // The clients polled (in the same order in clients_; accepting below only appends).
    const std::size_t polled = clients_.size();
    for (std::size_t i = 0; i < polled; ++i) {
      Client& c = clients_[i];
      const short ev = fds[i + 3].revents;
      if (c.fd < 0) continue;
      if (c.subscriber) {
        if ((ev & (POLLIN | POLLHUP | POLLERR)) != 0) on_subscriber_readable(c);
        if (c.fd >= 0 && (stream_ready || (ev & POLLOUT) != 0)) feed(c, now);
        continue;
      }
      if (ev == 0) continue;
      if (c.replying) {
        flush(c);
      } else {
        on_readable(c);
      }
    }
    std::erase_if(clients_, [](const Client& c) { return c.fd < 0; });
    now = Clock::now();
    if (listening && (fds[1].revents & POLLIN) != 0) accept_clients(now);
  }
}

void ControlServer::accept_clients(std::chrono::steady_clock::time_point now) {
  // A few per wake-up: one poll round for the clients between batches.
  for (std::size_t i = 0; i < options_.max_clients; ++i) {
    int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (fd < 0 && (errno == EMFILE || errno == ENFILE)) {
      if (!out_of_fds_) {
        log_warning("control socket: out of file descriptors (%s): one client at a time on a spare one, "
                    "else accepting retried every 100 ms",
                    std::strerror(errno));
      }
      out_of_fds_ = true;
      if (reserve_fd_ >= 0) {  // give up the spare descriptor for this one client
        ::close(reserve_fd_);
        reserve_fd_ = -1;
        fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
      }
      if (fd < 0) {
        // The connection waits in the backlog: poll for it again only in 100 ms (no busy loop).
        accept_paused_until_ = now + std::chrono::milliseconds(100);
        return;
      }
    }
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      return;  // EAGAIN: none left
    }
    if (out_of_fds_ && reserve_fd_ >= 0) {  // accepted without the spare
      out_of_fds_ = false;
      log_notice("control socket: file descriptors available again");
    }
    admit(fd, now);
  }
}

void ControlServer::admit(int fd, std::chrono::steady_clock::time_point now) {
  if (clients_.size() >= options_.max_clients) {
    // Every slot taken: the oldest client still silent makes room (replies in flight finish).
    auto oldest = clients_.end();
    for (auto it = clients_.begin(); it != clients_.end(); ++it) {
      if (!it->replying && !it->subscriber && (oldest == clients_.end() || it->deadline < oldest->deadline)) oldest = it;
    }
    if (oldest == clients_.end()) {
      send_once(fd, error_json("busy: too many connections") + "\n");
      ::close(fd);
      return;
    }
    send_once(oldest->fd, error_json("dropped: too many connections, and this one sent nothing") + "\n");
    close_client(*oldest);
    clients_.erase(oldest);
  }
  Client& c = clients_.emplace_back();
  c.fd = fd;
  c.deadline = now + options_.client_timeout;
  // Who it is, before anything of it is read.
  ucred cred{};
  socklen_t len = sizeof cred;
  if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0) {
    c.reply = error_json(std::string("cannot read peer credentials: ") + std::strerror(errno)) + "\n";
    c.replying = true;
    flush(c);
    return;
  }
  PeerCredentials peer{cred.pid, cred.uid, cred.gid, {}};
  if (!(policy_.allow_root && peer.uid == 0) && !(policy_.allow_uid && peer.uid == *policy_.allow_uid)) {
    peer.groups = peer_groups(fd, peer.uid, peer.gid);
  }
  if (const std::string why = check_access(peer, policy_); !why.empty()) {
    log_warning("control socket: refused pid %d uid %u: %s", static_cast<int>(peer.pid),
                static_cast<unsigned>(peer.uid), why.c_str());
    c.reply = error_json(why) + "\n";
    c.replying = true;
    flush(c);
  }
}

void ControlServer::on_readable(Client& c) {
  char buf[512];
  for (;;) {
    const ssize_t n = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN) return;  // the rest of the line later
      close_client(c);
      return;
    }
    bool complete = n == 0;  // EOF: a last line without '\n' counts
    if (n > 0) {
      const std::string_view chunk(buf, static_cast<std::size_t>(n));
      const auto nl = chunk.find('\n');
      c.line.append(chunk.substr(0, nl));
      complete = nl != std::string_view::npos;
    }
    if (c.line.size() > kMaxRequestLine) {
      c.reply = error_json("request line longer than " + std::to_string(kMaxRequestLine) + " bytes") + "\n";
    } else if (complete && trim(c.line) == "subscribe" && options_.stream != nullptr) {
      start_subscription(c, std::chrono::steady_clock::now());
      return;
    } else if (complete) {
      c.reply = handle_request(api_, c.line) + "\n";
    } else {
      continue;
    }
    c.replying = true;
    flush(c);
    return;
  }
}

void ControlServer::flush(Client& c) {
  while (c.sent < c.reply.size()) {
    const ssize_t n = ::send(c.fd, c.reply.data() + c.sent, c.reply.size() - c.sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      c.sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) return;  // the rest when POLLOUT says so
    break;                                 // the client is gone
  }
  close_client(c);
}

void ControlServer::start_subscription(Client& c, std::chrono::steady_clock::time_point now) {
  if (subscribers_ >= options_.max_subscribers) {
    c.reply = error_json("busy: " + std::to_string(subscribers_) + " subscribers already, at most " +
                         std::to_string(options_.max_subscribers)) + "\n";
    c.replying = true;
    flush(c);
    return;
  }
  ++subscribers_;
  c.subscriber = true;
  c.line.clear();
  c.cursor = options_.stream->subscribe();
  // The kernel's share of the subscriber's buffer, bounded like ours.
  const int sndbuf = static_cast<int>(std::min<std::size_t>(options_.subscriber_buffer, 1 << 20));
  (void)::setsockopt(c.fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
  const StreamOptions& o = options_.stream->options();
  c.reply = "{\"ok\":true,\"stream\":\"telemetry\",\"window_cycles\":" + std::to_string(o.window_cycles) +
            ",\"capacity\":" + std::to_string(o.capacity) + "}\n";
  c.sent = 0;
  c.deadline = std::chrono::steady_clock::time_point::max();
  feed(c, now);
}

// A subscriber's queue: the stream's lines up to its buffer, then as much as the socket takes.
void ControlServer::feed(Client& c, std::chrono::steady_clock::time_point now) {
  if (c.sent > 0) {
    c.reply.erase(0, c.sent);
    c.sent = 0;
  }
  bool progress = false;
  bool blocked = false;
  // Until the socket takes no more, or the subscriber has every line there is.
  while (!blocked) {
    if (c.sent == c.reply.size()) {
      c.reply.clear();
      c.sent = 0;
    }
    if (options_.stream->read(c.cursor, c.reply, options_.subscriber_buffer) == 0 && c.sent == c.reply.size()) break;
    while (c.sent < c.reply.size()) {
      const ssize_t n = ::send(c.fd, c.reply.data() + c.sent, c.reply.size() - c.sent, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        c.sent += static_cast<std::size_t>(n);
        progress = true;
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == EAGAIN) {
        blocked = true;
        break;
      }
      close_client(c);  // gone
      return;
    }
  }
  if (c.sent == c.reply.size()) {
    c.reply.clear();
    c.sent = 0;
    c.deadline = std::chrono::steady_clock::time_point::max();
  } else if (progress || c.deadline == std::chrono::steady_clock::time_point::max()) {
    c.deadline = now + options_.subscriber_stall;  // from the last byte it took
  }
}

// A subscriber says nothing more: input is discarded, its end closes the subscription.
void ControlServer::on_subscriber_readable(Client& c) {
  char sink[512];
  for (;;) {
    const ssize_t n = ::recv(c.fd, sink, sizeof sink, MSG_DONTWAIT);
    if (n > 0) continue;
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) return;
    close_client(c);
    return;
  }
}

void ControlServer::close_client(Client& c) {
  if (c.fd < 0) return;
  if (c.subscriber) {
    c.subscriber = false;
    --subscribers_;
    options_.stream->unsubscribe();
  }
  // Unread input at close would turn the peer's end of the reply into ECONNRESET: drop it first
  // (a refused client's request, never parsed, or what follows the line).
  char sink[1024];
  for (int i = 0; i < 16 && ::recv(c.fd, sink, sizeof sink, MSG_DONTWAIT) > 0; ++i) {
  }
  ::close(c.fd);
  c.fd = -1;
  if (reserve_fd_ < 0) reserve_fd_ = ::eventfd(0, EFD_CLOEXEC);  // a descriptor is free: the spare back
}

}  // namespace teleop::daemon
