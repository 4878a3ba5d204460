#include "teleop/daemon/feedback_collector.hpp"

#include <algorithm>
#include <cstdio>

#include "teleop/drivers/error_frame.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {

using drivers::ReceivedFrame;

namespace {

std::string hex(std::uint32_t id) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%03X", id);
  return text;
}

std::string name_of(const drivers::cia402::DriveClient& drive) {
  return "node " + std::to_string(drive.config().node) + " (" + drive.config().name + ")";
}

std::string name_of(const drivers::ForceSensorClient& sensor) {
  return "force sensor node " + std::to_string(sensor.config().node);
}

}  // namespace

FeedbackCollector::FeedbackCollector(std::span<const BusPort> buses, const drivers::canopen::CobIds& cob_ids,
                                     const Clock& clock, CanLogRing* can_log)
    : buses_(buses), cob_ids_(cob_ids), clock_(clock), can_log_(can_log) {
  RouteTable nobody;
  nobody.fill(kNobody);
  routes_.assign(buses_.size(), nobody);
  wires_.assign(buses_.size(), Wire{});
  timelines_.resize(buses_.size());
  // The bus's own objects hold their ids too, so that a client on the SYNC id is a start-up error
  // like any other clash.
  for (std::size_t b = 0; b < routes_.size(); ++b) {
    const auto own = drivers::canopen::cob_claims_of_bus(b, kSync, cob_ids_);
    check_claims(b, own, kNobody);
    claims_.insert(claims_.end(), own.begin(), own.end());
    routes_[b][cob_ids_.sync] = kSync;
  }
}

// The rule config's check_cob_ids applies to the file (drivers' find_cob_clash: one COB-ID, one
// object per bus), applied to the setup the cycle runs, hand-built ones included: every object of
// each client's node, not only those it consumes. With unique node ids and the default bases no
// two clients meet.
void FeedbackCollector::check_claims(std::size_t bus, std::span<const drivers::canopen::CobClaim> claims,
                                     Route replaced) const {
  const auto who = [&](const drivers::canopen::CobClaim& c) {
    const std::string object(drivers::canopen::cob_object_name(c.object));
    return c.owner == kSync ? object : route_name(static_cast<Route>(c.owner)) + " " + object;
  };
  if (bus >= routes_.size()) {
    throw Error(ErrorKind::usage, route_name(static_cast<Route>(claims.front().owner)) + ": on bus " +
                                      std::to_string(bus) + ", but the collector has " +
                                      std::to_string(routes_.size()) + " buses");
  }
  for (const auto& c : claims) {
    if (c.id >= kCobIds) {
      throw Error(ErrorKind::usage, "found COB-ID " + hex(c.id) + " on bus " + buses_[bus].name + " for " + who(c) +
                                        ", expected an 11-bit identifier");
    }
  }
  // Those held (free of clashes) first: a clash pairs one of them, or an earlier new one, with a
  // new one.
  std::vector<drivers::canopen::CobClaim> all;
  for (const auto& c : claims_) {
    if (c.owner != replaced) all.push_back(c);
  }
  all.insert(all.end(), claims.begin(), claims.end());
  if (const auto clash = drivers::canopen::find_cob_clash(all)) {
    const auto& first = all[clash->first];
    throw Error(ErrorKind::usage, "found COB-ID " + hex(first.id) + " on bus " + buses_[bus].name + " for both " +
                                      who(first) + " and " + who(all[clash->second]) +
                                      ", expected distinct identifiers");
  }
}

std::string FeedbackCollector::route_name(Route route) const {
  if (route == kSync) return "SYNC";
  if (route == kOurCommand) return "an RPDO";
  if (route == kForceSensor) return force_sensor_ ? name_of(*force_sensor_) : "the force sensor";
  if (route >= drives_.size()) return "drive " + std::to_string(route);
  return name_of(*drives_[route].client);
}

