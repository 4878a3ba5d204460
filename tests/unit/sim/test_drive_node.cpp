// DriveNode and ForceSensorNode on their own: SDO server answers byte for byte, NMT and boot-up,
// the CiA 402 state machine, heartbeat/SYNC loss, PDO mapping objects, malformed frames.
// (Above 500 lines: the node's dictionary is checked object by object, byte for byte.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <iterator>
#include <stdexcept>
#include <utility>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/force_sensor.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/error.hpp"
#include "teleop/sim/drive_node.hpp"
#include "teleop/sim/force_sensor_node.hpp"

namespace teleop::sim {
namespace {

using drivers::CanFrame;
using drivers::MemoryBus;
using drivers::canopen::NmtCommand;
using drivers::canopen::NmtState;
using drivers::cia402::DriveState;
using Bytes = std::vector<std::uint8_t>;

constexpr std::int64_t kMs = 1'000'000;
constexpr drivers::canopen::NodeId kNode = 5;

CanFrame frame_of(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  CanFrame frame;
  frame.id = id;
  frame.size = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (std::uint8_t byte : bytes) frame.data[i++] = byte;
  return frame;
}

Bytes bytes_of(const CanFrame& frame) { return Bytes(frame.data.begin(), frame.data.begin() + frame.size); }

// An expedited SDO frame written out by hand (not with the codec under test elsewhere).
Bytes sdo_bytes(std::uint8_t command, std::uint16_t index, std::uint8_t subindex, std::uint32_t value) {
  return {command,
          static_cast<std::uint8_t>(index & 0xFF),
          static_cast<std::uint8_t>(index >> 8),
          subindex,
          static_cast<std::uint8_t>(value & 0xFF),
          static_cast<std::uint8_t>((value >> 8) & 0xFF),
          static_cast<std::uint8_t>((value >> 16) & 0xFF),
          static_cast<std::uint8_t>((value >> 24) & 0xFF)};
}

CanFrame sdo_request(std::uint8_t command, std::uint16_t index, std::uint8_t subindex, std::uint32_t value = 0) {
  CanFrame frame;
  frame.id = 0x600 + kNode;
  frame.size = 8;
  const Bytes bytes = sdo_bytes(command, index, subindex, value);
  for (std::size_t i = 0; i < 8; ++i) frame.data[i] = bytes[i];
  return frame;
}

drivers::MemoryEndpointOptions named(const char* name) {
  drivers::MemoryEndpointOptions options;
  options.name = name;
  options.queue_capacity = 512;
  return options;
}

// One node on a MemoryBus; the test plays the master. Frames go to the node by on_frame() and
// its answers are read back from the master's endpoint.
class NodeBench {
 public:
  explicit NodeBench(DriveNodeOptions options = make_options())
      : master_(bus_.add_endpoint(named("master"))), node_(bus_.add_endpoint(named("node")), options) {
    node_.power_on(now_);
  }

  static DriveNodeOptions make_options() {
    DriveNodeOptions options;
    options.node = kNode;
    options.rated_torque_mnm = 1500;
    return options;
  }

  DriveNode& node() { return node_; }
  std::int64_t& now() { return now_; }

  // Feeds one frame; a SYNC is handled as the emulator does (latch, then TPDOs).
  FrameFeed feed(const CanFrame& frame) {
    const FrameFeed feed = node_.on_frame(frame, now_);
    if (feed == FrameFeed::sync) {
      node_.on_sync(now_);
      node_.send_tpdos();
    }
    return feed;
  }
  std::vector<CanFrame> take() {
    std::vector<CanFrame> frames;
    drivers::ReceivedFrame received;
    while (master_.receive(received, 0) == drivers::ReceiveStatus::frame) frames.push_back(received.frame);
    return frames;
  }
  // The single answer to a request.
  CanFrame answer(const CanFrame& request) {
    take();
    (void)feed(request);
    std::vector<CanFrame> frames = take();
    EXPECT_EQ(frames.size(), 1U);
    return frames.empty() ? CanFrame{} : frames.front();
  }
  void nmt(NmtCommand command, drivers::canopen::NodeId node = kNode) {
    (void)feed(drivers::canopen::encode_nmt({command, node}));
  }
  void sdo_write_ok(std::uint16_t index, std::uint8_t subindex, std::uint32_t value, std::uint8_t size) {
    const CanFrame response = answer(drivers::canopen::encode_sdo(
        {drivers::canopen::SdoKind::download_request, kNode, index, subindex, value, size, 0}, true));
    EXPECT_EQ(bytes_of(response), sdo_bytes(0x60, index, subindex, 0)) << std::hex << index;
  }
  // RPDO1 then SYNC: returns the TPDOs answered at that SYNC.
  std::vector<CanFrame> command(std::uint16_t controlword, std::int16_t torque = 0) {
    take();
    const auto raw_torque = static_cast<std::uint16_t>(torque);
    (void)feed(frame_of(0x200 + kNode, {static_cast<std::uint8_t>(controlword & 0xFF),
                                             static_cast<std::uint8_t>(controlword >> 8),
                                             static_cast<std::uint8_t>(raw_torque & 0xFF),
                                             static_cast<std::uint8_t>(raw_torque >> 8)}));
    (void)feed(drivers::canopen::encode_sync());
    return take();
  }
  // NMT start and mode CST: ready for controlwords.
  void make_operational() {
    sdo_write_ok(0x6060, 0, 10, 1);
    nmt(NmtCommand::start);
    take();
  }
  void enable(std::int16_t torque = 0) {
    make_operational();
    command(0x06);
    command(0x07);
    command(0x0F, torque);
    ASSERT_EQ(node_.drive_state(), DriveState::operation_enabled);
  }

