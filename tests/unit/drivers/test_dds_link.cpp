// The master–slave DDS link (drivers/network/, issue 14) through the real Cyclone DDS: two links
// in this process (Cyclone's in-process path) and a peer process over loopback UDP
// (dds_link_peer), on a test-unique domain and partition with the loopback config of
// dds_link_test_env.hpp.
#include <dds/dds.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "dds_link_test_env.hpp"
#include "teleop/drivers/dds_link.hpp"
#include "teleop/error.hpp"

extern char** environ;

namespace teleop::drivers {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

DdsLinkSettings settings(LinkRole role, std::uint64_t hash = 0xC0FFEE) {
  DdsLinkSettings s;
  s.role = role;
  s.network.domain_id = test::test_domain_id();
  s.network.partition = test::test_partition();
  s.network.timeout_ms = 100;
  s.config_hash = hash;
  return s;
}

// Polls `done` every 0.5 ms for at most `limit`.
bool wait_for(const std::function<bool()>& done, std::chrono::milliseconds limit = 10s) {
  const auto end = Clock::now() + limit;
  while (Clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(500us);
  }
  return done();
}

bool discovered(const DdsLink& a, const DdsLink& b) {
  return wait_for([&] { return a.matched_peer_writers() == 2 && b.matched_peer_writers() == 2; });
}

StateMessage state(std::uint64_t seq, int joints = 2) {
  StateMessage m;
  m.sequence = seq;
  m.joints = static_cast<std::uint8_t>(joints);
  for (int j = 0; j < joints; ++j) {
    const auto i = static_cast<std::size_t>(j);
    m.position[i] = 0.001 * static_cast<double>(seq) + j;
    m.velocity[i] = -0.5 * j;
    m.effort[i] = 3.0 + j;
  }
  return m;
}

class DdsLinkTest : public testing::Test {
 protected:
  void SetUp() override { test::use_loopback_dds(); }
};

TEST(NetworkSettings, TopicNamesFollowRos2AndPrefixesAreChecked) {
  NetworkSettings s;
  EXPECT_EQ(state_topic(s, LinkRole::master), "rt/teleopd/master/state");
  EXPECT_EQ(energy_topic(s, LinkRole::slave), "rt/teleopd/slave/energy");
  s.topic_prefix = "lab_a/arm2";
  EXPECT_EQ(state_topic(s, LinkRole::slave), "rt/lab_a/arm2/slave/state");
  EXPECT_EQ(topic_prefix_problem("lab_a/arm2"), "");
  EXPECT_EQ(topic_prefix_problem("/teleopd"), "a '/' at the start or end");
  EXPECT_EQ(topic_prefix_problem("a//b"), "an empty name between two '/'");
  EXPECT_EQ(topic_prefix_problem("lab/2arm"), "a name that starts with a digit");
  EXPECT_EQ(topic_prefix_problem("lab-a"), "the character '-'");
  EXPECT_EQ(partition_problem("lab*"), "the pattern character '*'");
  s.timeout_ms = 50;
  EXPECT_NO_THROW(validate(s));
  s.domain_id = 233;
  EXPECT_THROW(validate(s), Error);
}

TEST(NetworkSettings, FrameIdCarriesSequenceHashAndProtocol) {
  const std::string id = state_frame_id(42, 0xABCDEF0123456789ULL, 1);
  EXPECT_EQ(id, "teleopd;seq=42;hash=abcdef0123456789;proto=1");
  std::uint64_t seq = 0, hash = 0;
  std::uint32_t proto = 0;
  ASSERT_TRUE(parse_state_frame_id(id.c_str(), seq, hash, proto));
  EXPECT_EQ(seq, 42U);
  EXPECT_EQ(hash, 0xABCDEF0123456789ULL);
  EXPECT_EQ(proto, 1U);
  for (const char* bad : {"", "base_link", "teleopd;seq=;hash=abcdef0123456789;proto=1",
                          "teleopd;seq=1;hash=abcdef012345678;proto=1", "teleopd;seq=1;hash=abcdef0123456789;proto=1x",
                          "teleopd;seq=1;hash=abcdef0123456789"}) {
    EXPECT_FALSE(parse_state_frame_id(bad, seq, hash, proto)) << bad;
  }
}

TEST_F(DdsLinkTest, MasterAndSlaveExchangeStateAndEnergy) {
  DdsLink master(settings(LinkRole::master));
  DdsLink slave(settings(LinkRole::slave));
  ASSERT_TRUE(discovered(master, slave));
  EXPECT_EQ(slave.last_receive_ns(), 0);

  // Best effort with keep-last 1: a state can be lost or overwritten, so push until one is seen.
  // On a loaded machine the link's writer thread may not have drained the ring yet: a refused
  // push is the ring being full (counted by the link), not a failure of the exchange.
  StateMessage got;
  std::uint64_t seq = 0;
  ASSERT_TRUE(wait_for([&] {
    (void)master.try_push_state(state(++seq));
    return slave.poll_state(got);
  }));
  EXPECT_GE(got.sequence, 1U);
  EXPECT_LE(got.sequence, seq);
  const StateMessage sent = state(got.sequence);
  EXPECT_EQ(got.joints, 2);
  for (std::size_t j = 0; j < 2; ++j) {
    EXPECT_EQ(got.position[j], sent.position[j]);
    EXPECT_EQ(got.velocity[j], sent.velocity[j]);
    EXPECT_EQ(got.effort[j], sent.effort[j]);
  }
  // The send time was stamped at the write (0 pushed), the receive time on taking it: both wall
  // clock, in order, and close.
  EXPECT_GT(got.send_time_ns, 0);
  EXPECT_GE(got.receive_time_ns, got.send_time_ns);
  EXPECT_LT(got.receive_time_ns - got.send_time_ns, 1'000'000'000);
  EXPECT_GT(slave.last_receive_ns(), 0);

  // Energy: reliable, every record arrives once and in order, with its own send time.
  for (std::uint64_t k = 1; k <= 50; ++k) {
    ASSERT_TRUE(slave.try_push_energy({.sequence = k, .quantum_J = 1e-4 * static_cast<double>(k),
                                       .sender_tank_J = 0.01 * static_cast<double>(k), .acknowledged = k + 7,
                                       .send_time_ns = 1'700'000'000'000'000'000 + static_cast<std::int64_t>(k)}));
  }
  std::uint64_t next = 1;
  ASSERT_TRUE(wait_for([&] {
    EnergyMessage e;
    while (master.poll_energy(e)) {
      EXPECT_EQ(e.sequence, next);
      EXPECT_EQ(e.quantum_J, 1e-4 * static_cast<double>(next));
      EXPECT_EQ(e.sender_tank_J, 0.01 * static_cast<double>(next));
      EXPECT_EQ(e.acknowledged, next + 7);
      EXPECT_EQ(e.send_time_ns, 1'700'000'000'000'000'000 + static_cast<std::int64_t>(next));
      ++next;
    }
    return next == 51;
  }));
  const DdsLinkCounters c = master.counters();
  EXPECT_EQ(c.received_energy, 50U);
  EXPECT_EQ(c.refused, 0U);
  EXPECT_EQ(slave.counters().sent_energy, 50U);
  EXPECT_EQ(master.last_refusal(), "");
}

// A second process: Cyclone's wire path over the loopback interface, not its in-process one.
TEST_F(DdsLinkTest, TwoProcessesExchangeOverLoopbackUdp) {
  const DdsLinkSettings s = settings(LinkRole::master, 0x1234);
  const std::string domain = std::to_string(s.network.domain_id);
  const std::string hash = "1234";
  const char* argv[] = {TELEOP_DDS_LINK_PEER, domain.c_str(), s.network.partition.c_str(), hash.c_str(), nullptr};
  pid_t child = 0;
  ASSERT_EQ(posix_spawn(&child, TELEOP_DDS_LINK_PEER, nullptr, nullptr, const_cast<char**>(argv), environ), 0);
  int echoed_states = 0, echoed_energy = 0;
  std::vector<std::int64_t> round_trips_ns;
  {
    DdsLink master(s);
    std::uint64_t seq = 0;
    const bool done = wait_for([&] {
      ++seq;
      StateMessage out = state(seq);
      timespec now{};
      clock_gettime(CLOCK_REALTIME, &now);
      out.send_time_ns = std::int64_t{now.tv_sec} * 1'000'000'000 + now.tv_nsec;
      (void)master.try_push_state(out);
      (void)master.try_push_energy({.sequence = seq, .quantum_J = 1e-3});
      StateMessage m;
      while (master.poll_state(m)) {
        const StateMessage sent = state(m.sequence);
        EXPECT_EQ(m.position[1], 2.0 * sent.position[1]) << m.sequence;  // the peer doubled it
        round_trips_ns.push_back(m.receive_time_ns - m.send_time_ns);  // both this side's clock
        ++echoed_states;
      }
      EnergyMessage e;
      while (master.poll_energy(e)) {
        EXPECT_EQ(e.quantum_J, 0.5e-3);
        EXPECT_LE(e.sequence, seq);
        ++echoed_energy;
      }
      return echoed_states >= 20 && echoed_energy >= 20;
    }, 20s);
    EXPECT_TRUE(done) << "echoed states " << echoed_states << ", energy " << echoed_energy;
    EXPECT_EQ(master.refused(), 0U) << master.last_refusal();
  }
  // Through both rings, both network threads (each looks for records to send every 200 µs) and
  // loopback UDP twice.
  ASSERT_FALSE(round_trips_ns.empty());
  std::sort(round_trips_ns.begin(), round_trips_ns.end());
  EXPECT_GT(round_trips_ns.front(), 0);
  EXPECT_LT(round_trips_ns.back(), 1'000'000'000);
  std::printf("round trip master -> slave -> master over loopback: median %.0f us, max %.0f us (%zu states)\n",
              1e-3 * static_cast<double>(round_trips_ns[round_trips_ns.size() / 2]),
              1e-3 * static_cast<double>(round_trips_ns.back()), round_trips_ns.size());
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "peer status " << status;
}

TEST_F(DdsLinkTest, PeerWithAnotherConfigHashIsRefused) {
  DdsLink master(settings(LinkRole::master, 0xAA));
  DdsLink slave(settings(LinkRole::slave, 0xBB));
  ASSERT_TRUE(discovered(master, slave));
  std::uint64_t seq = 0;
  ASSERT_TRUE(wait_for([&] {
    (void)master.try_push_state(state(++seq));
    (void)master.try_push_energy({.sequence = seq, .quantum_J = 1e-3});
    return slave.counters().refused >= 20;
  }));
  StateMessage m;
  EnergyMessage e;
  EXPECT_FALSE(slave.poll_state(m));
  EXPECT_FALSE(slave.poll_energy(e));
  EXPECT_EQ(slave.last_receive_ns(), 0);  // a refused peer is no sign of life
  const std::string why = slave.last_refusal();
  EXPECT_NE(why.find("refused a record of the master on rt/teleopd/master/"), std::string::npos) << why;
  EXPECT_NE(why.find("its config hash is 0x00000000000000aa, ours 0x00000000000000bb (the two sides' "
                     "configurations differ)"), std::string::npos) << why;
  EXPECT_EQ(slave.counters().received_state + slave.counters().received_energy, 0U);
}

TEST_F(DdsLinkTest, PeerWithAnotherProtocolVersionIsRefused) {
  DdsLinkSettings other = settings(LinkRole::slave);
  other.protocol = kNetworkProtocolVersion + 1;
  DdsLink master(settings(LinkRole::master));
  DdsLink slave(other);
  ASSERT_TRUE(discovered(master, slave));
  std::uint64_t seq = 0;
  ASSERT_TRUE(wait_for([&] {
    (void)slave.try_push_energy({.sequence = ++seq, .quantum_J = 1e-3});
    return master.refused() >= 5;
  }));
  EnergyMessage e;
  EXPECT_FALSE(master.poll_energy(e));
  EXPECT_EQ(master.last_receive_ns(), 0);
  EXPECT_EQ(master.last_refusal(), "refused a record of the slave on rt/teleopd/slave/energy: its protocol version is " +
                                       std::to_string(kNetworkProtocolVersion + 1) + ", ours " +
                                       std::to_string(kNetworkProtocolVersion) + " (the two teleopd versions differ)");
}

// The peer going silent: the time of its last record stops, which is what the cycle's
// network.timeout_ms check reads.
TEST_F(DdsLinkTest, LastReceiveStopsWhenThePeerFallsSilent) {
  DdsLink master(settings(LinkRole::master));
  auto slave = std::make_unique<DdsLink>(settings(LinkRole::slave));
  ASSERT_TRUE(discovered(master, *slave));
  std::uint64_t seq = 0;
  ASSERT_TRUE(wait_for([&] {
    (void)slave->try_push_state(state(++seq));
    return master.last_receive_ns() != 0;
  }));
  slave.reset();
  std::this_thread::sleep_for(50ms);  // records in flight land
  const std::int64_t last = master.last_receive_ns();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(master.last_receive_ns(), last);
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  EXPECT_GT(std::int64_t{now.tv_sec} * 1'000'000'000 + now.tv_nsec - last, 200'000'000);
}

// The rings drop, and count, rather than block: the network thread is slowed to one look per
// 100 ms, so pushes outrun it.
TEST_F(DdsLinkTest, HandOffDropsAndCountsWhenFull) {
  DdsLinkSettings s = settings(LinkRole::master);
  s.send_poll_ns = 100'000'000;
  DdsLink master(s);
  int refused_states = 0, refused_energy = 0;
  const auto start = Clock::now();
  for (std::uint64_t k = 1; k <= 1000; ++k) {
    if (!master.try_push_state(state(k))) ++refused_states;
    if (!master.try_push_energy({.sequence = k, .quantum_J = 1e-3})) ++refused_energy;
  }
  // Waiting for the thread to drain would take 100 ms per ring-full (seconds in all): 2000 pushes
  // that do not wait take microseconds.
  EXPECT_LT(Clock::now() - start, 1s);
  EXPECT_GE(refused_states, 1000 - 2 * 16);  // the ring holds 16, the thread may drain it once
  EXPECT_GE(refused_energy, 1000 - 2 * 256);
  const DdsLinkCounters c = master.counters();
  EXPECT_EQ(c.dropped_outgoing_state, static_cast<std::uint64_t>(refused_states));
  EXPECT_EQ(c.dropped_outgoing_energy, static_cast<std::uint64_t>(refused_energy));
}

// A cycle that does not poll: received records beyond the ring are dropped and counted.
TEST_F(DdsLinkTest, IncomingRingDropsAndCountsWhenTheCycleDoesNotPoll) {
  // A history as deep as the burst: DDS itself keeps every record until the network thread takes
  // it, however loaded the machine (with 64, a thread late by 64 records loses the oldest in the
  // reader's history, before the ring: safe, but not what this test is about).
  DdsLinkSettings m = settings(LinkRole::master), s = settings(LinkRole::slave);
  m.network.energy.depth = s.network.energy.depth = 1000;
  DdsLink master(m);
  DdsLink slave(s);
  ASSERT_TRUE(discovered(master, slave));
  std::uint64_t pushed = 0;
  ASSERT_TRUE(wait_for([&] {
    for (int i = 0; i < 20 && pushed < 600; ++i) {
      if (slave.try_push_energy({.sequence = pushed + 1, .quantum_J = 1e-3})) ++pushed;
    }
    return master.counters().received_energy == 600;
  }));
  const DdsLinkCounters c = master.counters();
  EXPECT_EQ(c.dropped_incoming_energy, 600U - 256U);  // the ring to the cycle holds 256
  std::uint64_t next = 1;
  EnergyMessage e;
  while (master.poll_energy(e)) EXPECT_EQ(e.sequence, next++);
  EXPECT_EQ(next, 257U);  // the oldest kept, the newest dropped
}

TEST_F(DdsLinkTest, RealTimeCallsAllocateNothing) {
  DdsLink master(settings(LinkRole::master));
  DdsLink slave(settings(LinkRole::slave));
  ASSERT_TRUE(discovered(master, slave));
  StateMessage m;
  EnergyMessage e;
  std::uint64_t polled = 0;
  {
    test::AllocationCounter counter;
    for (std::uint64_t k = 1; k <= 500; ++k) {
      (void)master.try_push_state(state(k));
      (void)master.try_push_energy({.sequence = k, .quantum_J = 1e-3});
      while (slave.poll_state(m)) ++polled;
      while (slave.poll_energy(e)) ++polled;
      (void)slave.last_receive_ns();
      (void)slave.refused();
      (void)slave.counters();
      std::this_thread::sleep_for(200us);  // (the sleep is the test's, not the cycle's)
    }
    EXPECT_EQ(counter.allocations(), 0U);
  }
  EXPECT_GT(polled, 0U);  // the polls did take records, on this thread
}

// What a DDS tool (or a ROS 2 node) sees of teleopd: Cyclone's own discovery data, the
// DCPSPublication built-in topic read by a participant of its own. Debian's cyclonedds-tools has
// no topic lister (ddsperf and idlc only), so this is the check of the naming.
TEST_F(DdsLinkTest, DiscoveryShowsRos2TopicAndTypeNamesAndTheQos) {
  DdsLink master(settings(LinkRole::master));
  struct Seen {
    std::string type, partition;
    dds_reliability_kind_t reliability = DDS_RELIABILITY_BEST_EFFORT;
    dds_history_kind_t history = DDS_HISTORY_KEEP_ALL;
    std::int32_t depth = 0;
  };
  std::map<std::string, Seen> seen;
  const dds_entity_t observer = dds_create_participant(test::test_domain_id(), nullptr, nullptr);
  ASSERT_GT(observer, 0);
  const dds_entity_t reader = dds_create_reader(observer, DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
  ASSERT_GT(reader, 0);
  EXPECT_TRUE(wait_for([&] {
    void* samples[8] = {nullptr};
    dds_sample_info_t infos[8];
    const dds_return_t n = dds_take(reader, samples, infos, 8, 8);
    for (dds_return_t i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
      Seen& s = seen[ep->topic_name];
      s.type = ep->type_name;
      dds_duration_t blocking = 0;
      (void)dds_qget_reliability(ep->qos, &s.reliability, &blocking);
      (void)dds_qget_history(ep->qos, &s.history, &s.depth);
      uint32_t parts = 0;
      char** names = nullptr;
      if (dds_qget_partition(ep->qos, &parts, &names) && parts > 0) s.partition = names[0];
      for (uint32_t p = 0; p < parts; ++p) dds_free(names[p]);
      dds_free(names);
    }
    if (n > 0) dds_return_loan(reader, samples, n);
    return seen.count("rt/teleopd/master/state") == 1 && seen.count("rt/teleopd/master/energy") == 1;
  }));
  dds_delete(observer);
  const Seen& state = seen["rt/teleopd/master/state"];
  EXPECT_EQ(state.type, "sensor_msgs::msg::dds_::JointState_");
  EXPECT_EQ(state.reliability, DDS_RELIABILITY_BEST_EFFORT);
  EXPECT_EQ(state.history, DDS_HISTORY_KEEP_LAST);
  EXPECT_EQ(state.depth, 1);
  EXPECT_EQ(state.partition, test::test_partition());
  const Seen& energy = seen["rt/teleopd/master/energy"];
  EXPECT_EQ(energy.type, "teleopd::msg::dds_::Energy_");
  EXPECT_EQ(energy.reliability, DDS_RELIABILITY_RELIABLE);
  EXPECT_EQ(energy.history, DDS_HISTORY_KEEP_LAST);
  EXPECT_EQ(energy.depth, 64);
}

TEST(DdsLinkSettings, BadSettingsAreRefusedBeforeDds) {
  DdsLinkSettings s = settings(LinkRole::master);
  s.network.topic_prefix = "a b";
  try {
    DdsLink link(s);
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_EQ(std::string(e.what()), "network: topic_prefix has the character ' '");
  }
}

}  // namespace
}  // namespace teleop::drivers
