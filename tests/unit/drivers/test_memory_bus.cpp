// This file provides the counting operator new/delete for all of test_drivers. Above 500 lines:
// the MemoryBus's one test file, its untimed faults and its timed wire (one public header).
#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <array>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "alloc_counter.hpp"
#include "teleop/drivers/bus_load.hpp"
#include "teleop/drivers/error_frame.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers {
namespace {

CanFrame frame_with(std::uint32_t id, std::uint8_t size = 8, std::uint8_t first_byte = 0) {
  CanFrame frame;
  frame.id = id;
  frame.size = size;
  for (std::uint8_t i = 0; i < size; ++i) frame.data[i] = static_cast<std::uint8_t>(first_byte + i);
  return frame;
}

// Everything still queued at `endpoint`, as ids, oldest first.
std::vector<std::uint32_t> drain_ids(CanBus& endpoint) {
  std::vector<std::uint32_t> ids;
  ReceivedFrame received;
  while (endpoint.receive(received, 0) == ReceiveStatus::frame) ids.push_back(received.frame.id);
  return ids;
}

MemoryEndpointOptions named(const char* name, std::size_t capacity = 64) {
  MemoryEndpointOptions options;
  options.name = name;
  options.queue_capacity = capacity;
  return options;
}

bool same_frame(const CanFrame& a, const CanFrame& b) {
  return a.id == b.id && a.extended == b.extended && a.remote == b.remote && a.error == b.error &&
         a.size == b.size && a.data == b.data;
}

// ---- delivery --------------------------------------------------------------------------------

TEST(MemoryBus, DeliversToEveryOtherEndpointButNotToTheSender) {
  MemoryBus bus;
  auto& master = bus.add_endpoint(named("master"));
  auto& drive = bus.add_endpoint(named("drive"));
  auto& sensor = bus.add_endpoint(named("sensor"));
  CanFrame sent = frame_with(0x1234567, 5, 0xA0);
  sent.extended = true;

  ASSERT_EQ(master.send(sent), SendStatus::sent);

  for (CanBus* receiver : {static_cast<CanBus*>(&drive), static_cast<CanBus*>(&sensor)}) {
    ReceivedFrame received;
    ASSERT_EQ(receiver->receive(received, 0), ReceiveStatus::frame) << receiver->name();
    EXPECT_TRUE(same_frame(received.frame, sent)) << receiver->name();
    EXPECT_EQ(receiver->counters().frames_received, 1U);
  }
  ReceivedFrame own;
  EXPECT_EQ(master.receive(own, 0), ReceiveStatus::timeout);
  EXPECT_EQ(master.counters().frames_sent, 1U);
  EXPECT_EQ(master.counters().frames_received, 0U);
  EXPECT_EQ(master.name(), "master");
}

TEST(MemoryBus, KeepsTheOrderOfFramesFromSeveralSenders) {
  MemoryBus bus;
  auto& a = bus.add_endpoint(named("a"));
  auto& b = bus.add_endpoint(named("b"));
  auto& reader = bus.add_endpoint(named("reader"));
  for (std::uint32_t id = 1; id <= 10; ++id) {
    ASSERT_EQ((id % 2 == 0 ? a : b).send(frame_with(id)), SendStatus::sent);
  }
  std::array<ReceivedFrame, 4> batch;
  ASSERT_EQ(reader.receive_batch(batch), 4U);
  EXPECT_EQ(batch[0].frame.id, 1U);
  EXPECT_EQ(batch[3].frame.id, 4U);
  EXPECT_EQ(drain_ids(reader), (std::vector<std::uint32_t>{5, 6, 7, 8, 9, 10}));
  EXPECT_EQ(drain_ids(a), (std::vector<std::uint32_t>{1, 3, 5, 7, 9}));
  EXPECT_EQ(drain_ids(b), (std::vector<std::uint32_t>{2, 4, 6, 8, 10}));
}

TEST(MemoryBus, EmptyQueueTimesOutAtOnceWhateverTheDeadline) {
  MemoryBus bus;
  auto& only = bus.add_endpoint(named("only"));
  ReceivedFrame received;
  // A far deadline would hang a bus with a clock; this one has none (the caller steps peers).
  EXPECT_EQ(only.receive(received, INT64_MAX), ReceiveStatus::timeout);
  std::array<ReceivedFrame, 2> batch;
  EXPECT_EQ(only.receive_batch(batch), 0U);
}

TEST(MemoryBus, StampsFramesWithTheVirtualClockAtDelivery) {
  MemoryBus bus;
  auto& tx = bus.add_endpoint(named("tx"));
  auto& rx = bus.add_endpoint(named("rx"));
  bus.set_time_ns(1'000'000);
  ASSERT_EQ(tx.send(frame_with(0x181)), SendStatus::sent);
  bus.advance_time_ns(250'000);
  ASSERT_EQ(tx.send(frame_with(0x182)), SendStatus::sent);
  bus.advance_time_ns(1'000'000);  // reading later does not change the stamps

  ReceivedFrame first, second;
  ASSERT_EQ(rx.receive(first, 0), ReceiveStatus::frame);
  ASSERT_EQ(rx.receive(second, 0), ReceiveStatus::frame);
  EXPECT_EQ(first.timestamp_ns, 1'000'000);
  EXPECT_EQ(second.timestamp_ns, 1'250'000);
  EXPECT_EQ(bus.time_ns(), 2'250'000);
}

TEST(MemoryBus, EndpointFiltersWorkLikeKernelFilters) {
  MemoryBus bus;
  auto& tx = bus.add_endpoint(named("tx"));
  MemoryEndpointOptions options = named("tpdo1-of-node-1");
  options.filters = {CanIdFilter::exact(0x181)};
  options.error_classes = CAN_ERR_BUSOFF;
  auto& rx = bus.add_endpoint(options);

  CanFrame extended_0x181 = frame_with(0x181);
  extended_0x181.extended = true;
  ASSERT_EQ(tx.send(frame_with(0x182)), SendStatus::sent);
  ASSERT_EQ(tx.send(extended_0x181), SendStatus::sent);
  ASSERT_EQ(tx.send(frame_with(0x181)), SendStatus::sent);
  ErrorFrameInfo controller;
  controller.controller_problem = true;
  bus.inject_error_frame(build_error_frame(controller));  // not in error_classes
  bus.inject_bus_off();                                   // in error_classes

  ReceivedFrame received;
  ASSERT_EQ(rx.receive(received, 0), ReceiveStatus::frame);
  EXPECT_EQ(received.frame.id, 0x181U);
  EXPECT_FALSE(received.frame.extended);
  ASSERT_EQ(rx.receive(received, 0), ReceiveStatus::frame);
  EXPECT_TRUE(received.frame.error);
  EXPECT_EQ(received.frame.id, CAN_ERR_BUSOFF);
  EXPECT_EQ(rx.receive(received, 0), ReceiveStatus::timeout);
}

TEST(MemoryBus, OverflowDropsTheNewestAndCountsIt) {
  MemoryBus bus;
  auto& tx = bus.add_endpoint(named("tx"));
  auto& small = bus.add_endpoint(named("small", 4));
  auto& large = bus.add_endpoint(named("large", 16));
  for (std::uint32_t id = 1; id <= 6; ++id) ASSERT_EQ(tx.send(frame_with(id)), SendStatus::sent);

  EXPECT_EQ(small.queued(), 4U);
  EXPECT_EQ(small.counters().frames_dropped, 2U);
  EXPECT_EQ(large.counters().frames_dropped, 0U);
  EXPECT_EQ(drain_ids(small), (std::vector<std::uint32_t>{1, 2, 3, 4}));
  // Room again once read.
  ASSERT_EQ(tx.send(frame_with(7)), SendStatus::sent);
  EXPECT_EQ(drain_ids(small), (std::vector<std::uint32_t>{7}));
  EXPECT_EQ(small.counters().frames_dropped, 2U);
  EXPECT_EQ(drain_ids(large).size(), 7U);
}

TEST(MemoryBus, RefusesFramesLongerThanClassicCan) {
  MemoryBus bus;
  auto& tx = bus.add_endpoint(named("tx"));
  auto& rx = bus.add_endpoint(named("rx"));
  EXPECT_EQ(tx.send(frame_with(0x100, 9)), SendStatus::failed);
  EXPECT_EQ(tx.counters().send_failures, 1U);
  EXPECT_EQ(rx.queued(), 0U);
}

// ---- the generator behind the faults ------------------------------------------------------

TEST(SplitMix64, MatchesTheReferenceSequence) {
  SplitMix64 random(1234567);
  EXPECT_EQ(random.next(), 6457827717110365317ULL);
  EXPECT_EQ(random.next(), 3203168211198807973ULL);
  EXPECT_EQ(random.next(), 9817491932198370423ULL);
  EXPECT_EQ(SplitMix64(0).next(), 0xE220A8397B1DCDAFULL);
  EXPECT_EQ(SplitMix64::to_unit(0), 0.0);
  EXPECT_LT(SplitMix64::to_unit(UINT64_MAX), 1.0);
}

// ---- faults ----------------------------------------------------------------------------------

struct TwoEndpoints {
  explicit TwoEndpoints(std::uint64_t seed = 1) : bus(MemoryBusOptions{seed, 8}) {}
  MemoryBus bus;
  MemoryBus::Endpoint& tx = bus.add_endpoint(named("tx", 256));
  MemoryBus::Endpoint& rx = bus.add_endpoint(named("rx", 256));

  void send_ids(std::uint32_t first, std::uint32_t last) {
    for (std::uint32_t id = first; id <= last; ++id) {
      ASSERT_EQ(tx.send(frame_with(id)), SendStatus::sent);
    }
  }
};

TEST(MemoryBusFaults, DropProbabilityZeroAndOneAreExact) {
  TwoEndpoints never;
  never.bus.set_drop_probability(0.0);
  never.send_ids(1, 100);
  EXPECT_EQ(drain_ids(never.rx).size(), 100U);

  TwoEndpoints always;
  always.bus.set_drop_probability(1.0);
  always.send_ids(1, 100);
  EXPECT_TRUE(drain_ids(always.rx).empty());
  EXPECT_EQ(always.bus.fault_counters().dropped_at_random, 100U);
  EXPECT_EQ(always.tx.counters().frames_sent, 100U);  // the sender cannot tell
}

TEST(MemoryBusFaults, RandomDropsFollowTheSeededStream) {
  TwoEndpoints pair(42);
  pair.bus.set_drop_probability(0.5);
  pair.send_ids(0, 11);
  // Golden pattern for seed 42: frames 1, 2, 5, 6, 7, 8 are lost.
  const std::vector<std::uint32_t> expected{0, 3, 4, 9, 10, 11};
  EXPECT_EQ(drain_ids(pair.rx), expected);
  EXPECT_EQ(pair.bus.fault_counters().dropped_at_random, 6U);

  // The same, derived from the documented draw order (three draws per frame, drop first).
  SplitMix64 random(42);
  std::vector<std::uint32_t> derived;
  for (std::uint32_t id = 0; id <= 11; ++id) {
    const bool dropped = SplitMix64::to_unit(random.next()) < 0.5;
    (void)random.next();
    (void)random.next();
    if (!dropped) derived.push_back(id);
  }
  EXPECT_EQ(derived, expected);
}

TEST(MemoryBusFaults, SameSeedSameFaultsDifferentSeedDifferentFaults) {
  const auto run = [](std::uint64_t seed) {
    TwoEndpoints pair(seed);
    pair.bus.set_drop_probability(0.3);
    pair.bus.set_corruption(0.3);
    pair.send_ids(1, 200);
    std::vector<std::uint64_t> seen;
    ReceivedFrame received;
    while (pair.rx.receive(received, 0) == ReceiveStatus::frame) {
      std::uint64_t digest = received.frame.id;
      for (std::uint8_t byte : received.frame.payload()) digest = digest * 131 + byte;
      seen.push_back(digest);
    }
    return seen;
  };
  EXPECT_EQ(run(7), run(7));
  EXPECT_NE(run(7), run(8));
}

TEST(MemoryBusFaults, CorruptionFlipsTheChosenBitsOfTheChosenByte) {
  TwoEndpoints pair;
  pair.bus.set_corruption(1.0, 2, 0x81);
  const CanFrame sent = frame_with(0x201, 8, 0x10);
  ASSERT_EQ(pair.tx.send(sent), SendStatus::sent);
  ReceivedFrame received;
  ASSERT_EQ(pair.rx.receive(received, 0), ReceiveStatus::frame);
  CanFrame expected = sent;
  expected.data[2] = static_cast<std::uint8_t>(0x12 ^ 0x81);
  EXPECT_TRUE(same_frame(received.frame, expected));
  EXPECT_EQ(pair.bus.fault_counters().corrupted, 1U);
}

TEST(MemoryBusFaults, RandomCorruptionPositionFollowsTheSeededStream) {
  TwoEndpoints pair(7);
  pair.bus.set_corruption(1.0);  // random byte, one random bit
  pair.send_ids(1, 4);
  // Golden for seed 7 with 8-byte frames: (byte, bit) = (2, 0), (1, 6), (1, 2), (4, 7).
  const std::array<std::pair<int, int>, 4> flips{{{2, 0}, {1, 6}, {1, 2}, {4, 7}}};
  for (const auto& [byte, bit] : flips) {
    ReceivedFrame received;
    ASSERT_EQ(pair.rx.receive(received, 0), ReceiveStatus::frame);
    CanFrame expected = frame_with(received.frame.id);
    expected.data[byte] = static_cast<std::uint8_t>(expected.data[byte] ^ (1U << bit));
    EXPECT_TRUE(same_frame(received.frame, expected)) << "frame " << received.frame.id;
  }
  EXPECT_EQ(pair.bus.fault_counters().corrupted, 4U);
}

TEST(MemoryBusFaults, CorruptionLeavesFramesWithoutDataAlone) {
  TwoEndpoints pair;
  pair.bus.set_corruption(1.0);
  ASSERT_EQ(pair.tx.send(frame_with(0x080, 0)), SendStatus::sent);  // SYNC
  ReceivedFrame received;
  ASSERT_EQ(pair.rx.receive(received, 0), ReceiveStatus::frame);
  EXPECT_EQ(received.frame.size, 0);
  EXPECT_EQ(pair.bus.fault_counters().corrupted, 0U);
}

TEST(MemoryBusFaults, DelayHoldsEachFrameUntilNFurtherFramesAreSent) {
  TwoEndpoints pair;
  pair.bus.set_delay_frames(2);
  ASSERT_EQ(pair.tx.send(frame_with(1)), SendStatus::sent);
  ASSERT_EQ(pair.tx.send(frame_with(2)), SendStatus::sent);
  EXPECT_TRUE(drain_ids(pair.rx).empty());
  ASSERT_EQ(pair.tx.send(frame_with(3)), SendStatus::sent);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{1}));
  ASSERT_EQ(pair.tx.send(frame_with(4)), SendStatus::sent);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{2}));
  EXPECT_EQ(pair.bus.delayed_frames_held(), 2U);

  pair.bus.release_delayed_frames();
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{3, 4}));
  EXPECT_EQ(pair.bus.fault_counters().delayed, 4U);
}

