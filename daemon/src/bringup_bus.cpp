// The bring-up tools' buses (bringup.hpp): a SocketCAN interface, or a configuration's emulated
// devices in-process over MemoryBuses in virtual time; and the loops that run a scan or one SDO
// transfer to its end on one of them.
#include <algorithm>
#include <memory>

#include "teleop/daemon/bringup.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/drivers/socketcan_bus.hpp"
#include "teleop/error.hpp"
#include "teleop/sim/device_emulator.hpp"
#include "teleop/sim/emulator_config.hpp"

namespace teleop::daemon {
namespace {

using drivers::CanFrame;
using drivers::ReceivedFrame;
using drivers::ReceiveStatus;
using drivers::SendStatus;

constexpr std::int64_t kMs = 1'000'000;
// A transmit queue that stays full this long: no node acknowledges our frames.
constexpr std::int64_t kBlockedLimitNs = 1000 * kMs;

class SocketToolBus final : public ToolBus {
 public:
  explicit SocketToolBus(const std::string& interface) : bus_(options(interface)) {}
  SendStatus send(const CanFrame& frame) override { return bus_.send(frame); }
  ReceiveStatus receive(ReceivedFrame& out, std::int64_t deadline_ns) override {
    return bus_.receive(out, deadline_ns);
  }
  std::int64_t now_ns() override { return drivers::canopen::monotonic_now_ns(); }
  std::string describe() const override { return std::string(bus_.name()) + " (SocketCAN)"; }

 private:
  static drivers::SocketCanOptions options(const std::string& interface) {
    drivers::SocketCanOptions o;
    o.interface = interface;
    o.send_retry_budget_ns = 10 * kMs;  // no cycle to keep: wait for the queue rather than drop
    return o;
  }
  drivers::SocketCanBus bus_;
};

// The emulated devices of a configuration, in-process. The emulator runs while a tool waits:
// virtual time advances a millisecond at a time (the nodes' timers), so a scan's timeouts take
// no wall-clock time and the run is the same every time.
class Emulation {
 public:
  Emulation(const config::TeleopdConfig& config) {
    std::vector<drivers::CanBus*> device_side;
    for (const config::BusConfig& b : config.buses) {
      auto& bus = memory_.emplace_back(std::make_unique<drivers::MemoryBus>());
      drivers::MemoryEndpointOptions endpoint;
      endpoint.name = b.name;
      endpoint.queue_capacity = 1024;
      tool_side_.push_back(&bus->add_endpoint(endpoint));
      endpoint.name = b.name + "-devices";
      device_side.push_back(&bus->add_endpoint(endpoint));
    }
    emulator_ = std::make_unique<sim::DeviceEmulator>(sim::emulator_setup(config), device_side);
    source_ = config.source;
  }
  drivers::MemoryBus::Endpoint& endpoint(std::size_t bus) { return *tool_side_[bus]; }
  [[nodiscard]] std::int64_t now_ns() const noexcept { return now_ns_; }
  void advance_to(std::int64_t t) noexcept {
    now_ns_ = t;
    for (auto& bus : memory_) bus->set_time_ns(now_ns_);
    emulator_->poll(now_ns_);
  }
  [[nodiscard]] const std::string& source() const noexcept { return source_; }

 private:
  std::vector<std::unique_ptr<drivers::MemoryBus>> memory_;
  std::vector<drivers::MemoryBus::Endpoint*> tool_side_;
  std::unique_ptr<sim::DeviceEmulator> emulator_;
  std::int64_t now_ns_ = 0;
  std::string source_;
};

class EmulatedToolBus final : public ToolBus {
 public:
  EmulatedToolBus(std::shared_ptr<Emulation> emulation, std::size_t bus, std::string name)
      : emulation_(std::move(emulation)), bus_(bus), name_(std::move(name)) {}
  SendStatus send(const CanFrame& frame) override { return emulation_->endpoint(bus_).send(frame); }
  ReceiveStatus receive(ReceivedFrame& out, std::int64_t deadline_ns) override {
    for (;;) {
      const ReceiveStatus status = emulation_->endpoint(bus_).receive(out, 0);
      if (status != ReceiveStatus::timeout) return status;
      const std::int64_t now = emulation_->now_ns();
      if (now >= deadline_ns) return ReceiveStatus::timeout;
      emulation_->advance_to(std::min(deadline_ns, now + kMs));
    }
  }
  std::int64_t now_ns() override { return emulation_->now_ns(); }
  std::string describe() const override {
    return name_ + " (in-process emulator of " + emulation_->source() + ", virtual time)";
  }

