#pragma once
// What came back after this cycle's SYNC: the receive loop up to the feedback deadline, the
// dispatch of each frame to the clients, and the one freshness rule (docs/design.md "Held
// samples"): a sample is fresh only if it arrived after this cycle's SYNC.
//
// Routing: a table per bus from 11-bit COB-ID to the one client that consumes it (what each client
// lists in consumed_cob_ids()), filled at start-up by add_drive() and set_force_sensor(); a frame
// goes to its id's client only, SYNC is recognised, and a frame on any other id is ignored.
//
// Real-time after construction: begin_cycle(), collect() and the queries allocate nothing.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "teleop/daemon/bus_timeline.hpp"
#include "teleop/daemon/telemetry.hpp"
#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/node_ids.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::drivers {
class MemoryBus;
}

namespace teleop::daemon {

// One configured bus as the cycle uses it.
struct BusPort {
  drivers::CanBus* bus = nullptr;
  std::string name;  // config name, e.g. "sim0"
  // True for the MemoryBus: nothing arrives while the cycle waits (the emulator runs only when
  // polled), so the cycle stops collecting as soon as the queue is empty.
  bool frames_arrive_only_when_polled = false;
  // The timed MemoryBus: receive(out, deadline) returns at once, and a timeout means nothing
  // more arrives before the deadline (memory_bus.hpp), so the collector waits on it too.
  bool wire_timed = false;
  // Our own frames come back once they left the wire (ReceivedFrame::own): the bus tells whether
  // an RPDO went out before the next SYNC. Without it an RPDO is taken to have been on time.
  bool echoes_own_frames = false;
  // The timed MemoryBus behind `bus`, whose time the cycle's SYNC is sent at (sim_bus.hpp). In
  // real time that time can be ahead of the thread's clock: the collector's waits on it take no
  // wall-clock time, so a cycle that woke early by the bus's time has its SYNC go out when the
  // cycle before ended on the wire, as a real bus's thread could not have written it sooner. The
  // feedback deadline then counts from that SYNC, not from the wake-up. Null: any other bus.
  const drivers::MemoryBus* timed_bus = nullptr;
};

class Clock {
 public:
  virtual ~Clock() = default;
  [[nodiscard]] virtual std::int64_t now_ns() const noexcept = 0;
  // The clock both sides of a master–slave pair share (CLOCK_REALTIME, synchronised by chrony or
  // PTP): the send times of the records to the peer. A virtual clock is its own.
  [[nodiscard]] virtual std::int64_t realtime_ns() const noexcept { return now_ns(); }
};

// Frames seen by collect(), for CycleTotals.
struct FrameCounts {
  std::uint64_t received = 0;
  std::uint64_t ignored = 0;  // not for any client: unknown ids, garbage
  std::uint64_t error_frames = 0;
  // Another CANopen master on the bus: a SYNC, or an RPDO to one of our drives, that teleopd did
  // not send (a bus never hands a sender its own frames back: SocketCAN's CAN_RAW_RECV_OWN_MSGS
  // is off, the MemoryBus does not echo).
  std::uint64_t foreign = 0;
  std::uint64_t own = 0;  // our own frames echoed back (BusPort::echoes_own_frames)
};

class FeedbackCollector {
 public:
  // What collect() reports while it runs (on the cycle's thread).
  class Events {
   public:
    // A bus reported bus-off; `ns` is the error frame's time.
    virtual void on_bus_off(std::int64_t ns) noexcept = 0;

   protected:
    ~Events() = default;
  };

