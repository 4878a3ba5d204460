#pragma once
// One emulated CiA 402 drive node on a CanBus (the device side of drivers/cia402/drive.hpp):
//   - object dictionary: the table of object_dictionary.hpp (CiA 301: 0x1000, 0x1001, 0x1008,
//     0x1009, 0x100A, 0x1016, 0x1017, 0x1018; the PDO objects; manufacturer: 0x2001 inject fault,
//     0x2002 a writable label string; CiA 402: 0x603F, 0x6040, 0x6041,
//     0x6060, 0x6061, 0x6064, 0x606C, 0x6071, 0x6072, 0x6076, 0x6077, 0x6502), with an SDO server
//     for expedited and segmented transfers, both directions, that aborts unknown objects
//     (0x06020000) and sub-indices (0x06090011), writes to read-only objects (0x06010002), reads
//     of write-only ones (0x06010001), wrong sizes (0x06070012 too high, 0x06070013 too low,
//     0x06070010 size not indicated for an object shorter than 4 bytes, or a segmented length
//     other than indicated), values outside the table's limits (0x06090031 above, 0x06090032
//     below) or otherwise refused (0x06090030), a toggle bit not alternated (0x05030000), a
//     segmented transfer left silent for sdo_timeout_ns (0x05040000) and command specifiers it
//     does not serve (block transfers, segments with no transfer: 0x05040001);
//   - NMT slave: boot-up heartbeat at power-on and after reset node / reset communication, then
//     pre-operational; start, stop, enter pre-operational. SDO works in pre-operational and
//     operational, PDOs only in operational;
//   - heartbeat producer (0x1017) and consumer of the master's heartbeat (0x1016:01), SYNC monitor;
//   - CiA 402 power state machine driven by the controlword (RPDO1 or SDO 0x6040); the target
//     torque is clamped to 0x6072 (statusword bit 11 while it clamps);
//   - the quirks of real drives (options.quirks, drive_quirks.hpp), each off by default:
//     statusword bits that are not failures (7, 8, 10, 11, 14, 15), slow transitions, a fault at
//     power-on (persistent or clearable), remote (bit 9) clear, STO low (bit 4 clear, shutdown
//     refused), a late boot-up, no CST in 0x6502.
//
// Timing model: the RPDO1 received in a period is applied at the next SYNC (transmission type 1):
// the owner calls on_sync() for every SYNC, then sets the motion (set_motion()) and calls
// send_tpdos(); DeviceEmulator does this for all nodes of a bus in a fixed order.
//
// Choices where CiA 402 leaves room (the master client copes with all of them):
//   - only CST (mode 10) is implemented: 0x6060 accepts 0 (no mode) and 10, other values abort
//     with 0x06090030; enable operation in mode 0 is refused and the drive stays switched on;
//   - ready to switch on + enable operation goes to operation enabled (transitions 3 + 4);
//   - quick stop active stays until disable voltage (quick stop option code 5..8 behaviour, no
//     return through enable operation);
//   - leaving NMT operational switches the power stage off (switch on disabled) unless in fault;
//   - the heartbeat consumer (CiA 301: armed by the first heartbeat after configuration), the
//     SYNC monitor and RPDO1's deadline monitoring (CiA 301: the event timer 0x1400:05 of an RPDO;
//     armed by the first RPDO1 after it is written, restarted when operation is enabled; the last
//     two only while operational and operation enabled) all stop the motor: zero torque, fault,
//     EMCY (0x8130 heartbeat, 0xFF01 SYNC lost, 0x8250 RPDO timeout), error register set. The
//     torque goes off at the instant the monitor expires (torque_at()), the fault and its EMCY
//     when the node notices it: at its next poll(), frame or SYNC. EMCY is sent in
//     pre-operational and operational only (CiA 301 forbids it in stopped);
//   - reset communication restores 0x1016, 0x1017 and the PDO objects, not the drive state (a
//     fault survives it); reset node also restores the application (mode, controlword, torque,
//     fault cleared);
//   - PDO mapping objects accept only the default mapping (docs/design.md): COB-ID = the default one
//     (bit 31 may disable the PDO), transmission type 1, entries equal to the default entries.
//
// Real-time: everything after construction is noexcept and allocation-free; frames are sent at
// once on the bus, in the order the events happen.
#include <array>
#include <cstdint>
#include <span>
#include <string>

