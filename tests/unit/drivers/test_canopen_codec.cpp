// CANopen codecs against hand-written bytes (CiA 301), both directions. The expected arrays are
// written out from the specification, never produced by the encoder under test.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {
namespace {

CanFrame frame_of(std::uint32_t id, std::vector<std::uint8_t> bytes) {
  CanFrame frame;
  frame.id = id;
  frame.size = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) frame.data[i] = bytes[i];
  return frame;
}

std::vector<std::uint8_t> bytes_of(const CanFrame& frame) {
  return {frame.data.begin(), frame.data.begin() + frame.size};
}

// ---- NMT ---------------------------------------------------------------------------------------

TEST(CanopenCodecNmt, EncodesCommandThenNode) {
  const CanFrame start = encode_nmt({NmtCommand::start, 5});
  EXPECT_EQ(start.id, 0x000U);
  EXPECT_FALSE(start.extended);
  EXPECT_FALSE(start.remote);
  EXPECT_EQ(bytes_of(start), (std::vector<std::uint8_t>{0x01, 0x05}));
  EXPECT_EQ(bytes_of(encode_nmt({NmtCommand::stop, 0x7F})),
            (std::vector<std::uint8_t>{0x02, 0x7F}));
  EXPECT_EQ(bytes_of(encode_nmt({NmtCommand::enter_pre_operational, 0})),
            (std::vector<std::uint8_t>{0x80, 0x00}));
  EXPECT_EQ(bytes_of(encode_nmt({NmtCommand::reset_node, 3})),
            (std::vector<std::uint8_t>{0x81, 0x03}));
  EXPECT_EQ(bytes_of(encode_nmt({NmtCommand::reset_communication, 2})),
            (std::vector<std::uint8_t>{0x82, 0x02}));
}

TEST(CanopenCodecNmt, DecodesAndRejects) {
  const auto msg = decode_nmt(frame_of(0x000, {0x82, 0x04}));
  ASSERT_TRUE(msg.has_value());
  EXPECT_EQ(msg->command, NmtCommand::reset_communication);
  EXPECT_EQ(msg->node, 4);
  const auto all = decode_nmt(frame_of(0x000, {0x01, 0x00}));
  ASSERT_TRUE(all.has_value());
  EXPECT_EQ(all->command, NmtCommand::start);
  EXPECT_EQ(all->node, 0);

  EXPECT_FALSE(decode_nmt(frame_of(0x000, {0x01})));              // DLC 1
  EXPECT_FALSE(decode_nmt(frame_of(0x000, {0x01, 0x02, 0x03})));  // DLC 3
  EXPECT_FALSE(decode_nmt(frame_of(0x001, {0x01, 0x02})));        // wrong id
  EXPECT_FALSE(decode_nmt(frame_of(0x000, {0x03, 0x02})));        // unknown command
  EXPECT_FALSE(decode_nmt(frame_of(0x000, {0x01, 0x80})));        // node 128
  CanFrame rtr = frame_of(0x000, {0x01, 0x02});
  rtr.remote = true;
  EXPECT_FALSE(decode_nmt(rtr));
  CanFrame ext = frame_of(0x000, {0x01, 0x02});
  ext.extended = true;
  EXPECT_FALSE(decode_nmt(ext));
}

TEST(CanopenCodecNmt, HonoursOverriddenCobId) {
  CobIds ids;
  ids.nmt = 0x010;
  EXPECT_EQ(encode_nmt({NmtCommand::start, 1}, ids).id, 0x010U);
  EXPECT_TRUE(decode_nmt(frame_of(0x010, {0x01, 0x01}), ids));
  EXPECT_FALSE(decode_nmt(frame_of(0x000, {0x01, 0x01}), ids));
}

// ---- SYNC --------------------------------------------------------------------------------------

