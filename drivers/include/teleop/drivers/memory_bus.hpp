#pragma once
// An in-process CAN bus for tests and the offline simulation: any number of endpoints, each a
// CanBus; a frame sent by one endpoint is queued at every other endpoint (never at the sender,
// like a raw socket without CAN_RAW_RECV_OWN_MSGS).
//
// Deterministic by construction:
//  - No clock. receive() on an empty queue returns ReceiveStatus::timeout at once, whatever the
//    deadline: nothing can arrive while the caller waits, because the peers only run when the
//    caller steps them. The owner drives time with set_time_ns()/advance_time_ns(); a frame is
//    stamped with the virtual time at which it entered the receiver's queue.
//  - Faults are drawn from a seeded generator (SplitMix64). Every frame sent consumes exactly
//    three draws, in this order: drop, corruption, corruption position. The stream therefore
//    depends only on the seed and the number of frames sent, not on which faults are enabled.
//  - Single-threaded: the bus and its endpoints must be used from one thread (the test's or the
//    simulation's). There are no locks.
//
// Wire time (MemoryBusOptions::wire.bitrate > 0; docs/design.md "The timed bus"): one frame on the
// wire at a time, never preempted; among the frames ready when the wire goes idle the lowest
// arbitration field wins; each takes exact_frame_bits() (bus_load.hpp: its real bit stream,
// stuff bits and the 3-bit intermission included) at the bitrate. A frame is ready when sent
// (the bus's time, or the endpoint's set_transmit_time_ns()), plus adapter_tx_ns from a
// host_adapter endpoint; it reaches a receiver at its end of frame, plus adapter_rx_ns at a
// host_adapter. The schedule is decided lazily, when a receiver asks: a host endpoint's
// receive_batch() takes what has arrived by the bus's time, receive(out, deadline) moves the
// bus's time to the next arrival up to the deadline (a timeout moves it to the deadline); a
// sees_ahead endpoint (the in-process devices, which only run when polled) gets every frame
// already sent as soon as its place on the wire is decided, stamped with its arrival, and
// answers by those stamps. A frame sent after the schedule was decided past its ready time is not
// re-arbitrated against the frames decided before it (it can only wait longer than on a real
// bus; in the cycle this happens only to RPDOs sent after feedback that missed its deadline).
//
// Memory: add_endpoint() allocates the endpoint's fixed-capacity queue; the delay line is
// allocated by the constructor. After that, send/receive/receive_batch allocate nothing.
// A full queue drops the newest frame and counts it in that endpoint's frames_dropped.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/can_filter.hpp"
#include "teleop/drivers/can_frame.hpp"