void FeedbackCollector::add_drive(drivers::cia402::DriveClient& client, std::size_t bus, bool use_drive_velocity) {
  const auto route = static_cast<Route>(drives_.size());
  if (drives_.size() >= kOurCommand) throw Error(ErrorKind::usage, name_of(client) + ": more drives than the table holds");
  const auto claims = drivers::canopen::cob_claims_of_node(bus, route, client.config().node, client.config().cob_ids);
  drives_.push_back(Drive{&client, bus, use_drive_velocity});  // named by route_name while checked
  try {
    check_claims(bus, claims, kNobody);
  } catch (...) {
    drives_.pop_back();
    throw;
  }
  held_cycles_.push_back(0);
  claims_.insert(claims_.end(), claims.begin(), claims.end());
  for (const std::uint16_t id : client.consumed_cob_ids()) routes_[bus][id] = route;
  // Its RPDO1 too: a frame on it comes from another master.
  routes_[bus][client.cyclic().rpdo1().cob_id] = kOurCommand;
}

void FeedbackCollector::set_force_sensor(drivers::ForceSensorClient& sensor, std::size_t bus) {
  const auto claims = drivers::canopen::cob_claims_of_node(bus, kForceSensor, sensor.config().node,
                                                           sensor.config().cob_ids);
  drivers::ForceSensorClient* const before = force_sensor_;
  force_sensor_ = &sensor;  // named by route_name while checked
  try {
    check_claims(bus, claims, kForceSensor);  // a sensor set before gives its ids up
  } catch (...) {
    force_sensor_ = before;
    throw;
  }
  std::erase_if(claims_, [](const drivers::canopen::CobClaim& c) { return c.owner == kForceSensor; });
  claims_.insert(claims_.end(), claims.begin(), claims.end());
  for (auto& table : routes_) std::replace(table.begin(), table.end(), kForceSensor, kNobody);
  force_bus_ = bus;
  for (const std::uint16_t id : sensor.consumed_cob_ids()) routes_[bus][id] = kForceSensor;
}

std::uint64_t FeedbackCollector::receive_drops() const noexcept {
  std::uint64_t drops = 0;
  for (const auto& port : buses_) drops += port.bus->counters().frames_dropped;
  return drops;
}

void FeedbackCollector::begin_cycle(std::int64_t sync_ns) noexcept {
  sync_ns_ = sync_ns;
  waited_ns_ = waited_late_ns_ = 0;
  for (std::size_t b = 0; b < wires_.size(); ++b) {
    Wire& w = wires_[b];
    // Nothing has moved a timed bus's time since the SYNC's send(): its time is the SYNC's.
    const drivers::MemoryBus* timed = buses_[b].timed_bus;
    w.sync_sent_ns = timed ? std::max(sync_ns, timed->time_ns()) : sync_ns;
    w.sync_seen = w.exhausted = false;
    w.rpdos_sent_last = w.rpdos_sent;
    w.rpdos_sent = 0;
  }
  for (Drive& d : drives_) {
    d.sent_last_cycle = d.sent_this_cycle;
    d.sent_this_cycle = d.missed_sync = false;
  }
  for (auto& d : drives_) d.client->cyclic().begin_cycle();
  if (force_sensor_) force_sensor_->begin_cycle();
}

void FeedbackCollector::note_command_sent(std::size_t axis) noexcept {
  Drive& d = drives_[axis];
  d.sent_this_cycle = true;
  if (!buses_[d.bus].echoes_own_frames) return;
  ++d.rpdos_in_flight;
  ++wires_[d.bus].rpdos_sent;
}

// Our own frames, back from the wire: this cycle's SYNC, and the RPDOs of the cycle before. An
// RPDO still in flight when the SYNC's echo comes reached its drive after that SYNC.
void FeedbackCollector::on_own_frame(std::size_t bus, const ReceivedFrame& rx) noexcept {
  ++counts_.own;
  Wire& w = wires_[bus];
  BusTimeline& t = timelines_[bus];
  if (drivers::canopen::is_sync(rx.frame, cob_ids_)) {
    if (w.sync_seen) return;
    w.sync_seen = true;
    w.sync_echo_ns = rx.timestamp_ns;
    bool any_late = false;
    for (Drive& d : drives_) {
      if (d.bus != bus || d.rpdos_in_flight == 0) continue;
      d.missed_sync = any_late = true;
      ++t.late_rpdos;
    }
    if (w.rpdos_sent_last > 0 && w.last_rpdo_end_ns >= 0 && !any_late) {
      t.rpdo_margin.add(rx.timestamp_ns - w.last_rpdo_end_ns);
      if (w.last_feedback_ns >= 0) t.feedback_to_rpdo.add(w.last_rpdo_end_ns - w.last_feedback_ns);
    }
    return;
  }
  if (rx.frame.extended || rx.frame.id >= kCobIds || routes_[bus][rx.frame.id] != kOurCommand) return;
  for (Drive& d : drives_) {
    if (d.bus != bus || d.client->cyclic().rpdo1().cob_id != rx.frame.id || d.rpdos_in_flight == 0) continue;
    --d.rpdos_in_flight;
    if (d.missed_sync) t.rpdo_margin.add(w.sync_echo_ns - rx.timestamp_ns);  // < 0: after its SYNC
    w.last_rpdo_end_ns = rx.timestamp_ns;
    break;
  }
}