TEST(MemoryBusFaults, ADelayedTargetIsOvertakenByOtherFrames) {
  TwoEndpoints pair;
  const std::array<CanIdFilter, 1> tpdo1_of_node_1{CanIdFilter::exact(0x181)};
  pair.bus.set_fault_filter(tpdo1_of_node_1);
  pair.bus.set_delay_frames(1);
  ASSERT_EQ(pair.tx.send(frame_with(0x181)), SendStatus::sent);     // held
  ASSERT_EQ(pair.tx.send(frame_with(0x080, 0)), SendStatus::sent);  // passes, then 0x181 is due
  ASSERT_EQ(pair.tx.send(frame_with(0x201)), SendStatus::sent);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{0x080, 0x181, 0x201}));
}

TEST(MemoryBusFaults, ChangingTheDelayReleasesHeldFrames) {
  TwoEndpoints pair;
  pair.bus.set_delay_frames(3);
  pair.send_ids(1, 2);
  EXPECT_TRUE(drain_ids(pair.rx).empty());
  pair.bus.set_delay_frames(0);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{1, 2}));
  pair.send_ids(3, 3);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{3}));
  EXPECT_THROW(pair.bus.set_delay_frames(9), Error);  // max_delay_frames = 8
}

TEST(MemoryBusFaults, SilenceDropsTheNextNFrames) {
  TwoEndpoints pair;
  pair.bus.silence_next_frames(3);
  pair.send_ids(1, 5);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{4, 5}));
  EXPECT_EQ(pair.bus.fault_counters().dropped_by_silence, 3U);
}

