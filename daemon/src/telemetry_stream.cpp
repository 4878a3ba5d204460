#include "teleop/daemon/telemetry_stream.hpp"

#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <limits>
#include <system_error>

#include "teleop/daemon/latency_histogram.hpp"
#include "teleop/json.hpp"

namespace teleop::daemon {
namespace {

// The scalars of a window line, then the per-joint ones; each kept as min and max over the
// window plus the last sample's value. The names are the stream's field names (teleopctl(1)).
constexpr const char* kScalars[] = {"tank", "desired_energy", "reclaimed", "reclaim_bound", "damper_power",
                                    "torque_scale", "wakeup_us", "compute_us"};
constexpr std::size_t kScalarCount = std::size(kScalars);
constexpr const char* kPerJoint[] = {"master_position", "slave_position", "position_error", "master_force",
                                     "environment_force"};
constexpr std::size_t kPerJointCount = std::size(kPerJoint);
constexpr std::size_t kQuantities = kScalarCount + kPerJointCount * kMaxJoints;

constexpr std::size_t joint_slot(std::size_t quantity, std::size_t joint) {
  return kScalarCount + quantity * kMaxJoints + joint;
}

// This sample's value of each quantity; `previous` (may be null) for the damper's power.
void values_of(const CycleSample& s, const CycleSample* previous, double* v) {
  v[0] = s.tank;
  v[1] = s.desired_energy;
  v[2] = s.reclaimed;
  v[3] = s.reclaim_bound;
  // The damper's power: what it took from the user since the previous sample, over the time.
  double power = 0.0;
  if (previous != nullptr && s.time_ns > previous->time_ns) {
    power = (s.damper_extracted - previous->damper_extracted) / (1e-9 * static_cast<double>(s.time_ns - previous->time_ns));
  }
  v[4] = power;
  v[5] = s.torque_scale;
  v[6] = 1e-3 * s.wakeup_latency_ns;
  v[7] = 1e-3 * s.compute_ns;
  for (std::size_t j = 0; j < s.joints && j < static_cast<std::size_t>(kMaxJoints); ++j) {
    v[joint_slot(0, j)] = s.master_position[j];
    v[joint_slot(1, j)] = s.slave_position[j];
    v[joint_slot(2, j)] = s.master_position[j] - s.slave_position[j];
    v[joint_slot(3, j)] = s.master_torque[j];
    v[joint_slot(4, j)] = s.interaction_force[j];
  }
}

void append_triple(std::string& out, double min, double max, double last) {
  out += '[';
  json::append_number(out, min);
  out += ',';
  json::append_number(out, max);
  out += ',';
  json::append_number(out, last);
  out += ']';
}

}  // namespace

TelemetryStream::TelemetryStream(StreamOptions options) : options_(options) {
  options_.window_cycles = std::max(1, options_.window_cycles);
  options_.capacity = std::max<std::size_t>(1, options_.capacity);
  event_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (event_fd_ < 0) throw std::system_error(errno, std::generic_category(), "telemetry stream: eventfd");
  ring_.resize(options_.capacity);
  acc_.min.assign(kQuantities, 0.0);
  acc_.max.assign(kQuantities, 0.0);
  acc_.last_values.assign(kQuantities, 0.0);
  scratch_.reserve(2048);
}

TelemetryStream::~TelemetryStream() {
  if (event_fd_ >= 0) ::close(event_fd_);
}

void TelemetryStream::add(const CycleSample& sample, std::uint64_t ring_dropped) {
  const std::uint64_t index = sample.cycle / static_cast<std::uint64_t>(options_.window_cycles);
  if (acc_.open && index != acc_.index) flush_window(ring_dropped);
  double v[kQuantities] = {};
  values_of(sample, acc_.have_previous ? &acc_.previous : nullptr, v);
  if (!acc_.open) {
    acc_.open = true;
    acc_.index = index;
    acc_.first_cycle = sample.cycle;
    acc_.samples = 0;
    acc_.saturated_before = acc_.have_previous ? acc_.previous.saturated_torques : sample.saturated_torques;
    std::copy(v, v + kQuantities, acc_.min.begin());
    std::copy(v, v + kQuantities, acc_.max.begin());
  }
  for (std::size_t i = 0; i < kQuantities; ++i) {
    // NaN (a controller without that figure) stays NaN: min/max would drop it.
    if (std::isnan(v[i])) {
      acc_.min[i] = acc_.max[i] = v[i];
      continue;
    }
    acc_.min[i] = std::min(acc_.min[i], v[i]);
    acc_.max[i] = std::max(acc_.max[i], v[i]);
  }
  acc_.last_cycle = sample.cycle;
  ++acc_.samples;
  acc_.last = sample;
  std::copy(v, v + kQuantities, acc_.last_values.begin());
  acc_.previous = sample;
  acc_.have_previous = true;
  // The window's last cycle: out now rather than when the next window's first sample comes.
  if ((sample.cycle + 1) % static_cast<std::uint64_t>(options_.window_cycles) == 0) flush_window(ring_dropped);
}

void TelemetryStream::flush_window(std::uint64_t ring_dropped) {
  const CycleSample& s = acc_.last;
  const std::vector<double>& last = acc_.last_values;
  std::string& out = scratch_;
  out.clear();
  out += "{\"type\":\"window\",\"t\":";
  json::append_number(out, 1e-9 * static_cast<double>(s.time_ns));
  out += ",\"cycle\":[";
  json::append_number(out, acc_.first_cycle);
  out += ',';
  json::append_number(out, acc_.last_cycle);
  out += "],\"samples\":";
  json::append_number(out, acc_.samples);
  out += ",\"window_cycles\":";
  json::append_number(out, options_.window_cycles);
  out += ",\"state\":";
  json::append_quoted(out, to_string(s.state));
  out += ",\"joints\":";
  json::append_number(out, static_cast<int>(s.joints));
  for (std::size_t i = 0; i < kScalarCount; ++i) {
    out += ",\"";
    out += kScalars[i];
    out += "\":";
    append_triple(out, acc_.min[i], acc_.max[i], last[i]);
  }
  for (std::size_t q = 0; q < kPerJointCount; ++q) {
    out += ",\"";
    out += kPerJoint[q];
    out += "\":[";
    for (std::size_t j = 0; j < s.joints; ++j) {
      if (j > 0) out += ',';
      const std::size_t k = joint_slot(q, j);
      append_triple(out, acc_.min[k], acc_.max[k], last[k]);
    }
    out += ']';
  }
  out += ",\"saturated\":";
  json::append_number(out, s.saturated_torques - acc_.saturated_before);
  out += ",\"saturated_total\":";
  json::append_number(out, s.saturated_torques);
  out += ",\"ring_dropped\":";
  json::append_number(out, ring_dropped);
  out += '}';
  acc_.open = false;
  publish(out);
}

void TelemetryStream::add_histogram(const LatencyHistogram& wakeup, std::int64_t time_ns) {
  std::string& out = scratch_;
  out.clear();
  out += "{\"type\":\"histogram\",\"t\":";
  json::append_number(out, 1e-9 * static_cast<double>(time_ns));
  out += ",\"samples\":";
  json::append_number(out, wakeup.count());
  // Non-empty buckets only, as [upper edge in µs, count] (latency_histogram.hpp's buckets).
  out += ",\"wakeup_us\":[";
  bool first = true;
  for (std::size_t b = 0; b < LatencyHistogram::kBuckets; ++b) {
    const std::uint64_t n = wakeup.bucket_count(b);
    if (n == 0) continue;
    if (!first) out += ',';
    first = false;
    out += '[';
    const std::int64_t edge = LatencyHistogram::upper_edge_ns(b);
    json::append_number(out, edge == std::numeric_limits<std::int64_t>::max() ? 1e-3 * static_cast<double>(wakeup.max_ns())
                                                                              : 1e-3 * static_cast<double>(edge));
    out += ',';
    json::append_number(out, n);
    out += ']';
  }
  out += "]}";
  publish(out);
}

void TelemetryStream::publish(const std::string& line) {
  bool wake = false;
  {
    std::lock_guard lock(mutex_);
    ring_[sequence_ % ring_.size()].assign(line);  // keeps the slot's capacity: no allocation once warm
    ++sequence_;
    wake = subscribers_ > 0;
  }
  if (wake) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(event_fd_, &one, sizeof one);  // non-blocking
  }
}

