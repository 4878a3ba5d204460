// The emulated drive's SDO server against hand-written CiA 301 frames (segmented transfers, the
// toggle bit, every abort code of a misuse), its CiA 301/402 objects, and its EDS read back and
// compared with the live dictionary over SDO (SdoClient on a MemoryBus).
#include <gtest/gtest.h>

#include <initializer_list>
#include <string>
#include <vector>

#include "sdo_bench.hpp"
#include "teleop/drivers/canopen/eds.hpp"
#include "teleop/sim/eds_export.hpp"
#include "teleop/sim/object_dictionary.hpp"

namespace teleop::sim {
namespace {

using drivers::CanFrame;
using testing::SdoBench;
using Bytes = std::vector<std::uint8_t>;
namespace co = drivers::canopen;

constexpr co::NodeId kNode = 5;
constexpr std::int64_t kMs = 1'000'000;

DriveNodeOptions options() {
  DriveNodeOptions o;
  o.node = kNode;
  o.rated_torque_mnm = 1500;
  return o;
}

CanFrame request(std::initializer_list<std::uint8_t> bytes) {
  CanFrame frame;
  frame.id = 0x600 + kNode;
  frame.size = 8;
  std::size_t i = 0;
  for (const std::uint8_t b : bytes) frame.data[i++] = b;
  return frame;
}

Bytes bytes_of(const CanFrame& frame) { return Bytes(frame.data.begin(), frame.data.begin() + frame.size); }

// The single answer to a request, as bytes.
Bytes answer(SdoBench& bench, const CanFrame& frame) {
  const std::vector<CanFrame> answers = bench.to_node(frame);
  EXPECT_EQ(answers.size(), 1U);
  if (answers.empty()) return {};
  EXPECT_EQ(answers.front().id, 0x580U + kNode);
  return bytes_of(answers.front());
}

Bytes abort_bytes(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
  return {0x80,
          static_cast<std::uint8_t>(index & 0xFF),
          static_cast<std::uint8_t>(index >> 8),
          sub,
          static_cast<std::uint8_t>(code & 0xFF),
          static_cast<std::uint8_t>((code >> 8) & 0xFF),
          static_cast<std::uint8_t>((code >> 16) & 0xFF),
          static_cast<std::uint8_t>(code >> 24)};
}

TEST(DriveSdoSegmented, UploadsTheDeviceNameInSegments) {
  DriveNodeOptions o = options();
  o.device_name = "Drive-0123456789";  // 16 bytes: 7 + 7 + 2
  SdoBench bench(o);
  EXPECT_EQ(answer(bench, request({0x40, 0x08, 0x10, 0x00})), (Bytes{0x41, 0x08, 0x10, 0x00, 16, 0, 0, 0}));
  EXPECT_EQ(answer(bench, request({0x60})), (Bytes{0x00, 'D', 'r', 'i', 'v', 'e', '-', '0'}));
  EXPECT_EQ(answer(bench, request({0x70})), (Bytes{0x10, '1', '2', '3', '4', '5', '6', '7'}));
  // Last: toggle 0, n = 5 (0x0A), c = 1.
  EXPECT_EQ(answer(bench, request({0x60})), (Bytes{0x0B, '8', '9', 0, 0, 0, 0, 0}));
  // The transfer is over: another segment request has no transfer.
  EXPECT_EQ(answer(bench, request({0x70})), abort_bytes(0, 0, 0x05040001));
  // Through the client, all three strings.
  EXPECT_TRUE(bench.read(0x1008, 0).ok());
  EXPECT_EQ(bench.client().text(), "Drive-0123456789");
  EXPECT_TRUE(bench.read(0x1009, 0).ok());
  EXPECT_EQ(bench.client().text(), "emulator");
  EXPECT_TRUE(bench.read(0x100A, 0).ok());
  EXPECT_EQ(bench.client().text(), "teleop-vcan-sim");
}

TEST(DriveSdoSegmented, ChecksTheToggleBit) {
  SdoBench bench(options());
  (void)answer(bench, request({0x40, 0x08, 0x10, 0x00}));
  EXPECT_EQ(answer(bench, request({0x70})), abort_bytes(0x1008, 0, 0x05030000));  // first must be 0
  (void)answer(bench, request({0x21, 0x72, 0x60, 0x00, 2, 0, 0, 0}));  // segmented write of 0x6072
  EXPECT_EQ(answer(bench, request({0x1B, 0x2C, 0x01})), abort_bytes(0x6072, 0, 0x05030000));
  EXPECT_EQ(bench.node().max_torque_per_mille(), 0x7FFF);
}

TEST(DriveSdoSegmented, DownloadsANumberInSegments) {
  SdoBench bench(options());
  EXPECT_EQ(answer(bench, request({0x21, 0x72, 0x60, 0x00, 2, 0, 0, 0})), (Bytes{0x60, 0x72, 0x60, 0, 0, 0, 0, 0}));
  // Two bytes, toggle 0, n = 5, last: 0x0B. The answer carries the toggle: 0x20.
  EXPECT_EQ(answer(bench, request({0x0B, 0x2C, 0x01})), (Bytes{0x20, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(bench.node().max_torque_per_mille(), 300);
  // Through the client (two segments of a 4-byte value are not needed; one segmented is).
  const std::vector<std::uint8_t> value{0xDC, 0x05, 0x00, 0x00};
  EXPECT_TRUE(bench.write_data(0x6076, 0, value, /*segmented=*/true).ok());
  EXPECT_EQ(bench.node().rated_torque_mnm(), 1500U);
}

TEST(DriveSdoSegmented, AbortsLengthErrors) {
  SdoBench bench(options());
  // Indicated 4 bytes for a UNSIGNED16: too high; 1 byte: too low (at the initiate).
  EXPECT_EQ(answer(bench, request({0x21, 0x72, 0x60, 0x00, 4, 0, 0, 0})), abort_bytes(0x6072, 0, 0x06070012));
  EXPECT_EQ(answer(bench, request({0x21, 0x72, 0x60, 0x00, 1, 0, 0, 0})), abort_bytes(0x6072, 0, 0x06070013));
  // Indicated 2, sent 3: more than indicated.
  (void)answer(bench, request({0x21, 0x72, 0x60, 0x00, 2, 0, 0, 0}));
  EXPECT_EQ(answer(bench, request({0x09, 1, 2, 3})), abort_bytes(0x6072, 0, 0x06070012));
  // Indicated 4 for 0x6076, sent 2 and the end: not what was indicated.
  (void)answer(bench, request({0x21, 0x76, 0x60, 0x00, 4, 0, 0, 0}));
  EXPECT_EQ(answer(bench, request({0x0B, 1, 2})), abort_bytes(0x6076, 0, 0x06070010));
  // Not indicated, 3 bytes to a UNSIGNED16: too high when it ends.
  (void)answer(bench, request({0x20, 0x72, 0x60, 0x00}));
  EXPECT_EQ(answer(bench, request({0x09, 1, 2, 3})), abort_bytes(0x6072, 0, 0x06070012));
  EXPECT_EQ(bench.node().rated_torque_mnm(), 1500U);
  EXPECT_EQ(bench.node().max_torque_per_mille(), 0x7FFF);
}

TEST(DriveSdoSegmented, ATransferLeftSilentTimesOut) {
  SdoBench bench(options());
  (void)answer(bench, request({0x40, 0x08, 0x10, 0x00}));
  bench.node().poll(999 * kMs);
  EXPECT_TRUE(bench.frames().empty());
  bench.node().poll(1001 * kMs);
  const std::vector<CanFrame> frames = bench.frames();
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(bytes_of(frames[0]), abort_bytes(0x1008, 0, 0x05040000));
  EXPECT_EQ(answer(bench, request({0x60})), abort_bytes(0, 0, 0x05040001));  // it is gone
}

TEST(DriveSdoAborts, EveryMisuseHasItsCode) {
  SdoBench bench(options());
  EXPECT_EQ(answer(bench, request({0x40, 0x02, 0x10, 0x00})), abort_bytes(0x1002, 0, 0x06020000));
  EXPECT_EQ(answer(bench, request({0x40, 0x18, 0x10, 0x05})), abort_bytes(0x1018, 5, 0x06090011));
  EXPECT_EQ(answer(bench, request({0x23, 0x18, 0x10, 0x01, 1, 0, 0, 0})), abort_bytes(0x1018, 1, 0x06010002));
  EXPECT_EQ(answer(bench, request({0x21, 0x08, 0x10, 0x00, 3, 0, 0, 0})), abort_bytes(0x1008, 0, 0x06010002));
  EXPECT_EQ(answer(bench, request({0x40, 0x01, 0x20, 0x00})), abort_bytes(0x2001, 0, 0x06010001));
  EXPECT_EQ(answer(bench, request({0x22, 0x72, 0x60, 0x00, 1, 0, 0, 0})), abort_bytes(0x6072, 0, 0x06070010));
  EXPECT_EQ(answer(bench, request({0x23, 0x72, 0x60, 0x00, 1, 0, 0, 0})), abort_bytes(0x6072, 0, 0x06070012));
  EXPECT_EQ(answer(bench, request({0x2F, 0x72, 0x60, 0x00, 1, 0, 0, 0})), abort_bytes(0x6072, 0, 0x06070013));
  EXPECT_EQ(answer(bench, request({0x2F, 0x60, 0x60, 0x00, 4, 0, 0, 0})), abort_bytes(0x6060, 0, 0x06090030));
  EXPECT_EQ(answer(bench, request({0x2B, 0x72, 0x60, 0x00, 0x00, 0x80})), abort_bytes(0x6072, 0, 0x06090031));
  EXPECT_EQ(answer(bench, request({0x23, 0x76, 0x60, 0x00, 0, 0, 0, 0})), abort_bytes(0x6076, 0, 0x06090032));
  EXPECT_EQ(answer(bench, request({0x2B, 0x01, 0x20, 0x00, 0x01, 0x00})), abort_bytes(0x2001, 0, 0x06090032));
  EXPECT_EQ(answer(bench, request({0x00, 1, 2, 3})), abort_bytes(0, 0, 0x05040001));  // segment, no transfer
  EXPECT_EQ(answer(bench, request({0xC0, 0x08, 0x10, 0x00})), abort_bytes(0x1008, 0, 0x05040001));  // block
  EXPECT_EQ(answer(bench, request({0xE0, 0x08, 0x10, 0x00})), abort_bytes(0x1008, 0, 0x05040001));  // cs 7
  // 0x05030000 and 0x05040000: DriveSdoSegmented.ChecksTheToggleBit, ATransferLeftSilentTimesOut.
  // A client abort ends a transfer without an answer.
  (void)answer(bench, request({0x40, 0x08, 0x10, 0x00}));
  EXPECT_TRUE(bench.to_node(request({0x80, 0x08, 0x10, 0x00, 0, 0, 4, 5})).empty());
  EXPECT_EQ(answer(bench, request({0x60})), abort_bytes(0, 0, 0x05040001));
}

TEST(DriveSdoObjects, Cia301AndCia402Objects) {
  DriveNodeOptions o = options();
  o.identity = {0x0000'009A, 0x0003'0402, 0x0002'0001, 0x1234'5678};
  SdoBench bench(o);
  const auto value = [&](std::uint16_t index, std::uint8_t sub) {
    const co::SdoResult& r = bench.read(index, sub);
    EXPECT_TRUE(r.ok()) << co::describe(r);
    return r.value;
  };
  EXPECT_EQ(value(0x1000, 0), 0x0002'0192U);
  EXPECT_EQ(value(0x1018, 0), 4U);
  EXPECT_EQ(value(0x1018, 1), 0x9AU);
  EXPECT_EQ(value(0x1018, 2), 0x0003'0402U);
  EXPECT_EQ(value(0x1018, 3), 0x0002'0001U);
  EXPECT_EQ(value(0x1018, 4), 0x1234'5678U);
  EXPECT_EQ(value(0x6502, 0), 1U << 9U);  // CST only
  EXPECT_EQ(value(0x603F, 0), 0U);
  EXPECT_EQ(value(0x6072, 0), 0x7FFFU);
  // The serial defaults to the node id.
  SdoBench plain(options());
  EXPECT_EQ(plain.read(0x1018, 4).value, kNode);
  // The manufacturer's command object injects a fault: 0x603F and 0x1001 say which.
  EXPECT_TRUE(bench.write(0x2001, 0, 0x5530, 2).ok());
  EXPECT_EQ(bench.node().drive_state(), drivers::cia402::DriveState::fault);
  EXPECT_EQ(value(0x603F, 0), 0x5530U);
  EXPECT_EQ(value(0x1001, 0), 0x01U);
}

TEST(DriveSdoObjects, MaxTorqueClampsAndSetsInternalLimit) {
  SdoBench bench(options());
  EXPECT_TRUE(bench.write(0x6060, 0, 10, 1).ok());
  EXPECT_TRUE(bench.write(0x6072, 0, 300, 2).ok());
  (void)bench.to_node(co::encode_nmt({co::NmtCommand::start, kNode}));
  for (const std::uint32_t cw : {0x06U, 0x07U, 0x0FU}) EXPECT_TRUE(bench.write(0x6040, 0, cw, 2).ok());
  EXPECT_TRUE(bench.write(0x6071, 0, static_cast<std::uint16_t>(std::int16_t{-500}), 2).ok());
  bench.node().on_sync(bench.now());
  EXPECT_EQ(bench.node().applied_torque_per_mille(), -300);
  EXPECT_NE(bench.node().statusword() & 0x0800U, 0U);  // internal limit active
  EXPECT_TRUE(bench.write(0x6071, 0, 200, 2).ok());
  bench.node().on_sync(bench.now());
  EXPECT_EQ(bench.node().applied_torque_per_mille(), 200);
  EXPECT_EQ(bench.node().statusword() & 0x0800U, 0U);
}

TEST(DriveDictionary, TableIsSortedAndUnique) {
  const auto table = drive_dictionary();
  for (std::size_t i = 1; i < table.size(); ++i) {
    const auto key = [](const OdEntry& e) { return (std::uint32_t{e.index} << 8U) | e.subindex; };
    EXPECT_LT(key(table[i - 1]), key(table[i])) << std::hex << table[i].index;
  }
  // CiA 301 mandatory objects and those issue 12 names.
  for (const int index : {0x1000, 0x1001, 0x1008, 0x1009, 0x100A, 0x1016, 0x1017, 0x1018, 0x1400, 0x1600,
                                    0x1800, 0x1A00, 0x603F, 0x6040, 0x6041, 0x6060, 0x6061, 0x6064, 0x606C, 0x6071,
                                    0x6072, 0x6076, 0x6077, 0x6502}) {
    EXPECT_TRUE(od_object_exists(static_cast<std::uint16_t>(index))) << std::hex << index;
  }
}

// The EDS teleop-vcan-sim --write-eds writes, parsed back, against the node over SDO: every entry
// exists with the type's length, reads its DefaultValue, refuses what its AccessType refuses,
// and the dictionary has nothing the EDS does not list.
TEST(DriveEds, WrittenFileMatchesTheLiveDictionary) {
  EmulatorSetup setup;
  setup.source = "test";
  setup.buses = {"can"};
  drivers::cia402::AxisUnits units;
  units.rated_torque_mnm = 1234.4;
  units.counts_per_unit = 1e7;
  EmulatedAxis axis{"can", kNode, units};
  axis.identity = {0x0000'009A, 0x402, 0x0001'0002, 77};
  setup.master.push_back(axis);
  axis.node = 6;
  setup.slave.push_back(axis);
  const std::vector<EdsExport> files = drive_eds_files(setup);
  ASSERT_EQ(files.size(), 2U);
  EXPECT_EQ(files[0].file_name, "node-5.eds");
  EXPECT_EQ(files[1].file_name, "node-6.eds");
  for (std::size_t f = 0; f < files.size(); ++f) {
    const co::EdsFile eds = co::parse_eds(files[f].text, files[f].file_name);
    const co::NodeId node = f == 0 ? kNode : 6;
    SdoBench bench(setup, node);  // the emulator the file was written from, over SDO
    EXPECT_EQ(eds.find(0x6076, 0)->default_value, "0x4D2");  // 1234 mN·m
    EXPECT_EQ(eds.device_info.vendor_number, 0x9AU);
    EXPECT_EQ(eds.device_info.revision_number, 0x0001'0002U);
    std::size_t entries = 0;
    for (const co::EdsObject& object : eds.objects) {
      for (const co::EdsEntry& e : object.entries) {
        ++entries;
        SCOPED_TRACE(eds.where(e.lines.section));
        ASSERT_NE(find_od_entry(e.index, e.subindex), nullptr);
        const co::SdoResult& read = bench.read(e.index, e.subindex);
        if (!co::access_readable(e.access)) {
          EXPECT_EQ(read.abort_code, 0x06010001U);
        } else if (e.data_type == co::DataType::visible_string) {
          ASSERT_TRUE(read.ok());
          EXPECT_EQ(bench.client().text(), e.default_value);
        } else {
          ASSERT_TRUE(read.ok()) << co::describe(read);
          EXPECT_EQ(read.length, co::data_type_size(e.data_type));
          const auto expected = e.default_number(node);
          ASSERT_TRUE(expected.has_value());
          const std::uint64_t mask = (std::uint64_t{1} << (8U * read.length)) - 1U;
          EXPECT_EQ(read.value, static_cast<std::uint64_t>(*expected) & mask);
        }
        // A write of the EDS's width: refused for read-only entries, otherwise never for its
        // access, length or range (a PDO object in use may refuse it for the device state).
        const std::uint8_t size = co::data_type_size(e.data_type);
        if (size == 0 || e.index == 0x2001) continue;  // 0x2001 acts: Cia301AndCia402Objects
        const std::int64_t value = e.default_number(node).value_or(e.low_limit.value_or(0));
        const co::SdoResult& write = bench.write(e.index, e.subindex, static_cast<std::uint32_t>(value), size);
        if (!co::access_writable(e.access)) {
          EXPECT_EQ(write.abort_code, 0x06010002U);
        } else {
          EXPECT_TRUE(write.ok() || write.abort_code == 0x08000022U) << co::describe(write);
        }
      }
    }
    EXPECT_EQ(entries, drive_dictionary().size());
    // Objects the EDS does not list do not exist; sub-indices beyond do not either.
    for (const int i : {0x1002, 0x1010, 0x1A03, 0x6073, 0x6080}) {
      const auto index = static_cast<std::uint16_t>(i);
      ASSERT_EQ(eds.find(index), nullptr);
      EXPECT_EQ(bench.read(index, 0).abort_code, 0x06020000U) << std::hex << index;
    }
    for (const co::EdsObject& object : eds.objects) {
      const auto sub = static_cast<std::uint8_t>(object.entries.back().subindex + 1);
      EXPECT_EQ(bench.read(object.index, sub).abort_code, 0x06090011U) << std::hex << object.index;
    }
  }
}

}  // namespace
}  // namespace teleop::sim
