// SocketCanBus on a real kernel interface (vcan0 by default, TELEOP_VCAN_IFACE overrides it).
// Every test skips, saying why, when the interface cannot be opened: development machines run
// kernels without CAN; the vcan tier runs these in a VM that has it:
//   modprobe vcan && ip link add dev vcan0 type vcan && ip link set vcan0 up
// The tests use ids 0x5F0..0x5FF and 0x1ABCDE0.. so that other traffic on the bus (candump,
// an emulator) does not disturb them: every receiving bus is filtered to those ids.
#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cerrno>
#include <cstdlib>
#include <ctime>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "teleop/drivers/error_frame.hpp"
#include "teleop/drivers/link_control.hpp"
#include "teleop/drivers/socketcan_bus.hpp"

namespace teleop::drivers {
namespace {

std::string vcan_interface() {
  const char* name = std::getenv("TELEOP_VCAN_IFACE");
  return name != nullptr && *name != '\0' ? name : "vcan0";
}

std::int64_t monotonic_ns() {
  timespec t{};
  ::clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint32_t kTestId = 0x5F1;
constexpr std::uint32_t kOtherTestId = 0x5F2;
constexpr std::uint32_t kExtendedTestId = 0x1ABCDE1;

const std::vector<CanIdFilter> kTestIds{
    CanIdFilter{0x5F0, 0x7F0},                        // 0x5F0..0x5FF, 11-bit
    CanIdFilter{0x1ABCDE0, 0x1FFFFFF0, true, false},  // 0x1ABCDE0..F, 29-bit
};

CanFrame data_frame(std::uint32_t id, std::uint8_t size, std::uint8_t first = 0x11) {
  CanFrame frame;
  frame.id = id;
  frame.size = size;
  for (std::uint8_t i = 0; i < size; ++i) frame.data[i] = static_cast<std::uint8_t>(first + i);
  return frame;
}

class SocketCanVcan : public ::testing::Test {
 protected:
  void SetUp() override {
    try {
      sender_ = open({});
    } catch (const CanError& e) {
      GTEST_SKIP() << "needs a CAN interface '" << vcan_interface() << "' (" << e.what()
                   << "); run in the vcan tier, or create one: modprobe vcan; ip link add dev "
                      "vcan0 type vcan; ip link set vcan0 up; set TELEOP_VCAN_IFACE for "
                      "another name";
    }
  }

  static std::unique_ptr<SocketCanBus> open(std::vector<CanIdFilter> filters,
                                            std::uint32_t error_classes = kDefaultErrorClasses,
                                            int receive_buffer_bytes = 0) {
    SocketCanOptions options;
    options.interface = vcan_interface();
    options.filters = std::move(filters);
    options.error_classes = error_classes;
    options.receive_buffer_bytes = receive_buffer_bytes;
    return std::make_unique<SocketCanBus>(options);
  }
  // The sender hears nothing but error frames it asked for: filter it to an id nobody uses.
  static std::vector<CanIdFilter> nothing() { return {CanIdFilter::exact(0x5FF)}; }

  std::unique_ptr<SocketCanBus> sender_;
};

void expect_same(const CanFrame& got, const CanFrame& want) {
  EXPECT_EQ(got.id, want.id);
  EXPECT_EQ(got.extended, want.extended);
  EXPECT_EQ(got.remote, want.remote);
  EXPECT_EQ(got.error, want.error);
  ASSERT_EQ(got.size, want.size);
  for (std::size_t i = 0; i < want.size; ++i) EXPECT_EQ(got.data[i], want.data[i]) << "byte " << i;
}

TEST_F(SocketCanVcan, FramesArriveIntactAtOtherSocketsButNotAtTheSender) {
  auto receiver = open(kTestIds);
  sender_ = open(kTestIds);
  CanFrame extended = data_frame(kExtendedTestId, 3);
  extended.extended = true;
  CanFrame remote = data_frame(kOtherTestId, 0);
  remote.remote = true;
  const std::array<CanFrame, 4> frames{data_frame(kTestId, 8), data_frame(kTestId, 0), extended,
                                       remote};
  for (const CanFrame& frame : frames) ASSERT_EQ(sender_->send(frame), SendStatus::sent);

  for (const CanFrame& frame : frames) {
    ReceivedFrame received;
    ASSERT_EQ(receiver->receive(received, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
    expect_same(received.frame, frame);
  }
  ReceivedFrame own;
  EXPECT_EQ(sender_->receive(own, monotonic_ns() + 20 * kMs), ReceiveStatus::timeout);
  EXPECT_EQ(sender_->counters().frames_sent, 4U);
  EXPECT_EQ(receiver->counters().frames_received, 4U);
  EXPECT_EQ(receiver->name(), vcan_interface());
}

TEST_F(SocketCanVcan, KernelFiltersPassOnlyTheSelectedIds) {
  auto only_test_id = open({CanIdFilter::exact(kTestId)});
  CanFrame extended_same_bits = data_frame(kTestId, 1);
  extended_same_bits.extended = true;
  ASSERT_EQ(sender_->send(data_frame(kOtherTestId, 1)), SendStatus::sent);
  ASSERT_EQ(sender_->send(extended_same_bits), SendStatus::sent);
  ASSERT_EQ(sender_->send(data_frame(kTestId, 2, 0x42)), SendStatus::sent);

  ReceivedFrame received;
  ASSERT_EQ(only_test_id->receive(received, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
  expect_same(received.frame, data_frame(kTestId, 2, 0x42));
  EXPECT_EQ(only_test_id->receive(received, monotonic_ns() + 50 * kMs), ReceiveStatus::timeout);
}

TEST_F(SocketCanVcan, TimestampsAreTheKernelReceiveTimeOnTheMonotonicClock) {
  auto receiver = open(kTestIds);
  const std::int64_t before_send = monotonic_ns();
  ASSERT_EQ(sender_->send(data_frame(kTestId, 4)), SendStatus::sent);
  const std::int64_t after_send = monotonic_ns();
  // Read late: a timestamp taken at read time would be at least 30 ms after the send.
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  ReceivedFrame received;
  ASSERT_EQ(receiver->receive(received, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
  EXPECT_GE(received.timestamp_ns, before_send - 1 * kMs);  // slack for the clock conversion
  EXPECT_LE(received.timestamp_ns, after_send + 10 * kMs);
  EXPECT_EQ(receiver->timestamp_fallbacks(), 0U);
}

TEST_F(SocketCanVcan, ErrorFramesArriveDecodableAndOnlyWhereSubscribed) {
  auto default_classes = open(nothing());
  auto controller_only = open(nothing(), CAN_ERR_CRTL);
  auto no_errors = open(nothing(), 0);
  sender_ = open(nothing(), 0);
  // vcan has no controller to raise errors; a raw socket may send an error frame, which the
  // kernel delivers by error class like one from a driver.
  ErrorFrameInfo bus_off;
  bus_off.bus_off = true;
  bus_off.counters_valid = true;
  bus_off.tx_error_counter = 248;
  ASSERT_EQ(sender_->send(build_error_frame(bus_off)), SendStatus::sent);

  ReceivedFrame received;
  ASSERT_EQ(default_classes->receive(received, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
  EXPECT_TRUE(received.frame.error);
  EXPECT_EQ(received.frame.id, CAN_ERR_BUSOFF | CAN_ERR_CNT);
  EXPECT_EQ(decode_error_frame(received.frame), bus_off);
  EXPECT_EQ(default_classes->counters().error_frames, 1U);
  EXPECT_EQ(controller_only->receive(received, monotonic_ns() + 50 * kMs), ReceiveStatus::timeout);
  EXPECT_EQ(no_errors->receive(received, monotonic_ns() + 20 * kMs), ReceiveStatus::timeout);
}

TEST_F(SocketCanVcan, ReceiveWaitsUntilTheDeadlineAndNoLonger) {
  auto receiver = open({CanIdFilter::exact(0x5FE)});
  const std::int64_t start = monotonic_ns();
  ReceivedFrame received;
  EXPECT_EQ(receiver->receive(received, start + 40 * kMs), ReceiveStatus::timeout);
  const std::int64_t waited = monotonic_ns() - start;
  EXPECT_GE(waited, 40 * kMs);
  EXPECT_LT(waited, 400 * kMs);  // generous: the VM runs under TCG
  // A deadline in the past polls once.
  const std::int64_t poll_start = monotonic_ns();
  EXPECT_EQ(receiver->receive(received, 0), ReceiveStatus::timeout);
  EXPECT_LT(monotonic_ns() - poll_start, 20 * kMs);
}

TEST_F(SocketCanVcan, ReceiveBatchTakesWhatIsQueued) {
  auto receiver = open(kTestIds);
  for (std::uint8_t i = 0; i < 5; ++i) {
    ASSERT_EQ(sender_->send(data_frame(kTestId, 1, i)), SendStatus::sent);
  }
  ReceivedFrame first;
  ASSERT_EQ(receiver->receive(first, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // let the rest be queued
  std::array<ReceivedFrame, 8> batch;
  ASSERT_EQ(receiver->receive_batch(batch), 4U);
  EXPECT_EQ(first.frame.data[0], 0);
  for (std::uint8_t i = 0; i < 4; ++i) EXPECT_EQ(batch[i].frame.data[0], i + 1);
  EXPECT_EQ(receiver->receive_batch(batch), 0U);
}

TEST_F(SocketCanVcan, KernelReceiveDropsAreCounted) {
  auto small = open(kTestIds, kDefaultErrorClasses, 1);  // the kernel raises it to its minimum
  constexpr int kFlood = 2000;
  int sent = 0;
  std::int64_t longest_send = 0;
  for (int i = 0; i < kFlood; ++i) {
    const std::int64_t start = monotonic_ns();
    if (sender_->send(data_frame(kTestId, 8)) == SendStatus::sent) ++sent;
    longest_send = std::max(longest_send, monotonic_ns() - start);
  }
  // A full transmit queue is retried for at most the budget (100 µs), never longer; allow for
  // scheduling noise in the VM.
  EXPECT_LT(longest_send, 50 * kMs);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::array<ReceivedFrame, 64> batch;
  std::uint64_t received = 0;
  while (const std::size_t n = small->receive_batch(batch)) received += n;
  // The drop total travels with the next frame received, so send one more after the flood.
  ASSERT_EQ(sender_->send(data_frame(kOtherTestId, 1)), SendStatus::sent);
  ReceivedFrame marker;
  ASSERT_EQ(small->receive(marker, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
  ++received;
  ++sent;
  EXPECT_GT(small->counters().frames_dropped, 0U);
  EXPECT_EQ(received + small->counters().frames_dropped, static_cast<std::uint64_t>(sent));
}

TEST_F(SocketCanVcan, SendAndReceiveAllocateNothing) {
  auto receiver = open(kTestIds);
  const CanFrame frame = data_frame(kTestId, 8);
  ReceivedFrame received;
  std::array<ReceivedFrame, 4> batch;
  const teleop::test::AllocationCounter counter;
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(sender_->send(frame), SendStatus::sent);
    ASSERT_EQ(receiver->receive(received, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
    (void)receiver->receive_batch(batch);
  }
  EXPECT_EQ(counter.allocations(), 0U);
}


// ---- LinkControl on a real interface ------------------------------------------------------------
// vcan is a CAN link type, so LinkControl accepts it, but it has no controller: no CAN state, bit
// timing, error counters or restart (libsocketcan finds no link data and prints "no link data
// found" to stderr). up()/down() work and need CAP_NET_ADMIN; the interface is brought back up.
// Bitrate, restart-ms and restart after bus-off need a real CAN controller (a lab PC with can0).
class LinkControlVcan : public ::testing::Test {
 protected:
  void SetUp() override {
    try {
      link_ = std::make_unique<LinkControl>(vcan_interface());
      (void)open_test_bus();  // the kernel has CAN_RAW too
    } catch (const CanError& e) {
      GTEST_SKIP() << "needs a CAN interface '" << vcan_interface() << "' (" << e.what()
                   << "); run in the vcan tier";
    }
  }
  static std::unique_ptr<SocketCanBus> open_test_bus() {
    SocketCanOptions options;
    options.interface = vcan_interface();
    options.filters = kTestIds;
    return std::make_unique<SocketCanBus>(options);
  }
  std::unique_ptr<LinkControl> link_;
};

// The message of the CanError `call` throws, or "" when it returns.
template <typename Call>
std::string error_of(Call call, int* system_error = nullptr) {
  try {
    call();
  } catch (const CanError& e) {
    if (system_error != nullptr) *system_error = e.system_error();
    return e.what();
  }
  return "";
}

TEST_F(LinkControlVcan, AcceptsAVcanInterfaceAndSeesItUp) {
  EXPECT_EQ(link_->interface(), vcan_interface());
  EXPECT_TRUE(link_->is_up());
}

TEST_F(LinkControlVcan, ControllerQueriesFailNamingWhatWasAsked) {
  const std::string name = vcan_interface();
  // libsocketcan fails without errno: the reply has no CAN link data.
  EXPECT_TRUE(error_of([&] { (void)link_->state(); })
                  .starts_with(name + ": reading the CAN state: the driver did not report it"));
  EXPECT_TRUE(error_of([&] { (void)link_->bitrate(); })
                  .starts_with(name + ": reading the bit timing: the driver did not report it"));
  EXPECT_TRUE(error_of([&] { (void)link_->error_counters(); })
                  .starts_with(name + ": reading the error counters: the driver did not report it"));
  EXPECT_TRUE(error_of([&] { (void)link_->restart_ms(); })
                  .starts_with(name + ": reading restart-ms: the driver did not report it"));
  // Setting the bitrate reaches the kernel, which refuses it for vcan.
  int system_error = 0;
  EXPECT_EQ(error_of([&] { link_->set_bitrate(500'000); }, &system_error),
            name + ": " + LinkControl::describe_failure("setting the bitrate to 500000 bit/s", EOPNOTSUPP));
  EXPECT_EQ(system_error, EOPNOTSUPP);
  EXPECT_FALSE(error_of([&] { link_->restart(); }).empty());
  EXPECT_TRUE(link_->is_up());  // nothing above changed the interface
}

TEST_F(LinkControlVcan, DownIsSeenBySocketsAndUpRestoresTraffic) {
  auto receiver = open_test_bus();
  auto sender = open_test_bus();
  int system_error = 0;
  const std::string down_error = error_of([&] { link_->down(); }, &system_error);
  if (system_error == EPERM || system_error == EACCES) GTEST_SKIP() << down_error;
  ASSERT_EQ(down_error, "");
  struct BringBackUp {
    LinkControl& link;
    ~BringBackUp() { (void)error_of([&] { link.up(); }); }
  } restore{*link_};
  EXPECT_FALSE(link_->is_up());

  // An open socket learns of it once (ENETDOWN), then times out as usual.
  ReceivedFrame received;
  EXPECT_EQ(receiver->receive(received, monotonic_ns() + 200 * kMs), ReceiveStatus::failed);
  EXPECT_EQ(receiver->last_error(), ENETDOWN);
  EXPECT_EQ(receiver->receive(received, monotonic_ns() + 20 * kMs), ReceiveStatus::timeout);
  EXPECT_EQ(sender->send(data_frame(kTestId, 1)), SendStatus::failed);
  EXPECT_EQ(sender->last_error(), ENETDOWN);
  // A new bus refuses the interface (require_up).
  EXPECT_TRUE(error_of([&] { (void)open_test_bus(); }).starts_with(vcan_interface() + ": interface is down"));

  ASSERT_EQ(error_of([&] { link_->up(); }), "");
  EXPECT_TRUE(link_->is_up());
  // The old sockets carry traffic again.
  ASSERT_EQ(sender->send(data_frame(kTestId, 2, 0x21)), SendStatus::sent);
  ASSERT_EQ(receiver->receive(received, monotonic_ns() + 500 * kMs), ReceiveStatus::frame);
  expect_same(received.frame, data_frame(kTestId, 2, 0x21));
}

}  // namespace
}  // namespace teleop::drivers