void TelemetryStream::drain() const noexcept {
  std::uint64_t value = 0;
  [[maybe_unused]] const ssize_t n = ::read(event_fd_, &value, sizeof value);
}

StreamCursor TelemetryStream::subscribe() {
  std::lock_guard lock(mutex_);
  ++subscribers_;
  const std::uint64_t kept = std::min<std::uint64_t>(sequence_, ring_.size());
  return StreamCursor{sequence_ - kept, 0};
}

void TelemetryStream::unsubscribe() noexcept {
  std::lock_guard lock(mutex_);
  if (subscribers_ > 0) --subscribers_;
}

std::size_t TelemetryStream::read(StreamCursor& cursor, std::string& out, std::size_t max_bytes) {
  std::lock_guard lock(mutex_);
  const std::uint64_t oldest = sequence_ > ring_.size() ? sequence_ - ring_.size() : 0;
  if (cursor.next < oldest) {
    cursor.skipped += oldest - cursor.next;
    cursor.next = oldest;
  }
  std::size_t lines = 0;
  while (cursor.next < sequence_ && out.size() < max_bytes) {
    const std::string& line = ring_[cursor.next % ring_.size()];
    out.append(line, 0, line.size() - 1);  // without its closing brace
    out += ",\"skipped\":";
    json::append_number(out, cursor.skipped);
    out += "}\n";
    ++cursor.next;
    ++lines;
  }
  return lines;
}

std::uint64_t TelemetryStream::published() const {
  std::lock_guard lock(mutex_);
  return sequence_;
}

}  // namespace teleop::daemon