TEST(MemoryBusFaults, SilenceUntilClearedDropsEverythingUntilCleared) {
  TwoEndpoints pair;
  pair.bus.silence_until_cleared();
  pair.send_ids(1, 50);
  EXPECT_TRUE(drain_ids(pair.rx).empty());
  pair.bus.clear_silence();
  pair.send_ids(51, 52);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{51, 52}));
  EXPECT_EQ(pair.bus.fault_counters().dropped_by_silence, 50U);
}

TEST(MemoryBusFaults, FaultFilterLimitsFaultsToTheSelectedIds) {
  TwoEndpoints pair;
  const std::array<CanIdFilter, 1> node_3_tpdos{CanIdFilter{0x003, 0x07F}};  // any 0x?83
  pair.bus.set_fault_filter(node_3_tpdos);
  pair.bus.set_drop_probability(1.0);
  for (std::uint32_t id : {0x181U, 0x183U, 0x283U, 0x282U}) {
    ASSERT_EQ(pair.tx.send(frame_with(id)), SendStatus::sent);
  }
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{0x181, 0x282}));
  pair.bus.clear_faults();
  pair.send_ids(0x183, 0x183);
  EXPECT_EQ(drain_ids(pair.rx), (std::vector<std::uint32_t>{0x183}));
}