 private:
  MemoryBus bus_;
  MemoryBus::Endpoint& master_;
  std::int64_t now_ = 0;
  DriveNode node_;
};

// ---- NMT and boot-up ----------------------------------------------------------------------------

TEST(DriveNodeNmt, BootsIntoPreOperationalWithABootUpHeartbeat) {
  MemoryBus bus;
  auto& master = bus.add_endpoint(named("master"));
  DriveNode node(bus.add_endpoint(named("node")), NodeBench::make_options());
  EXPECT_FALSE(node.powered());
  EXPECT_EQ(node.nmt_state(), NmtState::boot_up);
  node.power_on(0);
  drivers::ReceivedFrame received;
  ASSERT_EQ(master.receive(received, 0), drivers::ReceiveStatus::frame);
  EXPECT_EQ(received.frame.id, 0x705U);
  EXPECT_EQ(bytes_of(received.frame), Bytes{0x00});
  EXPECT_EQ(node.nmt_state(), NmtState::pre_operational);
  EXPECT_EQ(node.drive_state(), DriveState::switch_on_disabled);
}

TEST(DriveNodeNmt, FollowsStartStopPreOperationalAndIgnoresOtherNodes) {
  NodeBench bench;
  bench.take();
  bench.nmt(NmtCommand::start, 6);
  EXPECT_EQ(bench.node().nmt_state(), NmtState::pre_operational);
  bench.nmt(NmtCommand::start);
  EXPECT_EQ(bench.node().nmt_state(), NmtState::operational);
  bench.nmt(NmtCommand::stop, 0);  // broadcast
  EXPECT_EQ(bench.node().nmt_state(), NmtState::stopped);
  // Stopped: no SDO answers.
  bench.take();
  EXPECT_EQ(bench.feed(sdo_request(0x40, 0x6041, 0)), FrameFeed::unexpected);
  EXPECT_TRUE(bench.take().empty());
  bench.nmt(NmtCommand::enter_pre_operational);
  EXPECT_EQ(bench.node().nmt_state(), NmtState::pre_operational);
  EXPECT_TRUE(bench.take().empty());  // NMT is never answered
}

TEST(DriveNodeNmt, ResetCommunicationBootsAgainAndRestoresCommunicationObjects) {
  NodeBench bench;
  bench.sdo_write_ok(0x1017, 0, 100, 2);
  bench.sdo_write_ok(0x1016, 1, (127U << 16) | 200U, 4);
  bench.sdo_write_ok(0x6060, 0, 10, 1);
  bench.nmt(NmtCommand::start);
  bench.take();
  bench.nmt(NmtCommand::reset_communication);
  const std::vector<CanFrame> frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].id, 0x705U);
  EXPECT_EQ(bytes_of(frames[0]), Bytes{0x00});
  EXPECT_EQ(bench.node().nmt_state(), NmtState::pre_operational);
  EXPECT_EQ(bench.node().heartbeat_producer_ms(), 0);
  EXPECT_EQ(bench.node().consumer_heartbeat(), 0U);
  EXPECT_EQ(bench.node().mode_of_operation(), 10);  // the application keeps its settings

  bench.nmt(NmtCommand::reset_node);
  EXPECT_EQ(bench.take().size(), 1U);
  EXPECT_EQ(bench.node().mode_of_operation(), 0);
  EXPECT_EQ(bench.node().counters().boot_ups_sent, 3U);
}

TEST(DriveNodeNmt, ANodeToldNotToBootStaysSilent) {
  NodeBench bench;
  bench.take();
  bench.node().faults().boot_up = false;
  bench.nmt(NmtCommand::reset_communication);
  EXPECT_TRUE(bench.take().empty());
  EXPECT_EQ(bench.node().nmt_state(), NmtState::boot_up);
  (void)bench.feed(sdo_request(0x40, 0x6041, 0));
  bench.nmt(NmtCommand::start);
  bench.node().poll(1000 * kMs);
  EXPECT_TRUE(bench.take().empty());
  EXPECT_EQ(bench.node().nmt_state(), NmtState::boot_up);
  bench.node().faults().boot_up = true;
  bench.nmt(NmtCommand::reset_communication);
  EXPECT_EQ(bench.take().size(), 1U);
  EXPECT_EQ(bench.node().nmt_state(), NmtState::pre_operational);
}

TEST(DriveNodeNmt, ProducesHeartbeatsAtTheProducerTime) {
  NodeBench bench;
  bench.now() = 10 * kMs;
  bench.sdo_write_ok(0x1017, 0, 100, 2);
  bench.node().poll(10 * kMs);
  std::vector<CanFrame> frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].id, 0x705U);
  EXPECT_EQ(bytes_of(frames[0]), Bytes{0x7F});
  bench.node().poll(109 * kMs);
  EXPECT_TRUE(bench.take().empty());
  bench.nmt(NmtCommand::start);
  bench.node().poll(110 * kMs);
  frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(bytes_of(frames[0]), Bytes{0x05});
  // A late poll sends one heartbeat, not the ones it missed.
  bench.node().poll(500 * kMs);
  bench.node().poll(500 * kMs);
  EXPECT_EQ(bench.take().size(), 1U);
  bench.node().faults().heartbeat = false;
  bench.node().poll(700 * kMs);
  EXPECT_TRUE(bench.take().empty());
}

// ---- SDO server ---------------------------------------------------------------------------------

TEST(DriveNodeSdo, DownloadIsConfirmedByteForByte) {
  NodeBench bench;
  const CanFrame response = bench.answer(frame_of(0x605, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00}));
  EXPECT_EQ(response.id, 0x585U);
  EXPECT_EQ(bytes_of(response), (Bytes{0x60, 0x60, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00}));
  EXPECT_EQ(bench.node().mode_of_operation(), 10);

  // u32 with size indicated (0x23), u16 (0x2B), u32 without size (0x22).
  EXPECT_EQ(bytes_of(bench.answer(frame_of(0x605, {0x23, 0x16, 0x10, 0x01, 0xC8, 0x00, 0x7F, 0x00}))),
            (Bytes{0x60, 0x16, 0x10, 0x01, 0, 0, 0, 0}));
  EXPECT_EQ(bench.node().consumer_heartbeat(), 0x007F00C8U);
  EXPECT_EQ(bytes_of(bench.answer(frame_of(0x605, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00}))),
            (Bytes{0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0}));
  EXPECT_EQ(bench.node().heartbeat_producer_ms(), 100);
  EXPECT_EQ(bytes_of(bench.answer(frame_of(0x605, {0x22, 0x76, 0x60, 0x00, 0xD0, 0x07, 0x00, 0x00}))),
            (Bytes{0x60, 0x76, 0x60, 0x00, 0, 0, 0, 0}));
  EXPECT_EQ(bench.node().rated_torque_mnm(), 2000U);
}

TEST(DriveNodeSdo, UploadsEveryReadableObjectByteForByte) {
  NodeBench bench;
  bench.node().set_motion(-123456, 789);
  struct Expected {
    std::uint16_t index;
    std::uint8_t subindex;
    std::uint8_t command;  // 0x4F one byte, 0x4B two, 0x43 four
    std::uint32_t value;
  };
  const Expected table[] = {
      {0x1000, 0, 0x43, 0x00020192}, {0x1001, 0, 0x4F, 0},          {0x1016, 0, 0x4F, 1},
      {0x1016, 1, 0x43, 0},          {0x1017, 0, 0x4B, 0},          {0x1400, 0, 0x4F, 5},
      {0x1400, 1, 0x43, 0x205},      {0x1400, 2, 0x4F, 1},          {0x1400, 5, 0x4B, 0},
      {0x1600, 0, 0x4F, 2},
      {0x1600, 1, 0x43, 0x60400010}, {0x1600, 2, 0x43, 0x60710010}, {0x1800, 0, 0x4F, 2},
      {0x1800, 1, 0x43, 0x185},      {0x1800, 2, 0x4F, 1},          {0x1801, 1, 0x43, 0x285},
      {0x1801, 2, 0x4F, 1},          {0x1A00, 0, 0x4F, 2},          {0x1A00, 1, 0x43, 0x60410010},
      {0x1A00, 2, 0x43, 0x60640020}, {0x1A01, 0, 0x4F, 2},          {0x1A01, 1, 0x43, 0x606C0020},
      {0x1A01, 2, 0x43, 0x60770010}, {0x6040, 0, 0x4B, 0},          {0x6041, 0, 0x4B, 0x0250},
      {0x6060, 0, 0x4F, 0},          {0x6061, 0, 0x4F, 0},          {0x6064, 0, 0x43, 0xFFFE1DC0},
      {0x606C, 0, 0x43, 789},        {0x6071, 0, 0x4B, 0},          {0x6076, 0, 0x43, 1500},
      {0x6077, 0, 0x4B, 0},
  };
  for (const Expected& e : table) {
    const CanFrame response = bench.answer(sdo_request(0x40, e.index, e.subindex));
    EXPECT_EQ(response.id, 0x585U);
    EXPECT_EQ(bytes_of(response), sdo_bytes(e.command, e.index, e.subindex, e.value))
        << std::hex << "0x" << e.index << ":" << unsigned{e.subindex};
  }
  // Signed values are sent as their two's complement in the object's width.
  bench.sdo_write_ok(0x6060, 0, 10, 1);
  bench.sdo_write_ok(0x6071, 0, static_cast<std::uint16_t>(std::int16_t{-300}), 2);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x6071, 0))), sdo_bytes(0x4B, 0x6071, 0, 0xFED4));
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x6061, 0))), sdo_bytes(0x4F, 0x6061, 0, 10));
}