TEST(CanopenCodecSync, EmptyFrameOn0x80) {
  const CanFrame sync = encode_sync();
  EXPECT_EQ(sync.id, 0x080U);
  EXPECT_EQ(sync.size, 0);
  EXPECT_FALSE(sync.remote);
  EXPECT_TRUE(is_sync(frame_of(0x080, {})));
  EXPECT_TRUE(is_sync(frame_of(0x080, {0x07})));  // with the optional counter
  EXPECT_FALSE(is_sync(frame_of(0x080, {0x07, 0x00})));
  EXPECT_FALSE(is_sync(frame_of(0x081, {})));
  CanFrame rtr = frame_of(0x080, {});
  rtr.remote = true;
  EXPECT_FALSE(is_sync(rtr));
}

// ---- Heartbeat ---------------------------------------------------------------------------------

TEST(CanopenCodecHeartbeat, EncodesStateByte) {
  const CanFrame boot = encode_heartbeat({3, NmtState::boot_up});
  EXPECT_EQ(boot.id, 0x703U);
  EXPECT_EQ(bytes_of(boot), (std::vector<std::uint8_t>{0x00}));
  EXPECT_EQ(bytes_of(encode_heartbeat({3, NmtState::stopped})), (std::vector<std::uint8_t>{0x04}));
  EXPECT_EQ(bytes_of(encode_heartbeat({3, NmtState::operational})),
            (std::vector<std::uint8_t>{0x05}));
  const CanFrame preop = encode_heartbeat({0x7F, NmtState::pre_operational});
  EXPECT_EQ(preop.id, 0x77FU);
  EXPECT_EQ(bytes_of(preop), (std::vector<std::uint8_t>{0x7F}));
}

TEST(CanopenCodecHeartbeat, DecodesAndRejects) {
  const auto hb = decode_heartbeat(frame_of(0x70A, {0x05}));
  ASSERT_TRUE(hb.has_value());
  EXPECT_EQ(hb->node, 10);
  EXPECT_EQ(hb->state, NmtState::operational);
  const auto boot = decode_heartbeat(frame_of(0x701, {0x00}));
  ASSERT_TRUE(boot.has_value());
  EXPECT_EQ(boot->state, NmtState::boot_up);

  EXPECT_FALSE(decode_heartbeat(frame_of(0x700, {0x05})));        // node 0
  EXPECT_FALSE(decode_heartbeat(frame_of(0x780, {0x05})));        // beyond node 127
  EXPECT_FALSE(decode_heartbeat(frame_of(0x70A, {})));            // DLC 0
  EXPECT_FALSE(decode_heartbeat(frame_of(0x70A, {0x05, 0x00})));  // DLC 2
  EXPECT_FALSE(decode_heartbeat(frame_of(0x70A, {0x06})));        // unknown state
  EXPECT_FALSE(decode_heartbeat(frame_of(0x70A, {0x85})));        // node-guarding toggle bit
  EXPECT_FALSE(decode_heartbeat(frame_of(0x60A, {0x05})));
}

// ---- SDO ---------------------------------------------------------------------------------------

TEST(CanopenCodecSdo, DownloadRequestEveryExpeditedSize) {
  // 0x6060:00 = 10 (i8): ccs=1, n=3, e=1, s=1 -> 0x2F.
  SdoMessage msg{SdoKind::download_request, 3, 0x6060, 0x00, 10, 1, 0};
  CanFrame frame = encode_sdo(msg, true);
  EXPECT_EQ(frame.id, 0x603U);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x2F, 0x60, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00}));
  // 0x1017:00 = 100 ms (u16): n=2 -> 0x2B.
  frame = encode_sdo({SdoKind::download_request, 3, 0x1017, 0x00, 100, 2, 0}, true);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00}));
  // 3 bytes: n=1 -> 0x27.
  frame = encode_sdo({SdoKind::download_request, 3, 0x2000, 0x05, 0x00ABCDEF, 3, 0}, true);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x27, 0x00, 0x20, 0x05, 0xEF, 0xCD, 0xAB, 0x00}));
  // 0x1016:01 = node 1, 150 ms (u32): n=0 -> 0x23.
  frame = encode_sdo({SdoKind::download_request, 3, 0x1016, 0x01, 0x00010096, 4, 0}, true);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x23, 0x16, 0x10, 0x01, 0x96, 0x00, 0x01, 0x00}));
  // Size not indicated: e=1, s=0 -> 0x22, all four bytes.
  frame = encode_sdo({SdoKind::download_request, 3, 0x2000, 0x00, 0x11223344, 0, 0}, true);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x22, 0x00, 0x20, 0x00, 0x44, 0x33, 0x22, 0x11}));
  // A value wider than its size is truncated rather than leaking into unused bytes.
  frame = encode_sdo({SdoKind::download_request, 3, 0x6040, 0x00, 0xFFFF0006, 2, 0}, true);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x2B, 0x40, 0x60, 0x00, 0x06, 0x00, 0x00, 0x00}));
}

