#pragma once
// One DriveNode on a MemoryBus and an SdoClient playing the master: transfers run to completion
// frame by frame (the client's frames to the node, the node's answers to the client).
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/drive_node.hpp"

namespace teleop::sim::testing {

inline drivers::MemoryEndpointOptions endpoint_named(const char* name) {
  drivers::MemoryEndpointOptions options;
  options.name = name;
  options.queue_capacity = 512;
  return options;
}

class SdoBench {
 public:
  // One DriveNode alone on the bus.
  explicit SdoBench(const DriveNodeOptions& options)
      : master_(bus_.add_endpoint(endpoint_named("master"))),
        node_(std::make_unique<DriveNode>(bus_.add_endpoint(endpoint_named("node")), options)),
        client_(options.node, options.cob_ids) {
    node_->power_on(now_);
    pump_ = [this] {
      drivers::ReceivedFrame rx;
      auto& node_end = bus_.endpoint(1);
      while (node_end.receive(rx, 0) == drivers::ReceiveStatus::frame) (void)node_->on_frame(rx.frame, now_);
    };
    (void)frames();  // the boot-up
  }
  // A whole DeviceEmulator of a one-bus setup; the client talks to `node`.
  SdoBench(const EmulatorSetup& setup, drivers::canopen::NodeId node)
      : master_(bus_.add_endpoint(endpoint_named("master"))), client_(node, setup.cob_ids) {
    std::array<drivers::CanBus*, 1> buses{&bus_.add_endpoint(endpoint_named("emulator"))};
    emulator_ = std::make_unique<DeviceEmulator>(setup, buses);
    pump_ = [this] { emulator_->poll(now_); };
    pump_();  // powers the nodes on
    (void)frames();
  }
  DriveNode& node() { return *node_; }
  drivers::canopen::SdoClient& client() { return client_; }
  std::int64_t& now() { return now_; }

  // Frames the master heard since the last call.
  std::vector<drivers::CanFrame> frames() {
    std::vector<drivers::CanFrame> out;
    drivers::ReceivedFrame rx;
    while (master_.receive(rx, 0) == drivers::ReceiveStatus::frame) out.push_back(rx.frame);
    return out;
  }
  // Sends a frame as the master and lets the node handle it; returns the node's answers.
  std::vector<drivers::CanFrame> to_node(const drivers::CanFrame& frame) {
    EXPECT_EQ(master_.send(frame), drivers::SendStatus::sent);
    pump_();
    return frames();
  }
  // Runs the client's transfer started with `first` to its end; returns its result.
  const drivers::canopen::SdoResult& run(std::optional<drivers::CanFrame> first) {
    EXPECT_TRUE(first.has_value());
    std::optional<drivers::CanFrame> next = first;
    for (int steps = 0; next && steps < 200; ++steps) {
      for (const drivers::CanFrame& answer : to_node(*next)) (void)client_.on_frame(answer);
      now_ += 1'000'000;
      next = client_.poll(now_);
    }
    return client_.result();
  }
  const drivers::canopen::SdoResult& read(std::uint16_t index, std::uint8_t sub) {
    return run(client_.start_upload(index, sub, now_));
  }
  const drivers::canopen::SdoResult& write(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) {
    return run(client_.start_download(index, sub, value, size, now_));
  }
  const drivers::canopen::SdoResult& write_data(std::uint16_t index, std::uint8_t sub,
                                                std::span<const std::uint8_t> data, bool segmented) {
    return run(client_.start_download_data(index, sub, data, now_, segmented));
  }

 private:
  drivers::MemoryBus bus_;
  drivers::MemoryBus::Endpoint& master_;
  std::unique_ptr<DriveNode> node_;
  std::unique_ptr<DeviceEmulator> emulator_;
  std::function<void()> pump_;
  drivers::canopen::SdoClient client_;
  std::int64_t now_ = 0;
};

}  // namespace teleop::sim::testing
