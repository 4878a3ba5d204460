#pragma once
// CiA 402 drive client: start-up, enable, shutdown, quick stop and fault reset of one drive node as
// a non-blocking state machine driven by received frames and the current time, so that many drives
// start in parallel over one bus. The per-cycle PDO path is DrivePdo (cyclic.hpp), owned here.
//
// Driving it (start-up loop, once per period):  send SYNC → feed every received frame to
// on_frame() → send the frames poll() returns. While a sequence runs the client owns RPDO1 (it
// sends the controlword with zero torque); in operation_enabled the caller sends RPDO1 itself via
// cyclic().command_frame(controlword::enable_operation, torque).
//
// Start-up (docs/design.md "CAN profile"): NMT reset communication → boot-up → device check
// (check_device: 0x1000, 0x6502, 0x1018) → SDO configuration
// (0x6060 = CST, 0x1017 producer time, 0x1016:01 consumer time, optional default PDO mapping,
// RPDO1 deadline 0x1400:05, extra writes each read back) → NMT start → first statusword (fault → fault reset
// 0x00, 0x80) → controlword 0x06 → 0x07 → 0x0F, each step waiting for its statusword. Any failure stops in step `failed`
// with a Failure naming the step and the reason; failure_message() formats it.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/canopen/heartbeat.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/drivers/cia402/statusword.hpp"

