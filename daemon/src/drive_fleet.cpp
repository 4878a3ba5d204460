#include "teleop/daemon/drive_fleet.hpp"

#include <algorithm>

namespace teleop::daemon {

using drivers::cia402::DriveSequence;
using drivers::cia402::DriveStep;

void DriveFleet::begin_startup(std::int64_t now) noexcept {
  for (auto* d : drives_) (void)d->begin_startup(now);
}

std::int64_t DriveFleet::startup_budget_ns() const noexcept {
  std::int64_t budget = 0;
  for (const auto* d : drives_) budget = std::max(budget, d->startup_budget_ns());
  return budget;
}

DriveFleet::StartupProgress DriveFleet::startup_progress() const noexcept {
  StartupProgress p;
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    const auto& d = *drives_[i];
    if (d.failed()) {
      p.failed = static_cast<int>(i);
      return p;
    }
    if ((d.step() != DriveStep::operation_enabled || d.busy()) && p.pending < 0) p.pending = static_cast<int>(i);
  }
  return p;
}

bool DriveFleet::any_busy() const noexcept {
  for (const auto* d : drives_) {
    if (d->busy()) return true;
  }
  return false;
}

void DriveFleet::begin_enable(std::int64_t now) noexcept {
  for (auto* d : drives_) {
    if (!d->begin_enable(now)) (void)d->begin_startup(now);
  }
}

// Quick stop for a safe stop (teleopctl enable brings it back), the full shutdown to NMT stopped
// for the process's end. A drive still in its start-up is stopped before NMT start.
void DriveFleet::begin_stop_sequences(std::int64_t now, bool shutting_down) noexcept {
  for (auto* d : drives_) {
    auto& client = *d;
    if (client.failed()) continue;
    const DriveStep step = client.step();
    const bool down = step == DriveStep::stopped || step == DriveStep::idle ||
                      (!shutting_down && (step == DriveStep::quick_stopped || step == DriveStep::disabled));
    if (down) continue;
    const auto wanted = shutting_down ? DriveSequence::shutdown : DriveSequence::quick_stop;
    if (client.busy() && client.sequence() == wanted) continue;  // on its way down
    const bool started = shutting_down ? client.begin_shutdown(now) : client.begin_quick_stop(now);
    if (!started) (void)client.abort_startup(now);
  }
}

bool DriveFleet::all_shut_down() const noexcept {
  for (const auto* d : drives_) {
    const DriveStep step = d->step();
    if (!(d->failed() || step == DriveStep::stopped || step == DriveStep::idle)) return false;
  }
  return true;
}

std::vector<std::string> DriveFleet::describe_identities() const {
  std::vector<std::string> lines;
  for (const auto* d : drives_) {
    lines.push_back(drivers::cia402::DriveClient::describe_identity(d->config(), d->identity()));
  }
  return lines;
}

}  // namespace teleop::daemon
