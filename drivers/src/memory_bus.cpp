#include "teleop/drivers/memory_bus.hpp"

#include <algorithm>

#include "teleop/drivers/bus_load.hpp"
#include "teleop/drivers/error_frame.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers {

// ---- Endpoint --------------------------------------------------------------------------------

MemoryBus::Endpoint::Endpoint(EndpointKey, MemoryBus& bus, const MemoryEndpointOptions& options)
    : bus_(bus),
      name_(options.name),
      filters_(options.filters),
      error_classes_(options.error_classes),
      host_adapter_(options.host_adapter),
      receive_own_(options.receive_own),
      sees_ahead_(options.sees_ahead),
      queue_(options.queue_capacity) {
  if (options.queue_capacity == 0) {
    throw Error(ErrorKind::parameter,
                "memory bus endpoint '" + options.name + "': queue_capacity must be at least 1");
  }
}

SendStatus MemoryBus::Endpoint::send(const CanFrame& frame) noexcept {
  return bus_.transmit(*this, frame);
}

ReceiveStatus MemoryBus::Endpoint::receive(ReceivedFrame& out, std::int64_t deadline_ns) noexcept {
  if (!bus_.timed()) return dequeue(out) ? ReceiveStatus::frame : ReceiveStatus::timeout;
  // Waits in virtual time: the next arrival up to the deadline, one frame at a time on the wire.
  const std::int64_t now = bus_.time_ns();
  const std::int64_t until = std::max(now, deadline_ns);
  bus_.schedule_until(sees_ahead_ ? INT64_MAX : until);
  if (count_ > 0 && head_arrived(until)) {
    bus_.set_time_ns(queue_[head_].timestamp_ns);
    return dequeue(out) ? ReceiveStatus::frame : ReceiveStatus::timeout;
  }
  bus_.set_time_ns(until);
  return ReceiveStatus::timeout;
}

std::size_t MemoryBus::Endpoint::receive_batch(std::span<ReceivedFrame> out) noexcept {
  if (bus_.timed()) bus_.schedule_until(sees_ahead_ ? INT64_MAX : bus_.time_ns());
  std::size_t taken = 0;
  while (taken < out.size() && head_arrived(bus_.time_ns()) && dequeue(out[taken])) ++taken;
  return taken;
}

bool MemoryBus::Endpoint::head_arrived(std::int64_t ns) const noexcept {
  return count_ > 0 && (sees_ahead_ || !bus_.timed() || queue_[head_].timestamp_ns <= ns);
}

bool MemoryBus::Endpoint::accepts(const CanFrame& frame) const noexcept {
  if (frame.error) return (frame.id & error_classes_) != 0;
  return passes(filters_, frame);
}

void MemoryBus::Endpoint::enqueue(const CanFrame& frame, std::int64_t timestamp_ns, bool own) noexcept {
  if (count_ == queue_.size()) {
    ++counters_.frames_dropped;  // newest lost, as when a socket's receive buffer is full
    return;
  }
  ReceivedFrame& slot = queue_[(head_ + count_) % queue_.size()];
  slot.frame = frame;
  slot.timestamp_ns = timestamp_ns;
  slot.own = own;
  ++count_;
}

bool MemoryBus::Endpoint::dequeue(ReceivedFrame& out) noexcept {
  if (count_ == 0) return false;
  out = queue_[head_];
  head_ = (head_ + 1) % queue_.size();
  --count_;
  ++counters_.frames_received;
  if (out.frame.error) ++counters_.error_frames;
  return true;
}

// ---- Bus -------------------------------------------------------------------------------------

MemoryBus::MemoryBus(const MemoryBusOptions& options)
    : random_(options.seed), delay_line_(options.max_delay_frames + 1) {
  if (options.shared_time_ns != nullptr) now_ns_ = options.shared_time_ns;
  wire_ = options.wire;
  if (wire_.adapter_tx_ns < 0 || wire_.adapter_rx_ns < 0) {
    throw Error(ErrorKind::parameter, "memory bus: adapter latencies must be >= 0 ns");
  }
  if (timed()) {
    pending_.reserve(options.max_pending_frames);
    cycle_start_id_ = options.cycle_start_id;
    sync_to_end_max_ns_.assign(2048, -1);
  }
}

void MemoryBus::set_time_ns(std::int64_t now_ns) noexcept {
  *now_ns_ = timed() ? std::max(*now_ns_, now_ns) : now_ns;
}

MemoryBus::~MemoryBus() = default;

void MemoryBus::clear_sync_to_end_max() noexcept {
  std::fill(sync_to_end_max_ns_.begin(), sync_to_end_max_ns_.end(), std::int64_t{-1});
}

MemoryBus::Endpoint& MemoryBus::add_endpoint(const MemoryEndpointOptions& options) {
  endpoints_.push_back(std::make_unique<Endpoint>(EndpointKey{}, *this, options));
  return *endpoints_.back();
}