TEST(CanopenCodecSdo, DecodesDownloadRequest) {
  const auto d = decode_sdo(frame_of(0x605, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0xEE, 0xEE}));
  ASSERT_TRUE(d.has_value());
  EXPECT_TRUE(d->to_server);
  EXPECT_EQ(d->message.kind, SdoKind::download_request);
  EXPECT_EQ(d->message.node, 5);
  EXPECT_EQ(d->message.index, 0x1017);
  EXPECT_EQ(d->message.subindex, 0);
  EXPECT_EQ(d->message.size, 2);
  EXPECT_EQ(d->message.value, 100U);  // bytes beyond n are not data
  const auto unsized =
      decode_sdo(frame_of(0x605, {0x22, 0x00, 0x20, 0x01, 0x01, 0x02, 0x03, 0x04}));
  ASSERT_TRUE(unsized.has_value());
  EXPECT_EQ(unsized->message.size, 0);
  EXPECT_EQ(unsized->message.value, 0x04030201U);
}

TEST(CanopenCodecSdo, DownloadResponse) {
  const CanFrame frame = encode_sdo({SdoKind::download_response, 3, 0x6060, 0x00, 0, 0, 0}, false);
  EXPECT_EQ(frame.id, 0x583U);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x60, 0x60, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00}));
  const auto d = decode_sdo(frame_of(0x583, {0x60, 0x16, 0x10, 0x01, 0x00, 0x00, 0x00, 0x00}));
  ASSERT_TRUE(d.has_value());
  EXPECT_FALSE(d->to_server);
  EXPECT_EQ(d->message.kind, SdoKind::download_response);
  EXPECT_EQ(d->message.node, 3);
  EXPECT_EQ(d->message.index, 0x1016);
  EXPECT_EQ(d->message.subindex, 1);
}