TEST(DriveNodeSdo, AbortsUnknownObjectsAndSubIndices) {
  NodeBench bench;
  CanFrame response = bench.answer(sdo_request(0x40, 0x1234, 0));
  EXPECT_EQ(response.id, 0x585U);
  EXPECT_EQ(bytes_of(response), (Bytes{0x80, 0x34, 0x12, 0x00, 0x00, 0x00, 0x02, 0x06}));
  response = bench.answer(sdo_request(0x2B, 0x1234, 0, 7));
  EXPECT_EQ(bytes_of(response), (Bytes{0x80, 0x34, 0x12, 0x00, 0x00, 0x00, 0x02, 0x06}));
  response = bench.answer(sdo_request(0x40, 0x6041, 1));
  EXPECT_EQ(bytes_of(response), (Bytes{0x80, 0x41, 0x60, 0x01, 0x11, 0x00, 0x09, 0x06}));
  EXPECT_EQ(bench.node().counters().sdo_aborts_sent, 3U);
}

TEST(DriveNodeSdo, AbortsWrongSizes) {
  NodeBench bench;
  // i8 0x6060 written with two bytes: too high.
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2B, 0x6060, 0, 10))),
            (Bytes{0x80, 0x60, 0x60, 0x00, 0x12, 0x00, 0x07, 0x06}));
  // u32 0x6076 written with two bytes: too low.
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2B, 0x6076, 0, 10))),
            (Bytes{0x80, 0x76, 0x60, 0x00, 0x13, 0x00, 0x07, 0x06}));
  // u16 0x6040 written without a size: four bytes do not match.
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x22, 0x6040, 0, 6))),
            (Bytes{0x80, 0x40, 0x60, 0x00, 0x10, 0x00, 0x07, 0x06}));
  EXPECT_EQ(bench.node().mode_of_operation(), 0);
  EXPECT_EQ(bench.node().rated_torque_mnm(), 1500U);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
}

TEST(DriveNodeSdo, AbortsWritesToReadOnlyObjects) {
  NodeBench bench;
  for (const auto& [index, command] : {std::pair<std::uint16_t, std::uint8_t>{0x6041, 0x2B}, {0x6064, 0x23},
                                       {0x606C, 0x23}, {0x6077, 0x2B}, {0x6061, 0x2F}, {0x1000, 0x23},
                                       {0x1001, 0x2F}}) {
    EXPECT_EQ(bytes_of(bench.answer(sdo_request(command, index, 0, 1))), sdo_bytes(0x80, index, 0, 0x06010002))
        << std::hex << index;
  }
}

TEST(DriveNodeSdo, AbortsValuesOutOfRange) {
  NodeBench bench;
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2F, 0x6060, 0, 8))), sdo_bytes(0x80, 0x6060, 0, 0x06090030));
  // Below the table's LowLimit (rated torque 0) and above its HighLimit (max torque 0x8000).
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x23, 0x6076, 0, 0))), sdo_bytes(0x80, 0x6076, 0, 0x06090032));
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2B, 0x6072, 0, 0x8000))), sdo_bytes(0x80, 0x6072, 0, 0x06090031));
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x23, 0x1016, 1, 0x01800064))),
            sdo_bytes(0x80, 0x1016, 1, 0x06090030));
}

TEST(DriveNodeSdo, AnswersAnUnknownCommandSpecifierWithAnAbort) {
  NodeBench bench;
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0xA0, 0x6041, 0))), sdo_bytes(0x80, 0x6041, 0, 0x05040001));
  EXPECT_EQ(bench.node().counters().malformed, 1U);
}

TEST(DriveNodeSdo, FaultInjectionAbortsTheChosenObject) {
  NodeBench bench;
  bench.node().faults().abort_sdo_index = 0x1017;
  bench.node().faults().abort_sdo_code = 0x08000020;
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2B, 0x1017, 0, 100))), sdo_bytes(0x80, 0x1017, 0, 0x08000020));
  EXPECT_EQ(bench.node().heartbeat_producer_ms(), 0);
}

// The knobs the drive client's tests use (tests/unit/drivers/cia402_bench.hpp): silence, objects
// the drive lacks, a value it keeps against the write.
TEST(DriveNodeSdo, FaultInjectionSilenceMissingObjectsAndKeptValues) {
  NodeBench bench;
  bench.node().faults().silent_sdo_index = 0x1017;
  bench.take();
  (void)bench.feed(drivers::canopen::encode_sdo(
      {drivers::canopen::SdoKind::download_request, kNode, 0x1017, 0, 100, 2, 0}, true));
  EXPECT_TRUE(bench.take().empty());
  EXPECT_EQ(bench.node().heartbeat_producer_ms(), 0);
  bench.node().faults().missing_objects = {0x6502, 0x1018};
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1018, 1))), sdo_bytes(0x80, 0x1018, 1, 0x06020000));
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x6502, 0))), sdo_bytes(0x80, 0x6502, 0, 0x06020000));
  EXPECT_EQ(bench.answer(sdo_request(0x40, 0x1000, 0)).data[0], 0x43);  // the others are there
  bench.node().faults().keeps_sdo_index = 0x6072;
  bench.node().faults().keeps_sdo_value = 4000;
  bench.sdo_write_ok(0x6072, 0, 5000, 2);  // confirmed...
  EXPECT_EQ(bench.node().max_torque_per_mille(), 4000);  // ...but kept
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2B, 0x6072, 0, 0x8000))), sdo_bytes(0x80, 0x6072, 0, 0x06090031))
      << "the range is still checked";
}

