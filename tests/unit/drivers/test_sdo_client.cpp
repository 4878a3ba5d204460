// SDO client: expedited success, abort (code and name), timeout, unexpected responses; segmented
// upload and download (toggle, lengths, aborts the client sends), against hand-written frames.
#include <gtest/gtest.h>

#include <vector>

#include "teleop/drivers/canopen/sdo_client.hpp"

namespace teleop::drivers::canopen {
namespace {

constexpr std::int64_t kMs = 1'000'000;

CanFrame response(NodeId node, std::vector<std::uint8_t> bytes) {
  CanFrame frame;
  frame.id = 0x580U + node;
  frame.size = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) frame.data[i] = bytes[i];
  return frame;
}

std::vector<std::uint8_t> bytes_of(const CanFrame& frame) {
  return {frame.data.begin(), frame.data.begin() + frame.size};
}

TEST(SdoClient, DownloadSucceeds) {
  SdoClient client(3);
  EXPECT_EQ(client.status(), SdoStatus::idle);
  const auto request = client.start_download(0x6060, 0x00, 10, 1, 0);
  ASSERT_TRUE(request.has_value());
  EXPECT_EQ(request->id, 0x603U);
  EXPECT_EQ(bytes_of(*request),
            (std::vector<std::uint8_t>{0x2F, 0x60, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00}));
  EXPECT_TRUE(client.busy());
  EXPECT_FALSE(client.start_upload(0x6041, 0, 0).has_value());  // one transfer at a time
  EXPECT_FALSE(client.poll(50 * kMs).has_value());
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0})), SdoFeed::completed);
  EXPECT_EQ(client.status(), SdoStatus::done);
  EXPECT_TRUE(client.result().ok());
  EXPECT_EQ(describe(client.result()), "SDO write 0x6060:00 = 10 done");
}

TEST(SdoClient, UploadReturnsValueAndSize) {
  SdoClient client(2);
  const auto request = client.start_upload(0x6076, 0x00, 0);
  ASSERT_TRUE(request.has_value());
  EXPECT_EQ(bytes_of(*request),
            (std::vector<std::uint8_t>{0x40, 0x76, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00}));
  EXPECT_EQ(client.on_frame(response(2, {0x43, 0x76, 0x60, 0x00, 0xDC, 0x05, 0x00, 0x00})),
            SdoFeed::completed);
  EXPECT_EQ(client.result().value, 1500U);
  EXPECT_EQ(client.result().size, 4);
  EXPECT_EQ(describe(client.result()), "SDO read 0x6076:00 = 1500 (0x5DC)");
}

TEST(SdoClient, AbortCarriesCodeAndName) {
  SdoClient client(3);
  (void)client.start_download(0x6060, 0x00, 10, 1, 0);
  EXPECT_EQ(client.on_frame(response(3, {0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06})),
            SdoFeed::completed);
  EXPECT_EQ(client.status(), SdoStatus::aborted);
  EXPECT_EQ(client.result().abort_code, 0x06090030U);
  EXPECT_EQ(client.result().abort_text(), "value range of parameter exceeded");
  EXPECT_EQ(describe(client.result()),
            "SDO write 0x6060:00 = 10 refused: abort 0x06090030 value range of parameter exceeded");
  EXPECT_EQ(client.counters().aborts_received, 1U);
}

TEST(SdoClient, TimeoutSendsAbortAndReports) {
  SdoClient client(3, {}, 100 * kMs);
  (void)client.start_download(0x1017, 0x00, 100, 2, 5 * kMs);
  EXPECT_FALSE(client.poll(104 * kMs).has_value());
  const auto abort = client.poll(105 * kMs);
  ASSERT_TRUE(abort.has_value());
  EXPECT_EQ(abort->id, 0x603U);
  EXPECT_EQ(bytes_of(*abort),
            (std::vector<std::uint8_t>{0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}));
  EXPECT_EQ(client.status(), SdoStatus::timed_out);
  EXPECT_EQ(client.counters().timeouts, 1U);
  EXPECT_FALSE(client.poll(200 * kMs).has_value());  // reported once
  EXPECT_EQ(describe(client.result(), client.timeout_ns()),
            "SDO write 0x1017:00 = 100 timed out: no response within 100 ms");
  // A late response after the timeout is unexpected, not a success.
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0})), SdoFeed::ignored);
  EXPECT_EQ(client.status(), SdoStatus::timed_out);
}