#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/can_frame.hpp"
#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/cia402/statusword.hpp"
#include "teleop/sim/drive_quirks.hpp"
#include "teleop/sim/object_dictionary.hpp"

namespace teleop::sim {

// EMCY error codes this emulator sends.
namespace emcy_code {
inline constexpr std::uint16_t error_reset = 0x0000;     // after a fault reset
inline constexpr std::uint16_t heartbeat_lost = 0x8130;  // CiA 301 life guard / heartbeat error
inline constexpr std::uint16_t sync_lost = 0xFF01;       // device specific: SYNC stayed away
inline constexpr std::uint16_t rpdo_timeout = 0x8250;    // CiA 301: RPDO timeout (0x1400:05 deadline)
inline constexpr std::uint16_t over_current = 0x2310;    // what fault_on_enable reports
}  // namespace emcy_code

// What a node did with a frame; the emulator counts by the most specific answer of its nodes.
enum class FrameFeed : std::uint8_t {
  not_for_us,  // another node's or another service's frame
  handled,     // a valid frame for this node, acted on
  sync,        // SYNC: the owner calls on_sync(), set_motion() and send_tpdos()
  unexpected,  // decodes, but not now: wrong NMT state, disabled PDO, our own transmit id (counted)
  malformed,   // on one of this node's ids but does not decode: wrong size, flags (counted)
};

enum class FaultCause : std::uint8_t { none, heartbeat_lost, sync_lost, injected, rpdo_timeout };

struct DriveNodeOptions {
  drivers::canopen::NodeId node = 1;  // 1..127
  drivers::canopen::CobIds cob_ids{};
  std::uint32_t rated_torque_mnm = 1000;       // 0x6076 at power-on
  std::int64_t sync_timeout_ns = 20'000'000;   // SYNC monitor while enabled; 0 = off
  std::uint16_t default_heartbeat_ms = 0;      // 0x1017 after (re)boot; CiA 301 default 0 = off
  std::uint32_t device_type = 0x0002'0192;     // 0x1000: CiA 402 (0x192), servo drive (2)
  DriveIdentity identity{};                    // 0x1018
  std::string device_name = "teleop emulated CiA 402 drive";  // 0x1008 (at most kMaxValueBytes)
  std::string hardware_version = "emulator";                  // 0x1009
  std::string software_version = "teleop-vcan-sim";           // 0x100A
  std::uint16_t max_torque_per_mille = 0x7FFF;  // 0x6072 at power-on: the torque is clamped to it
  std::int64_t sdo_timeout_ns = 1'000'000'000;  // a segmented transfer silent this long: 0x05040000
  DriveQuirks quirks{};
  // TPDO3 (0x60FD digital inputs) on at power-on: a drive set up to send its inputs. Off, it is
  // disabled (0x1802:01 bit 31) until the master maps and enables it.
  bool tpdo3 = false;
};

// Fault injection for tests and experiments. Changing a knob takes effect at the next event.
struct DriveNodeFaults {
  bool boot_up = true;     // false: the next NMT reset leaves the node silent (never boots)
  bool heartbeat = true;   // false: the heartbeat producer stays silent
  bool tpdos = true;       // false: no TPDO1/TPDO2/TPDO3 at SYNC
  bool tpdo3 = true;       // false: no TPDO3 at SYNC (the inputs' frame lost, the others sent)
  std::uint16_t abort_sdo_index = 0;  // != 0: every SDO request to this index is aborted with...
  std::uint32_t abort_sdo_code = drivers::canopen::sdo_abort::general;  // ...this code
  bool fault_on_enable = false;  // enable operation → fault with EMCY 0x2310
  std::uint16_t silent_sdo_index = 0;  // != 0: SDO requests to this index get no answer at all
  // Objects the drive lacks (0: unused): requests abort with 0x06020000, as for any unknown one.
  std::array<std::uint16_t, 4> missing_objects{};
  std::uint16_t keeps_sdo_index = 0;  // != 0: a valid write to this index is confirmed, but...
  std::uint32_t keeps_sdo_value = 0;  // ...the object takes this value (a drive that clamps silently)
  bool ignores_switch_on = false;  // switch on (transition 3) is not carried out: stays ready
};

struct DriveNodeCounters {
  std::uint64_t frames_handled = 0;
  std::uint64_t malformed = 0;
  std::uint64_t unexpected = 0;
  std::uint64_t syncs = 0;
  std::uint64_t sdo_requests = 0;
  std::uint64_t sdo_aborts_sent = 0;
  std::uint64_t boot_ups_sent = 0;
  std::uint64_t heartbeats_sent = 0;
  std::uint64_t emcys_sent = 0;
  std::uint64_t tpdos_sent = 0;
  std::uint64_t enables_refused = 0;  // enable operation while not in CST
  std::uint64_t commands_refused = 0;  // controlwords a quirk ignored (remote clear, STO low)
  std::uint64_t send_failures = 0;    // the bus refused a frame (it is lost)
  // SYNCs in operation enabled with no RPDO1 since the SYNC before: the torque latched is the
  // one before (a late RPDO, on a timed bus, waits for the next SYNC).
  std::uint64_t syncs_without_rpdo = 0;
};

class DriveNode {
 public:
  static constexpr std::uint32_t kPdoDisabled = drivers::canopen::pdo_invalid;  // bit 31 of a PDO COB-ID
  static constexpr std::size_t kMaxValueBytes = 64;  // the longest object value (strings)
  static constexpr std::uint32_t kModeBitCst = 1U << 9U;  // 0x6502 bit 9: cyclic sync. torque

