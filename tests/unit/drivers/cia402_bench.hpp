#pragma once
// One simulated bus for DriveClients and FakeDrives: every frame reaches everybody (as on CAN),
// one SYNC per 1 ms period. For the client tests that need many periods (quirks, conformance).
#include <memory>
#include <vector>

#include "cia402_fake_drive.hpp"
#include "teleop/drivers/cia402/drive.hpp"

namespace teleop::drivers::cia402::testing {

inline constexpr std::int64_t kBenchMs = 1'000'000;

struct Bench {
  std::vector<std::unique_ptr<DriveClient>> clients;
  std::vector<std::unique_ptr<FakeDrive>> drives;
  std::int64_t now = 0;

  DriveClient& add(DriveConfig config) {
    drives.push_back(std::make_unique<FakeDrive>(config.node));
    clients.push_back(std::make_unique<DriveClient>(std::move(config)));
    return *clients.back();
  }
  FakeDrive& drive(std::size_t i = 0) { return *drives[i]; }
  DriveClient& client(std::size_t i = 0) { return *clients[i]; }

  void deliver_to_clients(const std::vector<CanFrame>& frames) {
    for (const CanFrame& f : frames) {
      for (auto& c : clients) c->on_frame(f, now);
    }
  }
  void deliver_to_drives(const CanFrame& f) {
    for (auto& d : drives) d->on_frame(f, now);
  }
  void cycle() {
    now += kBenchMs;
    deliver_to_drives(canopen::encode_sync());
    for (auto& d : drives) d->tick(now);
    for (auto& d : drives) deliver_to_clients(d->take());
    for (auto& c : clients) {
      const auto out = c->poll(now);
      const std::vector<CanFrame> copy(out.begin(), out.end());
      for (const CanFrame& f : copy) deliver_to_drives(f);
    }
    for (auto& d : drives) deliver_to_clients(d->take());
  }
  int run_until_idle(int max_cycles = 5000) {
    for (int i = 0; i < max_cycles; ++i) {
      cycle();
      bool any_busy = false;
      for (auto& c : clients) any_busy = any_busy || c->busy();
      if (!any_busy) return i + 1;
    }
    return max_cycles;
  }
  // In operation enabled the caller's cycle sends RPDO1 (here: zero torque) itself.
  void run_operating(int cycles) {
    for (int i = 0; i < cycles; ++i) {
      cycle();
      for (auto& c : clients) {
        if (c->step() == DriveStep::operation_enabled) {
          deliver_to_drives(c->cyclic().command_frame(controlword::enable_operation, 0));
        }
      }
    }
  }
};

}  // namespace teleop::drivers::cia402::testing