void FeedbackCollector::close_cycle_timeline() noexcept {
  for (Drive& d : drives_) {
    const Wire& w = wires_[d.bus];
    d.command_late = buses_[d.bus].echoes_own_frames && d.sent_last_cycle && (d.missed_sync || !w.sync_seen);
  }
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    Wire& w = wires_[b];
    if (!buses_[b].echoes_own_frames) continue;
    std::int64_t last = -1;
    bool complete = bus_complete(b);
    for (const Drive& d : drives_) {
      if (d.bus != b) continue;
      const auto& fb = d.client->cyclic().feedback();
      last = std::max(last, fb.status_ns);
      if (d.use_drive_velocity || fb.motion_ns >= fresh_from_ns(b)) last = std::max(last, fb.motion_ns);
    }
    if (force_sensor_ && force_bus_ == b) last = std::max(last, force_sensor_->sample().received_ns);
    w.last_feedback_ns = complete ? last : -1;
    if (complete && last >= 0) timelines_[b].sync_to_feedback.add(last - (w.sync_seen ? w.sync_echo_ns : w.sync_sent_ns));
  }
}

void FeedbackCollector::dispatch(std::size_t bus, const ReceivedFrame& rx, Events& events) noexcept {
  if (rx.own) {
    on_own_frame(bus, rx);
    return;
  }
  ++counts_.received;
  if (can_log_) (void)can_log_->try_push(CanLogRecord{rx.timestamp_ns, static_cast<std::uint8_t>(bus), false, rx.frame});
  if (rx.frame.error) {
    ++counts_.error_frames;
    const auto info = drivers::decode_error_frame(rx.frame);
    if (info && info->bus_off) events.on_bus_off(rx.timestamp_ns);
    return;
  }
  // The clients take standard (11-bit) frames only; what the id's client does not take (rejected,
  // malformed) is ignored, like a frame on an id nobody registered.
  const bool routable = !rx.frame.extended && rx.frame.id < kCobIds;
  const Route route = routable ? routes_[bus][rx.frame.id] : kNobody;
  bool for_someone = false;
  if (route == kSync || route == kOurCommand) {
    // Only another master sends these: its SYNCs make our drives sample and latch out of step,
    // its RPDOs command them. Counted; the cycle safe-stops above safety.max_foreign_frames.
    for_someone = route == kOurCommand || drivers::canopen::is_sync(rx.frame, cob_ids_);
    if (for_someone) ++counts_.foreign;
  } else if (route == kForceSensor) {
    const auto feed = force_sensor_->on_frame(rx.frame, rx.timestamp_ns);
    for_someone = feed == drivers::ForceFeed::updated || feed == drivers::ForceFeed::state;
  } else if (route != kNobody) {
    for_someone = drives_[route].client->on_frame(rx.frame, rx.timestamp_ns) == drivers::cia402::DriveFeed::taken;
  }
  if (!for_someone) ++counts_.ignored;
}

// Fresh: arrived since this cycle's SYNC. A TPDO that answers the previous SYNC but comes late is
// read in this cycle, yet it is stale: counting it would run the axis one period behind for good.
// With our SYNC's echo, "after this cycle's SYNC" is after it on the wire (both stamps the bus's
// or the kernel's), whatever the thread's clock read when it woke.
std::int64_t FeedbackCollector::fresh_from_ns(std::size_t bus) const noexcept {
  return wires_[bus].sync_seen ? wires_[bus].sync_echo_ns : wires_[bus].sync_sent_ns;
}

