// Heartbeat consumer, EMCY consumer, NMT/SYNC producer helpers.
#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/canopen/heartbeat.hpp"
#include "teleop/drivers/canopen/nmt.hpp"
#include "teleop/drivers/canopen/sync.hpp"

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
  HeartbeatConsumer consumer;
  consumer.monitor(5, 300 * kMs);
  std::array<NodeId, 4> lost{};
  EXPECT_EQ(consumer.poll(10'000 * kMs, lost), 0U);  // never seen: not monitored yet

  auto event = consumer.on_frame(hb(5, 0x7F), 100 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::heartbeat);
  EXPECT_EQ(event.node, 5);
  EXPECT_EQ(consumer.node(5).state, NmtState::pre_operational);
  event = consumer.on_frame(hb(5, 0x05), 200 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::state_changed);
  EXPECT_EQ(event.previous, NmtState::pre_operational);
  EXPECT_EQ(event.state, NmtState::operational);

  EXPECT_EQ(consumer.poll(500 * kMs, lost), 0U);  // exactly the timeout: still alive
  EXPECT_EQ(consumer.poll(501 * kMs, lost), 1U);
  EXPECT_EQ(lost[0], 5);
  EXPECT_TRUE(consumer.node(5).lost);
  EXPECT_EQ(consumer.poll(600 * kMs, lost), 0U);  // reported once
  EXPECT_EQ(consumer.counters().losses, 1U);

  event = consumer.on_frame(hb(5, 0x05), 700 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::recovered);
  EXPECT_FALSE(consumer.node(5).lost);
}

TEST(HeartbeatConsumer, BootUpDetectionReArmsMonitoring) {
  HeartbeatConsumer consumer;
  consumer.monitor(7, 100 * kMs);
  (void)consumer.on_frame(hb(7, 0x05), 0);
  const auto event = consumer.on_frame(hb(7, 0x00), 50 * kMs);
  EXPECT_EQ(event.kind, HeartbeatEventKind::boot_up);
  EXPECT_EQ(event.state, NmtState::boot_up);
  EXPECT_EQ(consumer.node(7).boot_ups, 1U);
  EXPECT_FALSE(consumer.node(7).seen);
  std::array<NodeId, 1> lost{};
  EXPECT_EQ(consumer.poll(10'000 * kMs, lost), 0U);  // the rebooted node has no producer yet
}

TEST(HeartbeatConsumer, ManyNodesLostAtOnceAndForeignFrames) {
  HeartbeatConsumer consumer;
  for (NodeId n = 1; n <= 3; ++n) {
    consumer.monitor(n, 10 * kMs);
    (void)consumer.on_frame(hb(n, 0x05), 0);
  }
  (void)consumer.on_frame(hb(9, 0x05), 0);  // unmonitored
  CanFrame bad = hb(2, 0x05);
  bad.size = 2;
  EXPECT_EQ(consumer.on_frame(bad, 0).kind, HeartbeatEventKind::none);
  EXPECT_EQ(consumer.on_frame(hb(2, 0x33), 0).kind, HeartbeatEventKind::none);
  EXPECT_EQ(consumer.counters().unmonitored, 1U);
  EXPECT_EQ(consumer.counters().malformed, 2U);
  std::array<NodeId, 2> lost{};  // room for two of the three
  EXPECT_EQ(consumer.poll(11 * kMs, lost), 3U);
  EXPECT_EQ(lost[0], 1);
  EXPECT_EQ(lost[1], 2);
  consumer.forget(1);
  EXPECT_FALSE(consumer.node(1).monitored);
}

TEST(EmcyConsumer, RecordsLastEmergencyPerNode) {
  EmcyConsumer consumer;
  const auto emcy = consumer.on_frame(encode_emcy({4, 0x8611, 0x21, {1, 2, 3, 4, 5}}), 42);
  ASSERT_TRUE(emcy.has_value());
  EXPECT_EQ(emcy->error_code, 0x8611);
  EXPECT_TRUE(consumer.node(4).active);
  EXPECT_EQ(consumer.node(4).count, 1U);
  EXPECT_EQ(consumer.node(4).last_ns, 42);
  EXPECT_EQ(describe(*emcy),
            "EMCY 0x8611 following error (error register 0x21, vendor 01 02 03 04 05)");
  (void)consumer.on_frame(encode_emcy({4, 0x0000, 0x00, {}}), 43);
  EXPECT_FALSE(consumer.node(4).active);
  CanFrame short_emcy = encode_emcy({4, 0x2310, 0, {}});
  short_emcy.size = 2;
  EXPECT_FALSE(consumer.on_frame(short_emcy, 44).has_value());
  EXPECT_FALSE(consumer.on_frame(encode_sync(), 44).has_value());  // 0x080 is SYNC, not node 0
  EXPECT_EQ(consumer.counters().received, 2U);
  EXPECT_EQ(consumer.counters().malformed, 1U);
}

class RecordingBus final : public CanBus {
 public:
  std::vector<CanFrame> sent;
  SendStatus next = SendStatus::sent;
  SendStatus send(const CanFrame& frame) noexcept override {
    sent.push_back(frame);
    return next;
  }
  ReceiveStatus receive(ReceivedFrame&, std::int64_t) noexcept override {
    return ReceiveStatus::timeout;
  }
  std::size_t receive_batch(std::span<ReceivedFrame>) noexcept override { return 0; }
  BusCounters counters() const noexcept override { return {}; }
  std::string_view name() const noexcept override { return "recording"; }
};

TEST(NmtSyncProducers, SendTheCodecFrames) {
  RecordingBus bus;
  EXPECT_EQ(send_nmt(bus, NmtCommand::start, 0), SendStatus::sent);
  ASSERT_EQ(bus.sent.size(), 1U);
  EXPECT_EQ(bus.sent[0].id, 0x000U);
  EXPECT_EQ(bus.sent[0].size, 2);
  EXPECT_EQ(bus.sent[0].data[0], 0x01);
  EXPECT_EQ(bus.sent[0].data[1], 0x00);

  SyncProducer sync;
  EXPECT_EQ(sync.send(bus), SendStatus::sent);
  bus.next = SendStatus::would_block;
  EXPECT_EQ(sync.send(bus), SendStatus::would_block);
  EXPECT_EQ(sync.sent(), 1U);
  EXPECT_EQ(sync.failed(), 1U);
  EXPECT_EQ(bus.sent.back().id, 0x080U);
  EXPECT_EQ(bus.sent.back().size, 0);
}

}  // namespace
}  // namespace teleop::drivers::canopen
