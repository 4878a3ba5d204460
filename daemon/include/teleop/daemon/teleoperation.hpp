#pragma once
// The product's core: one master–slave pair of CiA 402 drives (plus a force sensor) on one or
// more CAN buses, driven period by period. Each call to cycle() is one period:
//   SYNC on every bus -> the in-process emulator runs, if any -> feedback collected up to the
//   deadline -> controller (passivity layer with friction reclaim, transparency layer) -> limits
//   and safety checks -> RPDOs (applied by the drives at the next SYNC) -> telemetry sample.
// Time is passed in, so the same code runs in real time (the Runner sleeps between calls) and
// faster than real time in tests (virtual time over the MemoryBus).
//
// With role master or slave (issue 14) only that side's drives are here, the per-side controller
// (control/side_controller.hpp) runs in place of the two-sided one, and the other side is a
// PeerLink: its records drained and this side's pushed each period, the start held at zero torque
// until the peer is heard, its silence or refusal a safe stop (docs/design.md "Roles").
//
// This class orchestrates; the jobs are elsewhere: FeedbackCollector (receive, dispatch, the
// freshness rule and its one counter), AxisIo (SI <-> PDO per axis, the JointSample), the
// CycleController of its mode (cycle_controller.hpp: local pair, one side of two PCs, calibration),
// SafetySupervisor (the checks, pure), DriveFleet (sequencing of the drives). Here: the states,
// the mailbox, telemetry. It takes its own TeleoperationParams only (from a configuration:
// teleoperation_params.hpp), no configuration type.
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

#include "teleop/control/bilateral_controller.hpp"
#include "teleop/control/calibration_controller.hpp"
#include "teleop/control/force_tare.hpp"
#include "teleop/control/side_controller.hpp"
#include "teleop/daemon/axis_io.hpp"
#include "teleop/daemon/calibration_cycle.hpp"
#include "teleop/daemon/cycle_controller.hpp"
#include "teleop/daemon/cycle_totals.hpp"
#include "teleop/daemon/drive_fleet.hpp"
#include "teleop/daemon/feedback_collector.hpp"
#include "teleop/daemon/flight_recorder.hpp"
#include "teleop/daemon/pair_cycle.hpp"
#include "teleop/daemon/peer_link.hpp"
#include "teleop/daemon/safety_supervisor.hpp"
#include "teleop/daemon/seqlock.hpp"
#include "teleop/daemon/side_cycle.hpp"
#include "teleop/daemon/station_input.hpp"
#include "teleop/daemon/stop_cause.hpp"
#include "teleop/daemon/drive_torque_check.hpp"
#include "teleop/daemon/stop_message.hpp"
#include "teleop/daemon/telemetry.hpp"
#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/cia402/units.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::daemon {

// The emulated devices when they run in-process (buses with interface "sim"). The cycle only
// lets them run; their ground truth (the plant's energies) is the simulation side's to observe.
class SimPeer {
 public:
  virtual ~SimPeer() = default;
  // Lets the emulator take the frames sent so far and answer (real-time safe).
  virtual void poll(std::int64_t now_ns) noexcept = 0;
};