  // Throws a parameter Error for a node id outside 1..127 or a rated torque of 0. The node is
  // powered off (silent) until power_on().
  DriveNode(drivers::CanBus& bus, const DriveNodeOptions& options);

  // Boots: boot-up heartbeat (unless faults().boot_up is false), then pre-operational.
  void power_on(std::int64_t now_ns) noexcept;

  // Every received frame of the bus (error frames included; they are not for us).
  [[nodiscard]] FrameFeed on_frame(const drivers::CanFrame& frame, std::int64_t now_ns) noexcept;
  // SYNC: applies the newest RPDO1 (controlword → state machine, target torque latched).
  void on_sync(std::int64_t now_ns) noexcept;
  // Position actual (0x6064, counts) and velocity actual (0x606C) as sampled at this SYNC.
  void set_motion(std::int32_t position_counts, std::int32_t velocity) noexcept;
  // The drive's digital inputs (0x60FD), as a switch wired to it sets them; sent in TPDO3.
  void set_digital_inputs(std::uint32_t bits) noexcept { digital_inputs_ = bits; }
  [[nodiscard]] std::uint32_t digital_inputs() const noexcept { return digital_inputs_; }
  // TPDO1 (statusword, position), TPDO2 (velocity, torque actual) and TPDO3 (digital inputs),
  // in NMT operational only.
  void send_tpdos() noexcept;
  // Timers: heartbeat producer, heartbeat consumer, SYNC monitor, RPDO deadline. Call at least
  // once per period.
  void poll(std::int64_t now_ns) noexcept;
  // The torque (per mille) the motor produces at time t, for a t not before the last SYNC (the
  // plant integrates from there): the latched torque until a monitor expires, even one the node
  // has not noticed yet (a real drive's timer runs on its own; this node looks at it when polled),
  // 0 from that instant.
  [[nodiscard]] std::int16_t torque_at(std::int64_t t_ns) const noexcept;
  // The first instant after t at which torque_at() changes by itself (a monitor expiring, or the
  // expiry of one already noticed), or INT64_MAX: where the plant splits its step.
  [[nodiscard]] std::int64_t next_torque_change_ns(std::int64_t t_ns) const noexcept;

