#include <gtest/gtest.h>

#include "teleop/json.hpp"
#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include "teleop/daemon/control_client.hpp"
#include "teleop/daemon/control_server.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {
namespace {

class FakeApi : public ControlApi {
 public:
  StatusSnapshot status() override {
    std::lock_guard lock(mutex);
    ++status_calls;
    return snapshot;
  }
  CommandResult stop() override {
    std::lock_guard lock(mutex);
    ++stop_calls;
    last_stop = std::chrono::steady_clock::now();
    return {true, "safe stop requested"};
  }
  CommandResult enable() override {
    std::lock_guard lock(mutex);
    ++enable_calls;
    if (refuse_enable) return {false, "drive master/0 in fault: clear it first"};
    return {true, "enabling"};
  }
  CommandResult engage(bool engage) override {
    std::lock_guard lock(mutex);
    engage_requests += engage ? "+" : "-";
    return {true, engage ? "engaging" : "disengaging"};
  }
  CommandResult clutch(bool clutch) override {
    std::lock_guard lock(mutex);
    clutch_requests += clutch ? "+" : "-";
    return {true, clutch ? "clutched" : "released"};
  }
  CommandResult set(const std::string& key, const std::string& value) override {
    std::lock_guard lock(mutex);
    last_key = key;
    last_value = value;
    if (key == "throw") throw std::runtime_error("boom");
    if (key != "damping") return {false, "unknown key '" + key + "'"};
    return {true, key + " = " + value};
  }
  std::vector<TunableInfo> tunables() override {
    TunableInfo t{.key = "damping", .unit = "N·s/m", .min = 0, .max = 10, .magnitude = false, .per_joint = true,
                  .is_switch = false, .what = "a \"quoted\" gain", .values = {1.5, 2}};
    return {t};
  }