  // `buses`, the clients and `can_log` must outlive the collector. Allocates the routing tables.
  FeedbackCollector(std::span<const BusPort> buses, const drivers::canopen::CobIds& cob_ids, const Clock& clock,
                    CanLogRing* can_log);
  // Start-up boundary. Drives are numbered in the order they are added (the cycle's axes). Each
  // client's consumed COB-IDs enter its bus's table. Every object of its node is checked first
  // (drivers' find_cob_clash): an id already taken on that bus (by another client's object, or
  // NMT and SYNC: possible only with custom COB-ID bases) or beyond 11 bits throws teleop::Error
  // naming both objects, and the collector is left as it was.
  void add_drive(drivers::cia402::DriveClient& client, std::size_t bus, bool use_drive_velocity);
  void set_force_sensor(drivers::ForceSensorClient& sensor, std::size_t bus);
  // The drive at `axis` (add_drive's order) carries a station input: the cycle waits for its TPDO3
  // as for the rest of the feedback, but a TPDO3 that does not come holds nothing (the input
  // reads released, inputs_fresh() false) and is no missed feedback.
  void wait_for_inputs(std::size_t axis) noexcept { drives_[axis].wants_inputs = true; }
  // Its TPDO3 arrived after this cycle's SYNC.
  [[nodiscard]] bool inputs_fresh(std::size_t axis) const noexcept;

  // Right after SYNC went out on every bus (`sync_ns`: when the cycle wrote it, its wake-up):
  // older frames are stale from now on.
  void begin_cycle(std::int64_t sync_ns) noexcept;
  // Receives and dispatches until every sample is fresh or the deadline passed; then counts, per
  // sample, the cycles it has been missing.
  void collect(std::int64_t deadline_ns, Events& events) noexcept;

  [[nodiscard]] bool drive_fresh(std::size_t axis) const noexcept;
  [[nodiscard]] bool force_fresh() const noexcept;  // true without a force sensor
  [[nodiscard]] bool all_fresh() const noexcept;
  // The one counter of missing feedback (the safety limit max_missed_cycles applies to it): the
  // cycles in a row, up to this one, whose sample was not fresh; 0 = fresh now.
  [[nodiscard]] std::uint32_t held_cycles(std::size_t axis) const noexcept { return held_cycles_[axis]; }
  [[nodiscard]] std::uint32_t force_held_cycles() const noexcept { return force_held_cycles_; }
  // A new start (the reference is taken from fresh samples): nothing is missing.
  void reset_held_cycles() noexcept;
  // When the last sample arrived, after SYNC; -1 if one is not fresh.
  [[nodiscard]] std::int64_t arrival_ns() const noexcept;
  [[nodiscard]] const FrameCounts& counts() const noexcept { return counts_; }
  // Frames the buses dropped before teleopd read them (the kernel's receive queue overflowed, or
  // the in-memory queue): any of them may have been an EMCY or a bus-off error frame.
  [[nodiscard]] std::uint64_t receive_drops() const noexcept;
  // This cycle's waits on a bus for feedback (stall_account.hpp): the time spent in them up to
  // the deadline (intended), and past it (the kernel woke the cycle late: the host's).
  [[nodiscard]] std::int64_t waited_ns() const noexcept { return waited_ns_; }
  // The cycle sent `axis`'s RPDO1 now (after collect()).
  void note_command_sent(std::size_t axis) noexcept;
  // After collect(): the RPDO1 sent to `axis` last cycle is not known to have reached the wire
  // before this cycle's SYNC (its echo came after the SYNC's, or the SYNC's has not come): the
  // drive may still apply the torque before it (docs/design.md "The timed bus"). Always false on a
  // bus without echoes.
  [[nodiscard]] bool command_late(std::size_t axis) const noexcept { return drives_[axis].command_late; }
  // Per bus (BusPort order): the measured timeline (bus_timeline.hpp). Filled on buses with echoes.
  [[nodiscard]] const std::vector<BusTimeline>& timelines() const noexcept { return timelines_; }
  [[nodiscard]] std::int64_t waited_late_ns() const noexcept { return waited_late_ns_; }