  // Enters fault now: zero torque, EMCY `error_code`, error register set.
  void inject_fault(std::uint16_t error_code, std::int64_t now_ns) noexcept;
  // The drive's own quick-stop input (a switch, not the bus): operation enabled → quick stop
  // active now; in any other state nothing happens.
  void quick_stop_input(std::int64_t now_ns) noexcept;
  [[nodiscard]] DriveNodeFaults& faults() noexcept { return faults_; }
  // The quirks, changed while running: remote_clear (switched to local control), voltage_missing
  // (STO pulled, released), the statusword bits and slow_transitions_ms take effect at the next
  // event; fault_at_power_on and late_boot_ms at the next reset or boot.
  [[nodiscard]] DriveQuirks& quirks() noexcept { return options_.quirks; }

  // ---- observation
  [[nodiscard]] drivers::canopen::NodeId node() const noexcept { return options_.node; }
  [[nodiscard]] bool powered() const noexcept { return powered_; }
  // boot_up while not booted (powered off, or stuck in a reset with faults().boot_up false).
  [[nodiscard]] drivers::canopen::NmtState nmt_state() const noexcept { return nmt_; }
  [[nodiscard]] drivers::cia402::DriveState drive_state() const noexcept { return power_; }
  [[nodiscard]] std::uint16_t statusword() const noexcept;
  [[nodiscard]] std::uint16_t controlword() const noexcept { return controlword_; }
  [[nodiscard]] std::int8_t mode_of_operation() const noexcept { return mode_; }
  [[nodiscard]] std::int16_t target_torque_per_mille() const noexcept { return target_torque_; }
  // The torque the motor produces now: the one latched at the last SYNC, in operation enabled
  // and NMT operational; 0 otherwise (this is also 0x6077 torque actual).
  [[nodiscard]] std::int16_t applied_torque_per_mille() const noexcept;
  [[nodiscard]] std::uint32_t rated_torque_mnm() const noexcept { return rated_torque_mnm_; }
  [[nodiscard]] std::uint8_t error_register() const noexcept { return error_register_; }
  [[nodiscard]] FaultCause fault_cause() const noexcept { return fault_cause_; }
  [[nodiscard]] std::uint16_t last_emcy_code() const noexcept { return last_emcy_code_; }
  [[nodiscard]] std::uint16_t heartbeat_producer_ms() const noexcept { return heartbeat_ms_; }
  [[nodiscard]] std::uint32_t consumer_heartbeat() const noexcept { return consumer_; }  // 0x1016:01
  [[nodiscard]] const DriveNodeCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const DriveNodeOptions& options() const noexcept { return options_; }
  [[nodiscard]] std::uint16_t error_code() const noexcept { return error_code_; }  // 0x603F
  [[nodiscard]] std::uint16_t max_torque_per_mille() const noexcept { return max_torque_; }
  // What an SDO upload of `entry` returns now: its bytes (little-endian; strings without a NUL)
  // in `out`, and their count.
  [[nodiscard]] std::size_t read_value(const OdEntry& entry, std::span<std::uint8_t> out) const noexcept;

 private:
  // PDOs of the default mapping: RPDO1 (0x1400/0x1600), TPDO1 (0x1800/0x1A00), TPDO2 (0x1801/0x1A01),
  // TPDO3 (0x1802/0x1A02, digital inputs; off at power-on unless options.tpdo3).
  enum PdoSlot : std::uint8_t { kRpdo1, kTpdo1, kTpdo2, kTpdo3, kPdoSlots };
  struct PdoObjects {
    std::uint32_t cob_id = 0;  // 0x1400/0x18xx:01, bit 31 = disabled
    std::uint8_t transmission_type = 1;
    std::uint16_t event_timer_ms = 0;       // 0x14xx:05 (RPDO1 only here): deadline, 0 = off
    std::uint8_t count = 0;                 // 0x16xx/0x1Axx:00
    std::array<std::uint32_t, 2> entries{};  // 0x16xx/0x1Axx:01..02 (index << 16 | sub << 8 | bits)
  };