TEST(CanopenCodecSdo, UploadRequestAndResponse) {
  const CanFrame request = encode_sdo({SdoKind::upload_request, 2, 0x6041, 0x00, 0, 0, 0}, true);
  EXPECT_EQ(request.id, 0x602U);
  EXPECT_EQ(bytes_of(request),
            (std::vector<std::uint8_t>{0x40, 0x41, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00}));
  const auto req = decode_sdo(frame_of(0x602, {0x40, 0x76, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00}));
  ASSERT_TRUE(req.has_value());
  EXPECT_TRUE(req->to_server);
  EXPECT_EQ(req->message.kind, SdoKind::upload_request);
  EXPECT_EQ(req->message.index, 0x6076);

  // Statusword 0x0237 (u16): scs=2, n=2, e=1, s=1 -> 0x4B.
  const CanFrame response =
      encode_sdo({SdoKind::upload_response, 2, 0x6041, 0x00, 0x0237, 2, 0}, false);
  EXPECT_EQ(response.id, 0x582U);
  EXPECT_EQ(bytes_of(response),
            (std::vector<std::uint8_t>{0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0x00, 0x00}));
  EXPECT_EQ(bytes_of(encode_sdo({SdoKind::upload_response, 2, 0x6061, 0x00, 10, 1, 0}, false)),
            (std::vector<std::uint8_t>{0x4F, 0x61, 0x60, 0x00, 0x0A, 0x00, 0x00, 0x00}));
  EXPECT_EQ(
      bytes_of(encode_sdo({SdoKind::upload_response, 2, 0x1018, 0x01, 0x000001A2, 4, 0}, false)),
      (std::vector<std::uint8_t>{0x43, 0x18, 0x10, 0x01, 0xA2, 0x01, 0x00, 0x00}));

  // Rated torque 0x6076 = 1500 mN·m as a u32.
  const auto rsp = decode_sdo(frame_of(0x582, {0x43, 0x76, 0x60, 0x00, 0xDC, 0x05, 0x00, 0x00}));
  ASSERT_TRUE(rsp.has_value());
  EXPECT_FALSE(rsp->to_server);
  EXPECT_EQ(rsp->message.kind, SdoKind::upload_response);
  EXPECT_EQ(rsp->message.size, 4);
  EXPECT_EQ(rsp->message.value, 1500U);
  const auto one = decode_sdo(frame_of(0x582, {0x4F, 0x61, 0x60, 0x00, 0x0A, 0xFF, 0xFF, 0xFF}));
  ASSERT_TRUE(one.has_value());
  EXPECT_EQ(one->message.size, 1);
  EXPECT_EQ(one->message.value, 10U);
}

TEST(CanopenCodecSdo, AbortBothDirections) {
  const CanFrame from_server =
      encode_sdo({SdoKind::abort, 3, 0x6060, 0x00, 0, 0, sdo_abort::value_range}, false);
  EXPECT_EQ(from_server.id, 0x583U);
  EXPECT_EQ(bytes_of(from_server),
            (std::vector<std::uint8_t>{0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06}));
  const CanFrame from_client =
      encode_sdo({SdoKind::abort, 3, 0x1017, 0x00, 0, 0, sdo_abort::timeout}, true);
  EXPECT_EQ(from_client.id, 0x603U);
  EXPECT_EQ(bytes_of(from_client),
            (std::vector<std::uint8_t>{0x80, 0x17, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05}));

  const auto d = decode_sdo(frame_of(0x583, {0x80, 0x00, 0x20, 0x07, 0x00, 0x00, 0x02, 0x06}));
  ASSERT_TRUE(d.has_value());
  EXPECT_FALSE(d->to_server);
  EXPECT_EQ(d->message.kind, SdoKind::abort);
  EXPECT_EQ(d->message.index, 0x2000);
  EXPECT_EQ(d->message.subindex, 7);
  EXPECT_EQ(d->message.abort_code, 0x06020000U);
  const auto c = decode_sdo(frame_of(0x603, {0x80, 0x00, 0x20, 0x07, 0x00, 0x00, 0x04, 0x05}));
  ASSERT_TRUE(c.has_value());
  EXPECT_TRUE(c->to_server);
  EXPECT_EQ(c->message.abort_code, 0x05040000U);
}