TEST(DriveNodeSdo, PdoMappingObjectsAcceptTheDefaultMappingOnly) {
  NodeBench bench;
  // The client's sequence for TPDO1: disable, clear, map, count, type, enable.
  bench.sdo_write_ok(0x1800, 1, 0x80000185, 4);
  bench.sdo_write_ok(0x1A00, 0, 0, 1);
  bench.sdo_write_ok(0x1A00, 1, 0x60410010, 4);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x23, 0x1A00, 2, 0x60770010))),
            sdo_bytes(0x80, 0x1A00, 2, 0x06040041));  // not the default entry
  bench.sdo_write_ok(0x1A00, 2, 0x60640020, 4);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2F, 0x1A00, 0, 3))), sdo_bytes(0x80, 0x1A00, 0, 0x06090031));
  bench.sdo_write_ok(0x1A00, 0, 2, 1);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x23, 0x1A00, 1, 0x60410010))),
            sdo_bytes(0x80, 0x1A00, 1, 0x08000022));  // count != 0
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2F, 0x1800, 2, 0xFF))), sdo_bytes(0x80, 0x1800, 2, 0x06090030));
  bench.sdo_write_ok(0x1800, 2, 1, 1);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x23, 0x1800, 1, 0x186))), sdo_bytes(0x80, 0x1800, 1, 0x06090030));

  // While TPDO1 is disabled only TPDO2 is sent.
  bench.sdo_write_ok(0x6060, 0, 10, 1);
  bench.nmt(NmtCommand::start);
  std::vector<CanFrame> tpdos = bench.command(0x06);
  ASSERT_EQ(tpdos.size(), 1U);
  EXPECT_EQ(tpdos[0].id, 0x285U);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);  // RPDO1 still works
  bench.sdo_write_ok(0x1800, 1, 0x185, 4);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2F, 0x1A00, 0, 0))), sdo_bytes(0x80, 0x1A00, 0, 0x08000022));
  tpdos = bench.command(0x06);
  ASSERT_EQ(tpdos.size(), 2U);
  EXPECT_EQ(tpdos[0].id, 0x185U);

  // Reset communication restores the default mapping.
  bench.sdo_write_ok(0x1400, 1, 0x80000205, 4);
  bench.nmt(NmtCommand::reset_communication);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1400, 1))), sdo_bytes(0x43, 0x1400, 1, 0x205));
}

// ---- CiA 402 state machine ----------------------------------------------------------------------

TEST(DriveNodeStateMachine, WalksUpToOperationEnabledAndReportsItInTpdo1) {
  NodeBench bench;
  bench.make_operational();
  bench.node().set_motion(0x01020304, -2);
  std::vector<CanFrame> tpdos = bench.command(0x06);
  ASSERT_EQ(tpdos.size(), 2U);
  EXPECT_EQ(tpdos[0].id, 0x185U);
  EXPECT_EQ(bytes_of(tpdos[0]), (Bytes{0x31, 0x02, 0x04, 0x03, 0x02, 0x01}));
  EXPECT_EQ(tpdos[1].id, 0x285U);
  EXPECT_EQ(bytes_of(tpdos[1]), (Bytes{0xFE, 0xFF, 0xFF, 0xFF, 0x00, 0x00}));
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.command(0x07);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switched_on);
  EXPECT_EQ(bench.node().statusword(), 0x0233);
  tpdos = bench.command(0x0F, 250);
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  ASSERT_EQ(tpdos.size(), 2U);
  EXPECT_EQ(bytes_of(tpdos[0]), (Bytes{0x37, 0x02, 0x04, 0x03, 0x02, 0x01}));
  EXPECT_EQ(bytes_of(tpdos[1]), (Bytes{0xFE, 0xFF, 0xFF, 0xFF, 0xFA, 0x00}));  // torque actual 250
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 250);
}

TEST(DriveNodeStateMachine, AppliesTheRpdoAtTheNextSyncOnly) {
  NodeBench bench;
  bench.make_operational();
  (void)bench.feed(frame_of(0x205, {0x06, 0x00, 0x00, 0x00}));
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  (void)bench.feed(drivers::canopen::encode_sync());
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.command(0x07);
  bench.command(0x0F, 100);
  // A newer torque acts from the next SYNC on; until then the latched one.
  (void)bench.feed(frame_of(0x205, {0x0F, 0x00, 0x2C, 0x01}));
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 100);
  EXPECT_EQ(bench.node().target_torque_per_mille(), 300);
  (void)bench.feed(drivers::canopen::encode_sync());
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 300);
}

TEST(DriveNodeStateMachine, GoesBackDownByEveryTransition) {
  NodeBench bench;
  bench.enable(400);
  bench.command(0x07, 400);  // 5: disable operation
  EXPECT_EQ(bench.node().drive_state(), DriveState::switched_on);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  bench.command(0x06);  // 6
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.command(0x00);  // 7
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  bench.command(0x06);
  bench.command(0x0F);  // 3 + 4
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  bench.command(0x06);  // 8
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.command(0x0F);
  bench.command(0x00);  // 9
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  bench.command(0x06);
  bench.command(0x07);
  bench.command(0x02);  // 10
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  bench.command(0x06);
  bench.command(0x0F, 300);
  bench.command(0x02, 300);  // 11: quick stop
  EXPECT_EQ(bench.node().drive_state(), DriveState::quick_stop_active);
  EXPECT_EQ(bench.node().statusword(), 0x0217);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  bench.command(0x0F, 300);  // stays: only disable voltage leaves quick stop active
  EXPECT_EQ(bench.node().drive_state(), DriveState::quick_stop_active);
  bench.command(0x00);  // 12
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
}

TEST(DriveNodeStateMachine, RefusesToEnableOutsideCst) {
  NodeBench bench;
  bench.nmt(NmtCommand::start);
  bench.command(0x06);
  bench.command(0x07);
  bench.command(0x0F, 500);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switched_on);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  EXPECT_EQ(bench.node().counters().enables_refused, 1U);
  // Once in CST it enables.
  bench.sdo_write_ok(0x6060, 0, 10, 1);
  bench.command(0x0F, 500);
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  // ... and refuses a mode change while enabled.
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2F, 0x6060, 0, 0))), sdo_bytes(0x80, 0x6060, 0, 0x08000022));
}

TEST(DriveNodeStateMachine, SdoControlwordActsAtOnce) {
  NodeBench bench;
  bench.sdo_write_ok(0x6040, 0, 0x06, 2);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x6041, 0))), sdo_bytes(0x4B, 0x6041, 0, 0x0231));
}

TEST(DriveNodeStateMachine, FaultNeedsARisingEdgeOfBit7) {
  NodeBench bench;
  bench.enable(300);
  bench.take();
  bench.node().inject_fault(0x2310, 0);
  std::vector<CanFrame> frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].id, 0x085U);
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0x10, 0x23, 0x03, 0, 0, 0, 0, 0}));
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  EXPECT_EQ(bench.node().statusword(), 0x0218);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  EXPECT_EQ(bench.node().error_register(), 0x03);
  EXPECT_EQ(bench.node().fault_cause(), FaultCause::injected);

  bench.command(0x0F, 300);  // no effect in fault
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  bench.command(0x00);
  frames = bench.command(0x80);  // rising edge: fault reset
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  EXPECT_EQ(bench.node().error_register(), 0);
  ASSERT_EQ(frames.size(), 3U);  // EMCY error reset, then the TPDOs
  EXPECT_EQ(frames[0].id, 0x085U);
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0, 0, 0, 0, 0, 0, 0, 0}));

  // Bit 7 held high is no new edge.
  bench.node().inject_fault(0x2310, 0);
  bench.command(0x80);
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  bench.command(0x00);
  bench.command(0x80);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
}