namespace teleop::drivers {

// Small, fast, and specified exactly (unlike the std distributions), so fault patterns are the
// same on every standard library.
class SplitMix64 {
 public:
  explicit constexpr SplitMix64(std::uint64_t seed) noexcept : state_(seed) {}
  constexpr std::uint64_t next() noexcept {
    std::uint64_t z = (state_ += 0x9E37'79B9'7F4A'7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58'476D'1CE4'E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D0'49BB'1331'11EBULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1) from the top 53 bits of one draw.
  static constexpr double to_unit(std::uint64_t draw) noexcept {
    return static_cast<double>(draw >> 11) * 0x1.0p-53;
  }

 private:
  std::uint64_t state_;
};

// The wire and the host's adapter; bitrate 0 = no wire time (every frame arrives at once).
struct WireTiming {
  std::uint32_t bitrate = 0;       // bit/s (buses[].bitrate)
  std::int64_t adapter_tx_ns = 0;  // host adapter: send() to ready for arbitration
  std::int64_t adapter_rx_ns = 0;  // host adapter: end of frame to the receive timestamp
};

struct MemoryBusOptions {
  std::uint64_t seed = 1;
  std::size_t max_delay_frames = 64;  // capacity of the delay line (set_delay_frames limit)
  WireTiming wire{};
  std::size_t max_pending_frames = 512;  // timed: frames sent and not yet on the wire
  // Timed: the id of the frame that starts a cycle (CANopen's SYNC, 0x080), from whose send() the
  // bus measures the end of every frame on the wire (sync_to_end_max_ns); -1 = not measured.
  std::int32_t cycle_start_id = 0x080;
  // Timed: the virtual time several buses of one process share (owned by the caller, outliving
  // the bus); null = the bus's own.
  std::int64_t* shared_time_ns = nullptr;
};

struct MemoryEndpointOptions {
  std::string name = "mem";
  std::size_t queue_capacity = 256;
  std::vector<CanIdFilter> filters;           // as CAN_RAW_FILTER; empty = every id
  std::uint32_t error_classes = 0xFFFF'FFFF;  // as CAN_RAW_ERR_FILTER; which error frames to take
  // Timed bus only (see the header comment).
  bool host_adapter = false;  // adapter_tx_ns / adapter_rx_ns apply to this endpoint
  bool receive_own = false;   // its own frames come back (ReceivedFrame::own) once on the wire
  bool sees_ahead = false;    // the in-process devices' side
};

// How often each fault struck, for tests to compare with what they expect.
struct FaultCounters {
  std::uint64_t dropped_at_random = 0;
  std::uint64_t dropped_by_silence = 0;
  std::uint64_t corrupted = 0;
  std::uint64_t delayed = 0;
  std::uint64_t error_frames_injected = 0;
  std::uint64_t sends_refused_bus_off = 0;
};

class MemoryBus {
  // Only the bus creates endpoints (an endpoint it does not know would never hear a frame).
  struct EndpointKey {
    explicit EndpointKey() = default;
  };

 public:
  class Endpoint;

  explicit MemoryBus(const MemoryBusOptions& options = {});
  ~MemoryBus();
  MemoryBus(const MemoryBus&) = delete;
  MemoryBus& operator=(const MemoryBus&) = delete;

  // Not real-time (allocates the queue). The reference stays valid for the bus's lifetime.
  Endpoint& add_endpoint(const MemoryEndpointOptions& options);
  // index < endpoint_count(), in the order added.
  [[nodiscard]] Endpoint& endpoint(std::size_t index) noexcept { return *endpoints_[index]; }
  [[nodiscard]] std::size_t endpoint_count() const noexcept { return endpoints_.size(); }

  // Virtual clock for receive timestamps (nanoseconds, the owner's choice of origin).
  // Timed, time only moves forward: an earlier time is ignored.
  void set_time_ns(std::int64_t now_ns) noexcept;
  void advance_time_ns(std::int64_t delta_ns) noexcept { set_time_ns(*now_ns_ + delta_ns); }
  [[nodiscard]] std::int64_t time_ns() const noexcept { return *now_ns_; }
  [[nodiscard]] bool timed() const noexcept { return wire_.bitrate > 0; }
  [[nodiscard]] const WireTiming& wire() const noexcept { return wire_; }
  // Timed: frames sent but not yet given their place on the wire, and those refused because
  // max_pending_frames were waiting (counted as the sender's send_failures too).
  [[nodiscard]] std::size_t pending_frames() const noexcept { return pending_.size(); }
  [[nodiscard]] std::uint64_t pending_overflows() const noexcept { return pending_overflows_; }
  // Timed: the longest time so far from the send() of a cycle's SYNC (cycle_start_id) to the end
  // of frame of standard id `id` on the wire in that cycle, ns; -1 when the id was never seen
  // after a SYNC. The measured counterpart of a response-time analysis.
  [[nodiscard]] std::int64_t sync_to_end_max_ns(std::uint32_t id) const noexcept {
    return id < sync_to_end_max_ns_.size() ? sync_to_end_max_ns_[id] : -1;
  }
  // Timed: forgets those longest times, so that the next ones measure one phase of a run (its
  // cyclic operation, without the start-up's SDO transfers). Allocates nothing.
  void clear_sync_to_end_max() noexcept;

  // ---- Fault injection. Faults apply to frames that pass the fault filter (all by default);
  // ---- frames that do not pass still consume their three draws.
  void set_fault_filter(std::span<const CanIdFilter> filters);  // empty = every frame
  // Each frame is lost with this probability (0..1).
  void set_drop_probability(double probability);
  // Each frame that survives the drop has `xor_mask` flipped in data[byte_index] with this
  // probability. byte_index < 0 picks a byte at random; xor_mask 0 flips one random bit.
  // Frames without data are never corrupted.
  void set_corruption(double probability, int byte_index = -1, std::uint8_t xor_mask = 0);
  // Holds each frame back until `frames` further frames have been sent on the bus; it is
  // delivered right after the last of them. With a fault filter, the frames it does not select
  // are not held and so overtake the held ones (a TPDO that misses its deadline, for instance).
  // Changing the delay first releases every frame held. Throws a parameter Error above
  // MemoryBusOptions::max_delay_frames.
  void set_delay_frames(std::size_t frames);
  void release_delayed_frames() noexcept;  // deliver every held frame now
  // A burst of silence: every frame is lost for the next `frames` frames sent, or, with
  // silence_until_cleared(), until clear_silence().
  void silence_next_frames(std::uint64_t frames) noexcept;
  void silence_until_cleared() noexcept;
  void clear_silence() noexcept;
  void clear_faults() noexcept;  // all of the above back to a healthy bus (releases held frames)

  // Delivers an error frame to every endpoint whose error_classes include one of its classes,
  // as the kernel does. Bypasses the faults (it comes from the controller, not the wire).
  void inject_error_frame(const CanFrame& error_frame) noexcept;
  // The controller goes bus-off: a CAN_ERR_BUSOFF frame is delivered and every send fails
  // (SendStatus::failed) until restart_after_bus_off(), which delivers CAN_ERR_RESTARTED.
  void inject_bus_off() noexcept;
  void restart_after_bus_off() noexcept;
  [[nodiscard]] bool bus_off() const noexcept { return bus_off_; }

  [[nodiscard]] FaultCounters fault_counters() const noexcept { return faults_; }
  [[nodiscard]] std::size_t delayed_frames_held() const noexcept { return delay_count_; }

 private:
  struct HeldFrame {
    CanFrame frame;
    const Endpoint* sender = nullptr;
    std::uint64_t release_at_sequence = 0;
  };

  struct PendingFrame {
    CanFrame frame;
    Endpoint* sender = nullptr;
    std::int64_t ready_ns = 0;
    std::uint64_t sequence = 0;
    std::int64_t sent_ns = 0;  // the bus's time at send()
  };

  SendStatus transmit(Endpoint& sender, const CanFrame& frame) noexcept;
  void deliver(const CanFrame& frame, const Endpoint* sender) noexcept;
  // Timed: onto the pending list (ready by the sender's clock), or delivered at once untimed.
  void admit(const CanFrame& frame, Endpoint* sender) noexcept;
  void release_due(std::uint64_t sequence) noexcept;
  // Timed: places on the wire every pending frame that starts by `horizon_ns`, in arbitration
  // order, and queues it at its receivers with its arrival time.
  void schedule_until(std::int64_t horizon_ns) noexcept;

  std::vector<std::unique_ptr<Endpoint>> endpoints_;
  std::int64_t own_time_ns_ = 0;
  std::int64_t* now_ns_ = &own_time_ns_;
  WireTiming wire_{};
  std::vector<PendingFrame> pending_;  // capacity fixed at construction
  std::int64_t wire_free_ns_ = 0;      // the wire is idle from here (intermission included)
  std::uint64_t pending_overflows_ = 0;
  std::int32_t cycle_start_id_ = -1;
  std::int64_t cycle_start_sent_ns_ = -1;  // send() of the last SYNC on the wire
  std::vector<std::int64_t> sync_to_end_max_ns_;  // per 11-bit id
  SplitMix64 random_;

  std::vector<CanIdFilter> fault_filter_;
  double drop_probability_ = 0.0;
  double corruption_probability_ = 0.0;
  int corruption_byte_ = -1;
  std::uint8_t corruption_mask_ = 0;
  std::uint64_t silence_remaining_ = 0;
  bool silence_until_cleared_ = false;
  bool bus_off_ = false;

  // Delay line: a ring of held frames, oldest first.
  std::vector<HeldFrame> delay_line_;
  std::size_t delay_head_ = 0;
  std::size_t delay_count_ = 0;
  std::size_t delay_frames_ = 0;
  std::uint64_t sequence_ = 0;  // frames sent on the bus so far

  FaultCounters faults_{};
};

class MemoryBus::Endpoint final : public CanBus {
 public:
  Endpoint(EndpointKey, MemoryBus& bus, const MemoryEndpointOptions& options);
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;

  [[nodiscard]] SendStatus send(const CanFrame& frame) noexcept override;
  // Never waits: see the header comment. The deadline is ignored.
  [[nodiscard]] ReceiveStatus receive(ReceivedFrame& out,
                                      std::int64_t deadline_ns) noexcept override;
  [[nodiscard]] std::size_t receive_batch(std::span<ReceivedFrame> out) noexcept override;
  [[nodiscard]] BusCounters counters() const noexcept override { return counters_; }
  [[nodiscard]] std::string_view name() const noexcept override { return name_; }

  [[nodiscard]] std::size_t queued() const noexcept { return count_; }
  [[nodiscard]] std::size_t capacity() const noexcept { return queue_.size(); }
  // Timed: the frames sent from now on are ready no earlier than `ns` (a device's answer after
  // its response time); clear_transmit_time() goes back to the bus's time.
  void set_transmit_time_ns(std::int64_t ns) noexcept { transmit_ns_ = ns; }
  void clear_transmit_time() noexcept { transmit_ns_ = INT64_MIN; }
  [[nodiscard]] bool timed() const noexcept { return bus_.timed(); }

 private:
  friend class MemoryBus;
  bool accepts(const CanFrame& frame) const noexcept;
  void enqueue(const CanFrame& frame, std::int64_t timestamp_ns, bool own = false) noexcept;
  bool dequeue(ReceivedFrame& out) noexcept;
  // Timed: the head of the queue has arrived by `ns` (a sees_ahead endpoint: always).
  [[nodiscard]] bool head_arrived(std::int64_t ns) const noexcept;

  MemoryBus& bus_;
  std::string name_;
  std::vector<CanIdFilter> filters_;
  std::uint32_t error_classes_;
  bool host_adapter_, receive_own_, sees_ahead_;
  std::int64_t transmit_ns_ = INT64_MIN;
  std::vector<ReceivedFrame> queue_;  // ring, capacity fixed at construction
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  BusCounters counters_{};
};

}  // namespace teleop::drivers
