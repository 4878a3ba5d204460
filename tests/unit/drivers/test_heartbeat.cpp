// Heartbeat consumer and EMCY consumer of one node (the ones DriveClient uses).
#include <gtest/gtest.h>

#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/canopen/heartbeat.hpp"

namespace teleop::drivers::canopen {
namespace {

constexpr std::int64_t kMs = 1'000'000;

CanFrame hb(NodeId node, std::uint8_t state) {
  CanFrame frame;
  frame.id = 0x700U + node;
  frame.size = 1;
  frame.data[0] = state;
  return frame;
}

TEST(HeartbeatConsumer, TracksStateAndDeclaresLoss) {
  HeartbeatConsumer consumer(5);
  EXPECT_FALSE(consumer.poll(10'000 * kMs));  // not monitored: never lost
  EXPECT_FALSE(consumer.status().last_state().has_value());

  auto event = consumer.on_frame(hb(5, 0x7F), 100 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::heartbeat);
  EXPECT_EQ(event.node, 5);
  EXPECT_EQ(consumer.status().last_state(), NmtState::pre_operational);
  consumer.monitor(300 * kMs, 150 * kMs);  // the producer time is written: the timeout runs
  event = consumer.on_frame(hb(5, 0x05), 200 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::state_changed);
  EXPECT_EQ(event.previous, NmtState::pre_operational);
  EXPECT_EQ(event.state, NmtState::operational);

  EXPECT_FALSE(consumer.poll(500 * kMs));  // exactly the timeout: still alive
  EXPECT_TRUE(consumer.poll(501 * kMs));
  EXPECT_TRUE(consumer.status().lost);
  EXPECT_TRUE(consumer.poll(600 * kMs));  // stays lost; counted once
  EXPECT_EQ(consumer.counters().losses, 1U);

  event = consumer.on_frame(hb(5, 0x05), 700 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::recovered);
  EXPECT_FALSE(consumer.status().lost);
  EXPECT_FALSE(consumer.poll(1000 * kMs));
}

TEST(HeartbeatConsumer, TheTimeoutRunsFromMonitorWithoutAHeartbeat) {
  HeartbeatConsumer consumer(5);
  consumer.monitor(100 * kMs, 1000 * kMs);
  EXPECT_FALSE(consumer.poll(1100 * kMs));
  EXPECT_TRUE(consumer.poll(1101 * kMs));  // a node that never starts producing is lost
  consumer.reset();
  EXPECT_FALSE(consumer.status().monitored);
  EXPECT_FALSE(consumer.poll(5000 * kMs));
  EXPECT_EQ(consumer.counters().losses, 1U);  // counters survive reset()
}

TEST(HeartbeatConsumer, BootUpIsReportedAndRestartsNothing) {
  HeartbeatConsumer consumer(7);
  consumer.monitor(100 * kMs, 0);
  (void)consumer.on_frame(hb(7, 0x05), 0);
  const auto event = consumer.on_frame(hb(7, 0x00), 50 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::boot_up);
  EXPECT_EQ(event.state, NmtState::boot_up);
  EXPECT_EQ(event.previous, NmtState::operational);
  EXPECT_EQ(consumer.counters().boot_ups, 1U);
  EXPECT_EQ(consumer.status().last_state(), NmtState::boot_up);
  EXPECT_EQ(consumer.status().last_ns, 0);  // a boot-up is not a heartbeat
  EXPECT_TRUE(consumer.poll(101 * kMs));    // the rebooted node produces nothing: lost
}

TEST(HeartbeatConsumer, OtherNodesAndMalformedFrames) {
  HeartbeatConsumer consumer(2);
  consumer.monitor(10 * kMs, 0);
  const auto other = consumer.on_frame(hb(9, 0x05), 0);
  EXPECT_EQ(other.kind, HeartbeatEventKind::other_node);
  EXPECT_EQ(other.node, 9);
  CanFrame bad = hb(2, 0x05);
  bad.size = 2;
  EXPECT_EQ(consumer.on_frame(bad, 0).kind, HeartbeatEventKind::none);
  EXPECT_EQ(consumer.on_frame(hb(2, 0x33), 0).kind, HeartbeatEventKind::none);  // no such state
  EXPECT_EQ(consumer.on_frame(hb(3, 0x33), 0).kind, HeartbeatEventKind::none);  // not its id
  CanFrame extended = hb(2, 0x05);
  extended.extended = true;
  EXPECT_EQ(consumer.on_frame(extended, 0).kind, HeartbeatEventKind::none);
  EXPECT_EQ(consumer.counters().other_nodes, 1U);
  EXPECT_EQ(consumer.counters().malformed, 2U);
  EXPECT_EQ(consumer.counters().heartbeats, 0U);
  EXPECT_FALSE(consumer.status().heard);
  EXPECT_TRUE(consumer.poll(11 * kMs));  // other nodes' heartbeats keep nobody alive
}

TEST(EmcyConsumer, RecordsTheNodesLastEmergency) {
  EmcyConsumer consumer(4);
  EXPECT_EQ(consumer.on_frame(encode_emcy({4, 0x8611, 0x21, {1, 2, 3, 4, 5}}), 42),
            EmcyFeed::received);
  ASSERT_TRUE(consumer.last().has_value());
  EXPECT_EQ(consumer.last()->error_code, 0x8611);
  EXPECT_EQ(consumer.last_ns(), 42);
  EXPECT_EQ(describe(*consumer.last()),
            "EMCY 0x8611 following error (error register 0x21, vendor 01 02 03 04 05)");
  EXPECT_EQ(consumer.on_frame(encode_emcy({4, 0x0000, 0x00, {}}), 43), EmcyFeed::received);
  EXPECT_EQ(consumer.last()->error_code, 0x0000);
  EXPECT_EQ(consumer.on_frame(encode_emcy({5, 0x2310, 0, {}}), 44), EmcyFeed::other_node);
  CanFrame short_emcy = encode_emcy({4, 0x2310, 0, {}});
  short_emcy.size = 2;
  EXPECT_EQ(consumer.on_frame(short_emcy, 44), EmcyFeed::not_emcy);
  EXPECT_EQ(consumer.on_frame(encode_sync(), 44), EmcyFeed::not_emcy);  // 0x080 is SYNC
  EXPECT_EQ(consumer.last()->error_code, 0x0000);
  EXPECT_EQ(consumer.counters().received, 2U);
  EXPECT_EQ(consumer.counters().errors, 1U);  // the error reset is not an error
  EXPECT_EQ(consumer.counters().other_nodes, 1U);
  EXPECT_EQ(consumer.counters().malformed, 1U);
  consumer.reset();
  EXPECT_FALSE(consumer.last().has_value());
  EXPECT_EQ(consumer.counters().errors, 1U);
}

}  // namespace
}  // namespace teleop::drivers::canopen