TEST(DriveNodeStateMachine, FaultOnEnableKnob) {
  NodeBench bench;
  bench.node().faults().fault_on_enable = true;
  bench.make_operational();
  bench.command(0x06);
  bench.command(0x07);
  const std::vector<CanFrame> frames = bench.command(0x0F, 100);
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  ASSERT_GE(frames.size(), 1U);
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0x10, 0x23, 0x03, 0, 0, 0, 0, 0}));
}

TEST(DriveNodeStateMachine, IgnoresSwitchOnKnobAndQuickStopInput) {
  NodeBench bench;
  bench.node().faults().ignores_switch_on = true;
  bench.make_operational();
  bench.command(0x06);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.command(0x07);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.command(0x0F);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
  bench.node().faults().ignores_switch_on = false;
  bench.command(0x07);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switched_on);
  bench.node().quick_stop_input(bench.now());  // not enabled: nothing
  EXPECT_EQ(bench.node().drive_state(), DriveState::switched_on);
  bench.command(0x0F);
  ASSERT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  bench.node().quick_stop_input(bench.now());
  EXPECT_EQ(bench.node().drive_state(), DriveState::quick_stop_active);
  EXPECT_EQ(bench.node().statusword() & 0x6FU, 0x07U);
}

// Switch on disabled shows the supply (bit 4) unless STO is low, so that the two can be told
// apart; a quirk switched while running shows at once.
TEST(DriveNodeStateMachine, VoltageEnabledFromSwitchOnDisabledUnlessStoIsLow) {
  NodeBench bench;
  EXPECT_EQ(bench.node().statusword(), 0x0250);
  bench.node().quirks().voltage_missing = true;
  EXPECT_EQ(bench.node().statusword(), 0x0240);
  bench.node().quirks().voltage_missing = false;
  bench.node().quirks().remote_clear = true;
  EXPECT_EQ(bench.node().statusword(), 0x0050);
}

TEST(DriveNodeStateMachine, LeavingNmtOperationalSwitchesThePowerOff) {
  NodeBench bench;
  bench.enable(300);
  bench.nmt(NmtCommand::enter_pre_operational);
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  // No PDOs outside operational: the RPDO is unexpected, SYNC brings no TPDO.
  bench.take();
  EXPECT_EQ(bench.feed(frame_of(0x205, {0x06, 0, 0, 0})), FrameFeed::unexpected);
  (void)bench.feed(drivers::canopen::encode_sync());
  EXPECT_TRUE(bench.take().empty());
  EXPECT_EQ(bench.node().drive_state(), DriveState::switch_on_disabled);
}

// ---- heartbeat consumer and SYNC monitor --------------------------------------------------------

TEST(DriveNodeMonitoring, MasterHeartbeatLossStopsTheMotor) {
  DriveNodeOptions options = NodeBench::make_options();
  options.sync_timeout_ns = 0;  // only the heartbeat consumer here
  NodeBench bench(options);
  bench.sdo_write_ok(0x1016, 1, (127U << 16) | 200U, 4);
  bench.enable(300);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 300);
  // Not armed before the first heartbeat (CiA 301).
  bench.node().poll(1000 * kMs);
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);

  bench.now() = 1000 * kMs;
  EXPECT_EQ(bench.feed(frame_of(0x77F, {0x05})), FrameFeed::handled);
  (void)bench.feed(drivers::canopen::encode_sync());
  bench.take();
  bench.node().poll(1200 * kMs);
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  bench.now() = 1200 * kMs;
  (void)bench.feed(drivers::canopen::encode_sync());  // SYNC keeps coming; the heartbeat does not
  bench.take();
  bench.node().poll(1200 * kMs + 1);
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  EXPECT_EQ(bench.node().fault_cause(), FaultCause::heartbeat_lost);
  const std::vector<CanFrame> frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].id, 0x085U);
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0x30, 0x81, 0x11, 0, 0, 0, 0, 0}));
  EXPECT_EQ(bench.node().error_register(), 0x11);
  // One event per loss.
  bench.node().poll(2000 * kMs);
  EXPECT_TRUE(bench.take().empty());
}

TEST(DriveNodeMonitoring, SyncLossStopsTheMotorWhileEnabled) {
  NodeBench bench;
  bench.now() = 5 * kMs;
  bench.enable(300);
  bench.take();
  bench.node().poll(25 * kMs);  // sync timeout 20 ms after the SYNC at 5 ms
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  bench.node().poll(25 * kMs + 1);
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  EXPECT_EQ(bench.node().fault_cause(), FaultCause::sync_lost);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  const std::vector<CanFrame> frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0x01, 0xFF, 0x81, 0, 0, 0, 0, 0}));
}

TEST(DriveNodeMonitoring, SyncIsNotMonitoredWhileDisabled) {
  NodeBench bench;
  bench.make_operational();
  bench.command(0x06);
  bench.node().poll(10'000 * kMs);
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
}

TEST(DriveNodeMonitoring, NoEmcyInStopped) {
  NodeBench bench;
  bench.nmt(NmtCommand::start);
  bench.nmt(NmtCommand::stop);
  bench.take();
  bench.node().inject_fault(0x2310, 0);
  EXPECT_TRUE(bench.take().empty());
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
}

// ---- RPDO deadline monitoring (CiA 301: 0x1400:05, the event timer of an RPDO) ---------------------

// NodeBench with the SYNC monitor off, the deadline 3 ms written, and enabled with `torque` at
// t = 10 ms (its last RPDO1 then).
struct DeadlineBench {
  explicit DeadlineBench(std::int16_t torque = 200) : bench(options()) {
    bench.sdo_write_ok(0x1400, 5, 3, 2);
    bench.now() = 10 * kMs;
    bench.enable(torque);
    bench.take();
  }
  static DriveNodeOptions options() {
    DriveNodeOptions o = NodeBench::make_options();
    o.sync_timeout_ns = 0;
    return o;
  }
  NodeBench bench;
};

TEST(DriveNodeDeadline, EventTimerIsAnUnsigned16ReadAndWrittenAndResetByResetCommunication) {
  NodeBench bench;
  bench.sdo_write_ok(0x1400, 5, 3, 2);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1400, 5))), sdo_bytes(0x4B, 0x1400, 5, 3));
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1400, 0))), sdo_bytes(0x4F, 0x1400, 0, 5));
  bench.sdo_write_ok(0x1400, 5, 65535, 2);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1400, 5))), sdo_bytes(0x4B, 0x1400, 5, 65535));
  // One byte is too little, four too many (abort 0x06070013 / 0x06070012).
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x2F, 0x1400, 5, 3))), sdo_bytes(0x80, 0x1400, 5, 0x06070013));
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x23, 0x1400, 5, 3))), sdo_bytes(0x80, 0x1400, 5, 0x06070012));
  // TPDOs have no event timer here, and RPDO1 no sub-index 3 or 4.
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1800, 5))), sdo_bytes(0x80, 0x1800, 5, 0x06090011));
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1400, 3))), sdo_bytes(0x80, 0x1400, 3, 0x06090011));
  bench.nmt(NmtCommand::reset_communication);
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1400, 5))), sdo_bytes(0x4B, 0x1400, 5, 0));
}

