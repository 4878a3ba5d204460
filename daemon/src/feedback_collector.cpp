#include "teleop/daemon/feedback_collector.hpp"

#include <algorithm>

#include "teleop/drivers/error_frame.hpp"

namespace teleop::daemon {

using drivers::ReceivedFrame;

FeedbackCollector::FeedbackCollector(std::span<const BusPort> buses, const drivers::canopen::CobIds& cob_ids,
                                     const Clock& clock, CanLogRing* can_log)
    : buses_(buses), cob_ids_(cob_ids), clock_(clock), can_log_(can_log) {}

void FeedbackCollector::add_drive(drivers::cia402::DriveClient& client, std::size_t bus, bool use_drive_velocity) {
  drives_.push_back(Drive{&client, bus, use_drive_velocity});
}

void FeedbackCollector::set_force_sensor(drivers::ForceSensorClient& sensor, std::size_t bus) {
  force_sensor_ = &sensor;
  force_bus_ = bus;
}

void FeedbackCollector::begin_cycle(std::int64_t sync_ns) noexcept {
  sync_ns_ = sync_ns;
  for (auto& d : drives_) d.client->cyclic().begin_cycle();
  if (force_sensor_) force_sensor_->begin_cycle();
}

void FeedbackCollector::dispatch(std::size_t bus, const ReceivedFrame& rx, Events& events) noexcept {
  ++counts_.received;
  if (can_log_) (void)can_log_->try_push(CanLogRecord{rx.timestamp_ns, static_cast<std::uint8_t>(bus), false, rx.frame});
  if (rx.frame.error) {
    ++counts_.error_frames;
    const auto info = drivers::decode_error_frame(rx.frame);
    if (info && info->bus_off) events.on_bus_off(rx.timestamp_ns);
    return;
  }
  bool for_someone = drivers::canopen::is_sync(rx.frame, cob_ids_);  // another master's SYNC: harmless
  for (auto& d : drives_) {
    if (d.bus != bus) continue;
    for_someone = d.client->on_frame(rx.frame, rx.timestamp_ns) == drivers::cia402::DriveFeed::taken || for_someone;
  }
  if (force_sensor_ && bus == force_bus_) {
    const auto feed = force_sensor_->on_frame(rx.frame, rx.timestamp_ns);
    for_someone = feed == drivers::ForceFeed::updated || feed == drivers::ForceFeed::state || for_someone;
  }
  if (!for_someone) ++counts_.ignored;
}

// Fresh: arrived since this cycle's SYNC. A TPDO that answers the previous SYNC but comes late is
// read in this cycle, yet it is stale: counting it would run the axis one period behind for good.
bool FeedbackCollector::drive_fresh(std::size_t axis) const noexcept {
  const auto& d = drives_[axis];
  const auto& fb = d.client->cyclic().feedback();
  return fb.status_fresh && fb.status_ns >= sync_ns_ &&
         (!d.use_drive_velocity || (fb.motion_fresh && fb.motion_ns >= sync_ns_));
}

bool FeedbackCollector::force_fresh() const noexcept {
  return !force_sensor_ || (force_sensor_->sample().fresh && force_sensor_->sample().received_ns >= sync_ns_);
}

bool FeedbackCollector::bus_complete(std::size_t bus) const noexcept {
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    if (drives_[i].bus == bus && !drive_fresh(i)) return false;
  }
  return !(force_sensor_ && force_bus_ == bus) || force_fresh();
}

bool FeedbackCollector::all_fresh() const noexcept {
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    if (!bus_complete(b)) return false;
  }
  return true;
}

std::int64_t FeedbackCollector::arrival_ns() const noexcept {
  if (!all_fresh()) return -1;
  std::int64_t last = sync_ns_;
  for (const auto& d : drives_) last = std::max(last, d.client->cyclic().feedback().status_ns);
  if (force_sensor_) last = std::max(last, force_sensor_->sample().received_ns);
  return last - sync_ns_;
}

void FeedbackCollector::collect(std::int64_t deadline_ns, Events& events) noexcept {
  for (;;) {
    for (std::size_t b = 0; b < buses_.size(); ++b) {
      // Bounded by the queue: a flooded bus cannot hold the cycle past the deadline for long.
      for (std::size_t n; (n = buses_[b].bus->receive_batch(batch_)) > 0;) {
        for (std::size_t i = 0; i < n; ++i) dispatch(b, batch_[i], events);
        if (n < batch_.size()) break;
      }
    }
    if (all_fresh() || clock_.now_ns() >= deadline_ns) return;
    // Wait on a bus whose feedback is still missing and that can deliver while we wait.
    std::size_t waiting = buses_.size();
    for (std::size_t b = 0; b < buses_.size(); ++b) {
      if (!buses_[b].frames_arrive_only_when_polled && !bus_complete(b)) {
        waiting = b;
        break;
      }
    }
    if (waiting == buses_.size()) return;  // only in-memory buses: nothing more can arrive
    ReceivedFrame rx;
    if (buses_[waiting].bus->receive(rx, deadline_ns) == drivers::ReceiveStatus::frame) dispatch(waiting, rx, events);
  }
}

}  // namespace teleop::daemon
