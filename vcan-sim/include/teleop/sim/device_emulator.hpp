#pragma once
// The emulated devices of an EmulatorSetup on CAN: one DriveNode per master and slave axis, the
// force-sensor node, the device physics (Plant) and one encoder per axis, on one CanBus per bus
// of the setup (`buses[i]` carries setup.buses[i]). A teleopd configuration becomes a setup in
// emulator_config.hpp; the emulator itself knows nothing of config/.
//
// Stepped by SYNC: the first SYNC of a period (on any bus)
//   1. advances the plant one control period (setup.period_s) with the torques the drives
//      apply now, i.e. those latched at the previous SYNC (zero where not enabled);
//   2. then, for every SYNC, the drives of that bus latch their newest RPDO1 (controlword and
//      torque) for the coming period;
//   3. samples position (encoder model: quantization + AWGN, in counts), velocity (true, in
//      0x606C units) and torque actual and sends TPDO1/TPDO2 of each drive of that bus in NMT
//      operational (master axes, then slave axes, in setup order), then the force sensor's TPDOs.
//      On a timed MemoryBus (memory_bus.hpp) each node's TPDOs are ready only after its response
//      time from the SYNC's arrival (mean + uniform jitter, drawn from the seed), and an RPDO that
//      arrives after a SYNC is latched at the next one, as frames are handled in wire order.
// A SYNC starts a new period when it was sent (its receive timestamp: the kernel's on SocketCAN,
// the virtual time over the MemoryBus) at least half a period after the SYNC that began the
// current one, or when its bus has already sent the current period's SYNC; so the SYNCs of one
// cycle on several buses step the plant once, however late and in whatever order this process
// reads them, and each cycle steps it once however its SYNC jitters. Over the MemoryBus a run is exact
// and as fast as the CPU allows; on a SocketCAN interface the daemon's SYNC sets real time.
//
// Stalls (docs/design.md "Stalls"): when the daemon stalls no SYNC and no RPDO come, yet a motor
// goes on with the torque it holds until its drive cuts it off. So the plant follows the clock:
// when a SYNC is a whole period late (by its send time, or by the time poll() is given),
// the plant advances the missing whole periods with each drive's torque_at(): the latched
// torque until that drive's RPDO deadline, SYNC monitor or heartbeat consumer expires (a step is
// split at that instant), then zero. The drive's fault and EMCY follow when it notices, at this
// poll. In-process (polled from the daemon's cycle) this happens at the first poll after the
// stall; teleop-vcan-sim polls at least once per period and catches up in real time. The plant's
// energy books integrate exactly the torques that acted, catch-ups included.
//
// Every conversion is the axis's UnitConverter (drivers/cia402/units.hpp), the one the daemon
// uses: reported position Encoder(q) in counts (so configs for the paper use counts_per_unit much
// finer than the quantization step), velocity in 0x606C units, applied torque from per mille and
// the node's current 0x6076 (rated_torque_mnm rounded at power-on).
//
// Real-time: poll() is noexcept and allocates nothing; construction throws a parameter Error
// naming the setup's source and what was expected.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/cia402/units.hpp"
#include "teleop/drivers/force_sensor.hpp"
#include "teleop/drivers/memory_bus.hpp"
#include "teleop/sim/drive_quirks.hpp"
#include "teleop/sim/drive_node.hpp"
#include "teleop/sim/force_sensor_node.hpp"
#include "teleop/sim/plant.hpp"
#include "teleop/sim/plant_model.hpp"