TEST(SdoClient, UnexpectedResponsesAreCountedAndIgnored) {
  SdoClient client(3);
  // Idle: any response is unexpected.
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0})), SdoFeed::ignored);
  (void)client.start_download(0x6060, 0x00, 10, 1, 0);
  // Other index, other subindex, wrong specifier (upload response to a download), abort for
  // another object, another node, a request echo, a malformed frame on our channel.
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0})), SdoFeed::ignored);
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x60, 0x60, 0x01, 0, 0, 0, 0})), SdoFeed::ignored);
  EXPECT_EQ(client.on_frame(response(3, {0x4F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0})),
            SdoFeed::ignored);
  EXPECT_EQ(client.on_frame(response(3, {0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x02, 0x06})),
            SdoFeed::ignored);
  EXPECT_EQ(client.on_frame(response(4, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0})),
            SdoFeed::not_for_us);
  CanFrame echo = response(3, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0});
  echo.id = 0x603;
  EXPECT_EQ(client.on_frame(echo), SdoFeed::not_for_us);
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x60, 0x60})), SdoFeed::ignored);
  EXPECT_EQ(client.counters().unexpected_responses, 5U);
  EXPECT_EQ(client.counters().other_node_responses, 1U);
  EXPECT_EQ(client.counters().malformed_responses, 1U);
  EXPECT_TRUE(client.busy());
  // The real response still completes the transfer.
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0})), SdoFeed::completed);
  EXPECT_TRUE(client.result().ok());
}

// CiA 301 segmented upload of a 10-byte string: initiate (0x41, size 10), segment requests 0x60 /
// 0x70, segments with n and c.
TEST(SdoClient, SegmentedUploadCollectsSegments) {
  SdoClient client(2, {}, 100 * kMs);
  (void)client.start_upload(0x1008, 0x00, 0);
  EXPECT_EQ(client.on_frame(response(2, {0x41, 0x08, 0x10, 0x00, 10, 0, 0, 0})), SdoFeed::progressed);
  auto request = client.poll(1 * kMs);
  ASSERT_TRUE(request.has_value());
  EXPECT_EQ(bytes_of(*request), (std::vector<std::uint8_t>{0x60, 0, 0, 0, 0, 0, 0, 0}));
  EXPECT_FALSE(client.poll(2 * kMs).has_value());  // sent once
  // 7 bytes, toggle 0, not last.
  EXPECT_EQ(client.on_frame(response(2, {0x00, 't', 'e', 'l', 'e', 'o', 'p', '-'})), SdoFeed::progressed);
  request = client.poll(3 * kMs);
  ASSERT_TRUE(request.has_value());
  EXPECT_EQ(bytes_of(*request), (std::vector<std::uint8_t>{0x70, 0, 0, 0, 0, 0, 0, 0}));
  // 3 bytes (n = 4), toggle 1, last.
  EXPECT_EQ(client.on_frame(response(2, {0x19, 's', 'i', 'm', 0, 0, 0, 0})), SdoFeed::completed);
  EXPECT_TRUE(client.result().ok());
  EXPECT_TRUE(client.result().segmented);
  EXPECT_EQ(client.result().length, 10U);
  EXPECT_EQ(client.text(), "teleop-sim");
  EXPECT_EQ(describe(client.result()), "SDO read 0x1008:00 = 10 bytes");
  EXPECT_FALSE(client.poll(4 * kMs).has_value());
}

TEST(SdoClient, SegmentedUploadTimeoutRestartsPerSegment) {
  SdoClient client(2, {}, 100 * kMs);
  (void)client.start_upload(0x1008, 0x00, 0);
  EXPECT_EQ(client.on_frame(response(2, {0x41, 0x08, 0x10, 0x00, 10, 0, 0, 0})), SdoFeed::progressed);
  ASSERT_TRUE(client.poll(90 * kMs).has_value());   // the segment request, sent at 90 ms
  EXPECT_FALSE(client.poll(150 * kMs).has_value());  // its own 100 ms: not over yet
  const auto abort = client.poll(190 * kMs);
  ASSERT_TRUE(abort.has_value());
  EXPECT_EQ(bytes_of(*abort), (std::vector<std::uint8_t>{0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}));
  EXPECT_EQ(client.status(), SdoStatus::timed_out);
}

TEST(SdoClient, SegmentedUploadToggleErrorAborts) {
  SdoClient client(2);
  (void)client.start_upload(0x1008, 0x00, 0);
  (void)client.on_frame(response(2, {0x41, 0x08, 0x10, 0x00, 10, 0, 0, 0}));
  (void)client.poll(0);
  // Toggle 1 where 0 was due.
  EXPECT_EQ(client.on_frame(response(2, {0x10, 't', 'e', 'l', 'e', 'o', 'p', '-'})), SdoFeed::completed);
  EXPECT_EQ(client.status(), SdoStatus::aborted);
  EXPECT_EQ(client.result().abort_code, 0x05030000U);
  const auto abort = client.poll(0);
  ASSERT_TRUE(abort.has_value());
  EXPECT_EQ(bytes_of(*abort), (std::vector<std::uint8_t>{0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x03, 0x05}));
}