// CiA 301 7.2.4.3.3..7: initiate with e = 0 and s = 1 carries the byte count; segments carry
// t (bit 4), n (bits 3..1: bytes without data), c (bit 0) and data in bytes 1..7.
TEST(CanopenCodecSdo, SegmentedDownload) {
  SdoMessage init{SdoKind::download_initiate, 3, 0x1008, 0x00, 10, 4, 0};
  EXPECT_EQ(bytes_of(encode_sdo(init, true)),
            (std::vector<std::uint8_t>{0x21, 0x08, 0x10, 0x00, 0x0A, 0x00, 0x00, 0x00}));
  const auto d = decode_sdo(frame_of(0x603, {0x21, 0x08, 0x10, 0x00, 0x0A, 0, 0, 0}));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->message.kind, SdoKind::download_initiate);
  EXPECT_EQ(d->message.value, 10U);
  EXPECT_EQ(d->message.size, 4);
  const auto unsized = decode_sdo(frame_of(0x603, {0x20, 0x08, 0x10, 0x00, 0xFF, 0, 0, 0}));
  ASSERT_TRUE(unsized);
  EXPECT_EQ(unsized->message.kind, SdoKind::download_initiate);
  EXPECT_EQ(unsized->message.size, 0);
  EXPECT_EQ(unsized->message.value, 0U);

  SdoMessage seg{SdoKind::download_segment, 3};
  seg.toggle = true;
  seg.last = true;
  seg.size = 3;
  seg.data = {'a', 'b', 'c', 0, 0, 0, 0};
  // toggle 1, n = 4 (0x08), c = 1: 0x10 | 0x08 | 0x01.
  EXPECT_EQ(bytes_of(encode_sdo(seg, true)),
            (std::vector<std::uint8_t>{0x19, 'a', 'b', 'c', 0, 0, 0, 0}));
  const auto s = decode_sdo(frame_of(0x603, {0x00, 1, 2, 3, 4, 5, 6, 7}));
  ASSERT_TRUE(s);
  EXPECT_EQ(s->message.kind, SdoKind::download_segment);
  EXPECT_FALSE(s->message.toggle);
  EXPECT_FALSE(s->message.last);
  EXPECT_EQ(s->message.size, 7);
  EXPECT_EQ(s->message.data[6], 7);

  SdoMessage ack{SdoKind::download_segment_response, 3};
  ack.toggle = true;
  EXPECT_EQ(bytes_of(encode_sdo(ack, false)), (std::vector<std::uint8_t>{0x30, 0, 0, 0, 0, 0, 0, 0}));
  const auto a = decode_sdo(frame_of(0x583, {0x20, 0, 0, 0, 0, 0, 0, 0}));
  ASSERT_TRUE(a);
  EXPECT_EQ(a->message.kind, SdoKind::download_segment_response);
  EXPECT_FALSE(a->message.toggle);
}

TEST(CanopenCodecSdo, SegmentedUpload) {
  SdoMessage init{SdoKind::upload_initiate_response, 2, 0x1008, 0x00, 0x1C, 4, 0};
  EXPECT_EQ(bytes_of(encode_sdo(init, false)),
            (std::vector<std::uint8_t>{0x41, 0x08, 0x10, 0x00, 0x1C, 0x00, 0x00, 0x00}));
  const auto i = decode_sdo(frame_of(0x582, {0x41, 0x08, 0x10, 0x00, 0x1C, 0, 0, 0}));
  ASSERT_TRUE(i);
  EXPECT_EQ(i->message.kind, SdoKind::upload_initiate_response);
  EXPECT_EQ(i->message.value, 0x1CU);

  SdoMessage req{SdoKind::upload_segment_request, 2};
  req.toggle = true;
  EXPECT_EQ(bytes_of(encode_sdo(req, true)), (std::vector<std::uint8_t>{0x70, 0, 0, 0, 0, 0, 0, 0}));
  const auto r = decode_sdo(frame_of(0x602, {0x60, 0, 0, 0, 0, 0, 0, 0}));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->message.kind, SdoKind::upload_segment_request);
  EXPECT_FALSE(r->message.toggle);

  // Last segment with 2 bytes: toggle 1, n = 5 (0x0A), c = 1.
  const auto s = decode_sdo(frame_of(0x582, {0x1B, 'h', 'i', 0, 0, 0, 0, 0}));
  ASSERT_TRUE(s);
  EXPECT_EQ(s->message.kind, SdoKind::upload_segment);
  EXPECT_TRUE(s->message.toggle);
  EXPECT_TRUE(s->message.last);
  EXPECT_EQ(s->message.size, 2);
  EXPECT_EQ(s->message.data[0], 'h');
  EXPECT_EQ(s->message.data[1], 'i');
}

