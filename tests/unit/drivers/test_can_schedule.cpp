#include <gtest/gtest.h>

#include <string>

#include "teleop/drivers/bus_load.hpp"
#include "teleop/drivers/can_schedule.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers {
namespace {

constexpr std::int64_t kUs = 1000;

ScheduledFrame frame(std::uint32_t id, std::uint32_t data_bytes, std::int64_t offset_us, std::int64_t jitter_us) {
  return {.id = id,
          .bits = worst_case_frame_bits(data_bytes, CanIdFormat::standard_11bit),
          .offset_ns = offset_us * kUs,
          .jitter_ns = jitter_us * kUs,
          .label = "0x" + std::to_string(id)};
}

// Three frames at 1 Mbit/s (1 us per bit), period 1 ms, all queued anywhere in the first 100 us:
// Davis et al.'s critical instant. By hand (C = 135, 95, 55 us):
//   0x100: blocked by the longest lower one (95), no one above:   100 + 95 + 135         = 330
//   0x200: blocked by 0x300 (55), 0x100 once ahead:                100 + 55 + 135 + 95    = 385
//   0x300: nothing below, both above once:                         100 + 135 + 95 + 55    = 385
TEST(CanSchedule, ThreeFramesAtOneMegabitMatchTheHandComputedResponses) {
  ScheduleInput in;
  in.frames = {frame(0x300, 0, 0, 100), frame(0x100, 8, 0, 100), frame(0x200, 4, 0, 100)};
  const auto r = analyse_can_schedule(in);
  ASSERT_EQ(r.size(), 3U);
  EXPECT_EQ(r[1].latest_end_ns, 330 * kUs);
  EXPECT_EQ(r[1].blocking_ns, 95 * kUs);
  EXPECT_EQ(r[1].interference_ns, 0);
  EXPECT_EQ(r[2].latest_end_ns, 385 * kUs);
  EXPECT_EQ(r[2].blocking_ns, 55 * kUs);
  EXPECT_EQ(r[2].interference_ns, 135 * kUs);
  EXPECT_EQ(r[0].latest_end_ns, 385 * kUs);
  EXPECT_EQ(r[0].blocking_ns, 0);
  EXPECT_EQ(r[0].interference_ns, 230 * kUs);
  for (const auto& f : r) EXPECT_EQ(f.instances, 1);
}

// Released together with no jitter, the lower frames cannot start first: no blocking, and the
// frames go out back to back (135, 230, 285 us). The same set with jitter (above) is later: the
// analysis tells the two apart.
TEST(CanSchedule, SimultaneousReleaseHasNoBlocking) {
  ScheduleInput in;
  in.frames = {frame(0x100, 8, 0, 0), frame(0x200, 4, 0, 0), frame(0x300, 0, 0, 0)};
  const auto r = analyse_can_schedule(in);
  EXPECT_EQ(r[0].latest_end_ns, 135 * kUs);
  EXPECT_EQ(r[1].latest_end_ns, 230 * kUs);
  EXPECT_EQ(r[2].latest_end_ns, 285 * kUs);
  for (const auto& f : r) EXPECT_EQ(f.blocking_ns, 0);
}

// A higher-priority frame that has certainly finished before a frame is queued does not delay it;
// one still on the wire (released 1 us later, so it may end after) does.
TEST(CanSchedule, OffsetsKeepFinishedFramesOut) {
  ScheduleInput in;
  in.frames = {frame(0x100, 8, 0, 0), frame(0x200, 4, 135, 0)};  // 0x100 ends at 135
  auto r = analyse_can_schedule(in);
  EXPECT_EQ(r[1].latest_end_ns, (135 + 95) * kUs);
  EXPECT_EQ(r[1].interference_ns, 0);
  in.frames[0] = frame(0x100, 8, 1, 0);  // ends at 136: 1 us into 0x200's release
  r = analyse_can_schedule(in);
  EXPECT_EQ(r[1].interference_ns, 135 * kUs);
  EXPECT_EQ(r[1].latest_end_ns, (135 + 135 + 95) * kUs);
}

// A lower-priority frame queued before a higher one blocks it (non-preemptive), once.
TEST(CanSchedule, ALowerFrameQueuedEarlierBlocks) {
  ScheduleInput in;
  in.frames = {frame(0x100, 0, 50, 0), frame(0x300, 8, 0, 60)};
  const auto r = analyse_can_schedule(in);
  EXPECT_EQ(r[0].blocking_ns, 135 * kUs);
  EXPECT_EQ(r[0].latest_end_ns, (50 + 135 + 55) * kUs);
  // Queued only after the higher frame's latest end, the lower one cannot block it.
  in.frames[1] = frame(0x300, 8, 240, 0);
  EXPECT_EQ(analyse_can_schedule(in)[0].blocking_ns, 0);
}

// Davis et al.'s fix: a frame whose busy period spans several periods is checked at every instance
// in it. At 125 kbit/s (8 us per bit) two 8-byte frames take 1080 us each; period 2500 us; the
// lower one, 0x200, is queued anywhere in its first 1000 us. By hand:
//   level busy period 6480 us, so Q = ceil((6480 + 1000) / 2500) = 3 instances;
//   0x100 can be blocked by 0x200 (queued at 0..1000, on the wire past 0): 1080 + 1080 = 2160;
//   0x200, q = 0: queued at 1000, 0x100 of period 0 ahead:          1000 + 1080 + 1080        = 3160
//          q = 1: its own first instance and 0x100 of periods 0, 1: 1000 + 3240 + 1080 - 2500 = 2820
//          q = 2: two own, 0x100 of periods 0..2:                   1000 + 5400 + 1080 - 5000 = 2480
TEST(CanSchedule, EveryInstanceOfTheBusyPeriodIsChecked) {
  ScheduleInput in;
  in.bitrate = 125'000;
  in.period_ns = 2500 * kUs;
  in.frames = {frame(0x100, 8, 0, 0), frame(0x200, 8, 0, 1000)};
  const auto r = analyse_can_schedule(in);
  EXPECT_EQ(r[0].latest_end_ns, 2160 * kUs);
  EXPECT_EQ(r[0].blocking_ns, 1080 * kUs);
  EXPECT_EQ(r[1].instances, 3);
  EXPECT_EQ(r[1].latest_end_ns, 3160 * kUs);
  EXPECT_EQ(r[1].interference_ns, 1080 * kUs);
}

TEST(CanSchedule, AFullBusHasNoBound) {
  ScheduleInput in;
  in.period_ns = 300 * kUs;
  in.frames = {frame(0x100, 8, 0, 0), frame(0x200, 8, 0, 0), frame(0x300, 0, 0, 0)};  // 135 + 135 + 55 > 300
  const auto r = analyse_can_schedule(in);
  EXPECT_TRUE(r[0].bounded());
  EXPECT_TRUE(r[1].bounded());  // 270 of 300 us: still fits
  EXPECT_FALSE(r[2].bounded());
}

TEST(CanSchedule, RefusesSetsThatDescribeNoBus) {
  const auto refused = [](const ScheduleInput& in, const std::string& expected) {
    try {
      (void)analyse_can_schedule(in);
      ADD_FAILURE() << "expected: " << expected;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::parameter);
      EXPECT_EQ(std::string(e.what()), expected);
    }
  };
  ScheduleInput in;
  in.frames = {frame(0x100, 8, 0, 0), frame(0x100, 4, 0, 0)};
  refused(in, "CAN schedule: 0x256 and 0x256 share an identifier");
  in.frames = {frame(0x100, 8, 0, 0)};
  in.bitrate = 0;
  refused(in, "CAN schedule: bitrate is 0");
  in.bitrate = 1'000'000;
  in.frames[0].jitter_ns = -1;
  refused(in, "CAN schedule: 0x256: negative release offset or jitter");
}

}  // namespace
}  // namespace teleop::drivers