// What the cycle needs of the configuration, bus names resolved to indices of the BusPorts
// (teleoperation_params() makes them from a configuration).
struct TeleoperationParams {
  struct Axis {
    drivers::cia402::DriveConfig drive;
    drivers::cia402::AxisUnits units;
    std::size_t bus = 0;
    bool use_drive_velocity = false;
    double position_offset = 0.0;  // SI, absolute reference only
  };
  struct ForceSensor {
    drivers::ForceSensorConfig sensor;
    std::size_t bus = 0;
    control::TareSettings tare;  // off by default (max_offset 0)
  };
  // canopen.*: what the cycle sends and waits for (the drives' own timeouts are in their
  // DriveConfig, and the start-up budget follows from their boot plans: DriveFleet).
  struct Canopen {
    drivers::canopen::CobIds cob_ids;
    drivers::canopen::NodeId master_node = 127;  // teleopd's own node id (its heartbeat)
    std::uint16_t master_heartbeat_ms = 50;      // 0: none
    std::uint32_t feedback_deadline_us = 500;    // TPDOs are collected until this far into the period
  };
  // safety.*: the supervisor's limits and the EMCY policy.
  struct Safety {
    SafetyLimits limits;
    // Any EMCY with an error, from a drive while running, is a safe stop, except those whose
    // error class (the code's high byte) is listed here: counted and logged as warnings.
    std::vector<std::uint8_t> emcy_warning_classes;
    [[nodiscard]] bool emcy_is_warning(std::uint16_t error_code) const noexcept {
      for (const std::uint8_t c : emcy_warning_classes) {
        if (c == (error_code >> 8U)) return true;
      }
      return false;
    }
  };
  std::size_t buses = 0;  // configured buses: one BusPort each
  control::ControllerParameters controller;
  // Role local (none): both sides here (PairCycle); master or slave: this side only, the other
  // over a PeerLink (SideCycle). docs/design.md "Roles".
  std::optional<control::Side> side;
  std::int64_t peer_timeout_ns = 0;  // network.timeout_ms (role master or slave)
  control::ExchangeSettings exchange;
  std::vector<Axis> master, slave;  // one per joint; with role master or slave the other side has none
  std::optional<ForceSensor> force_sensor;
  bool relative_reference = true;  // reference.mode relative
  // station.engage: at_start engages (after aligning) at every start; command waits for
  // teleopctl engage.
  bool engage_at_start = true;
  // station.inputs: a bit of a drive's 0x60FD (its TPDO3). With a dead-man input the input wins:
  // pressed engages (aligning first), released or lost disengages, whatever teleopctl said.
  struct Input {
    bool master = true;
    int joint = 0;
    unsigned bit = 0;
  };
  std::optional<Input> deadman;
  // The clutch's pedal: held (or lost: the slave holds, the safe side), clutched; let go, released.
  std::optional<Input> clutch;
  Canopen canopen;
  Safety safety;
  // This side's drives are here (role local: both).
  [[nodiscard]] bool drives_side(bool master_side) const noexcept {
    return !side || (*side == control::Side::master) == master_side;
  }
};