TEST(CanopenCodecSdo, RejectsMalformed) {
  EXPECT_FALSE(decode_sdo(frame_of(0x583, {0x60, 0x60, 0x60, 0x00})));                 // DLC 4
  EXPECT_FALSE(decode_sdo(frame_of(0x583, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0, 0})));  // DLC 9
  EXPECT_FALSE(decode_sdo(frame_of(0x580, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0})));     // node 0
  EXPECT_FALSE(decode_sdo(frame_of(0x600, {0x40, 0x60, 0x60, 0x00, 0, 0, 0, 0})));     // node 0
  EXPECT_FALSE(decode_sdo(frame_of(0x683, {0x40, 0x60, 0x60, 0x00, 0, 0, 0, 0})));     // beyond 127
  EXPECT_FALSE(decode_sdo(
      frame_of(0x583, {0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0})));  // request on response channel
  EXPECT_FALSE(decode_sdo(
      frame_of(0x603, {0x4B, 0x60, 0x60, 0x00, 0, 0, 0, 0})));  // response on request channel
  EXPECT_FALSE(decode_sdo(
      frame_of(0x603, {0x25, 0x60, 0x60, 0x00, 0x08, 0, 0, 0})));  // segmented initiate with n
  EXPECT_FALSE(decode_sdo(
      frame_of(0x583, {0x45, 0x60, 0x60, 0x00, 0x08, 0, 0, 0})));  // segmented initiate with n
  EXPECT_FALSE(decode_sdo(
      frame_of(0x603, {0x61, 0x60, 0x60, 0x00, 0, 0, 0, 0})));  // upload segment request, junk bits
  EXPECT_FALSE(decode_sdo(
      frame_of(0x583, {0x22, 0x60, 0x60, 0x00, 0, 0, 0, 0})));  // download segment response, junk
  EXPECT_FALSE(decode_sdo(
      frame_of(0x603, {0xC0, 0x60, 0x60, 0x00, 0, 0, 0, 0})));  // block download
  EXPECT_FALSE(
      decode_sdo(frame_of(0x583, {0x46, 0x60, 0x60, 0x00, 0x08, 0, 0, 0})));  // n without s
  EXPECT_FALSE(
      decode_sdo(frame_of(0x583, {0x53, 0x60, 0x60, 0x00, 0x08, 0, 0, 0})));  // reserved bit 4
  EXPECT_FALSE(
      decode_sdo(frame_of(0x583, {0xA0, 0x60, 0x60, 0x00, 0, 0, 0, 0})));  // block transfer
  EXPECT_FALSE(
      decode_sdo(frame_of(0x583, {0x81, 0x60, 0x60, 0x00, 0, 0, 0, 0})));  // abort with junk bits
  CanFrame ext = frame_of(0x583, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0});
  ext.extended = true;
  EXPECT_FALSE(decode_sdo(ext));
}

TEST(CanopenCodecSdo, AbortTextsFollowCia301) {
  EXPECT_EQ(sdo_abort_text(0x06020000), "object does not exist in the object dictionary");
  EXPECT_EQ(sdo_abort_text(0x06090030), "value range of parameter exceeded");
  EXPECT_EQ(sdo_abort_text(0x05040000), "SDO protocol timed out");
  EXPECT_EQ(sdo_abort_text(0x06010002), "attempt to write a read only object");
  EXPECT_EQ(sdo_abort_text(0x08000022),
            "data cannot be transferred or stored to the application because of the present device "
            "state");
  EXPECT_EQ(sdo_abort_text(0x12345678), "unknown abort code");
  // Every code the CiA 301 table lists has its own text.
  for (std::uint32_t code :
       {0x05030000U, 0x05040000U, 0x05040001U, 0x05040002U, 0x05040003U, 0x05040004U, 0x05040005U,
        0x06010000U, 0x06010001U, 0x06010002U, 0x06020000U, 0x06040041U, 0x06040042U, 0x06040043U,
        0x06040047U, 0x06060000U, 0x06070010U, 0x06070012U, 0x06070013U, 0x06090011U, 0x06090030U,
        0x06090031U, 0x06090032U, 0x06090036U, 0x060A0023U, 0x08000000U, 0x08000020U, 0x08000021U,
        0x08000022U, 0x08000023U, 0x08000024U}) {
    EXPECT_NE(sdo_abort_text(code), "unknown abort code") << std::hex << code;
  }
}

