#pragma once
// The product's core: one master–slave pair of CiA 402 drives (plus a force sensor) on one or
// more CAN buses, driven period by period. Each call to cycle() is one period:
//   SYNC on every bus -> the in-process emulator runs, if any -> feedback collected up to the
//   deadline -> controller (passivity layer with friction reclaim, transparency layer) -> limits
//   and safety checks -> RPDOs (applied by the drives at the next SYNC) -> telemetry sample.
// Time is passed in, so the same code runs in real time (the Runner sleeps between calls) and
// faster than real time in tests (virtual time over the MemoryBus).
//
// States: starting -> running <-> degraded -> safe_stop -> (enable) starting ... ; stopping ->
// stopped on shutdown. Safe stop zeroes the torques in the cycle that sees its cause (applied at
// the next SYNC) and then disables the drives.
//
// Thread use: cycle() on the real-time thread only. The request_*() and post_retune() calls may
// come from any thread; they only touch atomics and a single-slot mailbox.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/control/bilateral_controller.hpp"
#include "teleop/daemon/telemetry.hpp"
#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/cia402/units.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::daemon {

enum class StopCause : std::uint8_t {
  none,
  startup_failed,    // a drive failed a start-up step
  drive_failed,      // a drive fault, lost heartbeat or unexpected state while running
  emergency,         // an EMCY with an error while running (safety.emcy_warnings: the exceptions)
  feedback_lost,     // feedback missing for more than safety.max_missed_cycles
  bus_off,           // a bus reported bus-off
  non_finite,        // a non-finite measurement or command
  tank_violation,    // the tank went below safety.min_tank_energy
  startup_timeout,   // start-up did not complete in time (a drive or the force sensor silent)
  position_error,    // |q_m - q_s| above safety.max_position_error
  velocity_limit,    // a joint above safety.max_velocity
  operator_stop,     // teleopctl stop
  shutdown,          // SIGTERM / SIGINT / end of --duration
};
[[nodiscard]] const char* to_string(StopCause cause) noexcept;

// One configured bus as the cycle uses it.
struct BusPort {
  drivers::CanBus* bus = nullptr;
  std::string name;  // config name, e.g. "sim0"
  // True for the MemoryBus: nothing arrives while the cycle waits (the emulator runs only when
  // polled), so the cycle stops collecting as soon as the queue is empty.
  bool frames_arrive_only_when_polled = false;
};

// The emulated devices when they run in-process (buses with interface "sim").
class SimPeer {
 public:
  virtual ~SimPeer() = default;
  // Lets the emulator take the frames sent so far and answer (real-time safe).
  virtual void poll(std::int64_t now_ns) noexcept = 0;
  // Physically dissipated friction energy in the slave so far (for the run summary).
  [[nodiscard]] virtual double friction_dissipated() const noexcept = 0;
};

class Clock {
 public:
  virtual ~Clock() = default;
  [[nodiscard]] virtual std::int64_t now_ns() const noexcept = 0;
};

// Running totals kept by the cycle (read at the end of a run, or by tests between cycles).
struct CycleTotals {
  std::uint64_t cycles = 0;
  std::uint64_t missed_feedback = 0;
  std::uint64_t overruns = 0;
  std::uint16_t longest_overrun = 0;  // most periods skipped at once (a stall of the host or of teleopd)
  std::uint64_t saturated_torques = 0;
  std::uint64_t frames_received = 0;
  std::uint64_t frames_ignored = 0;  // not for any client: unknown ids, garbage
  std::uint64_t error_frames = 0;
  double force_error_sq = 0.0;       // sum over running cycles of (master torque - interaction force)^2, joint 0
  std::uint64_t running_cycles = 0;
  double max_reclaim_excess = 0.0;   // with a SimPeer: max of reclaimed - physically dissipated
  std::uint64_t emcy_warnings = 0;   // EMCYs of a class listed in safety.emcy_warnings (no stop)
};

class Teleoperation {
 public:
  // Throws (start-up boundary) on a configuration the drivers refuse.
  Teleoperation(const config::TeleopdConfig& config, std::vector<BusPort> buses, SimPeer* sim,
                const Clock& clock, SampleRing* samples = nullptr, CanLogRing* can_log = nullptr);
  ~Teleoperation();

  // Begins the start-up sequence of every drive (NMT reset, boot-up, SDO config, enable).
  void begin(std::int64_t now_ns);
  // Real-time: one period. `scheduled_ns` is when it should have started, `overrun_periods` how
  // many whole periods were skipped before it.
  void cycle(std::int64_t scheduled_ns, std::uint16_t overrun_periods = 0) noexcept;