class Teleoperation : private FeedbackCollector::Events {
 public:
  // Throws (start-up boundary) on a configuration the drivers refuse. One BusPort per configured
  // bus, in the configuration's order.
  Teleoperation(TeleoperationParams params, std::vector<BusPort> buses, SimPeer* sim, const Clock& clock,
                SampleRing* samples = nullptr, CanLogRing* can_log = nullptr);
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
  // Torque actual against the command in effect, per axis (config order): only after the run or
  // between cycles (tests), as totals().
  [[nodiscard]] const DriveTorqueCheck& drive_torque_check(std::size_t axis) const noexcept {
    return axes_[axis]->torque_check;
  }
  [[nodiscard]] std::size_t axis_count() const noexcept { return axes_.size(); }
  [[nodiscard]] const std::string& axis_name(std::size_t axis) const noexcept {  // "slave axis 0"
    return axes_[axis]->client.config().name;
  }
  [[nodiscard]] const CycleTotals& totals() const noexcept { return totals_; }
  // Per bus (the BusPorts' order): the measured timeline (bus_timeline.hpp); read it from another
  // thread only once the cycle has stopped.
  [[nodiscard]] const std::vector<BusTimeline>& bus_timelines() const noexcept { return feedback_.timelines(); }
  [[nodiscard]] const std::vector<BusPort>& bus_ports() const noexcept { return buses_; }
  // Role local only (the two-side controller).
  [[nodiscard]] const control::BilateralController& controller() const noexcept { return pair_->controller(); }
  // This teleopd's tank and its books, whatever the role.
  [[nodiscard]] const control::EnergyBookkeeping& energy() const noexcept { return active_->energy(); }
  // Role master or slave only: this side's controller.
  [[nodiscard]] const control::SideController* side_controller() const noexcept {
    return side_ ? &side_->controller() : nullptr;
  }
  // Role master or slave: the link to the peer, set before begin() and outliving the cycle
  // (throws without one, or with one for role local).
  void set_peer_link(PeerLink* link);
  // The peer's first record since the last start or enable has arrived (any thread).
  [[nodiscard]] bool peer_heard() const noexcept { return peer_heard_.load(std::memory_order_acquire); }
  [[nodiscard]] const drivers::cia402::DriveClient& drive(bool master, int joint) const noexcept;
  // The torques commanded in the last cycle (SI), for tests.
  [[nodiscard]] const control::JointVector& commanded_master() const noexcept { return commanded_master_; }
  [[nodiscard]] const control::JointVector& commanded_slave() const noexcept { return commanded_slave_; }
  // Increases every cycle that ran to its end: the watchdog's proof of life.
  [[nodiscard]] std::uint64_t heartbeat() const noexcept { return heartbeat_.load(std::memory_order_relaxed); }
  // EMCY warnings (safety.emcy_warnings) for the log, from any thread: how many so far, and the
  // last one as node << 16 | error code.
  [[nodiscard]] std::uint64_t emcy_warnings() const noexcept { return emcy_warnings_.load(std::memory_order_relaxed); }
  // One line per drive: what its start-up read of 0x1000, 0x6502 and 0x1018 found, with any
  // warning. Any thread once reached_running() (the start-up wrote it before); not real-time.
  [[nodiscard]] std::vector<std::string> describe_identities() const { return fleet_.describe_identities(); }
  // Frames of another CANopen master seen so far (for the log, from any thread).
  [[nodiscard]] std::uint64_t foreign_frames() const noexcept { return foreign_frames_.load(std::memory_order_relaxed); }
  // Frames the buses dropped before the cycle read them (for the log, from any thread).
  [[nodiscard]] std::uint64_t receive_drops() const noexcept { return receive_drops_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t last_emcy_warning() const noexcept {
    return last_emcy_warning_.load(std::memory_order_relaxed);
  }

  // Any thread.
  void request_safe_stop(StopCause cause) noexcept;
  void request_enable() noexcept;
  // teleopctl engage / disengage: the station aligns, then tracks; or holds the slave.
  void request_engage(bool engage) noexcept {
    engage_request_.store(engage ? 1 : 0, std::memory_order_release);
  }
  // teleopctl clutch on / off (or the clutch pedal, station_requests) (any thread, real-time safe): held while aligning
  // or engaged, the slave holds where it is and the master is free; let go, the master–slave offset
  // is re-based so that the slave goes on from where it holds (control/engage_gate.hpp). Does
  // nothing where has_clutch() is false.
  void request_clutch(bool clutch) noexcept { clutch_request_.store(clutch ? 1 : 0, std::memory_order_release); }
  // One teleopd only for now: with role master or slave the clutch would have to reach the slave's
  // PC, which computes the slave's reference, and the peer link does not carry it yet.
  [[nodiscard]] bool has_clutch() const noexcept { return side_ == nullptr && calibration_ == nullptr; }
  // Why teleopctl clutch on / off is refused now (empty: it is taken): no clutch here, or `on`
  // while the station is neither aligning nor engaged. Any thread, not real-time.
  [[nodiscard]] std::string clutch_refusal(bool clutch) const;
  // The station's state as the cycle last published it, and why it changed (any thread).
  [[nodiscard]] StationState station() const noexcept { return station_.load(std::memory_order_acquire); }
  [[nodiscard]] StationCause station_cause() const noexcept {
    return station_cause_.load(std::memory_order_acquire);
  }
  // The dead-man input as the cycle last read it (none without one; any thread).
  [[nodiscard]] InputState deadman() const noexcept { return deadman_.load(std::memory_order_acquire); }
  [[nodiscard]] bool has_clutch_input() const noexcept { return clutch_axis_ >= 0; }
  void request_shutdown() noexcept;
  // teleopctl tare: the cycle tares the force sensor over its standstill window, from the next
  // cycle on (force_tare.hpp); refused at once when not running. Any thread.
  void request_tare() noexcept { tare_requested_.store(true, std::memory_order_release); }
  // The last tare's result, its sequence counting finished tares (any thread; none without a
  // sensor or with tares off and never asked).
  [[nodiscard]] control::TareResult tare_result() const noexcept { return tare_result_.read(); }
  // The tare's standstill window (0 without a force sensor): how long a tare takes.
  [[nodiscard]] std::int64_t tare_window_ns() const noexcept;
  // Hands new tunables to the cycle, applied at the next cycle boundary. Validates them here, on
  // the caller's thread (throws control::ParameterError); false if another change is pending.
  bool post_retune(const control::ControllerParameters& params);

  // teleopd calibrate: per axis (master axes, then slave axes) a calibration controller, or null
  // for an axis that holds zero torque. Set before begin(); the controllers must outlive the
  // cycle. The cycle then runs them in place of the bilateral controller, behind the same
  // start-up, safety checks and stops (the master-slave position error excepted: the sides move
  // apart on purpose; safety.max_velocity applies to each calibration's filtered velocity).
  void set_calibration(std::vector<control::CalibrationController*> per_axis);
  // Every calibrated axis is done or stopped (any thread).
  [[nodiscard]] bool calibration_finished() const noexcept { return calibration_ && calibration_->finished(); }
  // The last status of axis `axis`'s calibration (any thread; a copy the cycle publishes).
  [[nodiscard]] control::CalibrationStatus calibration_status(std::size_t axis) const noexcept {
    return calibration_ ? calibration_->status(axis) : control::CalibrationStatus{};
  }

  // Tests only (not reachable from the config file or the command line): called in every cycle
  // right after its RPDOs went out, with the cycle's number (totals().cycles before it ends).
  // A hook that sleeps, or advances a virtual clock, is a stall of teleopd at the worst moment:
  // the torques just sent act until the drives' RPDO deadline cuts them (docs/design.md
  // "Stalls"). Set it while no cycle runs; it runs on the cycle's thread.
  void set_stall_hook(std::function<void(std::uint64_t cycle)> hook) { stall_hook_ = std::move(hook); }
  // The real cycle accounts for its own time (stall_account.hpp): each sample then says whether
  // the cycle stalled and whose the stall was. Set before begin(); must outlive the cycle.
  void set_accountant(CycleAccountant* accountant) noexcept { accountant_ = accountant; }
  // The flight recorder the cycle fills, one row per cycle (flight_recorder.hpp), or none. Set
  // before begin(); must outlive the cycle.
  void set_flight_recorder(FlightRecorder* recorder) noexcept { recorder_ = recorder; }

 private:
  // One drive of this teleopd (master axes, then slave axes).
  struct Axis {
    Axis(const drivers::cia402::DriveConfig& drive, AxisIo axis_io, std::size_t bus_index, bool is_master,
         int joint_index)
        : client(drive), io(axis_io), bus(bus_index), master(is_master), joint(joint_index) {}

    drivers::cia402::DriveClient client;
    AxisIo io;
    std::size_t bus;
    bool master;
    int joint;
    std::uint64_t emergencies_seen = 0;  // the client's EMCY count already acted on
    std::int16_t sent_per_mille = 0;     // the last command sent: in effect from the SYNC after it
    DriveTorqueCheck torque_check;       // 0x6077 against it, where TPDO2 is on the bus
  };
  void startup_step(std::int64_t now) noexcept;
  void control_step(std::int64_t now, int periods_elapsed) noexcept;
  // The controller's part of control_step: its step, the checks on its facts, the torques out.
  void controller_step(std::int64_t now, SafetyInputs& safety) noexcept;
  void count_running_cycle(Tracking tracking, std::span<const double> slave_reference) noexcept;
  void check_drive_torques() noexcept;
  // Publishes the station's state after this cycle's step, with the cause of a change.
  void update_station() noexcept;
  // After the feedback: the engage request of this cycle, from teleopctl and the dead-man input.
  void station_requests() noexcept;
  // The gate's engage request, a tare first where force_sensor.tare_at_engage asks for one.
  void request_engage_tared(bool engage) noexcept;
  // Role master or slave teleoperating: the cycle waits for, exchanges with and watches its peer.
  // A calibration (any role) needs none.
  [[nodiscard]] bool needs_peer() const noexcept { return side_ != nullptr && calibration_ == nullptr; }
  // Role master or slave, every cycle: drains the peer's records into the side controller, and
  // stops on silence or on a refused peer.
  void exchange_with_peer(std::int64_t now) noexcept;
  void stop_step(std::int64_t now) noexcept;
  void enter_safe_stop(StopCause cause, int axis, std::int64_t now) noexcept;
  void send(std::size_t bus, const drivers::CanFrame& frame, std::int64_t now) noexcept;
  void on_bus_off(std::int64_t ns) noexcept override;
  void publish_stop_record() noexcept;
  void send_drive_frames(std::int64_t now) noexcept;
  void send_torques(std::int64_t now, bool zero) noexcept;
  void capture_reference() noexcept;
  // The force sensor's tare at the start of operation (and, with the engage state machine, at
  // engage): begins the standstill window when tares are on and tare_at_start is set.
  void begin_operation_tare() noexcept;
  // Every running cycle: a tare requested from the socket begins; a window under way takes this
  // cycle's reading and the slave's velocity; a finished one is published.
  void tare_step(std::span<const double> slave_velocity, bool sensor_fresh) noexcept;
  void publish_tare() noexcept;
  void apply_pending_retune() noexcept;
  void publish(std::int64_t scheduled, std::int64_t wake, std::int64_t feedback_ns, std::uint16_t missed,
               std::uint16_t overrun) noexcept;
  // The flight recorder's row of this cycle: the supervisor's facts when it checked them, the
  // step's velocities, then the rest at the cycle's end.
  void record_safety_facts(const SafetyInputs& safety) noexcept;
  void record_step_facts(const StepSafetyFacts& facts) noexcept;
  void record_flight(std::int64_t wake) noexcept;

  TeleoperationParams params_;
  std::vector<BusPort> buses_;
  SimPeer* sim_;
  const Clock& clock_;
  SampleRing* samples_;
  CanLogRing* can_log_;
  std::int64_t period_ns_;
  FeedbackCollector feedback_;  // reads buses_, the axes' clients and the force sensor

  std::vector<std::unique_ptr<Axis>> axes_;  // master axes, then slave axes
  DriveFleet fleet_;                         // the axes' clients, in the same order
  std::optional<drivers::ForceSensorClient> force_sensor_;
  std::size_t force_bus_ = 0;
  std::unique_ptr<PairCycle> pair_;                // role local
  std::unique_ptr<SideCycle> side_;                // role master or slave
  std::unique_ptr<CalibrationCycle> calibration_;  // teleopd calibrate: in place of either
  CycleController* active_ = nullptr;              // the one the cycle steps
  std::atomic<bool> peer_heard_{false};
  bool waiting_for_peer_ = false;       // drives enabled at zero torque until the peer is heard
  std::int64_t peer_silence_ns_ = 0;    // for the stop message of peer_lost
  bool reference_captured_ = false;
  control::Measurements measurements_;
  control::JointVector commanded_master_, commanded_slave_;

  std::atomic<RunState> state_{RunState::starting};
  std::atomic<StopCause> cause_{StopCause::none};
  std::atomic<bool> reached_running_{false};
  double cause_position_ = 0.0;  // joint_limit: the position, and the hard limit it passed
  double cause_limit_ = 0.0;
  int cause_axis_ = -1;  // which axis caused the stop, -1 = none in particular (cycle thread only)
  bool cause_no_fresh_feedback_ = false;  // a start-up timeout by feedback never in time (cycle thread only)
  std::atomic<StopCause> requested_stop_{StopCause::none};
  std::atomic<bool> enable_requested_{false};
  std::atomic<std::int8_t> engage_request_{-1};  // -1 none, 0 disengage, 1 engage
  std::atomic<std::int8_t> clutch_request_{-1};  // -1 none, 0 let go, 1 hold
  std::atomic<StationState> station_{StationState::disengaged};
  std::atomic<StationCause> station_cause_{StationCause::start};
  StationCause pending_station_cause_ = StationCause::start;  // what the next change is due to
  int deadman_axis_ = -1;  // into axes_; -1: no dead-man input
  StationInputReader deadman_input_;
  bool deadman_pressed_ = false;  // as read last cycle
  std::atomic<InputState> deadman_{InputState::none};
  int clutch_axis_ = -1;  // into axes_; -1: no clutch input (teleopctl clutch only)
  StationInputReader clutch_input_;
  bool clutch_held_ = false;  // as the pedal said last cycle (lost counts as held)
  bool engage_after_tare_ = false;  // an engage waits for the tare's window (tare_at_engage)
  std::atomic<bool> shutdown_requested_{false};
  // Single-slot mailbox for retunes: free -> writing (a poster owns retune_params_) -> ready (the
  // cycle owns it) -> free.
  enum class Mailbox : std::uint8_t { free, writing, ready };
  std::atomic<Mailbox> retune_state_{Mailbox::free};
  control::ControllerParameters retune_params_;
  std::atomic<std::uint64_t> heartbeat_{0};
  std::atomic<std::uint64_t> foreign_frames_{0};
  std::atomic<std::uint64_t> receive_drops_{0};
  std::uint64_t foreign_at_start_ = 0;  // FrameCounts::foreign when running began
  std::function<void(std::uint64_t)> stall_hook_;  // tests only: set_stall_hook()
  CycleAccountant* accountant_ = nullptr;
  FlightRecorder* recorder_ = nullptr;
  FlightRow* flight_ = nullptr;  // this cycle's row, null when none is recorded

  // What stop_message() formats, copied by the cycle when it stops and read under a seqlock.
  Seqlock<StopRecord> stop_record_;
  std::optional<control::ForceTare> tare_;  // with a force sensor
  control::JointVector force_reading_;      // this cycle's reading before the tare's offset
  std::atomic<bool> tare_requested_{false};
  Seqlock<control::TareResult> tare_result_;
  std::uint32_t tare_published_ = 0;  // the tare_->result().sequence last published
  std::optional<drivers::canopen::Emcy> cause_emcy_;  // set with cause_ when an EMCY is the cause
  std::atomic<std::uint64_t> emcy_warnings_{0};
  std::atomic<std::uint32_t> last_emcy_warning_{0};

  std::int64_t next_master_heartbeat_ns_ = 0;
  std::int64_t next_sensor_start_ns_ = 0;
  std::int64_t stop_effective_ns_ = -1;  // when the drives apply the zero torque of a safe stop
  std::int64_t startup_deadline_ns_ = 0;
  CycleTotals totals_;
};

}  // namespace teleop::daemon