namespace {
void require_probability(double probability, const char* what) {
  if (!(probability >= 0.0 && probability <= 1.0)) {
    throw Error(ErrorKind::parameter, std::string("memory bus: ") + what + " probability " +
                                          std::to_string(probability) + " is outside [0, 1]");
  }
}
}  // namespace

void MemoryBus::set_fault_filter(std::span<const CanIdFilter> filters) {
  fault_filter_.assign(filters.begin(), filters.end());
}

void MemoryBus::set_drop_probability(double probability) {
  require_probability(probability, "drop");
  drop_probability_ = probability;
}

void MemoryBus::set_corruption(double probability, int byte_index, std::uint8_t xor_mask) {
  require_probability(probability, "corruption");
  if (byte_index >= static_cast<int>(CanFrame::kClassicMaxData)) {
    throw Error(ErrorKind::parameter, "memory bus: corruption byte index " +
                                          std::to_string(byte_index) + " is past a classic frame");
  }
  corruption_probability_ = probability;
  corruption_byte_ = byte_index;
  corruption_mask_ = xor_mask;
}

void MemoryBus::set_delay_frames(std::size_t frames) {
  if (frames + 1 > delay_line_.size()) {
    throw Error(
        ErrorKind::parameter,
        "memory bus: delay of " + std::to_string(frames) +
        " frames exceeds max_delay_frames = " + std::to_string(delay_line_.size() - 1));
  }
  release_delayed_frames();
  delay_frames_ = frames;
}

void MemoryBus::release_delayed_frames() noexcept { release_due(UINT64_MAX); }

void MemoryBus::silence_next_frames(std::uint64_t frames) noexcept { silence_remaining_ = frames; }

void MemoryBus::silence_until_cleared() noexcept { silence_until_cleared_ = true; }

void MemoryBus::clear_silence() noexcept {
  silence_remaining_ = 0;
  silence_until_cleared_ = false;
}

void MemoryBus::clear_faults() noexcept {
  fault_filter_.clear();
  drop_probability_ = 0.0;
  corruption_probability_ = 0.0;
  corruption_byte_ = -1;
  corruption_mask_ = 0;
  clear_silence();
  release_delayed_frames();
  delay_frames_ = 0;
}

void MemoryBus::inject_error_frame(const CanFrame& error_frame) noexcept {
  ++faults_.error_frames_injected;
  deliver(error_frame, nullptr);
}

void MemoryBus::inject_bus_off() noexcept {
  bus_off_ = true;
  inject_error_frame(make_bus_off_error_frame());
}

void MemoryBus::restart_after_bus_off() noexcept {
  if (!bus_off_) return;
  bus_off_ = false;
  inject_error_frame(make_restarted_error_frame());
}

SendStatus MemoryBus::transmit(Endpoint& sender, const CanFrame& frame) noexcept {
  BusCounters& sender_counters = sender.counters_;
  if (bus_off_ || frame.size > CanFrame::kClassicMaxData) {
    if (bus_off_) ++faults_.sends_refused_bus_off;
    ++sender_counters.send_failures;
    return SendStatus::failed;
  }
  ++sender_counters.frames_sent;
  const std::uint64_t sequence = sequence_++;

  // Always three draws per frame: see the header.
  const double drop_draw = SplitMix64::to_unit(random_.next());
  const double corrupt_draw = SplitMix64::to_unit(random_.next());
  const std::uint64_t position_draw = random_.next();

  CanFrame wire = frame;
  const bool targeted = !wire.error && passes(fault_filter_, wire);
  bool lost = false;
  bool delayed = false;
  if (targeted) {
    if (silence_until_cleared_ || silence_remaining_ > 0) {
      if (silence_remaining_ > 0) --silence_remaining_;
      ++faults_.dropped_by_silence;
      lost = true;
    } else if (drop_draw < drop_probability_) {
      ++faults_.dropped_at_random;
      lost = true;
    } else if (corrupt_draw < corruption_probability_ && wire.size > 0) {
      const std::size_t byte = corruption_byte_ >= 0
                                   ? static_cast<std::size_t>(corruption_byte_)
                                   : static_cast<std::size_t>(position_draw % wire.size);
      const auto mask = corruption_mask_ != 0
                            ? corruption_mask_
                            : static_cast<std::uint8_t>(1U << ((position_draw >> 32) % 8));
      if (byte < wire.size) {
        wire.data[byte] = static_cast<std::uint8_t>(wire.data[byte] ^ mask);
        ++faults_.corrupted;
      }
    }
    delayed = !lost && delay_frames_ > 0;
  }

  if (delayed) {
    // Capacity is max_delay_frames + 1 and at most delay_frames_ frames are held between
    // sends, so there is always room.
    HeldFrame& slot = delay_line_[(delay_head_ + delay_count_) % delay_line_.size()];
    slot = HeldFrame{wire, &sender, sequence + delay_frames_};
    ++delay_count_;
    ++faults_.delayed;
  } else if (!lost) {
    admit(wire, &sender);
  }
  release_due(sequence);
  return SendStatus::sent;
}