// No RPDO1 for longer than the event time while operation enabled: fault with EMCY 0x8250, torque
// off from the deadline's instant on (torque_at), error register generic + communication.
TEST(DriveNodeDeadline, NoRpdoForLongerThanTheEventTimeStopsTheMotorWithEmcy8250) {
  DeadlineBench d;
  NodeBench& bench = d.bench;
  DriveNode& node = bench.node();
  EXPECT_EQ(node.applied_torque_per_mille(), 200);
  const std::int64_t deadline = 13 * kMs;  // 3 ms after the last RPDO1 (10 ms)
  EXPECT_EQ(node.torque_at(deadline - 1), 200);
  EXPECT_EQ(node.torque_at(deadline), 0);  // expired, not yet noticed: off all the same
  EXPECT_EQ(node.next_torque_change_ns(11 * kMs), deadline);
  node.poll(deadline);  // expires strictly after the event time
  EXPECT_EQ(node.drive_state(), DriveState::operation_enabled);
  EXPECT_TRUE(bench.take().empty());
  node.poll(20 * kMs);  // noticed late
  EXPECT_EQ(node.drive_state(), DriveState::fault);
  EXPECT_EQ(node.fault_cause(), FaultCause::rpdo_timeout);
  EXPECT_EQ(node.applied_torque_per_mille(), 0);
  EXPECT_EQ(node.error_register(), 0x11);
  const std::vector<CanFrame> frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].id, 0x085U);
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0x50, 0x82, 0x11, 0, 0, 0, 0, 0}));
  // The plant, integrating from the last SYNC, still gets the torque up to the deadline.
  EXPECT_EQ(node.torque_at(12 * kMs), 200);
  EXPECT_EQ(node.torque_at(deadline), 0);
  EXPECT_EQ(node.next_torque_change_ns(12 * kMs), deadline);
  EXPECT_EQ(node.next_torque_change_ns(deadline), INT64_MAX);
  // One event per loss.
  node.poll(100 * kMs);
  EXPECT_TRUE(bench.take().empty());
  EXPECT_STREQ(fault_cause_name(FaultCause::rpdo_timeout), "RPDO timeout");
}

// RPDO1s within the event time keep it going; a SYNC or an RPDO after the deadline finds the drive
// in fault already (it does not latch the new torque).
TEST(DriveNodeDeadline, RpdosInTimeKeepItEnabledAndALateOneComesTooLate) {
  DeadlineBench d;
  NodeBench& bench = d.bench;
  for (int k = 1; k <= 100; ++k) {
    bench.now() = (10 + 2 * k) * kMs;  // every 2 ms
    bench.command(0x0F, 150);
  }
  EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 150);
  bench.now() = 214 * kMs;  // 4 ms after the last one
  bench.command(0x0F, 400);
  EXPECT_EQ(bench.node().drive_state(), DriveState::fault);
  EXPECT_EQ(bench.node().fault_cause(), FaultCause::rpdo_timeout);
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 0);
  EXPECT_EQ(bench.node().torque_at(213 * kMs - 1), 150);  // what acted until the deadline
  EXPECT_EQ(bench.node().torque_at(213 * kMs), 0);
}

// CiA 301: monitoring starts with the first RPDO1 after the event timer is written; 0 is off; it
// acts only while operation is enabled, and restarts when operation is enabled again.
TEST(DriveNodeDeadline, MonitorsOnlyOnceArmedAndWhileOperationEnabled) {
  {
    NodeBench bench(DeadlineBench::options());
    bench.make_operational();
    bench.sdo_write_ok(0x6040, 0, 0x06, 2);  // by SDO: no RPDO1
    bench.sdo_write_ok(0x6040, 0, 0x0F, 2);
    bench.sdo_write_ok(0x1400, 5, 3, 2);
    ASSERT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
    bench.node().poll(1000 * kMs);
    EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);  // never armed
  }
  {
    DeadlineBench d;  // enabled with the deadline, then shut down (ready to switch on)
    d.bench.now() = 11 * kMs;
    d.bench.command(0x06);
    EXPECT_EQ(d.bench.node().drive_state(), DriveState::ready_to_switch_on);
    d.bench.node().poll(1000 * kMs);
    EXPECT_EQ(d.bench.node().fault_cause(), FaultCause::none);
    // Enabled again after a long rest: the deadline runs from the enable, not from the rest.
    d.bench.now() = 1000 * kMs;
    d.bench.command(0x0F, 100);
    ASSERT_EQ(d.bench.node().drive_state(), DriveState::operation_enabled);
    d.bench.node().poll(1002 * kMs);
    EXPECT_EQ(d.bench.node().drive_state(), DriveState::operation_enabled);
    d.bench.node().poll(1003 * kMs + 1);
    EXPECT_EQ(d.bench.node().fault_cause(), FaultCause::rpdo_timeout);
  }
  {
    NodeBench bench(DeadlineBench::options());
    bench.sdo_write_ok(0x1400, 5, 0, 2);  // off
    bench.enable(100);
    bench.node().poll(1000 * kMs);
    EXPECT_EQ(bench.node().drive_state(), DriveState::operation_enabled);
  }
}

