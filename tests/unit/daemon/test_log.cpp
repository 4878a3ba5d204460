#include <gtest/gtest.h>

#include <string>

#include "teleop/daemon/log.hpp"

namespace teleop::daemon {
namespace {

TEST(Log, PriorityPrefixes) {
  EXPECT_EQ(format_log_line(LogLevel::info, "stats %d", 3), "<6>teleopd: stats 3\n");
  EXPECT_EQ(format_log_line(LogLevel::error, "bus %s", "can0"), "<3>teleopd: bus can0\n");
  EXPECT_EQ(format_log_line(LogLevel::warning, "w"), "<4>teleopd: w\n");
  EXPECT_EQ(format_log_line(LogLevel::notice, "n"), "<5>teleopd: n\n");
}

TEST(Log, LongLinesAreCutButEndWithNewline) {
  const std::string long_text(5000, 'x');
  const std::string line = format_log_line(LogLevel::info, "%s", long_text.c_str());
  EXPECT_LT(line.size(), 1024u);
  EXPECT_EQ(line.back(), '\n');
  EXPECT_EQ(line.rfind("<6>teleopd: xxx", 0), 0u);
}

TEST(Log, Identifier) {
  set_log_identifier("teleopd-test");
  EXPECT_EQ(format_log_line(LogLevel::info, "x"), "<6>teleopd-test: x\n");
  set_log_identifier("teleopd");
}

}  // namespace
}  // namespace teleop::daemon