std::int64_t FeedbackCollector::bus_deadline_ns(std::size_t bus, std::int64_t deadline_ns) const noexcept {
  return deadline_ns + (wires_[bus].sync_sent_ns - sync_ns_);
}

bool FeedbackCollector::drive_fresh(std::size_t axis) const noexcept {
  const auto& d = drives_[axis];
  const auto& fb = d.client->cyclic().feedback();
  const std::int64_t from = fresh_from_ns(d.bus);
  return fb.status_fresh && fb.status_ns >= from && (!d.use_drive_velocity || (fb.motion_fresh && fb.motion_ns >= from));
}

bool FeedbackCollector::inputs_fresh(std::size_t axis) const noexcept {
  const auto& d = drives_[axis];
  const auto& fb = d.client->cyclic().feedback();
  return fb.inputs_fresh && fb.inputs_ns >= fresh_from_ns(d.bus);
}

bool FeedbackCollector::force_fresh() const noexcept {
  return !force_sensor_ ||
         (force_sensor_->sample().fresh && force_sensor_->sample().received_ns >= fresh_from_ns(force_bus_));
}

bool FeedbackCollector::bus_complete(std::size_t bus) const noexcept {
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    if (drives_[i].bus == bus && (!drive_fresh(i) || (drives_[i].wants_inputs && !inputs_fresh(i)))) return false;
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
  // Each sample after its own bus's SYNC write (the same as the wake-up but on a timed bus ahead).
  std::int64_t last = 0;
  for (const auto& d : drives_) {
    last = std::max(last, d.client->cyclic().feedback().status_ns - wires_[d.bus].sync_sent_ns);
  }
  if (force_sensor_) last = std::max(last, force_sensor_->sample().received_ns - wires_[force_bus_].sync_sent_ns);
  return last;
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
    if (all_fresh()) break;
    // Wait on a bus whose feedback is still missing and that can deliver while we wait. A timed
    // MemoryBus first, until it says nothing more comes before the deadline: it keeps its own
    // time, so the deadline is the bus's, not how long this thread took to get here.
    std::size_t waiting = buses_.size();
    for (std::size_t b = 0; b < buses_.size() && waiting == buses_.size(); ++b) {
      if (buses_[b].wire_timed && !wires_[b].exhausted && !bus_complete(b)) waiting = b;
    }
    if (waiting == buses_.size() && clock_.now_ns() >= deadline_ns) break;
    for (std::size_t b = 0; b < buses_.size() && waiting == buses_.size(); ++b) {
      if (!buses_[b].frames_arrive_only_when_polled && !bus_complete(b)) waiting = b;
    }
    if (waiting == buses_.size()) break;  // only in-memory buses: nothing more can arrive
    ReceivedFrame rx;
    const std::int64_t wait_start = clock_.now_ns();
    const drivers::ReceiveStatus status = buses_[waiting].bus->receive(rx, bus_deadline_ns(waiting, deadline_ns));
    const std::int64_t wait_end = clock_.now_ns();
    waited_ns_ += std::max<std::int64_t>(0, std::min(wait_end, deadline_ns) - wait_start);
    waited_late_ns_ += std::max<std::int64_t>(0, wait_end - std::max(deadline_ns, wait_start));
    if (status == drivers::ReceiveStatus::frame) dispatch(waiting, rx, events);
    if (status == drivers::ReceiveStatus::timeout && buses_[waiting].wire_timed) wires_[waiting].exhausted = true;
  }
  // A timed bus: the SYNC's echo (and late RPDO echoes) may still be on the way when the
  // feedback came without waiting; by the bus's time it has arrived or it is late.
  count_held_cycles();
  close_cycle_timeline();
}

void FeedbackCollector::count_held_cycles() noexcept {
  for (std::size_t i = 0; i < drives_.size(); ++i) held_cycles_[i] = drive_fresh(i) ? 0 : held_cycles_[i] + 1;
  force_held_cycles_ = force_fresh() ? 0 : force_held_cycles_ + 1;
}

void FeedbackCollector::reset_held_cycles() noexcept {
  std::fill(held_cycles_.begin(), held_cycles_.end(), 0U);
  force_held_cycles_ = 0;
}

}  // namespace teleop::daemon