  std::mutex mutex;
  StatusSnapshot snapshot;
  int status_calls = 0, stop_calls = 0, enable_calls = 0;
  bool refuse_enable = false;
  std::string engage_requests;  // + per engage, - per disengage, in order
  std::string clutch_requests;  // + per clutch on, - per clutch off
  std::string last_key, last_value;
  std::chrono::steady_clock::time_point last_stop;
};

StatusSnapshot example_status() {
  StatusSnapshot s;
  s.state = RunState::safe_stop;
  s.state_cause = "feedback lost: slave/0 \"TPDO1\"";
  s.last_stop_file = "/var/log/teleopd/last-stop.csv";
  s.station = StationState::aligning;
  s.station_cause = StationCause::command;
  s.rate_hz = 1000;
  s.cycles = 123456;
  s.wakeup_latency = {3, 12, 40, 55.5, 123456};
  s.compute_time = {20, 30, 35, 41.25, 123456};
  s.missed_feedback = 7;
  s.overruns = 2;
  s.telemetry_dropped = 1;
  s.tank = 1.5;
  s.reclaimed = 0.25;
  s.damper_extracted = 0.125;
  s.injected_master = 0.5;
  s.injected_slave = 0.75;
  return s;
}

// --- protocol, without a socket ---

TEST(ControlProtocol, StatusJsonHasEveryField) {
  EXPECT_EQ(status_json(example_status()),
            "{\"ok\":true,\"state\":\"safe_stop\",\"state_cause\":\"feedback lost: slave/0 "
            "\\\"TPDO1\\\"\","
            "\"station\":\"aligning\",\"station_cause\":\"teleopctl\","
            "\"last_stop_file\":\"/var/log/teleopd/last-stop.csv\","
            "\"rate_hz\":1000,\"cycles\":123456,"
            "\"wakeup_latency\":{\"p50_us\":3,\"p99_us\":12,\"p999_us\":40,\"max_us\":55.5,"
            "\"samples\":123456},"
            "\"compute_time\":{\"p50_us\":20,\"p99_us\":30,\"p999_us\":35,\"max_us\":41.25,"
            "\"samples\":123456},"
            "\"missed_feedback\":7,\"overruns\":2,\"telemetry_dropped\":1,\"tank\":1.5,"
            "\"reclaimed\":0.25,"
            "\"damper_extracted\":0.125,\"injected_master\":0.5,\"injected_slave\":0.75}");
}

TEST(ControlProtocol, StatusJsonRoundTripsThroughTheClientParser) {
  StatusSnapshot s = example_status();
  s.tank = std::numeric_limits<double>::infinity();  // written as null, read back as NaN
  const ControlResponse r = parse_response(status_json(s));
  ASSERT_TRUE(r.ok);
  ASSERT_TRUE(r.status.has_value());
  EXPECT_EQ(r.status->state, RunState::safe_stop);
  EXPECT_EQ(r.status->state_cause, s.state_cause);
  EXPECT_EQ(r.status->last_stop_file, s.last_stop_file);
  EXPECT_EQ(r.status->station, StationState::aligning);
  EXPECT_EQ(r.status->station_cause, StationCause::command);
  EXPECT_EQ(r.status->cycles, 123456u);
  EXPECT_DOUBLE_EQ(r.status->wakeup_latency.max_us, 55.5);
  EXPECT_EQ(r.status->compute_time.samples, 123456u);
  EXPECT_EQ(r.status->missed_feedback, 7u);
  EXPECT_TRUE(std::isnan(r.status->tank));
  EXPECT_DOUBLE_EQ(r.status->injected_slave, 0.75);
}

// The dead-man input in status: sent only when there is one, read back, shown by teleopctl; and
// teleopctl engage refused while it is released or lost, with the reason.
TEST(ControlProtocol, TheDeadmanInputInStatusAndTheEngageRefusal) {
  StatusSnapshot s = example_status();
  EXPECT_EQ(status_json(s).find("deadman"), std::string::npos) << "no input configured: no field";
  s.deadman = InputState::released;
  s.station = StationState::disengaged;
  s.station_cause = StationCause::deadman_released;
  const ControlResponse r = parse_response(status_json(s));
  ASSERT_TRUE(r.status.has_value());
  EXPECT_EQ(r.status->deadman, InputState::released);
  EXPECT_EQ(r.status->station_cause, StationCause::deadman_released);
  const std::string shown = render_status(*r.status);
  EXPECT_NE(shown.find("disengaged (dead-man input released)"), std::string::npos) << shown;
  EXPECT_NE(shown.find("dead-man input:    released"), std::string::npos) << shown;
  EXPECT_STREQ(engage_refusal(InputState::released),
               "engage refused: the dead-man input is released (press it: the station engages by itself)");
  EXPECT_NE(std::string(engage_refusal(InputState::lost)).find("lost"), std::string::npos);
  EXPECT_EQ(engage_refusal(InputState::pressed), nullptr);
  EXPECT_EQ(engage_refusal(InputState::none), nullptr);
}

TEST(ControlProtocol, Dispatch) {
  FakeApi api;
  EXPECT_EQ(handle_request(api, "stop"), "{\"ok\":true,\"message\":\"safe stop requested\"}");
  EXPECT_EQ(handle_request(api, "  enable\r"), "{\"ok\":true,\"message\":\"enabling\"}");
  EXPECT_EQ(handle_request(api, "set damping 12.5"),
            "{\"ok\":true,\"message\":\"damping = 12.5\"}");
  EXPECT_EQ(handle_request(api, "set  note   a b  c "),
            "{\"ok\":false,\"error\":\"unknown key 'note'\"}");
  EXPECT_EQ(api.last_value, "a b  c");  // VALUE is the rest of the line
  EXPECT_EQ(api.stop_calls, 1);
  EXPECT_EQ(api.enable_calls, 1);
  EXPECT_EQ(handle_request(api, "engage"), "{\"ok\":true,\"message\":\"engaging\"}");
  EXPECT_EQ(handle_request(api, "disengage"), "{\"ok\":true,\"message\":\"disengaging\"}");
  EXPECT_EQ(handle_request(api, "engage now"), "{\"ok\":false,\"error\":\"engage takes no arguments\"}");
  EXPECT_EQ(api.engage_requests, "+-");
  EXPECT_EQ(handle_request(api, "clutch on"), "{\"ok\":true,\"message\":\"clutched\"}");
  EXPECT_EQ(handle_request(api, "clutch  off "), "{\"ok\":true,\"message\":\"released\"}");
  EXPECT_EQ(handle_request(api, "clutch"), "{\"ok\":false,\"error\":\"usage: clutch on|off\"}");
  EXPECT_EQ(handle_request(api, "clutch maybe"), "{\"ok\":false,\"error\":\"usage: clutch on|off\"}");
  EXPECT_EQ(api.clutch_requests, "+-");
  api.refuse_enable = true;
  EXPECT_EQ(handle_request(api, "enable"),
            "{\"ok\":false,\"error\":\"drive master/0 in fault: clear it first\"}");
}

TEST(ControlProtocol, MalformedRequests) {
  FakeApi api;
  EXPECT_EQ(handle_request(api, ""),
            "{\"ok\":false,\"error\":\"empty request (expected status, stop, enable, engage, "
            "disengage, clutch on|off, tare, set KEY VALUE, tunables or subscribe)\"}");
  EXPECT_EQ(handle_request(api, "launch rockets"),
            "{\"ok\":false,\"error\":\"unknown command 'launch' (expected status, stop, enable, "
            "engage, disengage, clutch on|off, tare, set KEY VALUE, tunables or subscribe)\"}");
  EXPECT_EQ(handle_request(api, "set damping"),
            "{\"ok\":false,\"error\":\"usage: set KEY VALUE\"}");
  EXPECT_EQ(handle_request(api, "set"), "{\"ok\":false,\"error\":\"usage: set KEY VALUE\"}");
  EXPECT_EQ(handle_request(api, "stop now"),
            "{\"ok\":false,\"error\":\"stop takes no arguments\"}");
  EXPECT_EQ(handle_request(api, "set throw 1"),
            "{\"ok\":false,\"error\":\"internal error: boom\"}");
  EXPECT_EQ(api.stop_calls, 0);
  EXPECT_EQ(json::quote("a\x01\n"), "\"a\\u0001\\n\"");
}

TEST(ControlProtocol, AccessPolicy) {
  AccessPolicy policy;
  policy.allow_gid = 990;
  policy.allow_uid = 1234;
  EXPECT_EQ(check_access({1, 0, 0, {}}, policy), "");               // root
  EXPECT_EQ(check_access({1, 1234, 1234, {}}, policy), "");         // the daemon's user
  EXPECT_EQ(check_access({1, 1000, 990, {}}, policy), "");          // primary group
  EXPECT_EQ(check_access({1, 1000, 1000, {27, 990}}, policy), "");  // supplementary group
  EXPECT_EQ(check_access({1, 1000, 1000, {27}}, policy),
            "permission denied: uid 1000 is not root and not in group teleopd");
  policy.allow_root = false;
  EXPECT_NE(check_access({1, 0, 0, {}}, policy), "");
}

TEST(ControlProtocol, ParseResponseRejectsGarbage) {
  EXPECT_THROW((void)parse_response("not json"), Error);
  EXPECT_THROW((void)parse_response("{\"message\":\"x\"}"), Error);
  EXPECT_THROW((void)parse_response("{\"ok\":true,\"state\":\"flying\"}"), Error);
  const ControlResponse r = parse_response("{\"ok\":false,\"error\":\"no\\\"pe\"}");
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.error, "no\"pe");
}

