#include <gtest/gtest.h>
#include <linux/can/error.h>

#include "alloc_counter.hpp"
#include "teleop/drivers/error_frame.hpp"

namespace teleop::drivers {
namespace {

// What the kernel's can-dev layer sends when a controller turns error passive on transmit while
// its receive counter passes the warning level.
CanFrame kernel_controller_frame() {
  CanFrame frame;
  frame.error = true;
  frame.id = CAN_ERR_CRTL | CAN_ERR_CNT;
  frame.size = CAN_ERR_DLC;
  frame.data[1] = CAN_ERR_CRTL_TX_PASSIVE | CAN_ERR_CRTL_RX_WARNING;
  frame.data[6] = 130;
  frame.data[7] = 97;
  return frame;
}

TEST(DecodeErrorFrame, IgnoresDataFrames) {
  CanFrame frame;
  frame.id = CAN_ERR_BUSOFF;  // an ordinary frame with id 0x40 is not an error frame
  EXPECT_FALSE(decode_error_frame(frame).has_value());
}

TEST(DecodeErrorFrame, ReadsControllerStateAndCounters) {
  const auto info = decode_error_frame(kernel_controller_frame());
  ASSERT_TRUE(info.has_value());
  EXPECT_TRUE(info->controller_problem);
  EXPECT_TRUE(info->counters_valid);
  EXPECT_TRUE(info->tx_passive);
  EXPECT_TRUE(info->rx_warning);
  EXPECT_FALSE(info->rx_passive);
  EXPECT_FALSE(info->tx_warning);
  EXPECT_TRUE(info->error_passive());
  EXPECT_TRUE(info->error_warning());
  EXPECT_FALSE(info->bus_off);
  EXPECT_FALSE(info->restarted);
  EXPECT_EQ(info->tx_error_counter, 130);
  EXPECT_EQ(info->rx_error_counter, 97);
  EXPECT_EQ(info->unknown_classes, 0U);
}

TEST(DecodeErrorFrame, MissingBytesOfAShortFrameReadAsZero) {
  CanFrame frame = kernel_controller_frame();
  frame.size = 2;  // data[6..7] hold values but are not part of the frame
  const auto info = decode_error_frame(frame);
  ASSERT_TRUE(info.has_value());
  EXPECT_TRUE(info->tx_passive);
  EXPECT_EQ(info->tx_error_counter, 0);
  EXPECT_EQ(info->rx_error_counter, 0);
}

TEST(BuildErrorFrame, BusOffAndRestartedFramesLookLikeTheKernels) {
  const CanFrame bus_off = make_bus_off_error_frame();
  EXPECT_TRUE(bus_off.error);
  EXPECT_EQ(bus_off.id, CAN_ERR_BUSOFF);
  EXPECT_EQ(bus_off.size, CAN_ERR_DLC);
  EXPECT_TRUE(decode_error_frame(bus_off)->bus_off);

  const CanFrame restarted = make_restarted_error_frame();
  EXPECT_EQ(restarted.id, CAN_ERR_RESTARTED);
  EXPECT_TRUE(decode_error_frame(restarted)->restarted);
  EXPECT_FALSE(decode_error_frame(restarted)->bus_off);
}

TEST(BuildErrorFrame, EncodesEveryByteWhereTheKernelPutsIt) {
  ErrorFrameInfo info;
  info.lost_arbitration = true;
  info.lost_arbitration_bit = 12;
  info.protocol_violation = true;
  info.protocol_type = CAN_ERR_PROT_STUFF | CAN_ERR_PROT_TX;
  info.protocol_location = CAN_ERR_PROT_LOC_DATA;
  info.transceiver_problem = true;
  info.transceiver_status = CAN_ERR_TRX_CANH_NO_WIRE;
  const CanFrame frame = build_error_frame(info);
  EXPECT_EQ(frame.id, CAN_ERR_LOSTARB | CAN_ERR_PROT | CAN_ERR_TRX);
  EXPECT_EQ(frame.data[0], 12);
  EXPECT_EQ(frame.data[1], 0);
  EXPECT_EQ(frame.data[2], CAN_ERR_PROT_STUFF | CAN_ERR_PROT_TX);
  EXPECT_EQ(frame.data[3], CAN_ERR_PROT_LOC_DATA);
  EXPECT_EQ(frame.data[4], CAN_ERR_TRX_CANH_NO_WIRE);
  EXPECT_EQ(frame.data[5], 0);  // reserved
}

TEST(ErrorFrameRoundTrip, EveryFlagSurvivesBuildThenDecode) {
  // Each boolean on its own, then all of them at once.
  bool ErrorFrameInfo::*const flags[] = {
      &ErrorFrameInfo::tx_timeout,
      &ErrorFrameInfo::lost_arbitration,
      &ErrorFrameInfo::controller_problem,
      &ErrorFrameInfo::protocol_violation,
      &ErrorFrameInfo::transceiver_problem,
      &ErrorFrameInfo::no_ack,
      &ErrorFrameInfo::bus_off,
      &ErrorFrameInfo::bus_error,
      &ErrorFrameInfo::restarted,
      &ErrorFrameInfo::counters_valid,
      &ErrorFrameInfo::rx_overflow,
      &ErrorFrameInfo::tx_overflow,
      &ErrorFrameInfo::rx_warning,
      &ErrorFrameInfo::tx_warning,
      &ErrorFrameInfo::rx_passive,
      &ErrorFrameInfo::tx_passive,
      &ErrorFrameInfo::back_to_error_active,
  };
  ErrorFrameInfo all;
  for (bool ErrorFrameInfo::*flag : flags) {
    ErrorFrameInfo one;
    one.*flag = true;
    all.*flag = true;
    EXPECT_EQ(decode_error_frame(build_error_frame(one)), one);
  }
  all.unknown_classes = 0x0100'0000;  // a class bit this decoder does not name
  all.lost_arbitration_bit = 3;
  all.protocol_type = 0x81;
  all.protocol_location = 0x19;
  all.transceiver_status = 0x70;
  all.tx_error_counter = 255;
  all.rx_error_counter = 1;
  EXPECT_EQ(decode_error_frame(build_error_frame(all)), all);
}

TEST(ErrorFrameRoundTrip, AKernelFrameSurvivesDecodeThenBuild) {
  const CanFrame original = kernel_controller_frame();
  const CanFrame rebuilt = build_error_frame(*decode_error_frame(original));
  EXPECT_EQ(rebuilt.id, original.id);
  EXPECT_EQ(rebuilt.size, original.size);
  EXPECT_EQ(rebuilt.data, original.data);
  EXPECT_TRUE(rebuilt.error);
}

TEST(DescribeErrorFrame, SaysWhatHappenedMostSevereFirst) {
  EXPECT_EQ(describe(*decode_error_frame(kernel_controller_frame())).view(),
            "controller: tx-passive rx-warning; tec=130 rec=97");
  EXPECT_EQ(describe(*decode_error_frame(make_bus_off_error_frame())).view(), "bus-off");

  ErrorFrameInfo info;
  info.bus_off = true;
  info.no_ack = true;
  info.protocol_violation = true;
  info.protocol_type = CAN_ERR_PROT_BIT0;
  info.protocol_location = CAN_ERR_PROT_LOC_ACK;
  EXPECT_EQ(describe(info).view(), "bus-off; no-ack; protocol: type 0x08 location 0x19");

  info = {};
  info.controller_problem = true;
  EXPECT_EQ(describe(info).view(), "controller: unspecified");
  EXPECT_EQ(describe(ErrorFrameInfo{}).view(), "no error class");
}

TEST(DescribeErrorFrame, EverythingAtOnceFitsAndAllocatesNothing) {
  ErrorFrameInfo all;
  all.tx_timeout = all.lost_arbitration = all.controller_problem = all.protocol_violation = true;
  all.transceiver_problem = all.no_ack = all.bus_off = all.bus_error = all.restarted = true;
  all.counters_valid = all.rx_overflow = all.tx_overflow = all.rx_warning = true;
  all.tx_warning = all.rx_passive = all.tx_passive = all.back_to_error_active = true;
  all.unknown_classes = 0x1000'0000;
  all.tx_error_counter = 255;
  all.rx_error_counter = 255;

  const teleop::test::AllocationCounter counter;
  const ErrorText text = describe(all);
  EXPECT_EQ(counter.allocations(), 0U);
  EXPECT_LT(text.size, ErrorText::kCapacity) << text.view();  // nothing was cut off
  EXPECT_TRUE(text.view().starts_with("bus-off; restarted; controller: tx-passive"));
  EXPECT_TRUE(text.view().ends_with("; tec=255 rec=255"));
}

}  // namespace
}  // namespace teleop::drivers