TEST(SdoClient, SegmentedUploadLengthMismatchAborts) {
  SdoClient client(2);
  (void)client.start_upload(0x1008, 0x00, 0);
  (void)client.on_frame(response(2, {0x41, 0x08, 0x10, 0x00, 10, 0, 0, 0}));
  (void)client.poll(0);
  EXPECT_EQ(client.on_frame(response(2, {0x0B, 'a', 'b', 0, 0, 0, 0, 0})), SdoFeed::completed);  // 2, last
  EXPECT_EQ(client.result().abort_code, 0x06070010U);
  ASSERT_TRUE(client.poll(0).has_value());
  // Too long for the client's buffer: refused at the initiate.
  (void)client.start_upload(0x1008, 0x00, 0);
  EXPECT_EQ(client.on_frame(response(2, {0x41, 0x08, 0x10, 0x00, 0x00, 0x10, 0, 0})), SdoFeed::completed);
  EXPECT_EQ(client.result().abort_code, 0x05040005U);
}

TEST(SdoClient, SegmentedDownloadSendsSegmentsWithToggle) {
  SdoClient client(3);
  const std::vector<std::uint8_t> data{'0', '1', '2', '3', '4', '5', '6', '7', '8'};
  const auto initiate = client.start_download_data(0x2100, 0x01, data, 0);
  ASSERT_TRUE(initiate.has_value());
  EXPECT_EQ(bytes_of(*initiate), (std::vector<std::uint8_t>{0x21, 0x00, 0x21, 0x01, 9, 0, 0, 0}));
  EXPECT_FALSE(client.poll(0).has_value());  // nothing before the server answers
  // A segment response before the initiate was confirmed is unexpected.
  EXPECT_EQ(client.on_frame(response(3, {0x20, 0, 0, 0, 0, 0, 0, 0})), SdoFeed::ignored);
  EXPECT_EQ(client.on_frame(response(3, {0x60, 0x00, 0x21, 0x01, 0, 0, 0, 0})), SdoFeed::progressed);
  auto segment = client.poll(0);
  ASSERT_TRUE(segment.has_value());
  EXPECT_EQ(bytes_of(*segment), (std::vector<std::uint8_t>{0x00, '0', '1', '2', '3', '4', '5', '6'}));
  EXPECT_EQ(client.on_frame(response(3, {0x20, 0, 0, 0, 0, 0, 0, 0})), SdoFeed::progressed);
  segment = client.poll(0);
  ASSERT_TRUE(segment.has_value());
  // toggle 1, n = 5, c = 1: 0x10 | 0x0A | 0x01.
  EXPECT_EQ(bytes_of(*segment), (std::vector<std::uint8_t>{0x1B, '7', '8', 0, 0, 0, 0, 0}));
  EXPECT_EQ(client.on_frame(response(3, {0x30, 0, 0, 0, 0, 0, 0, 0})), SdoFeed::completed);
  EXPECT_TRUE(client.result().ok());
  EXPECT_EQ(describe(client.result()), "SDO write 0x2100:01 (9 bytes) done");
}

TEST(SdoClient, SegmentedDownloadServerAbortAndToggleError) {
  SdoClient client(3);
  const std::vector<std::uint8_t> data(20, 'x');
  (void)client.start_download_data(0x1008, 0x00, data, 0);
  EXPECT_EQ(client.on_frame(response(3, {0x80, 0x08, 0x10, 0x00, 0x02, 0x00, 0x01, 0x06})), SdoFeed::completed);
  EXPECT_EQ(client.result().abort_code, 0x06010002U);
  EXPECT_FALSE(client.poll(0).has_value());  // the server aborted: nothing to send
  (void)client.start_download_data(0x2100, 0x00, data, 0);
  (void)client.on_frame(response(3, {0x60, 0x00, 0x21, 0x00, 0, 0, 0, 0}));
  (void)client.poll(0);
  EXPECT_EQ(client.on_frame(response(3, {0x30, 0, 0, 0, 0, 0, 0, 0})), SdoFeed::completed);  // toggle 1
  EXPECT_EQ(client.result().abort_code, 0x05030000U);
  // Short data goes expedited unless segmented is asked for; empty or too long is refused.
  const auto expedited = client.start_download_data(0x6072, 0x00, std::vector<std::uint8_t>{0xE8, 0x03}, 0);
  ASSERT_TRUE(expedited.has_value());
  EXPECT_EQ(bytes_of(*expedited), (std::vector<std::uint8_t>{0x2B, 0x72, 0x60, 0x00, 0xE8, 0x03, 0, 0}));
  (void)client.cancel();
  EXPECT_FALSE(client.start_download_data(0x2100, 0, std::vector<std::uint8_t>{}, 0).has_value());
  EXPECT_FALSE(
      client.start_download_data(0x2100, 0, std::vector<std::uint8_t>(SdoClient::kMaxData + 1, 0), 0).has_value());
}

}  // namespace
}  // namespace teleop::drivers::canopen