  [[nodiscard]] RunState state() const noexcept { return state_.load(std::memory_order_acquire); }
  [[nodiscard]] StopCause stop_cause() const noexcept { return cause_.load(std::memory_order_acquire); }
  // All drives reached operation enabled at least once (systemd READY).
  [[nodiscard]] bool reached_running() const noexcept { return reached_running_.load(std::memory_order_acquire); }
  // Human-readable cause with the drive's own message. Any thread (it reads a copy the cycle
  // publishes when it stops); not real-time: allocates.
  [[nodiscard]] std::string stop_message() const;
  [[nodiscard]] const CycleTotals& totals() const noexcept { return totals_; }
  [[nodiscard]] const control::BilateralController& controller() const noexcept { return *controller_; }
  [[nodiscard]] const drivers::cia402::DriveClient& drive(bool master, int joint) const noexcept;
  // The torques commanded in the last cycle (SI), for tests.
  [[nodiscard]] const control::JointVector& commanded_master() const noexcept { return commanded_master_; }
  [[nodiscard]] const control::JointVector& commanded_slave() const noexcept { return commanded_slave_; }
  // Increases every cycle that ran to its end: the watchdog's proof of life.
  [[nodiscard]] std::uint64_t heartbeat() const noexcept { return heartbeat_.load(std::memory_order_relaxed); }
  // EMCY warnings (safety.emcy_warnings) for the log, from any thread: how many so far, and the
  // last one as node << 16 | error code.
  [[nodiscard]] std::uint64_t emcy_warnings() const noexcept { return emcy_warnings_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t last_emcy_warning() const noexcept {
    return last_emcy_warning_.load(std::memory_order_relaxed);
  }

  // Any thread.
  void request_safe_stop(StopCause cause) noexcept;
  void request_enable() noexcept;
  void request_shutdown() noexcept;
  // Hands new tunables to the cycle, applied at the next cycle boundary. Validates them here, on
  // the caller's thread (throws control::ParameterError); false if another change is pending.
  bool post_retune(const control::ControllerParameters& params);

  // Tests only (not reachable from the config file or the command line): called in every cycle
  // right after its RPDOs went out, with the cycle's number (totals().cycles before it ends).
  // A hook that sleeps, or advances a virtual clock, is a stall of teleopd at the worst moment:
  // the torques just sent act until the drives' RPDO deadline cuts them (docs/design.md
  // "Stalls"). Set it while no cycle runs; it runs on the cycle's thread.
  void set_stall_hook(std::function<void(std::uint64_t cycle)> hook) { stall_hook_ = std::move(hook); }

 private:
  struct Axis;
  void startup_step(std::int64_t now) noexcept;
  void control_step(std::int64_t now, int periods_elapsed) noexcept;
  void stop_step(std::int64_t now) noexcept;
  void enter_safe_stop(StopCause cause, int axis, std::int64_t now) noexcept;
  void send(std::size_t bus, const drivers::CanFrame& frame, std::int64_t now) noexcept;
  void collect_feedback(std::int64_t deadline_ns) noexcept;
  [[nodiscard]] bool axis_fresh(const Axis& axis) const noexcept;
  [[nodiscard]] bool force_fresh() const noexcept;
  [[nodiscard]] bool bus_complete(std::size_t bus) const noexcept;
  void begin_stop_sequences(std::int64_t now) noexcept;
  void publish_stop_record() noexcept;
  void dispatch(std::size_t bus, const drivers::ReceivedFrame& rx) noexcept;
  void send_drive_frames(std::int64_t now) noexcept;
  void send_torques(std::int64_t now, bool zero) noexcept;
  [[nodiscard]] bool all_feedback_fresh() const noexcept;
  void capture_reference() noexcept;
  void apply_pending_retune() noexcept;
  void publish(std::int64_t scheduled, std::int64_t wake, std::int64_t feedback_ns, std::uint16_t missed,
               std::uint16_t overrun) noexcept;

  config::TeleopdConfig config_;
  std::vector<BusPort> buses_;
  SimPeer* sim_;
  const Clock& clock_;
  SampleRing* samples_;
  CanLogRing* can_log_;
  std::int64_t period_ns_;

  std::vector<std::unique_ptr<Axis>> axes_;  // master axes, then slave axes
  std::optional<drivers::ForceSensorClient> force_sensor_;
  std::size_t force_bus_ = 0;
  std::uint32_t force_consecutive_missed_ = 0;  // the drives' rule (Axis::consecutive_missed)
  std::unique_ptr<control::BilateralController> controller_;
  control::Measurements measurements_;
  control::JointVector commanded_master_, commanded_slave_;

  std::atomic<RunState> state_{RunState::starting};
  std::atomic<StopCause> cause_{StopCause::none};
  std::atomic<bool> reached_running_{false};
  int cause_axis_ = -1;  // which axis caused the stop, -1 = none in particular (cycle thread only)
  std::atomic<StopCause> requested_stop_{StopCause::none};
  std::atomic<bool> enable_requested_{false};
  std::atomic<bool> shutdown_requested_{false};
  // Single-slot mailbox for retunes: free -> writing (a poster owns retune_params_) -> ready (the
  // cycle owns it) -> free.
  enum class Mailbox : std::uint8_t { free, writing, ready };
  std::atomic<Mailbox> retune_state_{Mailbox::free};
  control::ControllerParameters retune_params_;
  std::atomic<std::uint64_t> heartbeat_{0};
  std::function<void(std::uint64_t)> stall_hook_;  // tests only: set_stall_hook()

  // What stop_message() formats, copied by the cycle when it stops and read under a seqlock.
  struct StopRecord {
    StopCause cause = StopCause::none;
    int axis = -1;
    bool drive_failure = false;  // `failure` is the cause's own account
    drivers::cia402::Failure failure;
    std::optional<drivers::canopen::Emcy> emcy;  // the EMCY that was the cause
  };
  StopRecord stop_record_;
  std::atomic<std::uint32_t> stop_record_seq_{0};
  std::optional<drivers::canopen::Emcy> cause_emcy_;  // set with cause_ when an EMCY is the cause
  std::atomic<std::uint64_t> emcy_warnings_{0};
  std::atomic<std::uint32_t> last_emcy_warning_{0};

  std::int64_t next_master_heartbeat_ns_ = 0;
  std::int64_t next_sensor_start_ns_ = 0;
  std::int64_t sync_ns_ = 0;             // when this cycle's SYNC went out: older frames are stale
  std::int64_t stop_effective_ns_ = -1;  // when the drives apply the zero torque of a safe stop
  std::int64_t startup_deadline_ns_ = 0;
  CycleTotals totals_;
  std::array<drivers::ReceivedFrame, 32> batch_{};
};

}  // namespace teleop::daemon