namespace teleop::drivers::cia402 {

struct SdoWrite {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t value = 0;
  std::uint8_t size = 0;  // 1, 2 or 4 bytes
  // Where the entry was configured ("lab.yaml:31:9 (devices.master.axes[0].sdo[1])"), named by
  // every failure of it; empty for the client's own writes.
  std::string origin{};
  bool operator==(const SdoWrite&) const = default;
};

// CiA 301 0x1018 identity object, subs 1-4.
enum class IdentityField : std::uint8_t { vendor, product, revision, serial };
inline constexpr std::size_t kIdentityFields = 4;
[[nodiscard]] std::string_view identity_field_name(IdentityField field) noexcept;

// Identity values a lab expects of a drive (the axis's `identity:`); an empty field is not checked.
struct ExpectedIdentity {
  std::array<std::optional<std::uint32_t>, kIdentityFields> fields{};
  [[nodiscard]] bool any() const noexcept {
    for (const auto& f : fields) {
      if (f) return true;
    }
    return false;
  }
  bool operator==(const ExpectedIdentity&) const = default;
};

// What the start-up read from the drive before configuring it (check_device). Plain values: it
// is copied out of the cycle thread for the log and the calibration record.
struct DeviceIdentity {
  bool device_type_read = false;
  std::uint32_t device_type = 0;  // 0x1000; low 16 bits 0x0192 = CiA 402
  bool supported_modes_read = false;  // false: the drive has no 0x6502 (a warning)
  std::uint32_t supported_modes = 0;  // 0x6502; bit 9 = cyclic synchronous torque
  bool identity_read = false;         // false: the drive has no 0x1018 (a warning)
  std::array<std::optional<std::uint32_t>, kIdentityFields> fields{};  // subs 1-4 (2-4 optional)
  bool operator==(const DeviceIdentity&) const = default;
};

struct DriveConfig {
  canopen::NodeId node = 0;  // 1..127
  std::string name;          // e.g. "slave axis 0"; named in every message
  canopen::CobIds cob_ids{};
  std::int8_t mode_of_operation = kModeCyclicSynchronousTorque;
  std::uint16_t heartbeat_producer_ms = 100;    // written to 0x1017; 0 = no heartbeat monitoring
  std::int64_t heartbeat_timeout_ns = 0;        // 0 = 3 × heartbeat_producer_ms
  canopen::NodeId consumer_heartbeat_node = 0;  // 0x1016:01: the master's heartbeat node; 0 = skip
  std::uint16_t consumer_heartbeat_ms = 0;
  bool write_pdo_mapping = false;  // write the default TPDO1/TPDO2/RPDO1 mapping (type 1, sync)
  // RPDO1's event timer, 0x1400:05 (UNSIGNED16 ms). CiA 301: for an RPDO it is deadline
  // monitoring, so a drive that gets no RPDO1 for this long stops producing torque by itself
  // (a stall of the master is bounded in the drive). 0 = not written. A drive that aborts the
  // write lacks it, and the start-up fails: the fallback, the communication-error reaction 0x6007
  // (abort connection option code), is not implemented.
  std::uint16_t rpdo_deadline_ms = 0;
  std::vector<SdoWrite> extra_sdo_writes;  // vendor settings (`sdo:`), written last, each read back
  // Before any write: read 0x1000 (refuse a device that is not CiA 402), 0x6502 (refuse one
  // without mode_of_operation; absent: a warning) and 0x1018 (checked against `identity`;
  // absent: a warning). Off by default for hand-fed tests; teleopd always turns it on.
  bool check_device = false;
  ExpectedIdentity identity;
  std::int64_t boot_up_timeout_ns = 500'000'000;
  std::int64_t sdo_timeout_ns = 100'000'000;
  std::int64_t state_timeout_ns = 500'000'000;  // per controlword step
  std::uint32_t fault_reset_attempts = 1;       // during start-up, when the drive starts in fault
};

enum class DriveStep : std::uint8_t {
  idle,                 // nothing started
  reset_communication,  // NMT reset communication sent, waiting for the boot-up
  configure,            // SDO writes
  nmt_start,            // NMT start sent, waiting for the first statusword (TPDO1)
  fault_reset,          // controlword 0x00, then 0x80, until the fault clears
  shutdown,             // 0x06, waiting for ready to switch on
  switch_on,            // 0x07, waiting for switched on
  enable_operation,     // 0x0F, waiting for operation enabled
  operation_enabled,    // resting: the caller's cycle owns RPDO1
  disable_operation,    // 0x07, waiting for switched on (way back; then shutdown, then NMT stop)
  stopped,              // resting: drive ready to switch on or lower, NMT stop sent
  quick_stop,           // 0x02, waiting for quick stop active or switch on disabled
  quick_stopped,        // resting
  disabled,             // resting: NMT operational, drive switch on disabled (after fault reset)
  failed,               // resting: see failure()
};

enum class DriveSequence : std::uint8_t {
  none,
  startup,
  enable,
  shutdown,
  quick_stop,
  fault_reset
};

enum class FailureReason : std::uint8_t {
  none,
  no_boot_up,            // no boot-up heartbeat within boot_up_timeout_ns
  sdo_abort,             // the drive refused an SDO write
  sdo_timeout,           // no SDO response within sdo_timeout_ns
  no_feedback,           // no statusword (TPDO1) within state_timeout_ns
  state_timeout,         // statusword did not reach the step's target within state_timeout_ns
  drive_fault,           // statusword reports fault / fault reaction active
  fault_not_cleared,     // fault reset did not clear the fault
  heartbeat_lost,        // no heartbeat within the heartbeat timeout
  unexpected_boot_up,    // the node rebooted in the middle of a sequence
  unexpected_nmt_state,  // heartbeat reports stopped / pre-operational after NMT start
  unexpected_state,      // the drive left operation enabled on its own (not a fault)
  not_a_drive,           // 0x1000 unreadable or not CiA 402 (failure.sdo holds the read)
  mode_not_supported,    // 0x6502 lacks the configured mode (failure.sdo.value: the modes)
  identity_mismatch,     // 0x1018 differs from the configured identity (identity_* below)
  readback_mismatch,     // an `sdo:` entry read back a different value (failure.sdo: the read)
  not_remote,            // statusword bit 9 (remote) clear: the drive ignores the bus
  voltage_missing,       // statusword bit 4 (voltage enabled) clear: STO low or no power stage
};

struct Failure {
  DriveStep step = DriveStep::idle;
  FailureReason reason = FailureReason::none;
  DriveSequence sequence = DriveSequence::none;
  canopen::SdoResult sdo{};      // sdo_abort / sdo_timeout
  std::uint16_t statusword = 0;  // last statusword (valid when have_statusword)
  bool have_statusword = false;
  std::uint16_t controlword = 0;  // last controlword sent
  std::int64_t waited_ns = 0;     // how long the step waited
  std::optional<canopen::Emcy> last_emcy;
  std::optional<canopen::NmtState> last_nmt_state;
  int sdo_entry = -1;  // the failing entry of DriveConfig::extra_sdo_writes, -1 = none
  std::optional<std::uint16_t> error_code;  // 0x603F, read after a fault at start-up
  IdentityField identity_field = IdentityField::vendor;  // identity_mismatch
  std::uint32_t identity_expected = 0;
  std::optional<std::uint32_t> identity_found;  // nullopt: the drive does not have it
};

// What DriveClient::on_frame did with a frame.
enum class DriveFeed : std::uint8_t {
  not_for_us,  // another node's, or no service of this client
  taken,       // this node's heartbeat, EMCY, SDO response or TPDO, acted on
  rejected,    // on one of this node's ids, but malformed or not expected now (counted, ignored)
};

struct DriveClientCounters {
  std::uint64_t frames_ignored = 0;    // this node's ids, but nothing to do with them in this step
  std::uint64_t outbox_overflows = 0;  // must stay 0; a bug if not
  std::uint64_t emergencies = 0;       // EMCYs of this node with an error (error reset 0x0000 not counted)
};

class DriveClient {
 public:
  static constexpr std::size_t kMaxSdoWrites = 40;
  // Reads before the writes (0x1000, 0x6502, 0x1018:1-4) and a read-back per `sdo:` entry.
  static constexpr std::size_t kMaxBootTransfers = 2 * kMaxSdoWrites + 6;

