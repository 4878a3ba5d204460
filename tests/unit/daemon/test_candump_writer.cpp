#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleop/daemon/candump_writer.hpp"

namespace teleop::daemon {
namespace {

drivers::CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  drivers::CanFrame f;
  f.id = id;
  f.size = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (const auto b : bytes) f.data[i++] = b;
  return f;
}

constexpr std::int64_t kWall = 1'699'999'999'123'456'789;  // ns

TEST(CandumpWriter, StandardFrame) {
  EXPECT_EQ(CandumpWriter::format_line(kWall, "can0", frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF})),
            "(1699999999.123456) can0 123#DEADBEEF\n");
  EXPECT_EQ(CandumpWriter::format_frame(frame(0x7, {0x0a})), "007#0A");  // 3 digits, uppercase
}

TEST(CandumpWriter, ExtendedFrame) {
  auto f = frame(0x1ABCDEF, {0x01, 0x02});
  f.extended = true;
  EXPECT_EQ(CandumpWriter::format_line(kWall, "vcan1", f),
            "(1699999999.123456) vcan1 01ABCDEF#0102\n");
}

TEST(CandumpWriter, RemoteRequest) {
  auto f = frame(0x123, {});
  f.remote = true;
  EXPECT_EQ(CandumpWriter::format_frame(f), "123#R");
  f.size = 5;  // an RTR asking for 5 bytes: lib.c appends the DLC
  EXPECT_EQ(CandumpWriter::format_frame(f), "123#R5");
  f.extended = true;
  f.id = 0x12345678 & 0x1FFFFFFF;
  f.size = 0;
  EXPECT_EQ(CandumpWriter::format_frame(f), "12345678#R");
}

TEST(CandumpWriter, ErrorFrameCarriesErrFlag) {
  auto f =
      frame(0x004, {0x00, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00});  // CAN_ERR_CRTL, rx warning
  f.error = true;
  EXPECT_EQ(CandumpWriter::format_line(kWall, "can0", f),
            "(1699999999.123456) can0 20000004#0004000000000000\n");
}

TEST(CandumpWriter, EmptyFrameAndSmallTimestamp) {
  EXPECT_EQ(CandumpWriter::format_line(1'000'001'000, "can0", frame(0x080, {})),
            "(0000000001.000001) can0 080#\n");
}

TEST(CandumpWriter, WritesFileWithOffsetAndInterfaceNames) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("teleop-candump-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = (dir / "can.log").string();
  {
    CandumpWriter w(path, {"can0", "can1"}, 1'000'000'000'000'000'000);  // mono 0 = wall 1e9 s
    CanLogRecord r;
    r.timestamp_ns = 2'500'000'000;  // 2.5 s monotonic
    r.bus = 1;
    r.frame = frame(0x181, {0x37, 0x02});
    ASSERT_TRUE(w.write(r));
    r.bus = 3;  // no name configured
    ASSERT_TRUE(w.write(r));
    ASSERT_TRUE(w.flush());
    EXPECT_EQ(w.lines(), 2u);
  }
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), "(1000000002.500000) can1 181#3702\n(1000000002.500000) bus3 181#3702\n");
  std::filesystem::remove_all(dir);
}

TEST(CandumpWriter, UnwritablePathThrowsWithThePath) {
  try {
    CandumpWriter w("/nonexistent-dir/x.log", {});
    FAIL() << "no exception";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x.log"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace teleop::daemon
