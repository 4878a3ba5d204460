// The subscribe stream (telemetry_stream.hpp): a window keeps each quantity's min, max and last
// value; a dropped sample leaves its window short; a subscriber that falls behind skips and
// counts; over the control socket a subscriber that does not read costs only its own lines.
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "teleop/daemon/control_client.hpp"
#include "teleop/daemon/control_protocol.hpp"
#include "teleop/daemon/control_server.hpp"
#include "teleop/daemon/latency_histogram.hpp"
#include "teleop/daemon/telemetry_stream.hpp"

namespace teleop::daemon {
namespace {

CycleSample sample(std::uint64_t cycle, double tank) {
  CycleSample s;
  s.cycle = cycle;
  s.time_ns = static_cast<std::int64_t>(cycle) * 1'000'000;
  s.state = RunState::running;
  s.joints = 2;
  s.tank = tank;
  s.desired_energy = 0.1;
  s.master_position = {0.01 * static_cast<double>(cycle), -1.0};
  s.slave_position = {0.0, -1.0};
  s.damper_extracted = 1e-3 * static_cast<double>(cycle);  // 1 mJ per 1 ms: 1 W
  s.wakeup_latency_ns = 20'000;
  return s;
}

std::vector<std::string> read_all(TelemetryStream& stream, StreamCursor& cursor) {
  std::string out;
  (void)stream.read(cursor, out, 1 << 20);
  std::vector<std::string> lines;
  std::size_t pos = 0, nl;
  while ((nl = out.find('\n', pos)) != std::string::npos) {
    lines.push_back(out.substr(pos, nl - pos));
    pos = nl + 1;
  }
  return lines;
}

bool has(const std::string& line, const std::string& part) { return line.find(part) != std::string::npos; }

TEST(TelemetryStream, AWindowKeepsTheSpikeAsItsMaxAndTheLastValue) {
  TelemetryStream stream(StreamOptions{.window_cycles = 10, .capacity = 16});
  StreamCursor cursor = stream.subscribe();
  for (std::uint64_t c = 0; c < 10; ++c) stream.add(sample(c, c == 4 ? 5.0 : 0.5 + 0.01 * static_cast<double>(c)), 0);
  const auto lines = read_all(stream, cursor);
  ASSERT_EQ(lines.size(), 1u);
  const std::string& w = lines[0];
  EXPECT_TRUE(has(w, "\"cycle\":[0,9],\"samples\":10,")) << w;
  // min 0.5 (cycle 0), max the spike of cycle 4, last cycle 9's.
  EXPECT_TRUE(has(w, "\"tank\":[0.5,5,0.59]")) << w;
  // Per joint: master position ramps 0 .. 0.09; the error is master - slave.
  EXPECT_TRUE(has(w, "\"master_position\":[[0,0.09,0.09],[-1,-1,-1]]")) << w;
  EXPECT_TRUE(has(w, "\"position_error\":[[0,0.09,0.09],[0,0,0]]")) << w;
  // The damper's power from the difference of its cumulative energy: 1 mJ per ms after the first.
  double p_min = -1, p_max = -1, p_last = -1;
  ASSERT_EQ(std::sscanf(w.c_str() + w.find("\"damper_power\":["), "\"damper_power\":[%lf,%lf,%lf]", &p_min, &p_max,
                        &p_last), 3) << w;
  EXPECT_EQ(p_min, 0.0);  // the first sample has no previous one
  EXPECT_NEAR(p_max, 1.0, 1e-12);
  EXPECT_NEAR(p_last, 1.0, 1e-12);
  EXPECT_TRUE(has(w, "\"wakeup_us\":[20,20,20]")) << w;
  EXPECT_TRUE(has(w, "\"skipped\":0}")) << w;
}

TEST(TelemetryStream, ADroppedSampleLeavesItsWindowShortNeverShifted) {
  TelemetryStream stream(StreamOptions{.window_cycles = 10, .capacity = 16});
  StreamCursor cursor = stream.subscribe();
  for (std::uint64_t c = 0; c < 20; ++c) {
    if (c == 5) continue;  // the ring dropped it
    stream.add(sample(c, 1.0), c > 5 ? 1 : 0);
  }
  const auto lines = read_all(stream, cursor);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_TRUE(has(lines[0], "\"cycle\":[0,9],\"samples\":9,")) << lines[0];
  EXPECT_TRUE(has(lines[0], "\"ring_dropped\":1,")) << lines[0];
  EXPECT_TRUE(has(lines[1], "\"cycle\":[10,19],\"samples\":10,")) << lines[1];
}

TEST(TelemetryStream, ASubscriberThatFallsBehindSkipsAndCounts) {
  TelemetryStream stream(StreamOptions{.window_cycles = 1, .capacity = 4});
  StreamCursor slow = stream.subscribe();
  for (std::uint64_t c = 0; c < 10; ++c) stream.add(sample(c, 1.0), 0);
  const auto lines = read_all(stream, slow);
  ASSERT_EQ(lines.size(), 4u);  // only the ring's four newest are left
  EXPECT_TRUE(has(lines.front(), "\"cycle\":[6,6]")) << lines.front();
  for (const auto& l : lines) EXPECT_TRUE(has(l, "\"skipped\":6}")) << l;
  // A new subscriber starts with what the ring holds, nothing skipped.
  StreamCursor late = stream.subscribe();
  const auto again = read_all(stream, late);
  ASSERT_EQ(again.size(), 4u);
  EXPECT_TRUE(has(again.back(), "\"skipped\":0}"));
  EXPECT_EQ(stream.published(), 10u);
}

TEST(TelemetryStream, HistogramLineHasTheNonEmptyBuckets) {
  TelemetryStream stream;
  StreamCursor cursor = stream.subscribe();
  LatencyHistogram h;
  h.record(20'500);
  h.record(20'700);
  h.record(1'500'000'000);  // past the last bucket: its edge is the max seen
  stream.add_histogram(h, 3'000'000'000);
  const auto lines = read_all(stream, cursor);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "{\"type\":\"histogram\",\"t\":3,\"samples\":3,\"wakeup_us\":[[21,2],[1.5e+06,1]],\"skipped\":0}");
}

// --- over the control socket ---

class NoApi : public ControlApi {
 public:
  StatusSnapshot status() override { return {}; }
  CommandResult stop() override { return {true, ""}; }
  CommandResult enable() override { return {true, ""}; }
  CommandResult set(const std::string&, const std::string&) override { return {false, "no"}; }
  std::vector<TunableInfo> tunables() override { return {}; }
};

int connect_raw(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path.c_str());
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// Reads what arrives within `ms`; empty on EOF.
std::string read_for(int fd, int ms) {
  std::string got;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
  char buf[65536];
  while (std::chrono::steady_clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 20) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  return got;
}

class StreamServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = std::filesystem::temp_directory_path() / ("teleop-stream-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    options.socket_path = (dir / "teleopd.sock").string();
    options.stream = &stream;
  }
  void TearDown() override { std::filesystem::remove_all(dir); }
  std::filesystem::path dir;
  TelemetryStream stream{StreamOptions{.window_cycles = 1, .capacity = 64}};
  ControlServerOptions options;
  NoApi api;
};

TEST_F(StreamServerTest, SubscribeGetsTheHeaderThenEveryLine) {
  ControlServer server(api, options);
  Subscription sub = subscribe(options.socket_path);
  EXPECT_EQ(sub.header, "{\"ok\":true,\"stream\":\"telemetry\",\"window_cycles\":1,\"capacity\":64}");
  for (std::uint64_t c = 0; c < 5; ++c) stream.add(sample(c, 1.0), 0);
  const std::string got = sub.pending + read_for(sub.fd, 300);
  std::size_t lines = 0;
  for (const char ch : got) lines += ch == '\n';
  EXPECT_EQ(lines, 5u) << got;
  ::close(sub.fd);
}

TEST_F(StreamServerTest, SubscribersBeyondTheLimitAreRefusedWithTheReason) {
  options.max_subscribers = 1;
  ControlServer server(api, options);
  Subscription first = subscribe(options.socket_path);
  try {
    (void)subscribe(options.socket_path);
    ADD_FAILURE() << "a second subscriber was admitted";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "subscribe refused: busy: 1 subscribers already, at most 1");
  }
  ::close(first.fd);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  Subscription again = subscribe(options.socket_path);  // the slot came back with the close
  ::close(again.fd);
}

TEST_F(StreamServerTest, ASubscriberThatDoesNotReadCostsOnlyItsOwnLines) {
  // A ring that holds the whole test: the reader never falls behind it, however slow this host.
  TelemetryStream big{StreamOptions{.window_cycles = 1, .capacity = 4096}};
  options.stream = &big;
  options.subscriber_buffer = 4096;
  options.subscriber_stall = std::chrono::milliseconds(500);
  ControlServer server(api, options);
  const int stalled = connect_raw(options.socket_path);
  ASSERT_GE(stalled, 0);
  const int small = 1024;
  ::setsockopt(stalled, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  ASSERT_EQ(::send(stalled, "subscribe\n", 10, MSG_NOSIGNAL), 10);
  Subscription reader = subscribe(options.socket_path);
  // Far more than the stalled one's buffers hold; the reader takes all of it as it comes.
  std::string got = reader.pending;
  for (std::uint64_t c = 0; c < 2000; ++c) {
    big.add(sample(c, 1.0), 0);
    if (c % 20 == 19) got += read_for(reader.fd, 5);
  }
  got += read_for(reader.fd, 500);
  std::size_t lines = 0;
  for (const char ch : got) lines += ch == '\n';
  EXPECT_EQ(lines, 2000u);
  EXPECT_TRUE(got.ends_with("\"cycle\":[1999,1999]") || got.find("\"cycle\":[1999,1999]") != std::string::npos);
  EXPECT_TRUE(got.ends_with(",\"skipped\":0}\n")) << "the reader skipped lines";
  // The stalled one is dropped once it took nothing for subscriber_stall: its read sees the end.
  // Without reading (a read would be progress): the server's close shows as POLLRDHUP even with
  // data still queued. At most 10 s on a loaded host.
  bool closed = false;
  for (int i = 0; i < 1000 && !closed; ++i) {
    pollfd p{stalled, POLLRDHUP, 0};
    closed = ::poll(&p, 1, 10) > 0 && (p.revents & POLLRDHUP) != 0;
  }
  EXPECT_TRUE(closed) << "the stalled subscriber is still connected";
  std::string rest;
  char buf[65536];
  ssize_t n;
  while ((n = ::recv(stalled, buf, sizeof buf, MSG_DONTWAIT)) > 0) rest.append(buf, static_cast<std::size_t>(n));
  EXPECT_LT(rest.size(), 64u * 1024) << "more than its buffers were queued for it";
  ::close(stalled);
  ::close(reader.fd);
}

// --- the client's side of tunables ---

TEST(ControlProtocol, TunablesRoundTripThroughTheClientParser) {
  const TunableInfo t{.key = "passivity.friction.coulomb", .unit = "N or N·m", .min = 0, .max = 1e4,
                      .magnitude = false, .per_joint = true, .is_switch = false, .what = "b_c \"of\" the slave",
                      .values = {0.1, 0.25}};
  const std::string json = tunables_json({t});
  const auto back = parse_tunables(json);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].key, t.key);
  EXPECT_EQ(back[0].unit, t.unit);
  EXPECT_EQ(back[0].what, t.what);
  EXPECT_EQ(back[0].max, 1e4);
  EXPECT_TRUE(back[0].per_joint);
  EXPECT_EQ(back[0].values, t.values);
  EXPECT_THROW((void)parse_tunables("{\"ok\":true}"), Error);
  EXPECT_EQ(response_string("{\"ok\":true,\"last_stop_file\":\"/var/x.csv\"}", "last_stop_file"), "/var/x.csv");
  EXPECT_EQ(response_string("{\"ok\":true}", "last_stop_file"), std::nullopt);
  EXPECT_EQ(response_string("not json", "last_stop_file"), std::nullopt);
}

}  // namespace
}  // namespace teleop::daemon