// --- over a real socket ---

class ControlServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = std::filesystem::temp_directory_path() / ("teleop-ctl-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    // The server creates the missing parent directory itself.
    options.socket_path = (dir / "run" / "teleopd.sock").string();
    options.client_timeout = std::chrono::milliseconds(300);
    api.snapshot = example_status();
  }
  void TearDown() override { std::filesystem::remove_all(dir); }

  std::filesystem::path dir;
  ControlServerOptions options;
  FakeApi api;
};

TEST_F(ControlServerTest, RoundTrip) {
  ControlServer server(api, options);
  struct stat st {};
  ASSERT_EQ(::stat(options.socket_path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0660u);

  const ControlResponse status = parse_response(send_request(options.socket_path, "status"));
  ASSERT_TRUE(status.ok);
  ASSERT_TRUE(status.status);
  EXPECT_EQ(status.status->state, RunState::safe_stop);
  EXPECT_EQ(status.status->cycles, 123456u);

  EXPECT_EQ(send_request(options.socket_path, "stop"),
            "{\"ok\":true,\"message\":\"safe stop requested\"}");
  EXPECT_EQ(send_request(options.socket_path, "enable"), "{\"ok\":true,\"message\":\"enabling\"}");
  EXPECT_EQ(send_request(options.socket_path, "set damping 3"),
            "{\"ok\":true,\"message\":\"damping = 3\"}");
  EXPECT_EQ(send_request(options.socket_path, "bogus"),
            "{\"ok\":false,\"error\":\"unknown command 'bogus' (expected status, stop, enable, "
            "engage, disengage, clutch on|off, tare, set KEY VALUE, tunables or subscribe)\"}");
  {
    std::lock_guard lock(api.mutex);
    EXPECT_EQ(api.stop_calls, 1);
    EXPECT_EQ(api.enable_calls, 1);
    EXPECT_EQ(api.last_key, "damping");
  }
  server.stop();
  EXPECT_FALSE(std::filesystem::exists(options.socket_path));  // removed on stop
  try {
    (void)send_request(options.socket_path, "status");
    FAIL() << "connected to a stopped server";
  } catch (const ControlClientError& e) {
    EXPECT_EQ(e.stage(), ControlClientError::Stage::connect);
    EXPECT_EQ(e.error(), ENOENT);
  }
}

TEST_F(ControlServerTest, RefusesPeersOutsideThePolicy) {
  options.allow_root = false;
  options.allow_own_uid = false;
  options.group = "";  // nobody is allowed
  ControlServer server(api, options);
  const ControlResponse r = parse_response(send_request(options.socket_path, "stop"));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("permission denied: uid"), std::string::npos) << r.error;
  std::lock_guard lock(api.mutex);
  EXPECT_EQ(api.stop_calls, 0);
}

