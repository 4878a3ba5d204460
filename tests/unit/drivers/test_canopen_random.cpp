// Seeded random frames (1e6) fed to every decoder and state machine: no crash, no read beyond the
// frame, and frames that are not the one a state machine waits for change nothing but counters.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>

#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/canopen/heartbeat.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::drivers {
namespace {

using namespace canopen;

// Random frames, biased towards the COB-ID ranges the decoders care about so that many of them
// get past the id check and exercise the size and specifier checks.
class FrameGenerator {
 public:
  explicit FrameGenerator(std::uint64_t seed) : rng_(seed) {}
  CanFrame next() {
    CanFrame frame;
    static constexpr std::array<std::uint32_t, 10> bases{0x000, 0x080, 0x180, 0x200, 0x280,
                                                         0x300, 0x580, 0x600, 0x700, 0x1A0};
    const std::uint32_t pick = draw(100);
    if (pick < 70) {
      frame.id = bases[draw(bases.size())] + draw(8);  // nodes 0..7: hits node 3 often
    } else {
      frame.id = draw(0x800);
    }
    const std::uint32_t size_pick = draw(100);
    frame.size = static_cast<std::uint8_t>(size_pick < 90 ? draw(9) : draw(256));  // some > 64
    frame.extended = draw(50) == 0;
    frame.remote = draw(50) == 0;
    frame.error = draw(100) == 0;
    frame.fd = draw(200) == 0;
    for (auto& byte : frame.data) byte = static_cast<std::uint8_t>(draw(256));
    // Make the SDO command byte plausible more often.
    if (draw(2) == 0) {
      static constexpr std::array<std::uint8_t, 8> commands{0x60, 0x80, 0x4F, 0x4B,
                                                            0x43, 0x2F, 0x40, 0x42};
      frame.data[0] = commands[draw(commands.size())];
      frame.data[1] = draw(2) == 0 ? 0x60 : static_cast<std::uint8_t>(draw(256));
      frame.data[2] = draw(2) == 0 ? 0x60 : static_cast<std::uint8_t>(draw(256));
      frame.data[3] = draw(2) == 0 ? 0x00 : static_cast<std::uint8_t>(draw(256));
    }
    // And heartbeat-shaped frames (DLC 1, a known state) on the heartbeat ids.
    if ((frame.id & 0x780U) == 0x700U && draw(2) == 0) {
      static constexpr std::array<std::uint8_t, 5> states{0x00, 0x04, 0x05, 0x7F, 0x85};
      frame.size = 1;
      frame.data[0] = states[draw(states.size())];
    }
    return frame;
  }

 private:
  std::uint32_t draw(std::size_t n) {
    return static_cast<std::uint32_t>(std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_));
  }
  std::mt19937_64 rng_;
};

// True for the frames the parked state machines below legitimately react to.
bool is_awaited_sdo_response(const CanFrame& frame) {
  const auto sdo = decode_sdo(frame);
  return sdo && !sdo->to_server && sdo->message.node == 3 && sdo->message.index == 0x6060 &&
         sdo->message.subindex == 0 &&
         (sdo->message.kind == SdoKind::download_response || sdo->message.kind == SdoKind::abort);
}
bool is_boot_up_of_node_3(const CanFrame& frame) {
  const auto hb = decode_heartbeat(frame);
  return hb && hb->node == 3 && hb->state == NmtState::boot_up;
}