// A new master after the old one died (the systemd tier's watchdog restart, issue 21): the old
// master armed the deadline and stopped, the drive faulted with 0x8250. The new master's start-up
// resets communication and configures by SDO for longer than the deadline, without RPDOs. CiA
// 301: NMT reset communication puts 0x1400:05 back to 0, monitoring off; the event timer written
// again arms with the first RPDO1 after it, and only a drive in operation enabled has a deadline
// to miss. Nothing of the old master's monitoring carries over, and the new arming works.
TEST(DriveNodeDeadline, ANewMasterAfterResetCommunicationIsNotHeldToTheOldMastersDeadline) {
  DeadlineBench d;  // deadline 3 ms, enabled with torque 200 at 10 ms (the old master's last RPDO1)
  NodeBench& bench = d.bench;
  DriveNode& node = bench.node();
  node.poll(20 * kMs);
  ASSERT_EQ(node.fault_cause(), FaultCause::rpdo_timeout);
  const auto rpdo_timeouts = [&] {
    int n = 0;
    for (const CanFrame& f : bench.take()) n += f.id == 0x085U && f.data[0] == 0x50 && f.data[1] == 0x82;
    return n;
  };
  EXPECT_EQ(rpdo_timeouts(), 1);
  // The new master, 2 s later: reset communication (the boot-up announces the fault present).
  bench.now() = 2000 * kMs;
  bench.nmt(NmtCommand::reset_communication);
  EXPECT_EQ(node.nmt_state(), NmtState::pre_operational);
  EXPECT_EQ(node.drive_state(), DriveState::fault);
  bench.take();
  EXPECT_EQ(bytes_of(bench.answer(sdo_request(0x40, 0x1400, 5))), sdo_bytes(0x4B, 0x1400, 5, 0));
  // SDO configuration, 50 ms of it, then NMT start; no RPDO1 for 200 ms.
  bench.now() = 2050 * kMs;
  bench.sdo_write_ok(0x1400, 5, 3, 2);
  bench.now() = 2100 * kMs;
  bench.make_operational();
  for (std::int64_t t = 2100; t <= 2300; t += 10) node.poll(t * kMs);
  EXPECT_EQ(rpdo_timeouts(), 0);
  // Fault reset and enable by RPDO1 (one every 1 ms), then 100 ms of RPDO1s every 2 ms: enabled.
  bench.now() = 2300 * kMs;
  for (const int controlword : {0x00, 0x80, 0x06, 0x07}) {
    bench.command(static_cast<std::uint16_t>(controlword));
    bench.now() += kMs;
  }
  bench.command(0x0F, 100);
  ASSERT_EQ(node.drive_state(), DriveState::operation_enabled);
  for (int k = 1; k <= 50; ++k) {
    bench.now() += 2 * kMs;
    bench.command(0x0F, 100);
    node.poll(bench.now() + kMs);
  }
  EXPECT_EQ(node.drive_state(), DriveState::operation_enabled);
  EXPECT_EQ(node.fault_cause(), FaultCause::none);
  EXPECT_EQ(rpdo_timeouts(), 0);
  // The new master's deadline is armed: no RPDO1 for longer than 3 ms faults again.
  node.poll(bench.now() + 3 * kMs + 1);
  EXPECT_EQ(node.fault_cause(), FaultCause::rpdo_timeout);
  EXPECT_EQ(rpdo_timeouts(), 1);
}

// Several monitors expired while nobody looked (a stall): the first to expire is the cause, and
// the torque went off at its instant.
TEST(DriveNodeDeadline, TheFirstMonitorToExpireIsTheCause) {
  NodeBench bench;  // SYNC monitor 20 ms
  bench.sdo_write_ok(0x1400, 5, 30, 2);
  bench.now() = 10 * kMs;
  bench.enable(250);
  bench.take();
  EXPECT_EQ(bench.node().next_torque_change_ns(10 * kMs), 30 * kMs);  // SYNC at 10 ms + 20 ms
  bench.node().poll(100 * kMs);
  EXPECT_EQ(bench.node().fault_cause(), FaultCause::sync_lost);
  EXPECT_EQ(bench.node().torque_at(29 * kMs), 250);
  EXPECT_EQ(bench.node().torque_at(30 * kMs), 0);
  const std::vector<CanFrame> frames = bench.take();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0x01, 0xFF, 0x81, 0, 0, 0, 0, 0}));
}

// ---- malformed frames ---------------------------------------------------------------------------

TEST(DriveNodeMalformed, CountsAndIgnoresBadFramesOnItsIds) {
  NodeBench bench;
  bench.make_operational();
  bench.command(0x06);
  const std::uint16_t statusword = bench.node().statusword();
  const DriveNodeCounters before = bench.node().counters();
  CanFrame remote = frame_of(0x205, {0x0F, 0, 0, 0});
  remote.remote = true;
  CanFrame extended = frame_of(0x205, {0x0F, 0, 0, 0});
  extended.extended = true;
  const CanFrame malformed[] = {
      frame_of(0x000, {0x01}),                         // NMT with DLC 1
      frame_of(0x000, {0x01, kNode, 0x00}),            // NMT with DLC 3
      frame_of(0x000, {0x55, kNode}),                  // unknown NMT command
      frame_of(0x605, {0x2F, 0x60, 0x60, 0, 1, 0, 0}),  // SDO with DLC 7
      frame_of(0x205, {0x0F, 0x00, 0x10}),             // RPDO1 with DLC 3
      frame_of(0x205, {0x0F, 0x00, 0x10, 0x00, 0x00}),  // RPDO1 with DLC 5
      remote,
      frame_of(0x080, {0x01, 0x02}),                   // SYNC with DLC 2
  };
  for (const CanFrame& frame : malformed) {
    EXPECT_EQ(bench.feed(frame), FrameFeed::malformed) << std::hex << frame.id;
  }
  const CanFrame unexpected[] = {
      frame_of(0x185, {0x37, 0x02, 0, 0, 0, 0}),  // someone transmits our TPDO1
      frame_of(0x705, {0x05}),                    // our heartbeat
      frame_of(0x305, {0x00, 0x00}),              // unmapped RPDO2
  };
  for (const CanFrame& frame : unexpected) {
    EXPECT_EQ(bench.feed(frame), FrameFeed::unexpected) << std::hex << frame.id;
  }
  EXPECT_EQ(bench.feed(extended), FrameFeed::not_for_us);
  EXPECT_EQ(bench.feed(frame_of(0x606, {0x40, 0x41, 0x60, 0, 0, 0, 0, 0})), FrameFeed::not_for_us);
  EXPECT_EQ(bench.feed(frame_of(0x7FF, {})), FrameFeed::not_for_us);
  EXPECT_TRUE(bench.take().empty());
  EXPECT_EQ(bench.node().counters().malformed - before.malformed, std::size(malformed));
  EXPECT_EQ(bench.node().counters().unexpected - before.unexpected, std::size(unexpected));
  EXPECT_EQ(bench.node().counters().frames_handled, before.frames_handled);
  EXPECT_EQ(bench.node().statusword(), statusword);
  EXPECT_EQ(bench.node().nmt_state(), NmtState::operational);
  // A SYNC still applies no controlword: the malformed RPDOs left nothing pending.
  (void)bench.feed(drivers::canopen::encode_sync());
  EXPECT_EQ(bench.node().drive_state(), DriveState::ready_to_switch_on);
}

TEST(DriveNodeOptionsCheck, RefusesBadNodeIds) {
  MemoryBus bus;
  auto& endpoint = bus.add_endpoint(named("node"));
  DriveNodeOptions options;
  options.node = 0;
  EXPECT_THROW(DriveNode(endpoint, options), Error);
  options.node = 128;
  EXPECT_THROW(DriveNode(endpoint, options), Error);
  options.node = 1;
  options.rated_torque_mnm = 0;
  EXPECT_THROW(DriveNode(endpoint, options), Error);
}

// ---- force sensor node --------------------------------------------------------------------------