// A client connected to the server's socket; -1 if the connect failed.
int connect_to(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, path.c_str());
  if (fd >= 0 && ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0) return fd;
  if (fd >= 0) ::close(fd);
  return -1;
}

// What the server sent, up to its '\n' or its close, waiting at most `timeout`.
std::string read_reply(int fd, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::string out;
  char buf[512];
  while (out.find('\n') == std::string::npos) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    pollfd pfd{fd, POLLIN, 0};
    if (left.count() <= 0 || ::poll(&pfd, 1, static_cast<int>(left.count())) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

TEST_F(ControlServerTest, StuckClientTimesOutAndOthersAreServed) {
  ControlServer server(api, options);
  const int stuck = connect_to(options.socket_path);
  ASSERT_GE(stuck, 0);
  ASSERT_EQ(::send(stuck, "sta", 3, 0), 3);  // no newline, and nothing more
  const auto t0 = std::chrono::steady_clock::now();
  const std::string reply = send_request(options.socket_path, "status", std::chrono::seconds(5));
  // Not after the stuck one's 300 ms: beside it.
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(150));
  EXPECT_TRUE(parse_response(reply).ok);
  char buf[256] = {};
  const ssize_t n = ::recv(stuck, buf, sizeof buf - 1, 0);
  ASSERT_GT(n, 0);
  EXPECT_EQ(std::string(buf), "{\"ok\":false,\"error\":\"timeout: no complete request line\"}\n");
  ::close(stuck);
}

// The operator's stop never waits behind other clients: 20 connections that send nothing (and
// would each hold a one-at-a-time server for its whole client_timeout, 5 s here) are open while
// stops are sent. Latency: from the start of send_request to the ControlApi's stop() call.
TEST_F(ControlServerTest, TwentySilentClientsDoNotDelayAStop) {
  options.client_timeout = std::chrono::seconds(5);
  ControlServer server(api, options);
  std::vector<int> silent;
  for (int i = 0; i < 20; ++i) {
    silent.push_back(connect_to(options.socket_path));
    ASSERT_GE(silent.back(), 0);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // all accepted and waiting
  std::vector<double> latency_ms, round_trip_ms;
  for (int i = 0; i < 20; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string reply = send_request(options.socket_path, "stop", std::chrono::seconds(5));
    const auto t1 = std::chrono::steady_clock::now();
    EXPECT_EQ(reply, "{\"ok\":true,\"message\":\"safe stop requested\"}");
    std::lock_guard lock(api.mutex);
    EXPECT_EQ(api.stop_calls, i + 1);
    latency_ms.push_back(ms_between(t0, api.last_stop));
    round_trip_ms.push_back(ms_between(t0, t1));
  }
  std::sort(latency_ms.begin(), latency_ms.end());
  std::sort(round_trip_ms.begin(), round_trip_ms.end());
  std::printf("stop with 20 silent clients connected, 20 requests: request to stop() median %.3f ms, max %.3f ms; "
              "round trip median %.3f ms, max %.3f ms (bound 100 ms)\n",
              latency_ms[10], latency_ms.back(), round_trip_ms[10], round_trip_ms.back());
  EXPECT_LT(latency_ms.back(), 100.0);
  EXPECT_LT(round_trip_ms.back(), 100.0);
  // The silent ones were served too, not dropped: still connected, no reply yet.
  for (const int fd : silent) {
    char c = 0;
    const ssize_t n = ::recv(fd, &c, 1, MSG_DONTWAIT);
    const int err = errno;
    EXPECT_EQ(n, -1);
    EXPECT_EQ(err, EAGAIN);
    ::close(fd);
  }
}

// SO_PEERCRED at accept: a refused peer hears so at once, without sending anything (a check after
// the request would wait for the line, and time out).
TEST_F(ControlServerTest, CredentialsAreCheckedAtAcceptBeforeReading) {
  options.allow_root = false;
  options.allow_own_uid = false;
  options.group = "";
  options.client_timeout = std::chrono::seconds(5);
  ControlServer server(api, options);
  const auto t0 = std::chrono::steady_clock::now();
  const int fd = connect_to(options.socket_path);
  ASSERT_GE(fd, 0);
  const std::string reply = read_reply(fd, std::chrono::seconds(2));
  const double ms = ms_between(t0, std::chrono::steady_clock::now());
  EXPECT_NE(reply.find("permission denied: uid"), std::string::npos) << reply;
  EXPECT_LT(ms, 500.0) << "the refusal came after " << ms << " ms";
  ::close(fd);
}

TEST_F(ControlServerTest, WithEverySlotTakenTheOldestSilentClientMakesRoom) {
  options.max_clients = 4;
  options.client_timeout = std::chrono::seconds(5);
  ControlServer server(api, options);
  std::vector<int> silent;
  for (int i = 0; i < 4; ++i) {
    silent.push_back(connect_to(options.socket_path));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // accepted in this order
  }
  EXPECT_TRUE(parse_response(send_request(options.socket_path, "status", std::chrono::seconds(1))).ok);
  EXPECT_EQ(read_reply(silent[0], std::chrono::seconds(1)),
            "{\"ok\":false,\"error\":\"dropped: too many connections, and this one sent nothing\"}\n");
  char c = 0;
  EXPECT_EQ(::recv(silent[1], &c, 1, MSG_DONTWAIT), -1);  // the others still wait
  for (const int fd : silent) ::close(fd);
}

// Out of file descriptors: the server neither spins on the connection it cannot accept nor stays
// stuck once descriptors are back. The process's descriptors are used up here, after the
// client sockets were made (connect needs none).
TEST_F(ControlServerTest, OutOfFileDescriptorsNeitherSpinsNorStaysStuck) {
  options.client_timeout = std::chrono::milliseconds(1500);
  ControlServer server(api, options);
  const int silent = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  const int waiting = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(silent, 0);
  ASSERT_GE(waiting, 0);
  int highest = 0;
  if (DIR* d = ::opendir("/proc/self/fd")) {
    while (const dirent* e = ::readdir(d)) highest = std::max(highest, std::atoi(e->d_name));
    ::closedir(d);
  }
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_NOFILE, &old), 0);
  rlimit low = old;
  low.rlim_cur = static_cast<rlim_t>(highest + 8);
  ASSERT_EQ(::setrlimit(RLIMIT_NOFILE, &low), 0);
  std::vector<int> fillers;
  for (int fd; (fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC)) >= 0;) fillers.push_back(fd);
  ASSERT_EQ(errno, EMFILE);

  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, options.socket_path.c_str());
  const auto* sa = reinterpret_cast<const sockaddr*>(&addr);
  ASSERT_EQ(::connect(silent, sa, sizeof addr), 0);  // accepted on the server's spare descriptor
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ(::connect(waiting, sa, sizeof addr), 0);  // cannot be accepted while `silent` holds it
  ASSERT_EQ(::send(waiting, "status\n", 7, MSG_NOSIGNAL), 7);
  rusage before{}, after{};
  ::getrusage(RUSAGE_SELF, &before);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ::getrusage(RUSAGE_SELF, &after);
  auto cpu_ms = [](const rusage& r) {
    return (static_cast<double>(r.ru_utime.tv_sec + r.ru_stime.tv_sec) * 1e3 +
            static_cast<double>(r.ru_utime.tv_usec + r.ru_stime.tv_usec) * 1e-3);
  };
  const double burnt = cpu_ms(after) - cpu_ms(before);
  // The silent client's timeout frees a descriptor: then the waiting one is served.
  const std::string reply = read_reply(waiting, std::chrono::seconds(3));
  for (const int fd : fillers) ::close(fd);
  ::setrlimit(RLIMIT_NOFILE, &old);
  std::printf("out of descriptors for 500 ms with a connection pending: %.1f ms of CPU (a spinning accept: ~500)\n",
              burnt);
  EXPECT_LT(burnt, 100.0);
  EXPECT_TRUE(parse_response(reply.substr(0, reply.find('\n'))).ok) << reply;
  EXPECT_EQ(read_reply(silent, std::chrono::seconds(1)),
            "{\"ok\":false,\"error\":\"timeout: no complete request line\"}\n");
  ::close(silent);
  ::close(waiting);
  // And served as usual afterwards.
  EXPECT_TRUE(parse_response(send_request(options.socket_path, "status", std::chrono::seconds(1))).ok);
}

TEST_F(ControlServerTest, StaleSocketIsReplacedLiveOneRefused) {
  {
    ControlServer first(api, options);
    EXPECT_THROW(ControlServer(api, options), std::system_error);  // the first one is listening
    EXPECT_TRUE(
        parse_response(send_request(options.socket_path, "status")).ok);  // and still served
  }
  // Leave a stale socket behind: bind without a server.
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, options.socket_path.c_str());
  ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0);
  ::close(fd);
  ASSERT_TRUE(std::filesystem::exists(options.socket_path));
  ControlServer third(api, options);
  EXPECT_TRUE(parse_response(send_request(options.socket_path, "status")).ok);
}

TEST_F(ControlServerTest, RefusesToReplaceARegularFile) {
  std::filesystem::create_directories(dir / "run");
  { std::ofstream(options.socket_path) << "precious"; }
  EXPECT_THROW(ControlServer(api, options), std::system_error);
  EXPECT_TRUE(std::filesystem::is_regular_file(options.socket_path));
}

}  // namespace
}  // namespace teleop::daemon