namespace teleop::sim {

// One emulated CiA 402 drive.
struct EmulatedAxis {
  std::string bus;                   // one of EmulatorSetup::buses
  drivers::canopen::NodeId node = 1;  // unique on its bus (canopen/node_ids.hpp)
  drivers::cia402::AxisUnits units;  // counts, gear ratio, rated torque (0x6076, rounded)
  DriveIdentity identity{};          // 0x1018
  DriveQuirks quirks{};              // how it departs from the textbook (none by default)
  SimResponseTime response{};           // SYNC to its TPDOs, on a timed MemoryBus (0: at once)
  bool tpdo3 = false;                // TPDO3 (0x60FD digital inputs) on at power-on
};

// At plant time at_s, the drive of that axis sets (value true) or clears a bit of its 0x60FD:
// a switch wired to the drive (sim.inputs).
struct EmulatedInput {
  double at_s = 0.0;
  bool master = true;
  int joint = 0;
  unsigned bit = 0;  // 0..31
  bool value = false;
};

struct EmulatedForceSensor {
  std::string bus;                   // one of EmulatorSetup::buses
  drivers::ForceSensorConfig sensor;  // node, axes, raw type, scale, offset; COB-IDs: the setup's
  SimResponseTime response{};
  // What the sensor reads on top of the plant's force (a drifted zero: sim.force_sensor.offset).
  std::array<double, drivers::ForceSensorConfig::kMaxAxes> reading_offset{};
};

// What the emulated devices are, and the CANopen timing they need.
struct EmulatorSetup {
  std::string source;                // for messages ("emulator (source): ..."); may be empty
  std::vector<std::string> buses;    // bus names, in the order of the CanBus span (1..kMaxBuses)
  std::vector<EmulatedAxis> master;  // one per joint, or none: another process drives that side
  std::vector<EmulatedAxis> slave;   // one per joint, or none (not both)
  std::optional<EmulatedForceSensor> force_sensor;  // none: no sensor node
  PlantModel plant;                  // plant.joints must equal the axes per side
  double period_s = 1e-3;            // control period: one plant step per period
  drivers::canopen::CobIds cob_ids{};
  std::int64_t sync_timeout_ns = 20'000'000;  // the drives' SYNC monitor while enabled; 0 = off
  std::vector<EmulatedInput> inputs;  // applied in time order (stable), each once
};

struct EmulatorOptions {
  std::uint64_t seed = 1;  // encoder noise: master joint i uses derive_seed(seed, 2i), slave 2i+1
  std::size_t max_frames_per_poll = 4096;  // per bus, so that a flooded bus cannot stall poll()
  // A catch-up after a stall integrates at most this many periods in one poll (60 s at 1 kHz);
  // the rest of a longer gap is skipped, the plant at rest in it (every drive's monitors have cut
  // its torque long before). Bounds poll() when the clock jumps.
  std::uint64_t max_catch_up_periods = 60'000;
};

struct EmulatorCounters {
  std::uint64_t frames_received = 0;
  std::uint64_t syncs = 0;
  std::uint64_t periods = 0;     // plant steps
  std::uint64_t catch_up_periods = 0;  // of those, stepped without a SYNC (the daemon was late)
  std::uint64_t catch_up_skips = 0;    // gaps longer than max_catch_up_periods (time skipped)
  std::uint64_t handled = 0;     // taken by a node
  std::uint64_t rejected = 0;    // on a node's id but malformed or unexpected (the node counts why)
  std::uint64_t unclaimed = 0;   // no node of that bus listens to the id
  std::uint64_t error_frames = 0;
  // Sum over the drives of DriveNodeCounters::syncs_without_rpdo: late RPDOs, by the plant's truth.
  std::uint64_t syncs_without_rpdo = 0;
};

// The plant's truth over the periods that began with every emulated drive in operation enabled
// (teleoperation proper: not the start-up, not after a stop). Only with both sides emulated.
// The vcan tier compares it between a run over vcan and the same configuration in virtual time.
struct OperationTruth {
  double time_s = 0.0;                // plant time in operation
  double tracking_sq_s = 0.0;         // integral of |q_m - q_s|^2 over it (all joints), m^2 s
  double max_tracking_error_m = 0.0;  // max |q_m - q_s| of a joint, at the end of a period
  double slave_friction_J = 0.0;      // the slave's friction dissipated in it
  double slave_travel_m = 0.0;        // the slave joints' path length (sum |dq_s| per period)
  double master_travel_m = 0.0;       // the master joints' (the user's motion)
  // max |dv_s|/dt of a joint over a period: what safety.max_acceleration claims to bound
  double max_slave_acceleration = 0.0;
  double max_slave_speed = 0.0;  // max |v_s| of a joint at the end of a period (an align's bound)
  [[nodiscard]] double rms_tracking_error_m() const noexcept;
};

class DeviceEmulator {
 public:
  static constexpr std::size_t kMaxBuses = 8;

  // Node ids must be unique per bus and every bus name known; the setup is not kept.
  DeviceEmulator(const EmulatorSetup& setup, std::span<drivers::CanBus* const> buses,
                 const EmulatorOptions& options = {});
  DeviceEmulator(const DeviceEmulator&) = delete;
  DeviceEmulator& operator=(const DeviceEmulator&) = delete;