TEST(MemoryBusFaults, BusOffIsReportedToAllAndStopsTrafficUntilRestart) {
  MemoryBus bus;
  auto& master = bus.add_endpoint(named("master"));
  auto& drive = bus.add_endpoint(named("drive"));
  bus.silence_until_cleared();  // injected error frames come from the controller, not the wire
  bus.inject_bus_off();
  EXPECT_TRUE(bus.bus_off());

  for (CanBus* endpoint : {static_cast<CanBus*>(&master), static_cast<CanBus*>(&drive)}) {
    ReceivedFrame received;
    ASSERT_EQ(endpoint->receive(received, 0), ReceiveStatus::frame);
    ASSERT_TRUE(received.frame.error);
    const auto info = decode_error_frame(received.frame);
    ASSERT_TRUE(info.has_value());
    EXPECT_TRUE(info->bus_off);
    EXPECT_EQ(endpoint->counters().error_frames, 1U);
  }
  EXPECT_EQ(master.send(frame_with(0x080, 0)), SendStatus::failed);
  EXPECT_EQ(master.counters().send_failures, 1U);
  EXPECT_EQ(bus.fault_counters().sends_refused_bus_off, 1U);

  bus.clear_silence();
  bus.restart_after_bus_off();
  EXPECT_FALSE(bus.bus_off());
  ReceivedFrame received;
  ASSERT_EQ(drive.receive(received, 0), ReceiveStatus::frame);
  EXPECT_TRUE(decode_error_frame(received.frame)->restarted);
  EXPECT_EQ(master.send(frame_with(0x080, 0)), SendStatus::sent);
  EXPECT_EQ(drain_ids(drive), (std::vector<std::uint32_t>{0x080}));
  EXPECT_EQ(bus.fault_counters().error_frames_injected, 2U);
}