 private:
  std::shared_ptr<Emulation> emulation_;
  std::size_t bus_;
  std::string name_;
};

class OpenedBuses final : public ToolBuses {
 public:
  void add(std::unique_ptr<ToolBus> bus, config::BusConfig config) {
    buses_.push_back(std::move(bus));
    configs_.push_back(std::move(config));
  }
};

// Sends, retrying a full transmit queue (would_block) until kBlockedLimitNs.
void send_frame(ToolBus& bus, const CanFrame& frame) {
  const std::int64_t start = bus.now_ns();
  for (;;) {
    const SendStatus status = bus.send(frame);
    if (status == SendStatus::sent) return;
    if (status == SendStatus::failed) {
      throw Error(ErrorKind::can, bus.describe() + ": sending failed (interface down, or bus-off)");
    }
    if (bus.now_ns() - start > kBlockedLimitNs) {
      throw Error(ErrorKind::can, bus.describe() +
                                      ": the transmit queue stayed full for 1 s: no node acknowledges the frames "
                                      "(is anything connected and powered, at this bitrate?)");
    }
    ReceivedFrame ignored;
    (void)bus.receive(ignored, bus.now_ns() + kMs);  // let the queue drain
  }
}

SdoOutcome finish(ToolBus& bus, drivers::canopen::SdoClient& client, const CanFrame& first) {
  send_frame(bus, first);
  while (client.busy()) {
    ReceivedFrame rx;
    if (bus.receive(rx, bus.now_ns() + 5 * kMs) == ReceiveStatus::frame && !rx.frame.error) {
      (void)client.on_frame(rx.frame);
    }
    if (const auto next = client.poll(bus.now_ns())) send_frame(bus, *next);
  }
  if (const auto abort = client.poll(bus.now_ns())) send_frame(bus, *abort);  // the client's own abort
  const auto data = client.data();
  return {client.result(), std::vector<std::uint8_t>(data.begin(), data.end())};
}

}  // namespace

std::unique_ptr<ToolBuses> ToolBuses::open_interface(const std::string& interface) {
  auto buses = std::make_unique<OpenedBuses>();
  config::BusConfig b;
  b.name = interface;
  b.interface = interface;
  buses->add(std::make_unique<SocketToolBus>(interface), b);
  return buses;
}

std::unique_ptr<ToolBuses> ToolBuses::open_config(const config::TeleopdConfig& config, const std::string& only) {
  auto buses = std::make_unique<OpenedBuses>();
  std::shared_ptr<Emulation> emulation;
  for (std::size_t i = 0; i < config.buses.size(); ++i) {
    const config::BusConfig& b = config.buses[i];
    if (!only.empty() && b.name != only && b.interface != only) continue;
    if (b.is_sim()) {
      if (!emulation) emulation = std::make_shared<Emulation>(config);
      buses->add(std::make_unique<EmulatedToolBus>(emulation, i, b.name), b);
    } else {
      buses->add(std::make_unique<SocketToolBus>(b.interface), b);
    }
  }
  return buses;
}

std::vector<drivers::canopen::NodeReport> scan_bus(ToolBus& bus, const drivers::canopen::NodeScanOptions& options) {
  drivers::canopen::NodeScan scan(options);
  scan.start(bus.now_ns());
  while (!scan.done()) {
    while (const auto frame = scan.take_frame()) send_frame(bus, *frame);
    // Wake for the next timeout, and at least every 10 ms.
    const std::int64_t deadline = std::min(scan.next_deadline_ns(), bus.now_ns() + 10 * kMs);
    ReceivedFrame rx;
    if (bus.receive(rx, deadline) == ReceiveStatus::frame) scan.on_frame(rx.frame, bus.now_ns());
    scan.poll(bus.now_ns());
  }
  return scan.reports();
}

SdoOutcome sdo_upload(ToolBus& bus, drivers::canopen::SdoClient& client, std::uint16_t index, std::uint8_t subindex) {
  const auto frame = client.start_upload(index, subindex, bus.now_ns());
  if (!frame) throw Error(ErrorKind::usage, "sdo_upload: a transfer is in progress");
  return finish(bus, client, *frame);
}

SdoOutcome sdo_download(ToolBus& bus, drivers::canopen::SdoClient& client, std::uint16_t index,
                        std::uint8_t subindex, std::span<const std::uint8_t> data) {
  const auto frame = client.start_download_data(index, subindex, data, bus.now_ns());
  if (!frame) {
    throw Error(ErrorKind::usage, "sdo_download: 1.." + std::to_string(drivers::canopen::SdoClient::kMaxData) +
                                      " bytes, and no transfer in progress");
  }
  return finish(bus, client, *frame);
}

}  // namespace teleop::daemon
