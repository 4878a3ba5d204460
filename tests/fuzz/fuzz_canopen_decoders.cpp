// libFuzzer target: the input is a sequence of CAN frames (and time steps) fed to every CANopen
// decoder and to every state machine of the CANopen / CiA 402 clients. Sanitizers catch memory and
// UB errors; __builtin_trap() marks a broken invariant.
//
// Input layout, repeated: [flags][id lo][id hi][size][8 data bytes][time step]
//   flags bit 0 extended, 1 remote, 2 error, 3 fd; bit 4..7 select an action on the drive client
//   (begin_shutdown / quick stop / fault reset / enable / startup) before the frame.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/canopen/heartbeat.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/force_sensor.hpp"

using namespace teleop::drivers;

namespace {
constexpr std::size_t kRecordSize = 13;

void check(bool invariant) {
  if (!invariant) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  canopen::SdoClient sdo(3, {}, 100'000'000);
  (void)sdo.start_upload(0x6041, 0, 0);
  canopen::HeartbeatConsumer heartbeats(3);
  heartbeats.monitor(300'000'000, 0);
  canopen::EmcyConsumer emcys(3);
  cia402::DrivePdo pdo(3);
  ForceSensorConfig sensor_config;
  sensor_config.node = 3;
  sensor_config.axes = 3;
  sensor_config.first_tpdo = 3;  // 0x383 / 0x483: does not overlap the drive's TPDO1/TPDO2
  ForceSensorClient sensor(sensor_config);
  cia402::DriveConfig drive_config;
  drive_config.node = 3;
  drive_config.write_pdo_mapping = (size % 2) == 1;
  cia402::DriveClient drive(drive_config);
  std::int64_t now = 0;
  (void)drive.begin_startup(now);

  for (std::size_t offset = 0; offset + kRecordSize <= size; offset += kRecordSize) {
    const std::uint8_t* record = data + offset;
    CanFrame frame;
    frame.extended = (record[0] & 0x01) != 0;
    frame.remote = (record[0] & 0x02) != 0;
    frame.error = (record[0] & 0x04) != 0;
    frame.fd = (record[0] & 0x08) != 0;
    frame.id = static_cast<std::uint32_t>(record[1] | (record[2] << 8)) &
               (frame.extended ? 0xFFFFU : 0x7FFU);
    frame.size = record[3];  // deliberately unchecked: decoders must cope with any size
    for (std::size_t i = 0; i < 8; ++i) frame.data[i] = record[4 + i];
    now += std::int64_t{record[12]} * 1'000'000;  // 0..255 ms

    switch (record[0] >> 4) {
      case 1:
        (void)drive.begin_shutdown(now);
        break;
      case 2:
        (void)drive.begin_quick_stop(now);
        break;
      case 3:
        (void)drive.begin_fault_reset(now);
        break;
      case 4:
        (void)drive.begin_enable(now);
        break;
      case 5:
        (void)drive.begin_startup(now);
        break;
      case 6:
        pdo.begin_cycle();
        sensor.begin_cycle();
        break;
      default:
        break;
    }

    (void)canopen::decode_nmt(frame);
    (void)canopen::is_sync(frame);
    (void)canopen::decode_heartbeat(frame);
    (void)canopen::decode_emcy(frame);
    if (const auto decoded = canopen::decode_sdo(frame)) {
      // A decoded SDO re-encodes to the same command semantics.
      const auto again =
          canopen::decode_sdo(canopen::encode_sdo(decoded->message, decoded->to_server));
      check(again.has_value() && again->message.kind == decoded->message.kind &&
            again->message.index == decoded->message.index &&
            again->message.value == decoded->message.value &&
            again->message.toggle == decoded->message.toggle && again->message.last == decoded->message.last);
      const bool segment = decoded->message.kind == canopen::SdoKind::download_segment ||
                           decoded->message.kind == canopen::SdoKind::upload_segment;
      if (segment) {
        check(decoded->message.size <= 7 && again->message.size == decoded->message.size);
        for (std::size_t i = 0; i < decoded->message.size; ++i) check(again->message.data[i] == decoded->message.data[i]);
      }
    }
    std::array<std::int64_t, 2> values{};
    (void)canopen::decode_pdo(pdo.tpdo1(), frame, values);

    (void)sdo.on_frame(frame);
    (void)sdo.poll(now);
    (void)heartbeats.on_frame(frame, now);
    (void)heartbeats.poll(now);
    (void)emcys.on_frame(frame, now);
    (void)pdo.on_frame(frame, now);
    (void)sensor.on_frame(frame, now);
    drive.on_frame(frame, now);
    const auto out = drive.poll(now);
    check(out.size() <= 8);
    check(drive.counters().outbox_overflows == 0);
    check(static_cast<int>(drive.step()) <= static_cast<int>(cia402::DriveStep::failed));
  }
  if (drive.failed()) check(!drive.failure_message().empty());
  return 0;
}