TEST(MemoryBusFaults, RejectsMeaninglessSettings) {
  MemoryBus bus;
  EXPECT_THROW(bus.set_drop_probability(1.5), Error);
  EXPECT_THROW(bus.set_drop_probability(-0.1), Error);
  EXPECT_THROW(bus.set_corruption(0.5, 8), Error);
  EXPECT_THROW(bus.add_endpoint(named("none", 0)), Error);
}

// ---- real-time claim ---------------------------------------------------------------------

TEST(MemoryBus, SendAndReceiveAllocateNothingAfterConstruction) {
  MemoryBus bus(MemoryBusOptions{99, 16});
  auto& master = bus.add_endpoint(named("master", 8));
  auto& drive = bus.add_endpoint(named("drive", 8));
  MemoryEndpointOptions filtered = named("sensor", 8);
  filtered.filters = {CanIdFilter::exact(0x181), CanIdFilter::exact(0x281)};
  auto& sensor = bus.add_endpoint(filtered);
  const std::array<CanIdFilter, 1> target{CanIdFilter::exact(0x181)};
  bus.set_fault_filter(target);
  bus.set_drop_probability(0.2);
  bus.set_corruption(0.2);
  bus.set_delay_frames(3);

  const teleop::test::AllocationCounter counter;
  std::array<ReceivedFrame, 8> batch;
  std::uint64_t received = 0;
  for (int cycle = 0; cycle < 1000; ++cycle) {
    bus.advance_time_ns(1'000'000);
    (void)master.send(frame_with(0x080, 0));
    (void)drive.send(frame_with(0x181, 6));
    (void)drive.send(frame_with(0x281, 6));
    (void)master.send(frame_with(0x201, 4));
    if (cycle == 500) {
      bus.inject_bus_off();
      bus.restart_after_bus_off();
    }
    ReceivedFrame one;
    while (master.receive(one, 0) == ReceiveStatus::frame) ++received;
    received += drive.receive_batch(batch);
    received += sensor.receive_batch(batch);
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_GT(received, 3000U);  // the loop did move frames
}

// ---- Timed bus ------------------------------------------------------------------------------

MemoryBusOptions timed_options(std::int64_t tx_ns, std::int64_t rx_ns) {
  MemoryBusOptions o;
  o.wire = WireTiming{.bitrate = 1'000'000, .adapter_tx_ns = tx_ns, .adapter_rx_ns = rx_ns};
  return o;
}
MemoryEndpointOptions endpoint_options(const char* name, bool host) {
  MemoryEndpointOptions o;
  o.name = name;
  o.host_adapter = o.receive_own = host;
  o.sees_ahead = !host;
  return o;
}

struct TimedRig {
  explicit TimedRig(std::int64_t tx_ns = 0, std::int64_t rx_ns = 0)
      : bus(timed_options(tx_ns, rx_ns)),
        host(bus.add_endpoint(endpoint_options("host", true))),
        devices(bus.add_endpoint(endpoint_options("devices", false))) {}
  MemoryBus bus;
  MemoryBus::Endpoint& host;
  MemoryBus::Endpoint& devices;
};

std::int64_t frame_ns(const CanFrame& f) { return std::int64_t{exact_frame_bits(f)} * 1000; }  // 1 Mbit/s

TEST(TimedMemoryBus, AFrameTakesItsExactBitsAndTheAdaptersLatencies) {
  TimedRig rig(/*tx_ns=*/20'000, /*rx_ns=*/7'000);
  rig.bus.set_time_ns(1'000'000);
  const CanFrame sync = frame_with(0x080, 0);
  ASSERT_EQ(rig.host.send(sync), SendStatus::sent);
  ReceivedFrame rx;
  ASSERT_EQ(rig.devices.receive_batch(std::span(&rx, 1)), 1U);
  const std::int64_t end_of_frame = 1'000'000 + 20'000 + frame_ns(sync) - 3'000;  // intermission after EOF
  EXPECT_EQ(rx.timestamp_ns, end_of_frame);
  // The host's own frame comes back when it left the wire, through the adapter.
  EXPECT_EQ(rig.host.receive_batch(std::span(&rx, 1)), 0U);  // not by the bus's time yet
  ASSERT_EQ(rig.host.receive(rx, 2'000'000), ReceiveStatus::frame);
  EXPECT_TRUE(rx.own);
  EXPECT_EQ(rx.timestamp_ns, end_of_frame + 7'000);
  EXPECT_EQ(rig.bus.time_ns(), end_of_frame + 7'000);
  // Nothing more: the wait ends at the deadline, and the bus's time with it.
  EXPECT_EQ(rig.host.receive(rx, 2'000'000), ReceiveStatus::timeout);
  EXPECT_EQ(rig.bus.time_ns(), 2'000'000);
}

TEST(TimedMemoryBus, LowestIdWinsAndTheFrameInFlightIsNeverPreempted) {
  TimedRig rig;
  rig.bus.set_time_ns(0);
  const CanFrame slow = frame_with(0x700, 8);  // on the wire first: ready first
  ASSERT_EQ(rig.devices.send(slow), SendStatus::sent);
  rig.devices.set_transmit_time_ns(10'000);  // ready while 0x700 is on the wire
  for (const std::uint32_t id : {0x281U, 0x182U, 0x181U}) ASSERT_EQ(rig.devices.send(frame_with(id, 6)), SendStatus::sent);
  rig.devices.clear_transmit_time();
  std::vector<std::uint32_t> order;
  std::vector<std::int64_t> stamps;
  ReceivedFrame rx;
  while (rig.host.receive(rx, 10'000'000) == ReceiveStatus::frame) {
    order.push_back(rx.frame.id);
    stamps.push_back(rx.timestamp_ns);
  }
  EXPECT_EQ(order, (std::vector<std::uint32_t>{0x700, 0x181, 0x182, 0x281}));
  ASSERT_EQ(stamps.size(), 4U);
  // Back to back: each starts at the previous one's end plus the intermission.
  EXPECT_EQ(stamps[0], frame_ns(slow) - 3'000);
  EXPECT_EQ(stamps[1], stamps[0] + 3'000 + frame_ns(frame_with(0x181, 6)) - 3'000);
  EXPECT_EQ(stamps[3] - stamps[2], frame_ns(frame_with(0x281, 6)));
}

TEST(TimedMemoryBus, AFrameReadyOnAnIdleWireGoesAtOnceWhateverItsId) {
  TimedRig rig;
  ASSERT_EQ(rig.devices.send(frame_with(0x700, 0)), SendStatus::sent);
  rig.devices.set_transmit_time_ns(1'000'000);  // long after 0x700 has gone
  ASSERT_EQ(rig.devices.send(frame_with(0x080, 0)), SendStatus::sent);
  ReceivedFrame rx;
  ASSERT_EQ(rig.host.receive(rx, 5'000'000), ReceiveStatus::frame);
  EXPECT_EQ(rx.frame.id, 0x700U);
  ASSERT_EQ(rig.host.receive(rx, 5'000'000), ReceiveStatus::frame);
  EXPECT_EQ(rx.frame.id, 0x080U);
  EXPECT_EQ(rx.timestamp_ns, 1'000'000 + frame_ns(frame_with(0x080, 0)) - 3'000);
}

TEST(TimedMemoryBus, AllocatesNothingOnceBuilt) {
  TimedRig rig(10'000, 10'000);
  const teleop::test::AllocationCounter counter;
  ReceivedFrame rx;
  std::array<ReceivedFrame, 8> batch;
  std::uint64_t received = 0;
  for (int cycle = 0; cycle < 1000; ++cycle) {
    const std::int64_t t = std::int64_t{cycle} * 1'000'000;
    rig.bus.set_time_ns(t);
    (void)rig.host.send(frame_with(0x080, 0));
    received += rig.devices.receive_batch(batch);
    rig.devices.set_transmit_time_ns(t + 150'000);
    (void)rig.devices.send(frame_with(0x181, 6));
    rig.devices.clear_transmit_time();
    while (rig.host.receive(rx, t + 500'000) == ReceiveStatus::frame) ++received;
    (void)rig.host.send(frame_with(0x201, 4));
  }
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_GT(received, 3000U);
}

}  // namespace
}  // namespace teleop::drivers