TEST(ForceSensorNode, SendsRawValuesTheClientDecodes) {
  MemoryBus bus;
  auto& master = bus.add_endpoint(named("master"));
  drivers::ForceSensorConfig config;
  config.node = 20;
  config.axes = 3;
  config.raw_type = drivers::ForceRawType::i32;
  config.first_tpdo = 2;
  config.scale = {1e-3, 2e-3, 1e-3, 1, 1, 1};
  config.offset = {0.5, 0, -1, 0, 0, 0};
  ForceSensorNode sensor(bus.add_endpoint(named("sensor")), config);
  sensor.power_on();
  drivers::ReceivedFrame received;
  ASSERT_EQ(master.receive(received, 0), drivers::ReceiveStatus::frame);
  EXPECT_EQ(received.frame.id, 0x714U);  // boot-up
  EXPECT_EQ(sensor.nmt_state(), NmtState::operational);  // self-starting

  sensor.set_force(0, 2.5);    // (2.5 - 0.5) / 1e-3 = 2000
  sensor.set_force(1, -1.0);   // -500
  sensor.set_force(2, -1.0);   // 0
  sensor.set_force(3, 99.0);   // beyond the axes: ignored
  sensor.send_tpdos();
  std::vector<CanFrame> frames;
  while (master.receive(received, 0) == drivers::ReceiveStatus::frame) frames.push_back(received.frame);
  ASSERT_EQ(frames.size(), 2U);
  EXPECT_EQ(frames[0].id, 0x294U);  // TPDO2: axes 0 and 1
  EXPECT_EQ(bytes_of(frames[0]), (Bytes{0xD0, 0x07, 0x00, 0x00, 0x0C, 0xFE, 0xFF, 0xFF}));
  EXPECT_EQ(frames[1].id, 0x394U);  // TPDO3: axis 2
  EXPECT_EQ(bytes_of(frames[1]), (Bytes{0, 0, 0, 0}));

  drivers::ForceSensorClient client(config);
  client.begin_cycle();
  for (const CanFrame& frame : frames) EXPECT_EQ(client.on_frame(frame, 0), drivers::ForceFeed::updated);
  EXPECT_TRUE(client.sample().fresh);
  EXPECT_NEAR(client.sample().force[0], 2.5, 1e-12);
  EXPECT_NEAR(client.sample().force[1], -1.0, 1e-12);
  EXPECT_NEAR(client.sample().force[2], -1.0, 1e-12);
}

TEST(ForceSensorNode, SaturatesI16AndObeysNmt) {
  MemoryBus bus;
  auto& master = bus.add_endpoint(named("master"));
  drivers::ForceSensorConfig config;
  config.node = 21;
  config.axes = 1;
  config.raw_type = drivers::ForceRawType::i16;
  config.scale[0] = 0.01;
  ForceSensorNode sensor(bus.add_endpoint(named("sensor")), config);
  sensor.power_on();
  sensor.set_force(0, 1e6);
  EXPECT_EQ(sensor.raw(0), 32767);
  sensor.set_force(0, -1e6);
  EXPECT_EQ(sensor.raw(0), -32768);
  sensor.set_force(0, std::nan(""));
  EXPECT_EQ(sensor.raw(0), 0);
  EXPECT_EQ(sensor.counters().saturated, 3U);
  EXPECT_EQ(sensor.on_frame(drivers::canopen::encode_nmt({NmtCommand::stop, 21})), FrameFeed::handled);
  drivers::ReceivedFrame received;
  while (master.receive(received, 0) == drivers::ReceiveStatus::frame) {
  }
  sensor.send_tpdos();
  EXPECT_EQ(master.receive(received, 0), drivers::ReceiveStatus::timeout);
  EXPECT_EQ(sensor.on_frame(drivers::canopen::encode_nmt({NmtCommand::start, 0})), FrameFeed::handled);
  sensor.set_force(0, -1.0);  // -100
  sensor.send_tpdos();
  ASSERT_EQ(master.receive(received, 0), drivers::ReceiveStatus::frame);
  EXPECT_EQ(received.frame.id, 0x195U);  // TPDO1 of node 21
  EXPECT_EQ(bytes_of(received.frame), (Bytes{0x9C, 0xFF}));
  // Anything on its SDO channel gets "object does not exist".
  EXPECT_EQ(sensor.on_frame(sdo_request(0x40, 0x1000, 0)), FrameFeed::not_for_us);  // node 5's channel
  CanFrame request = sdo_request(0x40, 0x1000, 0);
  request.id = 0x615;
  EXPECT_EQ(sensor.on_frame(request), FrameFeed::handled);
  ASSERT_EQ(master.receive(received, 0), drivers::ReceiveStatus::frame);
  EXPECT_EQ(bytes_of(received.frame), sdo_bytes(0x80, 0x1000, 0, 0x06020000));
}

// 0x60FD (digital inputs): SDO-readable, mappable into TPDO3 (0x385 here), which is off at
// power-on unless the drive was set up to send it (options.tpdo3).
TEST(DriveNodePdo, DigitalInputsReadBySdoAndSentInTpdo3OnceEnabled) {
  NodeBench bench;
  bench.node().set_digital_inputs(0x00010004U);
  const CanFrame read = bench.answer(drivers::canopen::encode_sdo(
      {drivers::canopen::SdoKind::upload_request, kNode, 0x60FD, 0, 0, 0, 0}, true));
  EXPECT_EQ(bytes_of(read), (Bytes{0x43, 0xFD, 0x60, 0x00, 0x04, 0x00, 0x01, 0x00}));
  bench.make_operational();
  const auto has_tpdo3 = [](const std::vector<CanFrame>& frames) {
    for (const CanFrame& f : frames) {
      if (f.id == 0x380U + kNode) return true;
    }
    return false;
  };
  EXPECT_FALSE(has_tpdo3(bench.command(0x06))) << "TPDO3 is off at power-on";
  // The master's mapping step, as the boot plan writes it for TPDO3.
  bench.nmt(NmtCommand::enter_pre_operational);
  bench.sdo_write_ok(0x1802, 1, 0x80000385U, 4);
  bench.sdo_write_ok(0x1A02, 0, 0, 1);
  bench.sdo_write_ok(0x1A02, 1, 0x60FD0020U, 4);
  bench.sdo_write_ok(0x1A02, 0, 1, 1);
  bench.sdo_write_ok(0x1802, 2, 1, 1);
  bench.sdo_write_ok(0x1802, 1, 0x385U, 4);
  bench.nmt(NmtCommand::start);
  const std::vector<CanFrame> frames = bench.command(0x06);
  ASSERT_TRUE(has_tpdo3(frames));
  for (const CanFrame& f : frames) {
    if (f.id == 0x385U) {
      EXPECT_EQ(bytes_of(f), (Bytes{0x04, 0x00, 0x01, 0x00}));
    }
  }
  bench.node().faults().tpdo3 = false;  // the inputs' frame lost, the rest still sent
  const std::vector<CanFrame> without = bench.command(0x06);
  EXPECT_FALSE(has_tpdo3(without));
  EXPECT_FALSE(without.empty());
}

TEST(DriveNodePdo, ADriveSetUpToSendItsInputsHasTpdo3OnAtPowerOn) {
  DriveNodeOptions options = NodeBench::make_options();
  options.tpdo3 = true;
  NodeBench bench(options);
  bench.make_operational();
  bench.node().set_digital_inputs(1U << 16U);
  bool sent = false;
  for (const CanFrame& f : bench.command(0x06)) sent |= f.id == 0x385U && bytes_of(f) == Bytes{0x00, 0x00, 0x01, 0x00};
  EXPECT_TRUE(sent);
}

}  // namespace
}  // namespace teleop::sim
