// teleopctl: asks a running teleopd for its status or gives it a command over the control socket.
//
// Exit codes: 0 done, 1 the daemon refused (or answered with an error), 2 usage,
// 3 cannot talk to the daemon (socket missing, permission, no reply).
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <unistd.h>
#include <chrono>
#include <exception>
#include <optional>
#include <thread>
#include <string>
#include <string_view>
#include <vector>

#include "teleop/daemon/control_client.hpp"
#include "teleop/daemon/control_protocol.hpp"
#include "teleop/error.hpp"
#include "teleop/json.hpp"
#include "view/view_server.hpp"

namespace {

using teleop::daemon::ControlClientError;

constexpr const char* kUsage =
    "usage: teleopctl [--socket PATH] [--json] [--timeout SECONDS] COMMAND\n"
    "commands:\n"
    "  status            state, timing and energy statistics\n"
    "  stop              safe stop now (zero torque, drives disabled)\n"
    "  enable            leave safe stop: drives back to operation enabled\n"
    "  engage            align the slave to the master, then track\n"
    "  disengage         hold the slave where it is, leave the master free\n"
    "  clutch on|off     on: hold the slave, free the master (while engaged); off: the\n"
    "                    slave goes on from where it holds, at the master's new offset\n"
    "  tare              zero the force sensor: its mean over a standstill window is\n"
    "                    subtracted; waits for the result (refused: exit 1)\n"
    "  set KEY VALUE     change a tunable parameter\n"
    "  tunables          the keys set takes: unit, range, value now\n"
    "  view [--listen HOST:PORT] [--allow-set] [--allow-remote]\n"
    "                    live plots in the browser (default 127.0.0.1:8321; read-only\n"
    "                    unless --allow-set; a non-loopback address needs --allow-remote)\n"
    "options:\n"
    "  --socket PATH     control socket (default /run/teleopd/teleopd.sock)\n"
    "  --json            print the daemon's JSON reply as it is\n"
    "  --timeout SECONDS give up waiting for the reply after this long (default 5)\n";

// Sends one request; on a socket failure prints why and returns nullopt (exit 3).
std::optional<teleop::daemon::ControlResponse> ask(const std::string& socket, const std::string& request,
                                                   std::chrono::milliseconds timeout, std::string* raw = nullptr);

// `tare`: the daemon starts it (or refuses at once); its result comes with a later status,
// when the status's tare sequence has grown past the one before the request.
int tare_command(const std::string& socket, std::chrono::milliseconds timeout, bool json) {
  const auto before = ask(socket, "status", timeout);
  if (!before) return 3;
  const std::uint64_t seen = before->status ? before->status->tare_sequence : 0;
  std::string raw;
  const auto started = ask(socket, "tare", timeout, &raw);
  if (!started) return 3;
  if (!started->ok) {
    if (json) std::printf("%s\n", raw.c_str());
    else std::fprintf(stderr, "teleopctl: tare: %s\n", started->error.c_str());
    return 1;
  }
  const auto give_up = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = ask(socket, "status", timeout);
    if (!now) return 3;
    if (now->status && now->status->tare_sequence > seen) {
      const auto& s = *now->status;
      if (json) {
        std::printf("{\"ok\":%s,\"message\":%s}\n", s.tare_applied ? "true" : "false",
                    teleop::json::quote(s.tare).c_str());
      } else {
        std::fprintf(s.tare_applied ? stdout : stderr, "%s\n", s.tare.c_str());
      }
      return s.tare_applied ? 0 : 1;
    }
  }
  std::fprintf(stderr, "teleopctl: tare: no result within the timeout (--timeout)\n");
  return 3;
}

int usage_error(const std::string& what) {
  std::fprintf(stderr, "teleopctl: %s\n%s", what.c_str(), kUsage);
  return 2;
}

// `tunables` as a table: key, value(s) now, range and unit.
std::string render_tunables(const std::string& reply) {
  const auto list = teleop::daemon::parse_tunables(reply);
  std::string out;
  char line[512];
  for (const auto& t : list) {
    std::string values;
    for (std::size_t i = 0; i < t.values.size(); ++i) {
      char v[32];
      if (t.is_switch) std::snprintf(v, sizeof v, "%s", t.values[i] != 0 ? "true" : "false");
      else std::snprintf(v, sizeof v, "%g", t.values[i]);
      values += (i ? ", " : "") + std::string(v);
    }
    std::string range = "true | false";
    if (!t.is_switch) {
      char r[96];
      std::snprintf(r, sizeof r, "%s[%g, %g] %s", t.magnitude ? "+-" : "", t.min, t.max, t.unit.c_str());
      range = r;
    }
    std::snprintf(line, sizeof line, "%-42s %-18s %s\n", (t.key + (t.per_joint ? "[i]" : "")).c_str(), values.c_str(),
                  range.c_str());
    out += line;
  }
  return out;
}

std::string hint(const ControlClientError& e) {
  if (e.stage() != ControlClientError::Stage::connect)
    return "is teleopd healthy? try journalctl -u teleopd";
  switch (e.error()) {
    case ENOENT:
      return "is teleopd running? (systemctl status teleopd)";
    case ECONNREFUSED:
      return "nothing listens there: is teleopd running? (the socket is stale)";
    case EACCES:
    case EPERM:
      return "permission: are you root or in group teleopd? (id -nG; log in again after usermod "
             "-aG)";
    default:
      return "is teleopd running?";
  }
}