// ---- EMCY --------------------------------------------------------------------------------------

TEST(CanopenCodecEmcy, EncodesCodeRegisterVendor) {
  const CanFrame frame = encode_emcy({4, 0x2310, 0x03, {0x01, 0x02, 0x03, 0x04, 0x05}});
  EXPECT_EQ(frame.id, 0x084U);
  EXPECT_EQ(bytes_of(frame),
            (std::vector<std::uint8_t>{0x10, 0x23, 0x03, 0x01, 0x02, 0x03, 0x04, 0x05}));
  EXPECT_EQ(bytes_of(encode_emcy({4, 0x0000, 0x00, {}})),
            (std::vector<std::uint8_t>{0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}));
}

TEST(CanopenCodecEmcy, DecodesAndRejects) {
  const auto emcy = decode_emcy(frame_of(0x0FF, {0x30, 0x81, 0x11, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE}));
  ASSERT_TRUE(emcy.has_value());
  EXPECT_EQ(emcy->node, 0x7F);
  EXPECT_EQ(emcy->error_code, 0x8130);
  EXPECT_EQ(emcy->error_register, 0x11);
  EXPECT_EQ(emcy->vendor, (std::array<std::uint8_t, 5>{0xAA, 0xBB, 0xCC, 0xDD, 0xEE}));
  EXPECT_FALSE(decode_emcy(frame_of(0x080, {0, 0, 0, 0, 0, 0, 0, 0})));  // SYNC id
  EXPECT_FALSE(decode_emcy(frame_of(0x084, {0x10, 0x23, 0x03})));        // short
  EXPECT_FALSE(decode_emcy(frame_of(0x100, {0, 0, 0, 0, 0, 0, 0, 0})));
}

TEST(CanopenCodecEmcy, TextsByCodeThenClass) {
  EXPECT_EQ(emcy_text(0x0000), "error reset or no error");
  EXPECT_EQ(emcy_text(0x1000), "generic error");
  EXPECT_EQ(emcy_text(0x2310), "continuous over-current");
  EXPECT_EQ(emcy_text(0x3210), "DC link over-voltage");
  EXPECT_EQ(emcy_text(0x4310), "excess temperature drive");
  EXPECT_EQ(emcy_text(0x5530), "data storage (non-volatile memory) error");
  EXPECT_EQ(emcy_text(0x6100), "internal software error");
  EXPECT_EQ(emcy_text(0x8110), "CAN overrun (objects lost)");
  EXPECT_EQ(emcy_text(0x8120), "CAN in error passive mode");
  EXPECT_EQ(emcy_text(0x8130), "life guard error or heartbeat error");
  EXPECT_EQ(emcy_text(0x8140), "recovered from bus-off");
  EXPECT_EQ(emcy_text(0x8611), "following error");
  EXPECT_EQ(emcy_text(0xFF00), "device specific");
  // Fallbacks: sub-class, then class.
  EXPECT_EQ(emcy_text(0x2399), "current, device output side");
  EXPECT_EQ(emcy_text(0xFF42), "device specific");
  EXPECT_EQ(emcy_text(0x5123), "device hardware");
  EXPECT_EQ(emcy_text(0x9001), "external error");
  EXPECT_EQ(emcy_text(0x0042), "error reset or no error");
  EXPECT_EQ(emcy_text(0xA000), "unknown error code");
}

// ---- PDO ---------------------------------------------------------------------------------------