  // Powers the nodes on at the first call (boot-up), drains every bus and dispatches its frames,
  // then runs the nodes' timers (heartbeats, consumer and SYNC monitors) with `now_ns`.
  void poll(std::int64_t now_ns) noexcept;

  [[nodiscard]] int joints() const noexcept { return joints_; }
  // Only for a side the setup has axes for.
  [[nodiscard]] DriveNode& master_drive(int joint) noexcept { return axes_[static_cast<std::size_t>(joint)].node; }
  [[nodiscard]] DriveNode& slave_drive(int joint) noexcept {
    return axes_[axes_.size() - static_cast<std::size_t>(joints_) + static_cast<std::size_t>(joint)].node;
  }
  [[nodiscard]] ForceSensorNode* force_sensor() noexcept { return force_sensor_ ? &*force_sensor_ : nullptr; }
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  // The joint torques (N·m or N) the drives apply now.
  [[nodiscard]] JointVector master_torque() const noexcept;
  [[nodiscard]] JointVector slave_torque() const noexcept;
  [[nodiscard]] const EmulatorCounters& counters() const noexcept;
  [[nodiscard]] const OperationTruth& operation_truth() const noexcept { return truth_; }
  // Max over the periods so far of energy_delivered_net(plant) (energy_audit.hpp): less the tank's
  // initial energy, the run's energy created by the plant's truth (its passivity: <= 0).
  [[nodiscard]] double max_energy_delivered_net_J() const noexcept { return max_delivered_net_J_; }
  // What runs where, one line per bus: for the start-up message. Allocates.
  [[nodiscard]] std::string describe() const;

 private:
  struct Axis {
    bool master;
    int joint;
    std::size_t bus;
    std::string name;  // "master axis 0"
    DriveNode node;
    drivers::cia402::UnitConverter units;
    Encoder encoder;
    SimResponseTime response;
  };
  // The answer's ready time on a timed bus: `sync_ns` plus the node's response time.
  [[nodiscard]] std::int64_t answer_at(std::int64_t sync_ns, const SimResponseTime& response) noexcept;

  void dispatch(std::size_t bus, const drivers::ReceivedFrame& rx, std::int64_t now_ns) noexcept;
  void on_sync(std::size_t bus, std::int64_t sent_ns, std::int64_t now_ns) noexcept;
  [[nodiscard]] static double joint_torque(const Axis& axis, std::int16_t per_mille) noexcept;
  // Advances the plant over the period that begins at start_ns (bus time), each drive's torque as
  // it acted, split where one goes off.
  void advance_period(std::int64_t start_ns) noexcept;
  // The periods that ended a whole period before now_ns without a SYNC.
  void catch_up(std::int64_t now_ns) noexcept;
  void sample(Axis& axis) noexcept;
  // The sim.inputs events due by the plant's time.
  void apply_inputs() noexcept;
  [[nodiscard]] bool all_in_operation() const noexcept;

  std::vector<drivers::CanBus*> buses_;
  std::vector<drivers::MemoryBus::Endpoint*> timed_;  // per bus: the timed MemoryBus's endpoint, or null
  drivers::SplitMix64 response_random_{1};
  SimResponseTime force_sensor_response_{};
  std::vector<std::string> bus_labels_;
  int joints_ = 0;
  std::int64_t period_ns_ = 0;
  double period_s_ = 0.0;
  EmulatorOptions options_;
  drivers::canopen::CobIds cob_ids_;
  Plant plant_;
  std::vector<Axis> axes_;  // master axes 0..N-1, then slave axes 0..N-1 (a side may have none)
  std::optional<ForceSensorNode> force_sensor_;
  std::size_t force_sensor_bus_ = 0;
  std::array<double, drivers::ForceSensorConfig::kMaxAxes> force_reading_offset_{};

  bool powered_ = false;
  bool any_sync_ = false;
  std::int64_t period_start_ns_ = 0;  // send time of the SYNC that began the current period
  std::uint64_t period_buses_ = 0;    // bit per bus: its SYNC of the current period has come
  std::array<drivers::ReceivedFrame, 64> batch_{};
  mutable EmulatorCounters counters_{};
  OperationTruth truth_{};
  double max_delivered_net_J_ = 0.0;
  bool both_sides_ = false;
  struct InputEvent {
    double at_s;
    std::size_t axis;  // into axes_
    std::uint32_t mask;
    bool value;
  };
  std::vector<InputEvent> inputs_;  // in time order
  std::size_t next_input_ = 0;
};

}  // namespace teleop::sim
