#include "teleop/daemon/control_client.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <variant>
#include <vector>

namespace teleop::daemon {
namespace {

// --- a small JSON reader: enough for the daemon's replies (objects, arrays, strings, numbers, bools) ---

struct JsonValue;
using JsonObject = std::map<std::string, JsonValue, std::less<>>;
using JsonArray = std::vector<JsonValue>;
struct JsonValue {
  std::variant<std::nullptr_t, bool, double, std::string, std::shared_ptr<JsonObject>, std::shared_ptr<JsonArray>> v;
};

class JsonReader {
 public:
  explicit JsonReader(std::string_view text) : s_(text) {}

  JsonValue document() {
    JsonValue v = value();
    skip_ws();
    if (pos_ != s_.size()) fail("trailing characters");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw Error(ErrorKind::protocol,
                "malformed response at offset " + std::to_string(pos_) + ": " + what);
  }
  void skip_ws() {
    while (pos_ < s_.size() &&
           (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r'))
      ++pos_;
  }
  bool eat(char c) {
    skip_ws();
    if (pos_ < s_.size() && s_[pos_] == c) {
      ++pos_;
      return true;
    }
    return false;
  }
  bool eat_word(std::string_view w) {
    if (s_.substr(pos_, w.size()) != w) return false;
    pos_ += w.size();
    return true;
  }

  JsonValue value() {
    skip_ws();
    if (pos_ >= s_.size()) fail("unexpected end");
    const char c = s_[pos_];
    if (c == '{') return object();
    if (c == '[') return array();
    if (c == '"') return JsonValue{string()};
    if (eat_word("true")) return JsonValue{true};
    if (eat_word("false")) return JsonValue{false};
    if (eat_word("null")) return JsonValue{nullptr};
    return JsonValue{number()};
  }

  JsonValue object() {
    ++pos_;  // '{'
    auto obj = std::make_shared<JsonObject>();
    if (eat('}')) return JsonValue{obj};
    do {
      skip_ws();
      if (pos_ >= s_.size() || s_[pos_] != '"') fail("expected a key");
      std::string key = string();
      if (!eat(':')) fail("expected ':'");
      (*obj)[std::move(key)] = value();
    } while (eat(','));
    if (!eat('}')) fail("expected ',' or '}'");
    return JsonValue{obj};
  }

  JsonValue array() {
    ++pos_;  // '['
    auto arr = std::make_shared<JsonArray>();
    if (eat(']')) return JsonValue{arr};
    do {
      arr->push_back(value());
    } while (eat(','));
    if (!eat(']')) fail("expected ',' or ']'");
    return JsonValue{arr};
  }

  std::string string() {
    ++pos_;  // '"'
    std::string out;
    while (pos_ < s_.size() && s_[pos_] != '"') {
      char c = s_[pos_++];
      if (c != '\\') {
        out += c;
        continue;
      }
      if (pos_ >= s_.size()) fail("bad escape");
      c = s_[pos_++];
      switch (c) {
        case 'n':
          out += '\n';
          break;
        case 't':
          out += '\t';
          break;
        case 'r':
          out += '\r';
          break;
        case 'b':
          out += '\b';
          break;
        case 'f':
          out += '\f';
          break;
        case 'u': {
          unsigned code = 0;
          if (pos_ + 4 > s_.size() ||
              std::from_chars(s_.data() + pos_, s_.data() + pos_ + 4, code, 16).ptr !=
                  s_.data() + pos_ + 4) {
            fail("bad \\u escape");
          }
          pos_ += 4;
          // The daemon escapes only control characters this way; encode the BMP point as UTF-8.
          if (code < 0x80) {
            out += static_cast<char>(code);
          } else if (code < 0x800) {
            out += static_cast<char>(0xC0 | (code >> 6));
            out += static_cast<char>(0x80 | (code & 0x3F));
          } else {
            out += static_cast<char>(0xE0 | (code >> 12));
            out += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (code & 0x3F));
          }
          break;
        }
        default:
          out += c;  // \" \\ \/
      }
    }
    if (pos_ >= s_.size()) fail("unterminated string");
    ++pos_;
    return out;
  }

  double number() {
    double d = 0;
    const auto r = std::from_chars(s_.data() + pos_, s_.data() + s_.size(), d);
    if (r.ec != std::errc{}) fail("expected a value");
    pos_ = static_cast<std::size_t>(r.ptr - s_.data());
    return d;
  }

  std::string_view s_;
  std::size_t pos_ = 0;
};

const JsonValue* find(const JsonObject& o, std::string_view key) {
  const auto it = o.find(key);
  return it == o.end() ? nullptr : &it->second;
}
double num(const JsonObject& o, std::string_view key) {
  const JsonValue* v = find(o, key);
  if (v == nullptr) return 0.0;
  if (const double* d = std::get_if<double>(&v->v)) return *d;
  if (std::holds_alternative<std::nullptr_t>(v->v)) return std::numeric_limits<double>::quiet_NaN();
  throw Error(ErrorKind::protocol,
              "malformed response: \"" + std::string(key) + "\" is not a number");
}
std::uint64_t count(const JsonObject& o, std::string_view key) {
  const double d = num(o, key);
  return d > 0 && d < 1.8e19 ? static_cast<std::uint64_t>(d) : 0;
}
std::string str(const JsonObject& o, std::string_view key) {
  const JsonValue* v = find(o, key);
  if (v == nullptr) return {};
  if (const std::string* s = std::get_if<std::string>(&v->v)) return *s;
  throw Error(ErrorKind::protocol,
              "malformed response: \"" + std::string(key) + "\" is not a string");
}
LatencyPercentiles percentiles(const JsonObject& o, std::string_view key) {
  LatencyPercentiles p;
  const JsonValue* v = find(o, key);
  if (v == nullptr) return p;
  const auto* inner = std::get_if<std::shared_ptr<JsonObject>>(&v->v);
  if (inner == nullptr)
    throw Error(ErrorKind::protocol,
                "malformed response: \"" + std::string(key) + "\" is not an object");
  p.p50_us = num(**inner, "p50_us");
  p.p99_us = num(**inner, "p99_us");
  p.p999_us = num(**inner, "p999_us");
  p.max_us = num(**inner, "max_us");
  p.samples = count(**inner, "samples");
  return p;
}

// --- socket helpers ---

int remaining_ms(std::chrono::steady_clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
      deadline - std::chrono::steady_clock::now());
  return left.count() > 0 ? static_cast<int>(left.count()) : 0;
}

struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

std::optional<RunState> parse_run_state(std::string_view name) noexcept {
  for (const RunState s : {RunState::starting, RunState::running, RunState::degraded,
                           RunState::safe_stop, RunState::stopping, RunState::stopped}) {
    if (name == to_string(s)) return s;
  }
  return std::nullopt;
}

namespace {

// An older daemon sends no station: it tracks from the start.
StationState parse_station(std::string_view name) noexcept {
  for (const StationState s :
       {StationState::disengaged, StationState::aligning, StationState::engaged, StationState::clutched}) {
    if (name == to_string(s)) return s;
  }
  return StationState::engaged;
}

StationCause parse_station_cause(std::string_view name) noexcept {
  for (const StationCause c : kStationCauses) {
    if (name == to_string(c)) return c;
  }
  return StationCause::start;
}

// An older daemon, or one without a dead-man input, sends none.
InputState parse_input_state(std::string_view name) noexcept {
  for (const InputState s : {InputState::pressed, InputState::released, InputState::lost}) {
    if (name == to_string(s)) return s;
  }
  return InputState::none;
}

}  // namespace

ControlResponse parse_response(std::string_view json) {
  const JsonValue doc = JsonReader(json).document();
  const auto* root = std::get_if<std::shared_ptr<JsonObject>>(&doc.v);
  if (root == nullptr) throw Error(ErrorKind::protocol, "malformed response: not a JSON object");
  const JsonObject& o = **root;
  const JsonValue* ok = find(o, "ok");
  if (ok == nullptr || !std::holds_alternative<bool>(ok->v)) {
    throw Error(ErrorKind::protocol, "malformed response: no \"ok\" field");
  }
  ControlResponse r;
  r.ok = std::get<bool>(ok->v);
  r.error = str(o, "error");
  r.message = str(o, "message");
  if (find(o, "state") != nullptr) {
    StatusSnapshot s;
    const std::string state = str(o, "state");
    const auto parsed = parse_run_state(state);
    if (!parsed) {
      throw Error(ErrorKind::protocol, "malformed response: unknown state \"" + state + "\"");
    }
    s.state = *parsed;
    s.state_cause = str(o, "state_cause");
    s.station = parse_station(str(o, "station"));
    s.station_cause = parse_station_cause(str(o, "station_cause"));
    s.deadman = parse_input_state(str(o, "deadman"));
    s.last_stop_file = str(o, "last_stop_file");
    s.rate_hz = num(o, "rate_hz");
    s.cycles = count(o, "cycles");
    s.wakeup_latency = percentiles(o, "wakeup_latency");
    s.compute_time = percentiles(o, "compute_time");
    s.missed_feedback = count(o, "missed_feedback");
    s.overruns = count(o, "overruns");
    s.telemetry_dropped = count(o, "telemetry_dropped");
    s.tank = num(o, "tank");
    s.reclaimed = num(o, "reclaimed");
    s.damper_extracted = num(o, "damper_extracted");
    s.injected_master = num(o, "injected_master");
    s.injected_slave = num(o, "injected_slave");
    if (find(o, "tare") != nullptr) {
      s.tare = str(o, "tare");
      s.tare_sequence = count(o, "tare_sequence");
      const JsonValue* applied = find(o, "tare_applied");
      s.tare_applied = applied != nullptr && std::holds_alternative<bool>(applied->v) && std::get<bool>(applied->v);
    }
    r.status = s;
  }
  return r;
}

std::string render_status(const StatusSnapshot& s) {
  using ull = unsigned long long;
  std::string out;
  char line[256];
  auto add = [&](const char* fmt, auto... args) {
    std::snprintf(line, sizeof line, fmt, args...);
    out += line;
  };
  auto latency = [&](const char* label, const LatencyPercentiles& p) {
    if (p.samples == 0) {
      add("%-18s no samples\n", label);
    } else {
      add("%-18s p50 %.1f, p99 %.1f, p99.9 %.1f, max %.1f µs (%llu samples)\n", label, p.p50_us,
          p.p99_us, p.p999_us, p.max_us, static_cast<ull>(p.samples));
    }
  };
  add("%-18s %s\n", "state:", to_string(s.state));
  if (!s.state_cause.empty()) add("%-18s %s\n", "cause:", s.state_cause.c_str());
  if (!s.last_stop_file.empty()) add("%-18s %s\n", "last stop file:", s.last_stop_file.c_str());
  add("%-18s %s (%s)\n", "station:", to_string(s.station), to_string(s.station_cause));
  if (s.deadman != InputState::none) add("%-18s %s\n", "dead-man input:", to_string(s.deadman));
  add("%-18s %g Hz\n", "rate:", s.rate_hz);
  add("%-18s %llu\n", "cycles:", static_cast<ull>(s.cycles));
  latency("wake-up latency:", s.wakeup_latency);
  latency("compute time:", s.compute_time);
  add("%-18s %llu frames\n", "missed feedback:", static_cast<ull>(s.missed_feedback));
  add("%-18s %llu periods\n", "overruns:", static_cast<ull>(s.overruns));
  add("%-18s %llu records\n", "telemetry drops:", static_cast<ull>(s.telemetry_dropped));
  add("%-18s %.6g J\n", "tank:", s.tank);
  add("%-18s reclaimed %.6g J, damper %.6g J, injected master %.6g J, slave %.6g J\n",
      "energies:", s.reclaimed, s.damper_extracted, s.injected_master, s.injected_slave);
  if (!s.tare.empty()) add("%-18s %s\n", "force tare:", s.tare.c_str());
  return out;
}

namespace {
// A connected control socket (throws ControlClientError, stage connect).
int connect_control(const std::string& socket_path) {
  using Stage = ControlClientError::Stage;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (socket_path.empty() || socket_path.size() >= sizeof addr.sun_path) {
    throw ControlClientError(
        Stage::connect, ENAMETOOLONG,
        "socket path empty or longer than " + std::to_string(sizeof addr.sun_path - 1) + " bytes");
  }
  std::memcpy(addr.sun_path, socket_path.c_str(), socket_path.size() + 1);

  Fd sock{::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0)};
  if (sock.fd < 0)
    throw ControlClientError(Stage::connect, errno, std::string("socket: ") + std::strerror(errno));
  // A Unix-socket connect fails or succeeds at once (no handshake to wait for).
  if (::connect(sock.fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const int err = errno;
    throw ControlClientError(Stage::connect, err, std::strerror(err));
  }
  const int fd = sock.fd;
  sock.fd = -1;
  return fd;
}
}  // namespace

std::vector<TunableInfo> parse_tunables(std::string_view json) {
  const JsonValue doc = JsonReader(json).document();
  const auto* root = std::get_if<std::shared_ptr<JsonObject>>(&doc.v);
  if (root == nullptr) throw Error(ErrorKind::protocol, "malformed response: not a JSON object");
  const JsonValue* list = find(**root, "tunables");
  const auto* arr = list ? std::get_if<std::shared_ptr<JsonArray>>(&list->v) : nullptr;
  if (arr == nullptr) throw Error(ErrorKind::protocol, "malformed response: no \"tunables\" list");
  std::vector<TunableInfo> out;
  for (const JsonValue& item : **arr) {
    const auto* o = std::get_if<std::shared_ptr<JsonObject>>(&item.v);
    if (o == nullptr) throw Error(ErrorKind::protocol, "malformed response: a tunable is not an object");
    TunableInfo t;
    t.key = str(**o, "key");
    t.unit = str(**o, "unit");
    t.min = num(**o, "min");
    t.max = num(**o, "max");
    t.what = str(**o, "what");
    auto flag = [&](std::string_view k) {
      const JsonValue* v = find(**o, k);
      return v != nullptr && std::holds_alternative<bool>(v->v) && std::get<bool>(v->v);
    };
    t.magnitude = flag("magnitude");
    t.per_joint = flag("per_joint");
    t.is_switch = flag("switch");
    if (const JsonValue* v = find(**o, "values")) {
      if (const auto* values = std::get_if<std::shared_ptr<JsonArray>>(&v->v)) {
        for (const JsonValue& x : **values) {
          const double* d = std::get_if<double>(&x.v);
          if (d == nullptr) throw Error(ErrorKind::protocol, "malformed response: a value of " + t.key + " is not a number");
          t.values.push_back(*d);
        }
      }
    }
    out.push_back(std::move(t));
  }
  return out;
}

std::optional<std::string> response_string(std::string_view json, std::string_view key) {
  try {
    const JsonValue doc = JsonReader(json).document();
    const auto* root = std::get_if<std::shared_ptr<JsonObject>>(&doc.v);
    if (root == nullptr) return std::nullopt;
    const JsonValue* v = find(**root, key);
    if (v == nullptr) return std::nullopt;
    if (const std::string* text = std::get_if<std::string>(&v->v)) return *text;
  } catch (const Error&) {
  }
  return std::nullopt;
}

Subscription subscribe(const std::string& socket_path, std::chrono::milliseconds timeout) {
  using Stage = ControlClientError::Stage;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  Fd sock{connect_control(socket_path)};
  const std::string_view request = "subscribe\n";
  if (::send(sock.fd, request.data(), request.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(request.size()))
    throw ControlClientError(Stage::send, errno, std::string("send: ") + std::strerror(errno));
  std::string got;
  char buf[4096];
  while (got.find('\n') == std::string::npos) {
    pollfd pfd{sock.fd, POLLIN, 0};
    const int ready = ::poll(&pfd, 1, remaining_ms(deadline));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0)
      throw ControlClientError(Stage::receive, ETIMEDOUT, "no reply within " + std::to_string(timeout.count()) + " ms");
    const ssize_t n = ::recv(sock.fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (n <= 0) throw ControlClientError(Stage::receive, n < 0 ? errno : ECONNRESET, "connection closed without a reply");
    got.append(buf, static_cast<std::size_t>(n));
  }
  const auto nl = got.find('\n');
  const ControlResponse header = parse_response(std::string_view(got).substr(0, nl));
  if (!header.ok) throw Error(ErrorKind::protocol, "subscribe refused: " + header.error);
  Subscription s;
  s.header = got.substr(0, nl);
  s.pending = got.substr(nl + 1);
  s.fd = sock.fd;
  sock.fd = -1;
  return s;
}

std::string send_request(const std::string& socket_path, std::string_view request,
                         std::chrono::milliseconds timeout) {
  using Stage = ControlClientError::Stage;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  Fd sock{connect_control(socket_path)};

  std::string line(request);
  line += '\n';
  std::string_view rest = line;
  while (!rest.empty()) {
    pollfd pfd{sock.fd, POLLOUT, 0};
    if (::poll(&pfd, 1, remaining_ms(deadline)) <= 0) {
      throw ControlClientError(Stage::send, ETIMEDOUT, "timed out sending the request");
    }
    const ssize_t n = ::send(sock.fd, rest.data(), rest.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (n < 0 && (errno == EPIPE || errno == ECONNRESET))
      break;  // the server closed early: read its reply
    if (n < 0)
      throw ControlClientError(Stage::send, errno, std::string("send: ") + std::strerror(errno));
    rest.remove_prefix(static_cast<std::size_t>(n));
  }
  ::shutdown(sock.fd, SHUT_WR);

  std::string reply;
  char buf[4096];
  for (;;) {
    pollfd pfd{sock.fd, POLLIN, 0};
    const int ready = ::poll(&pfd, 1, remaining_ms(deadline));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) {
      throw ControlClientError(Stage::receive, ETIMEDOUT,
                               "no reply within " + std::to_string(timeout.count()) + " ms");
    }
    const ssize_t n = ::recv(sock.fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (n < 0 && errno == ECONNRESET) break;  // the server closed: what it sent is all there is
    if (n < 0)
      throw ControlClientError(Stage::receive, errno, std::string("recv: ") + std::strerror(errno));
    if (n == 0) break;
    reply.append(buf, static_cast<std::size_t>(n));
    if (reply.find('\n') != std::string::npos) break;
  }
  const auto nl = reply.find('\n');
  if (nl != std::string::npos) reply.resize(nl);
  if (reply.empty())
    throw ControlClientError(Stage::receive, ECONNRESET, "connection closed without a reply");
  return reply;
}

}  // namespace teleop::daemon