// teleopctl view's own options, after the word view.
std::optional<teleop::daemon::ControlResponse> ask(const std::string& socket, const std::string& request,
                                                   std::chrono::milliseconds timeout, std::string* raw) {
  try {
    const std::string reply = teleop::daemon::send_request(socket, request, timeout);
    if (raw) *raw = reply;
    return teleop::daemon::parse_response(reply);
  } catch (const ControlClientError& e) {
    std::fprintf(stderr, "teleopctl: %s %s: %s\n  %s\n",
                 e.stage() == ControlClientError::Stage::connect ? "cannot connect to" : "no answer from",
                 socket.c_str(), e.what(), hint(e).c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "teleopctl: %s\n", e.what());
  }
  return std::nullopt;
}

int view_command(const std::string& socket, const std::vector<std::string>& words) {
  teleop::view::ViewOptions o;
  o.socket = socket;
  std::string listen = "127.0.0.1:8321";
  for (std::size_t i = 1; i < words.size(); ++i) {
    if (words[i] == "--allow-set") {
      o.allow_set = true;
    } else if (words[i] == "--allow-remote") {
      o.allow_remote = true;
    } else if (words[i] == "--listen" && i + 1 < words.size()) {
      listen = words[++i];
    } else {
      return usage_error("view: unknown argument '" + words[i] + "'");
    }
  }
  try {
    o.listen = teleop::view::parse_listen(listen);
    o.assets_dir = teleop::view::find_assets();
  } catch (const teleop::Error& e) {
    if (e.kind() == teleop::ErrorKind::usage) return usage_error(e.what());
    std::fprintf(stderr, "teleopctl view: %s\n", e.what());
    return 1;
  }
  o.dygraphs_dir = teleop::view::kDygraphsDir;
  if (::access((o.dygraphs_dir + "/dygraph.min.js").c_str(), R_OK) != 0) {
    std::fprintf(stderr, "teleopctl view: %s/dygraph.min.js: %s (apt install libjs-dygraphs)\n", o.dygraphs_dir.c_str(),
                 std::strerror(errno));
    return 1;
  }
  if (!o.listen.loopback) {
    if (!o.allow_remote) {
      return usage_error("view: --listen " + listen +
                         " is not a loopback address: anyone who reaches it sees the plots (and with --allow-set "
                         "changes the tunables); add --allow-remote to mean it");
    }
    std::fprintf(stderr, "teleopctl view: WARNING: listening on %s, not on the loopback: the view has no login; "
                 "whoever reaches this address sees it%s\n", listen.c_str(),
                 o.allow_set ? " and may change the tunables (--allow-set)" : "");
  }
  return teleop::view::run_view(o);
}

}  // namespace

int main(int argc, char** argv) {
  std::string socket = teleop::daemon::kDefaultControlSocket;
  bool json = false;
  double timeout_s = 5.0;
  std::vector<std::string> words;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (arg == "--json") {
      json = true;
    } else if (arg == "--socket" || arg == "--timeout") {
      if (i + 1 >= argc) return usage_error(std::string(arg) + " needs a value");
      const std::string value = argv[++i];
      if (arg == "--socket") {
        socket = value;
      } else {
        char* end = nullptr;
        timeout_s = std::strtod(value.c_str(), &end);
        if (end == value.c_str() || *end != '\0' || !(timeout_s > 0)) {
          return usage_error("--timeout wants a positive number of seconds, not '" + value + "'");
        }
      }
    } else if (arg.size() > 1 && arg[0] == '-' && words.empty()) {
      return usage_error("unknown option " + std::string(arg));
    } else {
      words.emplace_back(
          arg);  // after the command, everything is an argument (a VALUE may start with '-')
    }
  }
  if (words.empty()) return usage_error("no command");
  const std::string& cmd = words[0];
  if (cmd == "view") return view_command(socket, words);
  if (cmd == "tare") {
    if (words.size() != 1) return usage_error("tare takes no arguments");
    return tare_command(socket, std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000)), json);
  }
  if (cmd == "status" || cmd == "stop" || cmd == "enable" || cmd == "engage" || cmd == "disengage" ||
      cmd == "tunables") {
    if (words.size() != 1) return usage_error(cmd + " takes no arguments");
  } else if (cmd == "clutch") {
    if (words.size() != 2 || (words[1] != "on" && words[1] != "off")) return usage_error("clutch needs on or off");
  } else if (cmd == "set") {
    if (words.size() != 3) return usage_error("set needs KEY and VALUE");
  } else {
    return usage_error("unknown command '" + cmd + "'");
  }
  std::string request = cmd;
  for (std::size_t i = 1; i < words.size(); ++i) request += ' ' + words[i];

  std::string reply;
  try {
    reply = teleop::daemon::send_request(
        socket, request, std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000)));
  } catch (const ControlClientError& e) {
    const bool connecting = e.stage() == ControlClientError::Stage::connect;
    std::fprintf(stderr, "teleopctl: %s %s: %s\n  %s\n",
                 connecting ? "cannot connect to" : "no answer from", socket.c_str(), e.what(),
                 hint(e).c_str());
    return 3;
  }

  teleop::daemon::ControlResponse response;
  try {
    response = teleop::daemon::parse_response(reply);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "teleopctl: %s\n  reply: %s\n", e.what(), reply.c_str());
    return 3;
  }
  if (json) {
    std::printf("%s\n", reply.c_str());
  } else if (!response.ok) {
    std::fprintf(stderr, "teleopctl: %s: %s\n", cmd.c_str(), response.error.c_str());
  } else if (cmd == "tunables") {
    std::fputs(render_tunables(reply).c_str(), stdout);
  } else if (response.status) {
    std::fputs(teleop::daemon::render_status(*response.status).c_str(), stdout);
  } else {
    std::printf("%s\n", response.message.empty() ? "ok" : response.message.c_str());
  }
  return response.ok ? 0 : 1;
}