PdoMapping tpdo1_mapping() {  // statusword u16 + position actual i32 on 0x181
  PdoMapping m;
  m.cob_id = 0x181;
  m.entries[0] = {0x6041, 0, 16, false};
  m.entries[1] = {0x6064, 0, 32, true};
  m.count = 2;
  return m;
}

TEST(CanopenCodecPdo, PacksLittleEndianInMappingOrder) {
  const PdoMapping m = tpdo1_mapping();
  EXPECT_EQ(m.byte_size(), 6U);
  const std::array<std::int64_t, 2> values{0x0627, -2};
  const CanFrame frame = encode_pdo(m, values);
  EXPECT_EQ(frame.id, 0x181U);
  EXPECT_EQ(bytes_of(frame), (std::vector<std::uint8_t>{0x27, 0x06, 0xFE, 0xFF, 0xFF, 0xFF}));

  PdoMapping rpdo;  // controlword u16 + target torque i16 + an i8 on 0x201
  rpdo.cob_id = 0x201;
  rpdo.entries[0] = {0x6040, 0, 16, false};
  rpdo.entries[1] = {0x6071, 0, 16, true};
  rpdo.entries[2] = {0x6060, 0, 8, true};
  rpdo.count = 3;
  const std::array<std::int64_t, 3> cmd{0x000F, -1000, 10};
  EXPECT_EQ(bytes_of(encode_pdo(rpdo, cmd)),
            (std::vector<std::uint8_t>{0x0F, 0x00, 0x18, 0xFC, 0x0A}));
}

TEST(CanopenCodecPdo, UnpacksWithSignExtension) {
  const PdoMapping m = tpdo1_mapping();
  std::array<std::int64_t, 2> values{};
  ASSERT_TRUE(decode_pdo(m, frame_of(0x181, {0x37, 0x02, 0x00, 0x00, 0x00, 0x80}), values));
  EXPECT_EQ(values[0], 0x0237);
  EXPECT_EQ(values[1], -2147483648LL);
  ASSERT_TRUE(decode_pdo(m, frame_of(0x181, {0xFF, 0xFF, 0x39, 0x30, 0x00, 0x00}), values));
  EXPECT_EQ(values[0], 0xFFFF);  // unsigned entry stays positive
  EXPECT_EQ(values[1], 12345);

  EXPECT_FALSE(decode_pdo(m, frame_of(0x182, {0, 0, 0, 0, 0, 0}), values));     // wrong id
  EXPECT_FALSE(decode_pdo(m, frame_of(0x181, {0, 0, 0, 0, 0}), values));        // short
  EXPECT_FALSE(decode_pdo(m, frame_of(0x181, {0, 0, 0, 0, 0, 0, 0}), values));  // long
  std::array<std::int64_t, 1> too_few{};
  EXPECT_FALSE(decode_pdo(m, frame_of(0x181, {0, 0, 0, 0, 0, 0}), too_few));
}

TEST(CanopenCodecPdo, InvalidMappingNeverTouchesData) {
  PdoMapping bad;
  bad.cob_id = 0x281;
  bad.entries[0] = {0x606C, 0, 32, true};
  bad.entries[1] = {0x606C, 0, 32, true};
  bad.entries[2] = {0x6077, 0, 16, true};  // 10 bytes: exceeds a classic frame
  bad.count = 3;
  const std::array<std::int64_t, 3> values{1, 2, 3};
  EXPECT_EQ(encode_pdo(bad, values).size, 0);
  std::array<std::int64_t, 3> out{};
  EXPECT_FALSE(decode_pdo(bad, frame_of(0x281, {0, 0, 0, 0, 0, 0, 0, 0}), out));
  PdoMapping odd = tpdo1_mapping();
  odd.entries[1].bits = 24;
  EXPECT_FALSE(decode_pdo(odd, frame_of(0x181, {0, 0, 0, 0, 0}), out));
}

}  // namespace
}  // namespace teleop::drivers::canopen