  // Validates the configuration; throws a parameter Error naming the node and the field.
  explicit DriveClient(DriveConfig config);

  // Sequences. Each returns false (and changes nothing) when not allowed in the current step.
  [[nodiscard]] bool begin_startup(std::int64_t now_ns) noexcept;   // from idle, stopped, failed
  [[nodiscard]] bool begin_enable(std::int64_t now_ns) noexcept;    // from disabled, quick_stopped
  [[nodiscard]] bool begin_shutdown(std::int64_t now_ns) noexcept;  // once NMT is started
  [[nodiscard]] bool begin_quick_stop(std::int64_t now_ns) noexcept;   // once NMT is started
  [[nodiscard]] bool begin_fault_reset(std::int64_t now_ns) noexcept;  // once NMT is started
  // Ends a start-up that has not reached NMT start yet (begin_shutdown and begin_quick_stop need
  // NMT started): NMT stop, then resting in stopped.
  [[nodiscard]] bool abort_startup(std::int64_t now_ns) noexcept;

  // Every received frame; frames for other nodes are ignored cheaply. Says what it did with it,
  // so that the caller can count the frames nobody took.
  DriveFeed on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;
  // Once per period, after SYNC: checks timeouts and returns the frames to send now (valid until
  // the next call).
  [[nodiscard]] std::span<const CanFrame> poll(std::int64_t now_ns) noexcept;

  [[nodiscard]] DriveStep step() const noexcept { return step_; }
  [[nodiscard]] DriveSequence sequence() const noexcept { return sequence_; }
  // A sequence is running: the client owns RPDO1.
  [[nodiscard]] bool busy() const noexcept;
  [[nodiscard]] bool failed() const noexcept { return step_ == DriveStep::failed; }
  [[nodiscard]] const Failure& failure() const noexcept { return failure_; }
  // "node 3 (slave axis 0): SDO write 0x6060:00 = 10 refused: abort 0x06090030 value range of
  // parameter exceeded". Empty when not failed. Allocates: not for the cycle.
  [[nodiscard]] std::string failure_message() const;
  // The same text from a copy of the failure record, e.g. one taken on another thread.
  [[nodiscard]] static std::string describe_failure(const DriveConfig& config, const Failure& failure);

  [[nodiscard]] DrivePdo& cyclic() noexcept { return pdo_; }
  [[nodiscard]] const DrivePdo& cyclic() const noexcept { return pdo_; }
  // The COB-IDs on_frame() acts on (everything else is not_for_us): heartbeat, EMCY, SDO response,
  // TPDO1, TPDO2, in that order. Taken from the codec's encoders and the PDO mappings the client
  // decodes with, so a receiver can route frames here by id (the daemon's FeedbackCollector).
  [[nodiscard]] std::array<std::uint16_t, 5> consumed_cob_ids() const noexcept {
    const auto id = [](const CanFrame& frame) { return static_cast<std::uint16_t>(frame.id); };
    const canopen::NodeId n = config_.node;
    const canopen::CobIds& ids = config_.cob_ids;
    return {id(canopen::encode_heartbeat({n, canopen::NmtState::operational}, ids)),
            id(canopen::encode_emcy({n}, ids)),
            id(canopen::encode_sdo({canopen::SdoKind::download_response, n}, false, ids)),
            pdo_.tpdo1().cob_id, pdo_.tpdo2().cob_id};
  }
  // What the start-up read of the drive (check_device); valid once the configuration step began
  // its writes. describe_identity() formats it with its warnings for the log.
  [[nodiscard]] const DeviceIdentity& identity() const noexcept { return identity_; }
  // "node 1 (master axis 0): device type 0x00020192 (CiA 402), supported modes cyclic synchronous
  // torque (cst), vendor 0x000000FB, product ..., revision ..., serial ..." plus "; warning: ..."
  // for each of 0x6502 and 0x1018 the drive lacks.
  [[nodiscard]] static std::string describe_identity(const DriveConfig& config,
                                                     const DeviceIdentity& identity);
  [[nodiscard]] const DriveConfig& config() const noexcept { return config_; }
  [[nodiscard]] const DriveClientCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const canopen::SdoClient& sdo() const noexcept { return sdo_; }
  [[nodiscard]] std::optional<canopen::Emcy> last_emcy() const noexcept { return emcy_.last(); }

