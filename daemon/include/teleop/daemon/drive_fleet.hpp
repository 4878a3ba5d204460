#pragma once
// Every drive of the pair as one fleet: start-up, enable after a safe stop, and the way down
// (quick stop for a safe stop, the full shutdown at the process's end). It sequences the
// DriveClients; the frames they produce are sent by the cycle.
//
// Real-time after construction; drives are numbered in the order they are added (the cycle's axes).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "teleop/drivers/cia402/drive.hpp"

namespace teleop::daemon {

class DriveFleet {
 public:
  // Start-up boundary; `client` must outlive the fleet.
  void add(drivers::cia402::DriveClient& client) { drives_.push_back(&client); }

  // NMT reset, boot-up, SDO configuration, enable: each drive from the start.
  void begin_startup(std::int64_t now) noexcept;
  struct StartupProgress {
    int failed = -1;   // the first drive that failed its start-up, -1 = none
    int pending = -1;  // the first drive not yet resting in operation enabled, -1 = all are
  };
  [[nodiscard]] StartupProgress startup_progress() const noexcept;
  // How long the start-up may take: the longest of the drives' budgets (derived from each one's
  // boot plan, DriveClient::startup_budget_ns), since they start in parallel.
  [[nodiscard]] std::int64_t startup_budget_ns() const noexcept;

  // A drive still on its way somewhere (enable waits for it: it would refuse a new sequence).
  [[nodiscard]] bool any_busy() const noexcept;
  // Back to operation enabled after a safe stop: from quick stop straight back, a drive that
  // failed or was stopped starts over.
  void begin_enable(std::int64_t now) noexcept;
  // Takes down each drive that is not already down; called every cycle until each rests, it also
  // catches drives that finish a sequence (or a start-up) after the stop began.
  void begin_stop_sequences(std::int64_t now, bool shutting_down) noexcept;
  // The shutdown is over: every drive stopped, idle or failed.
  [[nodiscard]] bool all_shut_down() const noexcept;
  // Each drive's identity as its start-up read it (device type, modes, 0x1018, warnings), one
  // line per drive for the log; the calibration records DeviceIdentity itself. Not real-time:
  // call once the start-up has passed the device check (e.g. when running is reached).
  [[nodiscard]] std::vector<std::string> describe_identities() const;
  [[nodiscard]] std::size_t size() const noexcept { return drives_.size(); }
  [[nodiscard]] const drivers::cia402::DriveClient& drive(std::size_t i) const { return *drives_.at(i); }

 private:
  std::vector<drivers::cia402::DriveClient*> drives_;
};

}  // namespace teleop::daemon