void MemoryBus::release_due(std::uint64_t sequence) noexcept {
  while (delay_count_ > 0) {
    const HeldFrame& oldest = delay_line_[delay_head_];
    if (oldest.release_at_sequence > sequence) break;
    admit(oldest.frame, const_cast<Endpoint*>(oldest.sender));
    delay_head_ = (delay_head_ + 1) % delay_line_.size();
    --delay_count_;
  }
}

void MemoryBus::deliver(const CanFrame& frame, const Endpoint* sender) noexcept {
  for (const std::unique_ptr<Endpoint>& receiver : endpoints_) {
    if (receiver.get() == sender || !receiver->accepts(frame)) continue;
    receiver->enqueue(frame, *now_ns_);
  }
}

void MemoryBus::admit(const CanFrame& frame, Endpoint* sender) noexcept {
  if (!timed()) {
    deliver(frame, sender);
    return;
  }
  if (pending_.size() == pending_.capacity()) {  // never grows: the cycle allocates nothing
    ++pending_overflows_;
    if (sender) ++sender->counters_.send_failures;
    return;
  }
  std::int64_t ready = *now_ns_;
  if (sender) {
    ready = std::max(ready, sender->transmit_ns_);
    if (sender->host_adapter_) ready += wire_.adapter_tx_ns;
  }
  pending_.push_back(PendingFrame{frame, sender, ready, sequence_, *now_ns_});
}

namespace {
// The arbitration field as it goes out, first bit highest: a dominant (0) bit wins, so the lower
// key wins. A standard frame beats an extended one of the same base id (its IDE is dominant).
std::uint64_t arbitration_key(const CanFrame& f) noexcept {
  if (!f.extended) {
    return (std::uint64_t{f.id & 0x7FFU} << 21) | (std::uint64_t{f.remote} << 20);
  }
  return (std::uint64_t{(f.id >> 18) & 0x7FFU} << 21) | (1ULL << 20) | (1ULL << 19) |
         (std::uint64_t{f.id & 0x3FFFFU} << 1) | std::uint64_t{f.remote};
}
}  // namespace

void MemoryBus::schedule_until(std::int64_t horizon_ns) noexcept {
  while (!pending_.empty()) {
    std::int64_t earliest = INT64_MAX;
    for (const PendingFrame& p : pending_) earliest = std::min(earliest, p.ready_ns);
    const std::int64_t start = std::max(wire_free_ns_, earliest);
    if (start > horizon_ns) return;
    // The wire went idle at `start`: every frame ready by then arbitrates.
    std::size_t winner = pending_.size();
    for (std::size_t i = 0; i < pending_.size(); ++i) {
      const PendingFrame& p = pending_[i];
      if (p.ready_ns > start) continue;
      if (winner == pending_.size()) {
        winner = i;
        continue;
      }
      const PendingFrame& w = pending_[winner];
      const std::uint64_t kp = arbitration_key(p.frame), kw = arbitration_key(w.frame);
      if (kp < kw || (kp == kw && p.sequence < w.sequence)) winner = i;
    }
    const PendingFrame sent = pending_[winner];
    pending_.erase(pending_.begin() + static_cast<std::ptrdiff_t>(winner));
    const std::int64_t bits = exact_frame_bits(sent.frame);
    const std::int64_t bit_ns_num = 1'000'000'000;  // ns per bit = 1e9 / bitrate, kept exact
    const std::int64_t end_of_frame = start + (bits - kIntermissionBits) * bit_ns_num / wire_.bitrate;
    wire_free_ns_ = start + bits * bit_ns_num / wire_.bitrate;
    if (!sent.frame.extended && !sent.frame.error) {
      if (static_cast<std::int32_t>(sent.frame.id) == cycle_start_id_) cycle_start_sent_ns_ = sent.sent_ns;
      if (cycle_start_sent_ns_ >= 0) {
        std::int64_t& longest = sync_to_end_max_ns_[sent.frame.id & 0x7FFU];
        longest = std::max(longest, end_of_frame - cycle_start_sent_ns_);
      }
    }
    for (const std::unique_ptr<Endpoint>& receiver : endpoints_) {
      const bool own = receiver.get() == sent.sender;
      if ((own && !receiver->receive_own_) || !receiver->accepts(sent.frame)) continue;
      receiver->enqueue(sent.frame, end_of_frame + (receiver->host_adapter_ ? wire_.adapter_rx_ns : 0), own);
    }
  }
}

}  // namespace teleop::drivers