 private:
  void enter(DriveStep step, std::int64_t now_ns) noexcept;
  void fail(FailureReason reason, std::int64_t now_ns) noexcept;
  void fail_with_error_code(FailureReason reason, std::int64_t now_ns) noexcept;
  void queue(const CanFrame& frame) noexcept;
  // One SDO transfer of the configuration step: a check read, a write, or a write's read-back.
  enum class BootKind : std::uint8_t { device_type, supported_modes, identity, write, read_back };
  struct BootTransfer {
    BootKind kind = BootKind::write;
    std::uint16_t index = 0;
    std::uint8_t subindex = 0;
    std::uint32_t value = 0;
    std::uint8_t size = 0;
    int entry = -1;  // index into config_.extra_sdo_writes, -1 = the client's own
  };
  void send_next_sdo(std::int64_t now_ns) noexcept;
  void on_boot_transfer_done(std::int64_t now_ns) noexcept;  // configure: an SDO transfer ended
  [[nodiscard]] FailureReason power_up_timeout_reason() const noexcept;
  [[nodiscard]] bool sdo_timed_out(std::int64_t now_ns) noexcept;
  void on_statusword(std::int64_t now_ns) noexcept;
  void on_heartbeat(const canopen::HeartbeatEvent& hb, std::int64_t now_ns) noexcept;
  void check_timeouts(std::int64_t now_ns) noexcept;
  [[nodiscard]] std::uint16_t step_controlword() const noexcept;

  DriveConfig config_;
  canopen::SdoClient sdo_;
  DrivePdo pdo_;
  canopen::HeartbeatConsumer heartbeat_;
  canopen::EmcyConsumer emcy_;
  std::array<BootTransfer, kMaxBootTransfers> boot_{};
  std::size_t boot_count_ = 0;
  std::size_t next_sdo_ = 0;
  DeviceIdentity identity_{};
  bool reading_error_code_ = false;  // a fault in the start-up: 0x603F upload in progress, then fail
  FailureReason pending_failure_ = FailureReason::none;  // given once the 0x603F read ends
  std::optional<std::uint16_t> failure_error_code_;       // the 0x603F read, for the next fail()
  IdentityField failure_identity_field_ = IdentityField::vendor;
  std::int64_t heartbeat_timeout_ns_ = 0;

  DriveStep step_ = DriveStep::idle;
  DriveSequence sequence_ = DriveSequence::none;
  std::int64_t step_started_ns_ = 0;
  std::uint32_t fault_resets_left_ = 0;
  bool fault_reset_edge_low_sent_ = false;  // 0x00 sent; 0x80 next gives the rising edge
  bool statusword_seen_in_step_ = false;
  bool nmt_started_ = false;
  bool nmt_reset_sent_ = false;  // poll() has handed out the NMT reset of this start-up  // NMT start sent and no NMT stop since: RPDOs are meaningful
  std::uint16_t last_controlword_ = 0;

  Failure failure_{};
  DriveClientCounters counters_{};

  static constexpr std::size_t kOutboxCapacity = 8;
  std::array<CanFrame, kOutboxCapacity> queued_{};
  std::size_t queued_count_ = 0;
  std::array<CanFrame, kOutboxCapacity> outgoing_{};
};

[[nodiscard]] std::string_view step_name(DriveStep step) noexcept;

}  // namespace teleop::drivers::cia402