  void send(const drivers::CanFrame& frame) noexcept;
  void boot(std::int64_t now_ns) noexcept;
  void reset_communication() noexcept;
  void reset_application() noexcept;
  void set_nmt(drivers::canopen::NmtState state) noexcept;
  [[nodiscard]] FrameFeed on_nmt(const drivers::canopen::NmtMessage& message, std::int64_t now_ns) noexcept;
  [[nodiscard]] FrameFeed on_sdo_frame(const drivers::CanFrame& frame, std::int64_t now_ns) noexcept;
  [[nodiscard]] FrameFeed on_rpdo1(const drivers::CanFrame& frame, std::int64_t now_ns) noexcept;
  void on_consumer_heartbeat(std::int64_t now_ns) noexcept;
  // A segmented transfer in progress (CiA 301: one per SDO channel).
  struct SdoTransfer {
    enum class Kind : std::uint8_t { none, download, upload } kind = Kind::none;
    const OdEntry* entry = nullptr;
    bool toggle = false;          // of the next segment
    std::uint32_t length = 0;     // download: bytes indicated (0 = not); upload: bytes to send
    std::uint32_t offset = 0;     // bytes received / sent
    std::int64_t last_ns = 0;     // the last request of the transfer
    std::array<std::uint8_t, kMaxValueBytes> data{};
  };
  void answer_sdo(const drivers::canopen::SdoMessage& request, std::int64_t now_ns) noexcept;
  void on_sdo_segment(const drivers::canopen::SdoMessage& request, std::int64_t now_ns) noexcept;
  // Checks length, limits and writes; sends the response (to `last_segment` when a segmented
  // download ends, else the expedited one) or the abort.
  void finish_download(const OdEntry& entry, std::span<const std::uint8_t> bytes, bool size_indicated,
                       const drivers::canopen::SdoMessage* last_segment, std::int64_t now_ns) noexcept;
  [[nodiscard]] std::uint32_t supported_modes() const noexcept;
  void set_power(drivers::cia402::DriveState state, std::int64_t now_ns) noexcept;
  void send_sdo_abort(std::uint16_t index, std::uint8_t subindex, std::uint32_t code) noexcept;
  // 0 = written; otherwise the SDO abort code.
  [[nodiscard]] std::uint32_t write_object(std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                                           std::int64_t now_ns) noexcept;
  [[nodiscard]] std::uint32_t read_object(std::uint16_t index, std::uint8_t subindex) const noexcept;
  [[nodiscard]] std::uint32_t write_pdo_object(std::uint16_t index, std::uint8_t subindex,
                                               std::uint32_t value) noexcept;
  [[nodiscard]] bool pdo_active(PdoSlot slot) const noexcept;
  [[nodiscard]] std::uint32_t consumer_node() const noexcept { return (consumer_ >> 16U) & 0xFFU; }
  void apply_controlword(std::uint16_t controlword, std::int64_t now_ns) noexcept;
  // `off_ns`: when the torque went off (a monitor's expiry, noticed at now_ns); default now.
  void raise_fault(FaultCause cause, std::uint16_t error_code, std::int64_t now_ns,
                   std::int64_t off_ns = INT64_MIN) noexcept;
  // Heartbeat consumer, SYNC monitor, RPDO deadline: faults for those expired by now_ns.
  void supervise(std::int64_t now_ns) noexcept;
  [[nodiscard]] bool producing() const noexcept;
  // The earliest expiry of the monitors that would cut the torque now; INT64_MAX when none.
  [[nodiscard]] std::int64_t monitor_cutoff_ns() const noexcept;
  [[nodiscard]] std::int64_t rpdo_deadline_ns() const noexcept;
  [[nodiscard]] std::int64_t sync_deadline_ns() const noexcept;
  [[nodiscard]] std::int64_t consumer_deadline_ns() const noexcept;
  void send_emcy(std::uint16_t error_code) noexcept;
  void send_boot_up(std::int64_t now_ns) noexcept;

