// Zero heap allocations on the per-cycle path: SYNC, RPDO1 build, TPDO1/TPDO2 decode, heartbeat
// and EMCY consumers, force sensor, unit conversions, and DriveClient::on_frame/poll (including
// the whole start-up after construction). Counts operator new through alloc_counter.hpp.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>

#include "alloc_counter.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/canopen/heartbeat.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/cia402/units.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::drivers {
namespace {

constexpr std::int64_t kMs = 1'000'000;

// A bus with fixed storage that only counts what it is given.
class CountingBus final : public CanBus {
 public:
  std::size_t sent = 0;
  CanFrame last{};
  SendStatus send(const CanFrame& frame) noexcept override {
    ++sent;
    last = frame;
    return SendStatus::sent;
  }
  ReceiveStatus receive(ReceivedFrame&, std::int64_t) noexcept override {
    return ReceiveStatus::timeout;
  }
  std::size_t receive_batch(std::span<ReceivedFrame>) noexcept override { return 0; }
  BusCounters counters() const noexcept override { return {}; }
  std::string_view name() const noexcept override { return "counting"; }
};

CanFrame tpdo1(canopen::NodeId node, std::uint16_t statusword, std::int32_t position) {
  const std::array<std::int64_t, 2> values{statusword, position};
  return canopen::encode_pdo(cia402::default_tpdo1(node), values);
}

TEST(CanopenAllocation, StartUpAndCycleAllocateNothing) {
  cia402::DriveConfig config;
  config.node = 3;
  config.name = "slave axis 0";
  config.heartbeat_producer_ms = 100;
  cia402::DriveClient client(config);
  cia402::AxisUnits units;
  units.counts_per_unit = 4096 / (2 * std::numbers::pi);
  units.rated_torque_mnm = 500;
  const cia402::UnitConverter converter(units);
  ForceSensorConfig sensor_config;
  sensor_config.node = 0x20;
  ForceSensorClient sensor(sensor_config);
  canopen::HeartbeatConsumer heartbeats(3);
  heartbeats.monitor(300 * kMs, 0);
  canopen::EmcyConsumer emcys(3);
  const CanFrame sync = canopen::encode_sync();
  CountingBus bus;

  // Start-up after construction: driven by hand-fed frames.
  teleop::test::AllocationCounter startup_counter;
  std::int64_t now = 0;
  ASSERT_TRUE(client.begin_startup(now));
  for (const CanFrame& f : client.poll(now)) (void)bus.send(f);
  client.on_frame(canopen::encode_heartbeat({3, canopen::NmtState::boot_up}), now += kMs);
  client.on_frame(
      canopen::encode_sdo({canopen::SdoKind::download_response, 3, 0x6060, 0, 0, 0, 0}, false),
      now += kMs);
  client.on_frame(
      canopen::encode_sdo({canopen::SdoKind::download_response, 3, 0x1017, 0, 0, 0, 0}, false),
      now += kMs);
  ASSERT_EQ(client.step(), cia402::DriveStep::nmt_start);
  for (const std::uint16_t sw : std::array<std::uint16_t, 4>{0x0250, 0x0231, 0x0233, 0x0237}) {
    client.on_frame(tpdo1(3, sw, 0), now += kMs);
    client.on_frame(canopen::encode_heartbeat({3, canopen::NmtState::operational}), now);
    for (const CanFrame& f : client.poll(now)) (void)bus.send(f);
  }
  ASSERT_EQ(client.step(), cia402::DriveStep::operation_enabled) << client.failure_message();
  EXPECT_EQ(startup_counter.allocations(), 0U);

  // The cycle.
  const CanFrame status = tpdo1(3, 0x0237, 123);
  const std::array<std::int64_t, 2> motion_values{-5, 40};
  const CanFrame motion = canopen::encode_pdo(cia402::default_tpdo2(3), motion_values);
  CanFrame force_frame;
  force_frame.id = 0x1A0;
  force_frame.size = 4;
  force_frame.data[0] = 0x10;
  const CanFrame force = force_frame;
  const CanFrame heartbeat = canopen::encode_heartbeat({3, canopen::NmtState::operational});
  const CanFrame emcy = canopen::encode_emcy({3, 0x0000, 0, {}});

  teleop::test::AllocationCounter cycle_counter;
  double checksum = 0;
  for (int cycle = 0; cycle < 10'000; ++cycle) {
    now += kMs;
    (void)bus.send(sync);
    client.cyclic().begin_cycle();
    sensor.begin_cycle();
    for (const CanFrame* f : {&status, &motion, &force, &heartbeat, &emcy}) {
      client.on_frame(*f, now);
      (void)sensor.on_frame(*f, now);
      (void)heartbeats.on_frame(*f, now);
      (void)emcys.on_frame(*f, now);
    }
    (void)heartbeats.poll(now);
    const auto& fb = client.cyclic().feedback();
    checksum += converter.position(fb.position_counts) + converter.velocity(fb.velocity) +
                converter.torque(fb.torque_per_mille) + sensor.sample().force[0];
    const auto command = converter.torque_command(0.1 * std::sin(cycle * 1e-3));
    (void)bus.send(
        client.cyclic().command_frame(cia402::controlword::enable_operation, command.per_mille));
    for (const CanFrame& f : client.poll(now)) (void)bus.send(f);
  }
  EXPECT_EQ(cycle_counter.allocations(), 0U);
  EXPECT_EQ(client.step(), cia402::DriveStep::operation_enabled);
  EXPECT_TRUE(client.cyclic().feedback().fresh());
  EXPECT_TRUE(sensor.sample().fresh);
  EXPECT_GT(checksum, 0.0);
  EXPECT_EQ(bus.last.id, 0x203U);

  // The way back is allocation-free too.
  teleop::test::AllocationCounter shutdown_counter;
  ASSERT_TRUE(client.begin_shutdown(now));
  for (const std::uint16_t sw : std::array<std::uint16_t, 2>{0x0233, 0x0231}) {
    for (const CanFrame& f : client.poll(now += kMs)) (void)bus.send(f);
    client.on_frame(tpdo1(3, sw, 0), now);
  }
  for (const CanFrame& f : client.poll(now += kMs)) (void)bus.send(f);
  EXPECT_EQ(client.step(), cia402::DriveStep::stopped);
  EXPECT_EQ(shutdown_counter.allocations(), 0U);
}

TEST(CanopenAllocation, TheCounterCounts) {
  teleop::test::AllocationCounter counter;
  // A direct call: compilers may elide a new-expression, never an explicit operator call.
  void* memory = ::operator new(16);
  ::operator delete(memory);
  EXPECT_EQ(counter.allocations(), 1U);
}

}  // namespace
}  // namespace teleop::drivers
