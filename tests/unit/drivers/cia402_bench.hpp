#pragma once
// One emulated bus for DriveClients and the emulator's DriveNodes (vcan-sim/drive_node.hpp): a
// MemoryBus with the clients' end and the drives' end, one SYNC per 1 ms period, the drives run
// as DeviceEmulator runs them (on_sync, then motion and TPDOs). For the client tests that need many
// periods (start-up, failures, quirks, conformance). What each drive was sent is decoded from the
// frames the bench puts on the bus (the clients' and its SYNC); what it did is read from the node.
#include <gtest/gtest.h>

#include <array>
#include <memory>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/drive_node.hpp"
#include "teleop/sim/object_dictionary.hpp"

namespace teleop::drivers::cia402::testing {

inline constexpr std::int64_t kBenchMs = 1'000'000;
// The motion every drive samples at SYNC (TPDO1 position, TPDO2 velocity).
inline constexpr std::int32_t kBenchPosition = 1000;
inline constexpr std::int32_t kBenchVelocity = -250;

// What one drive was sent, and the controlwords it applied.
struct DriveLog {
  std::vector<canopen::NmtCommand> nmt_received;  // addressed to it or to all
  std::vector<canopen::SdoMessage> sdo_writes;    // download initiates to it
  // Its 0x6040 after each SYNC, from the first RPDO1 it took on; changes only.
  std::vector<std::uint16_t> controlwords_applied;
  bool took_rpdo1 = false;
};

class Bench {
 public:
  Bench()
      : clients_end_(bus_.add_endpoint(endpoint("teleopd"))), drives_end_(bus_.add_endpoint(endpoint("drives"))) {}

  // A client and its drive, powered on now. `drive` sets what it is (identity, quirks); its node
  // and COB-IDs are the client's.
  DriveClient& add(DriveConfig config, sim::DriveNodeOptions drive = {}) {
    drive.node = config.node;
    drive.cob_ids = config.cob_ids;
    drives_.push_back(std::make_unique<sim::DriveNode>(drives_end_, drive));
    logs_.emplace_back();
    clients_.push_back(std::make_unique<DriveClient>(std::move(config)));
    drives_.back()->power_on(now);
    deliver_to_clients();  // the power-on boot-up, before any start-up
    return *clients_.back();
  }
  sim::DriveNode& drive(std::size_t i = 0) { return *drives_[i]; }
  const DriveLog& log(std::size_t i = 0) const { return logs_[i]; }
  DriveClient& client(std::size_t i = 0) { return *clients_[i]; }
  std::size_t size() const { return clients_.size(); }
  // Every frame the drives were sent, SYNCs included, in order.
  const std::vector<CanFrame>& frames_to_drives() const { return sent_; }
  // What an SDO upload of index:sub would return now (the drive's object dictionary).
  std::uint32_t object(std::size_t i, std::uint16_t index, std::uint8_t sub) const {
    const sim::OdEntry* entry = sim::find_od_entry(index, sub);
    if (entry == nullptr) return 0xDEAD'BEEF;
    std::array<std::uint8_t, sim::DriveNode::kMaxValueBytes> bytes{};
    const std::size_t n = drives_[i]->read_value(*entry, bytes);
    std::uint32_t value = 0;
    for (std::size_t k = 0; k < n && k < 4; ++k) value |= std::uint32_t{bytes[k]} << (8 * k);
    return value;
  }

  // A frame from teleopd's side to the drives, taken in at once.
  void deliver_to_drives(const CanFrame& frame) {
    send(frame);
    drives_receive();
  }
  void cycle() {
    now += kBenchMs;
    bus_.set_time_ns(now);
    send(canopen::encode_sync());
    drives_receive();
    for (auto& d : drives_) d->poll(now);
    deliver_to_clients();
    for (auto& c : clients_) {
      const auto out = c->poll(now);
      const std::vector<CanFrame> copy(out.begin(), out.end());
      for (const CanFrame& f : copy) send(f);
    }
    drives_receive();
    deliver_to_clients();
  }
  int run_until_idle(int max_cycles = 5000) {
    for (int i = 0; i < max_cycles; ++i) {
      cycle();
      bool any_busy = false;
      for (auto& c : clients_) any_busy = any_busy || c->busy();
      if (!any_busy) return i + 1;
    }
    return max_cycles;
  }
  // In operation enabled the caller's cycle sends RPDO1 (here: zero torque) itself.
  void run_operating(int cycles) {
    for (int i = 0; i < cycles; ++i) {
      cycle();
      for (auto& c : clients_) {
        if (c->step() == DriveStep::operation_enabled) {
          deliver_to_drives(c->cyclic().command_frame(controlword::enable_operation, 0));
        }
      }
    }
  }

  std::int64_t now = 0;

 private:
  static MemoryEndpointOptions endpoint(const char* name) {
    MemoryEndpointOptions o;
    o.name = name;
    o.queue_capacity = 1024;
    return o;
  }
  void send(const CanFrame& frame) {
    ASSERT_EQ(clients_end_.send(frame), SendStatus::sent);
    sent_.push_back(frame);
    for (std::size_t i = 0; i < drives_.size(); ++i) {
      const canopen::NodeId node = drives_[i]->node();
      if (const auto nmt = canopen::decode_nmt(frame)) {
        if (nmt->node == 0 || nmt->node == node) logs_[i].nmt_received.push_back(nmt->command);
      } else if (const auto sdo = canopen::decode_sdo(frame)) {
        if (sdo->to_server && sdo->message.node == node && sdo->message.kind == canopen::SdoKind::download_request) {
          logs_[i].sdo_writes.push_back(sdo->message);
        }
      }
    }
  }
  // The emulator's order (DeviceEmulator): every frame to every node; at SYNC all nodes apply
  // their RPDO1, then each samples its motion and sends its TPDOs.
  void drives_receive() {
    ReceivedFrame rx;
    while (drives_end_.receive(rx, 0) == ReceiveStatus::frame) {
      bool sync = false;
      for (std::size_t i = 0; i < drives_.size(); ++i) {
        const sim::FrameFeed feed = drives_[i]->on_frame(rx.frame, now);
        sync = sync || feed == sim::FrameFeed::sync;
        if (feed == sim::FrameFeed::handled && rx.frame.id == clients_[i]->cyclic().rpdo1().cob_id) {
          logs_[i].took_rpdo1 = true;
        }
      }
      if (!sync) continue;
      for (auto& d : drives_) d->on_sync(now);
      for (std::size_t i = 0; i < drives_.size(); ++i) {
        auto& applied = logs_[i].controlwords_applied;
        const std::uint16_t cw = drives_[i]->controlword();
        if (logs_[i].took_rpdo1 && (applied.empty() || applied.back() != cw)) applied.push_back(cw);
        drives_[i]->set_motion(kBenchPosition, kBenchVelocity);
        drives_[i]->send_tpdos();
      }
    }
  }
  void deliver_to_clients() {
    ReceivedFrame rx;
    while (clients_end_.receive(rx, 0) == ReceiveStatus::frame) {
      for (auto& c : clients_) c->on_frame(rx.frame, now);
    }
  }

  MemoryBus bus_;
  CanBus& clients_end_;
  CanBus& drives_end_;
  std::vector<std::unique_ptr<DriveClient>> clients_;
  std::vector<std::unique_ptr<sim::DriveNode>> drives_;
  std::vector<DriveLog> logs_;
  std::vector<CanFrame> sent_;
};

}  // namespace teleop::drivers::cia402::testing