  drivers::CanBus& bus_;
  DriveNodeOptions options_;
  DriveNodeFaults faults_{};
  std::array<PdoObjects, kPdoSlots> default_pdos_{};
  std::array<PdoObjects, kPdoSlots> pdos_{};
  std::uint16_t sdo_request_id_;
  std::uint16_t sdo_response_id_;
  std::uint16_t heartbeat_id_;
  std::uint16_t emcy_id_;

  bool powered_ = false;
  drivers::canopen::NmtState nmt_ = drivers::canopen::NmtState::boot_up;

  // Communication objects.
  std::uint16_t heartbeat_ms_ = 0;      // 0x1017
  std::array<std::uint8_t, kMaxValueBytes> label_{};  // kUserLabelIndex (empty at power-on)
  std::size_t label_size_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
  std::uint32_t consumer_ = 0;          // 0x1016:01
  bool consumer_armed_ = false;         // a heartbeat of the consumer node arrived since configuration
  std::int64_t consumer_last_ns_ = 0;

  // Application objects.
  drivers::cia402::DriveState power_ = drivers::cia402::DriveState::switch_on_disabled;
  std::uint16_t controlword_ = 0;       // 0x6040, last applied
  std::int8_t mode_ = 0;                // 0x6060 / 0x6061
  std::int16_t target_torque_ = 0;      // 0x6071, newest received
  std::int16_t latched_torque_ = 0;     // target torque as latched at the last SYNC
  std::uint32_t rated_torque_mnm_;      // 0x6076
  std::int32_t position_counts_ = 0;    // 0x6064
  std::uint32_t digital_inputs_ = 0;    // 0x60FD
  std::int32_t velocity_ = 0;           // 0x606C
  std::uint8_t error_register_ = 0;     // 0x1001
  FaultCause fault_cause_ = FaultCause::none;
  std::uint16_t last_emcy_code_ = 0;

  bool rpdo_pending_ = false;           // an RPDO1 arrived since the last SYNC
  std::uint16_t pending_controlword_ = 0;
  std::int64_t last_sync_ns_ = 0;
  bool rpdo_deadline_armed_ = false;    // an RPDO1 arrived since 0x1400:05 was set (CiA 301)
  std::int64_t last_rpdo_ns_ = 0;       // when (or when operation was last enabled)
  // The torque a monitor cut at off_ns_ (noticed later): the plant still integrates it before then.
  std::int64_t off_ns_ = INT64_MIN;
  std::int16_t off_torque_ = 0;

  // Quirks, SDO, CiA 402 extras.
  SdoTransfer transfer_{};
  std::uint16_t error_code_ = 0;        // 0x603F: the last fault's code, 0 after a reset
  std::uint16_t max_torque_ = 0x7FFF;   // 0x6072
  bool torque_clamped_ = false;         // the latched torque was limited by 0x6072 (bit 11)
  std::uint64_t quirk_syncs_ = 0;       // SYNCs since power-on: the toggling bits' clock
  bool power_pending_ = false;          // slow_transitions_ms: a state change not shown yet
  drivers::cia402::DriveState pending_power_ = drivers::cia402::DriveState::switch_on_disabled;
  std::int64_t power_due_ns_ = 0;
  bool boot_pending_ = false;           // late_boot_ms: the boot-up is still to come
  std::int64_t boot_due_ns_ = 0;

  DriveNodeCounters counters_{};
};

[[nodiscard]] const char* fault_cause_name(FaultCause cause) noexcept;

}  // namespace teleop::sim