 private:
  struct Drive {
    drivers::cia402::DriveClient* client;
    std::size_t bus;
    bool use_drive_velocity;  // its TPDO2 (velocity actual) must be fresh too
    bool wants_inputs = false;  // its TPDO3 is waited for (wait_for_inputs)
    std::uint16_t rpdos_in_flight = 0;  // sent, echo not yet seen
    bool sent_this_cycle = false, sent_last_cycle = false;
    bool missed_sync = false;  // an RPDO was in flight when this cycle's SYNC echo came
    bool command_late = false;
  };
  // Per bus, for the late rule and the timeline.
  struct Wire {
    bool sync_seen = false;        // this cycle's SYNC echo
    std::int64_t sync_echo_ns = 0;
    std::int64_t last_rpdo_end_ns = -1;  // the last RPDO echo of the cycle before
    std::uint32_t rpdos_sent = 0, rpdos_sent_last = 0;
    std::int64_t last_feedback_ns = -1;  // of the cycle before
    bool exhausted = false;        // a timed bus answered a wait with a timeout this cycle
    std::int64_t sync_sent_ns = 0;  // this cycle's SYNC write: the wake-up, or a timed bus's time then
  };
  // A table entry: an index into drives_, or one of these.
  using Route = std::uint16_t;
  static constexpr Route kNobody = 0xFFFF;
  static constexpr Route kForceSensor = 0xFFFE;
  static constexpr Route kSync = 0xFFFD;
  static constexpr Route kOurCommand = 0xFFFC;  // a drive's RPDO1: we send it, nobody else may
  static constexpr std::size_t kCobIds = 2048;  // 11-bit identifiers
  // Flat, not a sorted vector searched by bisection: the lookup is one load, with no branches that
  // depend on the id, and a bus's table is 4 KiB (a cycle on a few buses keeps them in L1/L2).
  using RouteTable = std::array<Route, kCobIds>;

  // Start-up: throws unless `claims` (owned by a route, named by route_name) may join those held
  // on `bus`, less the ones `replaced` holds.
  void check_claims(std::size_t bus, std::span<const drivers::canopen::CobClaim> claims, Route replaced) const;
  [[nodiscard]] std::string route_name(Route route) const;
  [[nodiscard]] bool bus_complete(std::size_t bus) const noexcept;
  [[nodiscard]] std::int64_t fresh_from_ns(std::size_t bus) const noexcept;
  // The feedback deadline on `bus`: `deadline_ns` (counted from the wake-up), as late as its
  // SYNC went out after the wake-up (BusPort::timed_bus).
  [[nodiscard]] std::int64_t bus_deadline_ns(std::size_t bus, std::int64_t deadline_ns) const noexcept;
  void dispatch(std::size_t bus, const drivers::ReceivedFrame& rx, Events& events) noexcept;
  void count_held_cycles() noexcept;
  void on_own_frame(std::size_t bus, const drivers::ReceivedFrame& rx) noexcept;
  void close_cycle_timeline() noexcept;

  std::span<const BusPort> buses_;
  drivers::canopen::CobIds cob_ids_;
  const Clock& clock_;
  CanLogRing* can_log_;
  std::vector<Drive> drives_;
  std::vector<std::uint32_t> held_cycles_;  // per drive
  std::uint32_t force_held_cycles_ = 0;
  std::vector<RouteTable> routes_;  // one per bus
  // Every object's COB-ID on every bus (the bus's own, owned by kSync; each client's node), the
  // start-up check's record: the table holds only what the clients consume.
  std::vector<drivers::canopen::CobClaim> claims_;
  drivers::ForceSensorClient* force_sensor_ = nullptr;
  std::size_t force_bus_ = 0;
  std::int64_t sync_ns_ = 0;
  std::int64_t waited_ns_ = 0, waited_late_ns_ = 0;
  FrameCounts counts_;
  std::array<drivers::ReceivedFrame, 32> batch_{};
  std::vector<Wire> wires_;
  std::vector<BusTimeline> timelines_;
};

}  // namespace teleop::daemon