TEST(CanopenRandomFrames, MillionFramesChangeNothingButCounters) {
  constexpr int kFrames = 1'000'000;
  FrameGenerator generator(0x7E1E0D);

  SdoClient sdo(3);
  ASSERT_TRUE(sdo.start_download(0x6060, 0, 10, 1, 0).has_value());
  HeartbeatConsumer heartbeats(3);
  heartbeats.monitor(1'000'000'000, 0);
  EmcyConsumer emcys(3);
  cia402::DrivePdo pdo(3);
  ForceSensorConfig sensor_config;
  sensor_config.node = 0x20;
  sensor_config.axes = 3;
  ForceSensorClient sensor(sensor_config);
  cia402::DriveConfig drive_config;
  drive_config.node = 3;
  drive_config.heartbeat_producer_ms = 0;
  cia402::DriveClient drive(drive_config);
  ASSERT_TRUE(drive.begin_startup(0));
  (void)drive.poll(0);
  drive.on_frame(encode_heartbeat({3, NmtState::boot_up}), 0);
  ASSERT_EQ(drive.step(), cia402::DriveStep::configure);  // waits for the 0x6060 response

  std::uint64_t valid_heartbeats = 0, valid_emcys = 0, pdo_frames = 0, skipped = 0;
  for (int i = 0; i < kFrames; ++i) {
    const CanFrame frame = generator.next();
    // Pure decoders: any input, any result, no crash.
    (void)decode_nmt(frame);
    (void)is_sync(frame);
    if (decode_heartbeat(frame)) ++valid_heartbeats;
    if (decode_emcy(frame)) ++valid_emcys;
    std::array<std::int64_t, 2> values{};
    (void)decode_pdo(pdo.tpdo1(), frame, values);
    (void)decode_sdo(frame);

    if (is_awaited_sdo_response(frame) || is_boot_up_of_node_3(frame)) {
      ++skipped;  // the one kind of frame that is supposed to move them on
      continue;
    }
    (void)sdo.on_frame(frame);
    (void)heartbeats.on_frame(frame, i);
    (void)emcys.on_frame(frame, i);
    if (pdo.on_frame(frame, i) != cia402::PdoFeed::not_for_us) ++pdo_frames;
    (void)sensor.on_frame(frame, i);
    drive.on_frame(frame, 0);
    (void)drive.poll(0);  // time frozen: no timeout may fire
  }
  EXPECT_TRUE(sdo.busy());
  EXPECT_EQ(drive.step(), cia402::DriveStep::configure);
  EXPECT_TRUE(drive.sdo().busy());
  EXPECT_EQ(drive.counters().outbox_overflows, 0U);
  // Every valid heartbeat (except the skipped boot-ups) was accounted for exactly once.
  EXPECT_GT(valid_heartbeats, 1000U);
  const auto& hc = heartbeats.counters();
  EXPECT_LE(hc.heartbeats + hc.other_nodes, valid_heartbeats);
  EXPECT_GE(hc.heartbeats + hc.other_nodes + skipped, valid_heartbeats);
  EXPECT_EQ(emcys.counters().received + emcys.counters().other_nodes, valid_emcys);
  EXPECT_GT(valid_emcys, 1000U);
  const auto& pc = pdo.counters();
  EXPECT_EQ(pc.status_frames + pc.motion_frames + pc.input_frames + pc.malformed, pdo_frames);
  EXPECT_GT(pc.malformed, 1000U);
  EXPECT_GT(sdo.counters().unexpected_responses + sdo.counters().malformed_responses, 1000U);
  EXPECT_GT(sensor.counters().malformed, 100U);
}

TEST(CanopenRandomFrames, AnythingGoesForEveryDriveStep) {
  // No exclusions here: whatever happens, the client stays in a defined step and never overflows.
  FrameGenerator generator(42);
  cia402::DriveConfig config;
  config.node = 3;
  cia402::DriveClient drive(config);
  std::int64_t now = 0;
  for (int i = 0; i < 200'000; ++i) {
    if (!drive.busy()) {
      (void)drive.begin_startup(now);
      (void)drive.begin_shutdown(now);
    }
    drive.on_frame(generator.next(), now);
    now += 100'000;
    (void)drive.poll(now);
    ASSERT_LE(static_cast<int>(drive.step()), static_cast<int>(cia402::DriveStep::failed));
    if (drive.failed()) {
      ASSERT_FALSE(drive.failure_message().empty());
    }
  }
  EXPECT_EQ(drive.counters().outbox_overflows, 0U);
}

}  // namespace
}  // namespace teleop::drivers
